"""Imagined clips on disk: a transformer's imagined frame ``x_{t+H}`` and codes at each step of recorded episodes.

Written by ``videoworld robot imagine`` (``robot.imagine``), read by ``videoworld train robot_idm --imagined FILE``.
One ``.npz`` (no pickle, written atomically): ``rows (N,)`` the steps' indices in the split (``RobotClipDataset``'s
``row``), ``frames (N, 3, S, S)`` float16 in [-1, 1] at the tokenizer's size, ``codes (N, H)`` the code indices
(``(N, 0)`` for a video-only transformer) and ``meta`` (JSON: the split, its episodes, the transformer, H, S).
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from ..errors import BadValue
from ..io import atomic_path

FORMAT = "videoworld-imagined-clips-1"


def write_imagined(out: str | Path, rows: np.ndarray, frames: np.ndarray, codes: np.ndarray, meta: dict) -> None:
    with atomic_path(out) as tmp, open(tmp, "wb") as fh:
        np.savez(fh, rows=np.asarray(rows, np.int64), frames=np.asarray(frames, np.float16),
                 codes=np.asarray(codes, np.int64),
                 meta=np.frombuffer(json.dumps({**meta, "format": FORMAT}).encode(), np.uint8))


def load_imagined(path: str | Path, data: str | Path, horizon: int) -> tuple[dict, dict[int, int], np.ndarray, np.ndarray]:
    """The file ``path`` checked against the split ``data`` and the IDM's ``horizon`` -> (meta, row -> index,
    frames ``(N, 3, S, S)`` float32, codes ``(N, H)``)."""
    try:
        with np.load(path, allow_pickle=False) as z:
            meta = json.loads(bytes(z["meta"]).decode())
            rows, frames, codes = z["rows"], z["frames"].astype(np.float32), z["codes"]
    except (OSError, KeyError, ValueError) as e:
        raise BadValue(f"{path}: not an imagined-clips file (`videoworld robot imagine`): {e}") from None
    if meta.get("format") != FORMAT:
        raise BadValue(f"{path}: format {meta.get('format')!r}, expected {FORMAT!r}")
    if Path(meta["data"]) != Path(data).resolve():
        raise BadValue(f"{path}: imagined on the split {meta['data']}, not on {Path(data).resolve()}")
    if int(meta["horizon"]) != horizon:
        raise BadValue(f"{path}: clips of H = {meta['horizon']}, the IDM reads H = {horizon}")
    return meta, {int(r): i for i, r in enumerate(rows)}, frames, codes
