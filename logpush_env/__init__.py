"""LogPush: push-T with log-domain quasi-dynamic contact.

Importing the package registers the Gymnasium ids ``logpush_env/PushT-v0``,
``logpush_env/PushTNoRot-v0`` and ``logpush_env/PushBox-v0``.  The physics runs in
float64: the package turns on ``jax_enable_x64`` when it is imported (JAX's
default float32 is too coarse for the contact solve).
"""
import jax

jax.config.update("jax_enable_x64", True)

from .dynamics import StepResult, problem_data, step  # noqa: E402
from .params import PRESETS, ModelParams, preset  # noqa: E402
from .registration import ENV_IDS, register_envs  # noqa: E402

register_envs()

__all__ = ["ENV_IDS", "PRESETS", "ModelParams", "StepResult", "preset", "problem_data", "step"]
