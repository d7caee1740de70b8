"""Episode animations to GIF (frames drawn with matplotlib, written with Pillow)."""
from __future__ import annotations

from pathlib import Path

import numpy as np
from PIL import Image


PALETTE_FRAMES = 4  # the GIF's one palette is made from this many frames' worth of pixels


def write_gif(frames, path, fps: int = 10) -> Path:
    """Write RGB frames (each (H, W, 3) uint8) as a looping GIF, every frame mapped to one
    256-colour palette made from a regular subsample of all of them (``PALETTE_FRAMES``
    frames' worth of pixels; a palette per frame made 300 frames of 640 x 640 cost 14 s, this 1 s)."""
    frames = [np.asarray(f, dtype=np.uint8) for f in frames]
    if not frames:
        raise ValueError("write_gif needs at least one frame")
    stride = int(np.ceil(np.sqrt(len(frames) / PALETTE_FRAMES)))
    sample = np.concatenate([f[::stride, ::stride] for f in frames], axis=0)
    palette = Image.fromarray(sample).quantize(colors=256)
    images = [Image.fromarray(f).quantize(palette=palette, dither=Image.Dither.NONE) for f in frames]
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    images[0].save(path, save_all=True, append_images=images[1:], duration=int(1000 / fps), loop=0)
    return path


def record_episode(env, path, policy=None, actions=None, seed=None, options=None, max_steps: int = 300, fps: int = 10):
    """Run one episode of a ``render_mode="rgb_array"`` env and write it as a GIF.

    Drive it with ``policy`` (an object with ``act(obs) -> action``, or a callable)
    or with a fixed ``actions`` sequence (T, 2).  Returns (path, info of the last step).
    """
    if (policy is None) == (actions is None):
        raise ValueError("give exactly one of policy or actions")
    if env.unwrapped.render_mode != "rgb_array":
        raise ValueError(f"record_episode needs render_mode='rgb_array', got {env.unwrapped.render_mode!r}")
    act = getattr(policy, "act", policy)
    if hasattr(policy, "reset"):
        policy.reset()
    obs, info = env.reset(seed=seed, options=options)
    frames = [env.render()]
    steps = max_steps if actions is None else min(max_steps, len(actions))
    for t in range(steps):
        action = act(obs) if actions is None else actions[t]
        obs, _, terminated, truncated, info = env.step(action)
        frames.append(env.render())
        if terminated or truncated:
            break
    return write_gif(frames, path, fps), info
