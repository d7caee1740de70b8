"""LogPush: push-T with log-domain quasi-dynamic contact.

Importing the package registers the Gymnasium ids ``logpush_env/PushT-v0``,
``logpush_env/PushTNoRot-v0`` and ``logpush_env/PushBox-v0``.  Two process-wide
JAX settings come with the import:

- ``jax_enable_x64``: the physics runs in float64 (float32 is too coarse for the
  contact solve);
- ``jax_cpu_enable_async_dispatch = False`` (takes effect only if no JAX computation
  ran before the import): a single env step is a small computation whose cost is
  mostly dispatch, and JAX's asynchronous CPU dispatch makes it 1.5-3x slower.  To
  keep it, set it back to True after the import, before the first JAX computation.
"""
import jax

jax.config.update("jax_enable_x64", True)
jax.config.update("jax_cpu_enable_async_dispatch", False)

from .dynamics import StepResult, problem_data, step  # noqa: E402
from .params import PRESETS, ModelParams, preset  # noqa: E402
from .registration import ENV_IDS, register_envs  # noqa: E402

register_envs()

__all__ = ["ENV_IDS", "PRESETS", "ModelParams", "StepResult", "preset", "problem_data", "step"]
