"""``videoworld robot tokenize``: the frozen tokenizer and robot LDM run once over a CALVIN-format split.

The robot transformer then trains on integers, not pixels. One folder, written under a temporary name
and renamed when complete (a rerun with the same inputs finds it done)::

    out/robot_tokens.json   what made the tokens: checkpoints, grid_tokens, horizon, codebook sizes, tasks
    out/frame_tokens.npy    int32 (steps, G)   tokenizer codes of every frame (G = 16)
    out/codes.npy           int32 (steps, H)   LDM codes of the clip t..t+H (replicate padding at an episode's end)
    out/actions.npy         float32 (steps, 7) the relative actions (read by the action-oracle baseline only)
    out/ep_ids.npy          int64 (episodes, 2) first and last row of each episode
    out/labelled.npy        int64              episodes of the labelled subset
    out/step_task.npy       int64 (steps,)     task index (into ``tasks``), -1 outside any annotation
    out/step_emb.npy        int64 (steps,)     row of ``instructions.npy`` for the step, -1 outside any
    out/instructions.npy    float32 (annotations, D) sentence embeddings of the instructions

Rows are the split's steps renumbered 0.. in episode order. ``ActionBins`` quantises 7-D actions for
the oracle baseline (uniform bins on [-1, 1], the actions' range).
"""

from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import torch
import torch.nn.functional as F
from tqdm.auto import tqdm

from ..errors import BadValue, NotFound
from ..io import atomic_folder, write_json_atomic
from .calvin import CalvinSplit
from .clips import frames_to_tensor

ROBOT_TOKENS_VERSION = 1


@dataclass(frozen=True)
class ActionBins:
    """Uniform quantisation of each action dimension on [-1, 1] into ``n`` bins (bin centres at the ends)."""

    n: int = 21

    def encode(self, actions: np.ndarray) -> np.ndarray:
        a = np.clip(np.asarray(actions, np.float64), -1.0, 1.0)
        return np.rint((a + 1.0) / 2.0 * (self.n - 1)).astype(np.int64)

    def decode(self, bins: np.ndarray) -> np.ndarray:
        return (np.asarray(bins, np.float64) / (self.n - 1) * 2.0 - 1.0).astype(np.float32)


def preprocess(rgb: np.ndarray, size: int) -> torch.Tensor:
    """uint8 ``(T, h, w, 3)`` camera frames -> ``(T, 3, size, size)`` in [-1, 1], as the clip datasets read them."""
    x = frames_to_tensor(rgb)
    if x.shape[-1] != size:
        x = F.interpolate(x, size=(size, size), mode="area")
    return x


@torch.no_grad()
def _episode_tokens(tokenizer, ldm, rgb: np.ndarray, batch: int, device) -> tuple[np.ndarray, np.ndarray]:
    T = len(rgb)
    frames = preprocess(rgb, tokenizer.cfg.image_size).to(device)  # (T, 3, S, S)
    ftoks = np.concatenate([tokenizer.encode(frames[i : i + batch])[1].cpu().numpy() for i in range(0, T, batch)])
    H = ldm.cfg.horizon
    lframes = frames if ldm.cfg.image_size == tokenizer.cfg.image_size else preprocess(rgb, ldm.cfg.image_size).to(device)
    rows = np.minimum(np.arange(T)[:, None] + np.arange(H + 1)[None], T - 1)  # (T, H+1), replicate padding
    codes = [ldm.encode(lframes[torch.from_numpy(rows[i : i + batch]).to(device)]).cpu().numpy()
             for i in range(0, T, batch)]  # clips (b, H+1, 3, S, S) -> (b, H)
    return ftoks.reshape(T, -1).astype(np.int32), np.concatenate(codes).astype(np.int32)


def tokenize_split(tokenizer, ldm, data, out, sources: dict, batch: int = 64, device="cpu", progress: bool = True) -> dict:
    """Tokenize every episode of the split ``data`` into ``out`` (see the module doc); returns the metadata."""
    out = Path(out)
    meta_file = out / "robot_tokens.json"
    split = CalvinSplit(data)
    want = {"version": ROBOT_TOKENS_VERSION, "data": str(Path(data).resolve()), **sources}
    if meta_file.exists():
        meta = json.loads(meta_file.read_text())
        if {k: meta.get(k) for k in want} == want:
            return {**meta, "tokenized_now": 0}
        raise BadValue(f"{out}: holds tokens of other inputs ({meta_file}); choose a new --out or delete it")
    anns = split.annotations()
    tasks = sorted({a["task"] for a in anns})
    ep_rows, ftoks, codes, actions, step_task, step_emb = [], [], [], [], [], []
    embs = [a["emb"] for a in anns if a["emb"] is not None]
    row = 0
    for k in tqdm(range(len(split)), desc="tokenize robot episodes", disable=not progress, unit="episode"):
        start, end = (int(x) for x in split.ep_ids[k])
        ep = split.episode(k)
        f, c = _episode_tokens(tokenizer, ldm, ep["rgb_static"], batch, device)
        ftoks.append(f)
        codes.append(c)
        actions.append(np.asarray(ep["rel_actions"], np.float32))
        gid = np.arange(start, end + 1)
        st, se = np.full(len(gid), -1, np.int64), np.full(len(gid), -1, np.int64)
        for j, a in enumerate(anns):
            on = (gid >= a["start"]) & (gid <= a["end"])
            st[on] = tasks.index(a["task"])
            if a["emb"] is not None:
                se[on] = j
        step_task.append(st)
        step_emb.append(se)
        ep_rows.append((row, row + len(gid) - 1))
        row += len(gid)
    meta = {**want, "grid_tokens": int(ftoks[0].shape[1]) if ftoks else 0, "horizon": int(ldm.cfg.horizon),
            "frame_codebook": int(tokenizer.vocab_size), "code_codebook": int(ldm.codebook_size),
            "image_size": int(tokenizer.cfg.image_size), "tasks": tasks, "episodes": len(ep_rows), "steps": row,
            "instruction_dim": int(len(embs[0])) if embs else 0}
    arrays = {"frame_tokens": np.concatenate(ftoks), "codes": np.concatenate(codes),
              "actions": np.concatenate(actions), "ep_ids": np.asarray(ep_rows, np.int64).reshape(-1, 2),
              "labelled": np.asarray(sorted(split.labelled), np.int64),
              "step_task": np.concatenate(step_task), "step_emb": np.concatenate(step_emb),
              "instructions": np.stack(embs).astype(np.float32) if embs else np.zeros((0, 0), np.float32)}
    with atomic_folder(out) as tmp:  # replaces an empty or unfinished folder (no metadata)
        for name, v in arrays.items():
            np.save(tmp / f"{name}.npy", v)
        write_json_atomic(tmp / "robot_tokens.json", meta)
    return {**meta, "tokenized_now": len(ep_rows)}


class RobotTokens:
    """A ``tokenize_split`` folder, arrays memory-mapped."""

    ARRAYS = ("frame_tokens", "codes", "actions", "ep_ids", "labelled", "step_task", "step_emb", "instructions")

    def __init__(self, folder):
        self.folder = Path(folder)
        meta = self.folder / "robot_tokens.json"
        if not meta.is_file():
            raise NotFound(f"{self.folder}: not a robot token folder (no robot_tokens.json; "
                                    "run `videoworld robot tokenize`)")
        self.meta = json.loads(meta.read_text())
        if self.meta.get("version") != ROBOT_TOKENS_VERSION:
            raise BadValue(f"{meta}: robot token version {self.meta.get('version')}, expected {ROBOT_TOKENS_VERSION}")
        for name in self.ARRAYS:
            setattr(self, name, np.load(self.folder / f"{name}.npy", mmap_mode="r"))
        self.horizon = int(self.meta["horizon"])

    def __len__(self) -> int:
        return len(self.ep_ids)
