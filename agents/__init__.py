"""Learners, their evaluation and the comparisons, each in a room of its own (imports point down):
``compare`` (planners against learners, ``logpush mission``), ``imitation`` (planner and teacher
demonstrations as zarr / LeRobot datasets, BC, DAgger, Diffusion Policy), ``first_order`` (SHAC
and APG through the differentiable step), ``rl`` (Stable-Baselines3 baselines over seeds),
``evaluation`` (suites, rollouts in LogPush or gym-pusht, run files, interval statistics),
``calibrate`` (the model fitted to gym-pusht) and ``executor`` (local or Ray jobs)."""
