"""Model-free RL with Stable-Baselines3: the adapter over the batched JAX env, presets, the
rho curriculum, training, sweeps over seeds and the trained model as a controller."""
