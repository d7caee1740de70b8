"""Model-free RL compiled with the env: rejax's PPO and SAC over the gymnax adapter
(``logpush_env.gymnax_env``), the learner and the env's steps one XLA program."""
