"""The Stable-Baselines3 baseline on the LogPush envs: the SB3 adapter over the
batched JAX env, hyperparameter presets, the rho curriculum, training, seeded
task suites, evaluation and an agent wrapper with the controllers' ``act`` API."""
