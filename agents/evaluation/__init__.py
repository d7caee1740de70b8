"""What every learner and planner is measured with: seeded task suites, rollouts on a suite,
the run-directory files, interval statistics over seeds and learning-curve plots."""
