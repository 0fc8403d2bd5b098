"""Token sequences of robot episodes (VideoWorld Sec. 5): the Go vocabulary and windows, with steps H apart.

A step of a robot window spans ``H`` control steps (H = 10): its frame is ``x_t``, its codes describe
``x_t -> x_{t+H}``, and the next step's frame is ``x_{t+H}``. A window starts at every control step ``t``
and holds ``K`` steps (frames ``x_t, x_{t+H}, ..., x_{t+KH}``, clipped at the episode's last frame).
Each item carries ``cond``, the sentence embedding of the instruction, which the transformer takes as
its prefix. Layouts (the tokens are ``sequences.encode_window``'s, so the Go code reads them too):

- ``videoworld``: frames and the step's H LDM codes, loss on codes and later frames;
- ``video``: frames only (the video-only baseline);
- ``actions``: the action-oracle baseline: the ``videoworld`` sequence with the step's ground-truth
  actions (H x 7 ``ActionBins`` tokens, in the code range) in place of the latent codes.

With ``plan`` (``actions`` only) the step's actions are regressed instead of written: an item also carries
``plan (K, 7H)``, each step's H actions as recorded (continuous), and ``plan_pos (K,)``, where each step's
``<act>`` token sits in ``tokens`` (its state, which has seen the step's frame and everything before, predicts
the plan); the action tokens stay in the sequence as context (a player knows the actions it executed) and carry
no target. With ``pixels = S`` as well, an item carries ``pixels (K, 3, S, S)``: each step's camera frame (the
frame of its ``<act>``) from the split the tokens were made from (``robot_tokens.json``'s ``data``), resized as
the policies resize what the camera shows (``robot_tokens.preprocess``).
"""

from __future__ import annotations

import functools

import numpy as np
import torch
from torch.utils.data import Dataset

from ..errors import BadValue
from .calvin import CalvinSplit
from .robot_clips import CACHE_BYTES, episodes_in_budget
from .robot_tokens import ActionBins, RobotTokens, preprocess
from .sequences import Vocab, collate_sequences, encode_window

ROBOT_LAYOUTS = ("videoworld", "video", "actions")


def robot_vocab(tokens: RobotTokens, layout: str, episodes, bins: ActionBins, vocab: str = "compact") -> Vocab:
    """Frame and LDM codes: ``compact`` (those of the training episodes), ``digits`` (every frame code, the
    transformer reading and writing it by its FSQ digits; LDM codes compact) or ``full`` (both codebooks
    whole). Action bins are always whole."""
    if vocab not in ("compact", "digits", "full"):
        raise BadValue(f"unknown vocab {vocab!r} (compact, digits or full)")
    n_codes = bins.n if layout == "actions" else int(tokens.meta["code_codebook"])
    if vocab == "full":
        return Vocab.build(int(tokens.meta["frame_codebook"]), n_codes)
    rows = np.concatenate([np.arange(s, e + 1) for s, e in tokens.ep_ids[list(episodes)]]) if len(episodes) else []
    frames = None if vocab == "digits" else np.asarray(tokens.frame_tokens[rows])
    codes = None if layout == "actions" else np.asarray(tokens.codes[rows])
    return Vocab.build(int(tokens.meta["frame_codebook"]), n_codes, frames=frames, codes=codes)


def step_actions(tokens: RobotTokens, t: int, end: int, horizon: int) -> np.ndarray:
    """The H actions from row ``t`` (``(H, 7)``); past the episode's end: no motion, the last gripper state."""
    a = np.zeros((horizon, 7), np.float32)
    n = max(0, min(horizon, end - t + 1))
    a[:n] = tokens.actions[t : t + n]
    last = tokens.actions[min(t + n - 1, end) if n else end]
    a[n:, 6] = last[6]
    return a


class RobotSequenceDataset(Dataset):
    def __init__(self, tokens: RobotTokens | str, layout: str, vocab: Vocab, context: int = 3, episodes=None,
                 bins: ActionBins | None = None, plan: bool = False, pixels: int = 0):
        if layout not in ROBOT_LAYOUTS:
            raise BadValue(f"unknown robot layout {layout!r}; choose from {ROBOT_LAYOUTS}")
        if plan and layout != "actions":
            raise BadValue(f"a regressed plan replaces the action tokens of the actions layout, not {layout!r}")
        if pixels and not plan:
            raise BadValue("camera frames (pixels) are read at the <act> tokens of a regressed plan: pass plan=True")
        self.plan, self.pixels = plan, pixels
        self.tokens = tokens if isinstance(tokens, RobotTokens) else RobotTokens(tokens)
        if pixels:  # the split the tokens were made from, its episodes decoded once
            self.split = CalvinSplit(self.tokens.meta["data"])
            if len(self.split) != len(self.tokens):
                raise BadValue(f"{self.tokens.folder}: {len(self.tokens)} episodes, but its split "
                               f"{self.split.folder} holds {len(self.split)}")
            self._episode = functools.lru_cache(maxsize=episodes_in_budget(self.split, CACHE_BYTES))(self.split.episode)
        self.layout, self.vocab, self.context, self.bins = layout, vocab, context, bins or ActionBins()
        self.H = self.tokens.horizon
        episodes = range(len(self.tokens)) if episodes is None else episodes
        index = [(t, int(e)) for s, e in self.tokens.ep_ids[list(episodes)] for t in range(int(s), int(e) + 1)]
        self.index = np.array(index, np.int64).reshape(-1, 2)  # (row t, last row of its episode)
        g = int(self.tokens.meta["grid_tokens"])
        self.frame_len = g + 2
        self.code_len = {"videoworld": self.H + 2, "video": 0, "actions": 7 * self.H + 2}[layout]
        self.max_len = (context + 1) * self.frame_len + context * self.code_len
        dim = int(self.tokens.meta.get("instruction_dim", 0))
        self.cond_dim = dim

    def step_codes(self, t: int, end: int) -> np.ndarray:
        """The code values of the step at row ``t``: LDM codes ``(H,)`` or action bins ``(7H,)``."""
        if self.layout == "actions":
            return self.bins.encode(step_actions(self.tokens, t, end, self.H)).reshape(-1)
        return np.asarray(self.tokens.codes[min(t, end)], np.int64)

    def instruction(self, t: int) -> np.ndarray:
        j = int(self.tokens.step_emb[t])
        if j < 0 or self.cond_dim == 0:
            return np.zeros(self.cond_dim, np.float32)
        return np.asarray(self.tokens.instructions[j], np.float32)

    def __len__(self) -> int:
        return len(self.index)

    def __getitem__(self, i: int) -> dict:
        t, end = (int(x) for x in self.index[i])
        rows = np.minimum(t + self.H * np.arange(self.context + 1), end)  # (K+1,) frames H apart
        frames = np.asarray(self.tokens.frame_tokens[rows], np.int64)  # (K+1, G)
        codes = np.stack([self.step_codes(int(r), end) for r in t + self.H * np.arange(self.context)])  # (K, C)
        toks, kind = encode_window(self.vocab, "video" if self.layout == "video" else "videoworld", frames, codes)
        targets = np.where(np.isin(kind[1:], (2,) if self.plan else (1, 2)), toks[1:], -100)
        item = {"tokens": torch.from_numpy(toks[:-1]), "targets": torch.from_numpy(targets),
                "kind": torch.from_numpy(kind[1:].astype(np.int64)), "cond": torch.from_numpy(np.array(self.instruction(t), np.float32))}
        if self.plan:
            steps = t + self.H * np.arange(self.context)
            item["plan"] = torch.from_numpy(np.stack([step_actions(self.tokens, int(r), end, self.H).reshape(-1)
                                                      for r in steps]))  # (K, 7H)
            item["plan_pos"] = torch.from_numpy(np.flatnonzero(toks[:-1] == self.vocab.special("<act>")))  # (K,)
        if self.pixels:
            item["pixels"] = self.camera(np.minimum(steps, end))  # (K, 3, S, S)
        return item

    def camera(self, rows: np.ndarray) -> torch.Tensor:
        """The camera frames of token rows ``rows`` (one episode's) -> ``(n, 3, S, S)`` in [-1, 1]."""
        k = int(np.searchsorted(self.tokens.ep_ids[:, 1], rows[0]))  # the episode holding the rows
        rgb = self._episode(k)["rgb_static"][rows - int(self.tokens.ep_ids[k, 0])]  # (n, h, w, 3)
        return preprocess(np.asarray(rgb), self.pixels)


def collate_robot(items: list[dict], pad: int) -> dict:
    out = collate_sequences([{k: it[k] for k in ("tokens", "targets", "kind")} for it in items], pad)
    for key in ("cond", "plan", "plan_pos", "pixels"):  # (B, D), (B, K, 7H), (B, K), (B, K, 3, S, S)
        if key in items[0]:
            out[key] = torch.stack([it[key] for it in items])
    return out
