"""First-order policy learning through the smoothed step: SHAC (Xu et al., ICLR 2022) and
APG (Brax-style, no critic), in JAX with equinox networks and optax optimisers."""
