"""What a policy imagined against what it then saw: a strip of frames from one closed-loop episode.

A learned video policy plans from frame ``x_t`` by imagining ``x_{t+H}`` (the transformer's frame
tokens, decoded by the tokenizer) and acting towards it. The strip puts each imagined frame above the
frame the camera showed when the episode reached that step (both at the tokenizer's resolution, the
policy's own view), and the mean squared error between the two (pixels in [-1, 1], the tokenizer's
units) measures how far imagination and execution part. The action-oracle imagines no frames: its strip
is the executed row alone.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import torch

from ..data.clips import tensor_to_frames
from ..errors import BadValue
from ..io import atomic_path
from .evaluate import make_policy, run_episode
from .experts import instruction, make_env


def _to_image(frame: np.ndarray, scale: int) -> np.ndarray:
    """``(3, S, S)`` in [-1, 1] -> ``(S*scale, S*scale, 3)`` uint8, nearest-neighbour enlarged."""
    return tensor_to_frames(torch.from_numpy(frame)).repeat(scale, 0).repeat(scale, 1)


def strip_image(pairs: list, seen: list, columns: int = 6, scale: int = 4, gap: int = 2) -> np.ndarray:
    """Two rows: the imagined frames (``pairs``: ``(t, imagined, observed)``), below them the observed ones;
    with no pairs, the observed frames ``seen`` (``(t, frame)``) alone. White gaps between frames."""
    if pairs:
        rows = [[p[1] for p in pairs[:columns]], [p[2] for p in pairs[:columns]]]
    else:
        rows = [[f for _, f in seen[:columns]]]
    tiles = [[_to_image(f, scale) for f in row] for row in rows]
    h, w = tiles[0][0].shape[:2]
    n = max(len(r) for r in tiles)
    out = np.full((len(tiles) * (h + gap) - gap, n * (w + gap) - gap, 3), 255, np.uint8)
    for i, row in enumerate(tiles):
        for j, img in enumerate(row):
            out[i * (h + gap) : i * (h + gap) + h, j * (w + gap) : j * (w + gap) + w] = img
    return out


def frame_strip(env_name: str, policy_spec: str, task: str, path, seed: int = 1000, image_size: int = 64,
                max_steps: int | None = None, columns: int = 6) -> dict:
    """Run one episode of ``policy_spec`` on ``task`` (seed ``seed``), write its strip to ``path`` (PNG);
    the imagined-vs-observed error per frame and its mean, the episode's outcome."""
    import imageio.v3 as iio

    env = make_env(env_name, image_size=image_size, max_steps=max_steps)
    try:
        policy = make_policy(policy_spec, env, env_name, seed)
        if not hasattr(policy, "imagined_vs_seen"):
            raise BadValue(f"{policy_spec}: the policy keeps no frames to draw (a learned policy is needed)")
        ok, steps = run_episode(env, policy, task, instruction(env_name, task), seed)
    finally:
        env.close()
    pairs = policy.imagined_vs_seen()
    seen = [(t, policy.frames[t].numpy()) for t in range(policy.H, len(policy.frames), policy.H)]
    path = Path(path)
    with atomic_path(path) as tmp:
        iio.imwrite(tmp, strip_image(pairs, seen, columns), extension=".png")
    errors = [float(np.mean((im - ob) ** 2)) for _, im, ob in pairs]
    return {"path": str(path), "task": task, "seed": seed, "success": bool(ok), "steps": steps,
            "frames": [t for t, *_ in pairs[:columns]] or [t for t, _ in seen[:columns]],
            "mse": errors, "mean_mse": float(np.mean(errors)) if errors else None}
