"""Imagined clips: what a video policy's transformer imagines at every step of recorded episodes.

An IDM trained on true clips reads, at play, the frame and the codes the transformer imagines, which are not
the true ones (train as you play, for the reader). ``imagine_split`` replays recorded episodes through a
``videoworld`` or ``video`` policy (``robot.policy.TransformerPolicy``): at each step ``t`` of an episode the
prompt is the one the policy builds after observing the episode's frames ``0..t`` (``prompt(t)``; only those
frames are read), prompted with the episode's instruction, and the transformer generates, as at play, the codes
of the next H steps (``videoworld``) and the frame ``x_{t+H}``. The file (``data.imagined_clips``) holds by
row (the step's index in the split, ``RobotClipDataset``'s ``row``): the imagined frame ``(N, 3, S, S)`` float16
at the tokenizer's size and the code indices ``(N, H)`` (``(N, 0)`` for ``video``), with the split, the episodes
and the transformer named in ``meta``. ``videoworld train robot_idm --imagined FILE`` trains an IDM on them.

The episodes to imagine should be ones the transformer did not train on (its validation split): a transformer
imagines its training episodes better than the start states it meets at play.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import torch

from ..data.calvin import CalvinSplit
from ..data.imagined_clips import write_imagined
from ..data.robot_tokens import preprocess
from ..errors import BadValue
from ..train.tasks import holdout


def imagine_episode(policy, rgb: np.ndarray, cond: np.ndarray | None, batch: int = 64) -> tuple[np.ndarray, np.ndarray]:
    """One episode's camera frames ``(T, h, w, 3)`` -> the frames imagined at each step ``(T, 3, S, S)`` and the
    codes ``(T, H)`` (``(T, 0)`` without codes); ``cond (D,)``: the instruction's embedding (or None)."""
    policy.reset()
    policy.frames = list(preprocess(rgb, policy.size))  # (3, S, S) each: the frames a player would have seen
    frames, codes = [], []
    for a in range(0, len(policy.frames), batch):
        steps = range(a, min(a + batch, len(policy.frames)))
        c = None
        if policy.cond:
            c = torch.from_numpy(np.asarray(cond, np.float32))[None].expand(len(steps), -1).to(policy.device)
        f, k = policy.imagine([policy.prompt(t) for t in steps], c)
        frames.append(f.cpu().numpy().astype(np.float16))
        codes.append(k)
    return np.concatenate(frames), np.concatenate(codes)


def parse_episodes(text: str, n: int) -> list[int]:
    """``"A-B"`` (inclusive), ``"A,B,C"`` or ``"val"`` (the last 10% of ``n``, a transformer's validation split)."""
    if text == "val":
        return list(holdout(n, 0.1, "the split", "episodes")[1])
    try:
        out = []
        for part in text.split(","):
            lo, _, hi = part.partition("-")
            out += list(range(int(lo), int(hi or lo) + 1))
    except ValueError:
        raise BadValue(f"episodes: 'A-B', 'A,B,...' or 'val', got {text!r}") from None
    if not out or min(out) < 0 or max(out) >= n:
        raise BadValue(f"episodes {text!r}: the split holds episodes 0..{n - 1}")
    return sorted(set(out))


def imagine_split(policy, data: str | Path, episodes: list[int], out: str | Path, source: str, batch: int = 64,
                  progress=None) -> dict:
    """Imagine every step of ``episodes`` of the split ``data`` and write the file ``out``; returns its meta."""
    split = CalvinSplit(data)
    anns = {}
    for a in split.annotations():
        anns.setdefault(int(a["start"]), a)
    rows, frames, codes = [], [], []
    for k in episodes:
        s, e = (int(x) for x in split.ep_ids[k])
        ann = anns.get(s)
        if policy.cond and (ann is None or ann["emb"] is None):
            raise BadValue(f"{split.folder}: episode {k} has no instruction, and the transformer is conditioned on one")
        f, c = imagine_episode(policy, split.episode(k)["rgb_static"], None if ann is None else ann["emb"], batch)
        rows.append(np.arange(s, e + 1))
        frames.append(f)
        codes.append(c)
        if progress is not None:
            progress(1)
    meta = {"data": str(Path(data).resolve()), "steps": int(split.ep_ids[-1, 1]) + 1,
            "episodes": [int(k) for k in episodes], "transformer": source, "layout": policy.layout,
            "horizon": policy.H, "image_size": policy.size}
    write_imagined(out, np.concatenate(rows), np.concatenate(frames), np.concatenate(codes), meta)
    return {**meta, "clips": int(sum(len(r) for r in rows))}
