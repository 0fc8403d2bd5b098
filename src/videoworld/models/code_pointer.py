"""The first latent code read at the frame (``code_pointer = G``, the video layouts' option of ``models.transformer``).

The ``state`` layout left its plateau when its move was read at the cells (``board_tokens.PointHead``); the
``videoworld`` layout writes its move as LDM codes, whose first code says where the frame will change. Its
logits get the same reading: at an ``<act>`` query, where the step's first code is written, the logit of code
``c`` gains

    sum_s  A[c, s] * q . k_s / sqrt(dim),

``q`` from the query's last-layer state, ``k_s`` from the last-layer state of the latest frame token in slot ``s``
(the frame the player has just seen; ``G`` slots a frame), and ``A[c, s]`` how often slot ``s`` is one of the
frame's tokens that change over a step whose first code is ``c``, normalised over the slots (``code_slot_table``;
``code_min_rate = r``: equal weights on the slots that change in at least a share ``r`` of the code's steps).
``A`` is counted from the training tokens' frames and codes alone, what an unlabelled video shows (no move),
and kept as a buffer of the model, so a player scores its codes with the table it trained with. For a frame
of a token per intersection (``--vocab cells``) a code's row is the point where its stone lands; for a 4 x 4
grid, the patch. The query map starts at zero, so the model starts as the plain Llama.
"""

from __future__ import annotations

import math

import numpy as np
import torch
import torch.nn as nn


def code_slot_table(games, vocab, slots: int, min_rate: float = 0.0) -> np.ndarray:
    """``A`` ``(code ids, slots)`` (float32): for each code id of ``vocab``'s code range (with its unknown token),
    the share of each frame slot among the tokens that change over the steps whose first code it is, counted
    over ``games`` (token-store games: ``frame_tokens (T+1, G)``, ``codes (T, H)``); zero rows for codes never
    first or whose steps change no token. ``min_rate > 0``: instead, equal weights on the slots that change in at
    least that share of the code's steps (the move's own point changes in every one, its neighbours in some)."""
    lo, hi = vocab.code_range
    counts, steps = np.zeros((hi - lo, slots), np.float64), np.zeros(hi - lo, np.float64)
    for g in games:
        frames, codes = np.asarray(g["frame_tokens"]), np.asarray(g["codes"])
        if not len(codes):
            continue
        if frames.shape[1] != slots:
            raise ValueError(f"frames of {frames.shape[1]} tokens, the pointer reads {slots} slots")
        changed = frames[1 : len(codes) + 1] != frames[: len(codes)]  # (T, G)
        first = vocab.codes_to_tokens(codes[:, 0]) - lo  # (T,)
        np.add.at(counts, first, changed)
        np.add.at(steps, first, 1)
    if min_rate > 0:
        counts = (counts >= min_rate * steps[:, None]) & (steps[:, None] > 0)
    total = counts.sum(1, keepdims=True)
    return (counts / np.where(total > 0, total, 1)).astype(np.float32)


class CodePointer(nn.Module):
    """The first code's logits read at the frame: a score per slot from the query, spread over the codes."""

    def __init__(self, cfg):  # a models.transformer.TransformerConfig
        super().__init__()
        self.slots, self.act = cfg.code_pointer, cfg.act_id
        self.base, hi = cfg.code_ids
        self.width = hi - self.base
        self.frame_ids = cfg.frame_ids
        self.q = nn.Linear(cfg.dim, cfg.dim, bias=False)
        self.k = nn.Linear(cfg.dim, cfg.dim, bias=False)
        self.register_buffer("table", torch.zeros(self.width, self.slots))  # A (codes, G): set from the data

    def frame_slots(self, ids: torch.Tensor) -> torch.Tensor:
        """The slot of each frame token ``(B, S)`` (its place in its frame's run of tokens), -1 for the rest."""
        frame = (ids >= 0) & (ids < self.frame_ids)
        at = torch.arange(ids.shape[1], device=ids.device).expand_as(ids)
        opens = frame & ~torch.nn.functional.pad(frame, (1, 0))[:, :-1]  # a frame's first token
        start = torch.where(opens, at, -1).cummax(1).values
        return torch.where(frame, at - start, -1)

    def spread(self, scores: torch.Tensor) -> torch.Tensor:
        """Slot scores ``(..., G + 1)`` (``forward``) -> the codes' scores ``(..., codes)`` (through the table ``A``)."""
        return scores[..., : self.slots] @ self.table.to(scores.dtype).T

    def queries(self, scores: torch.Tensor) -> torch.Tensor:
        """Which rows of ``scores (..., G + 1)`` are ``<act>`` queries ``(...,)`` (the only rows ``spread`` changes)."""
        return scores[..., self.slots] > 0

    def forward(self, h_all: torch.Tensor, ids_all: torch.Tensor, t0: int) -> torch.Tensor:
        """Last-layer states ``(B, S, dim)`` and tokens ``(B, S)`` of every position so far -> slot scores
        ``(B, S - t0, G + 1)`` of the positions from ``t0`` on: zero except at ``<act>`` queries, whose last entry
        is 1 (``queries``: the logits change only there, even while the query map is still zero)."""
        b, s = ids_all.shape
        out = h_all.new_zeros(b, s - t0, self.slots + 1)
        rows, cols = (ids_all[:, t0:] == self.act).nonzero(as_tuple=True)  # the <act> queries (A,)
        if not len(rows):
            return out
        slot = self.frame_slots(ids_all)  # (B, S)
        at = torch.arange(s, device=ids_all.device)
        mark = torch.where(slot[..., None] == torch.arange(self.slots, device=ids_all.device), at[:, None], -1)
        latest = mark.cummax(1).values[:, t0:]  # (B, T, G) position of the latest token of slot s
        seen = latest[rows, cols]  # (A, G)
        keys = self.k(h_all[rows[:, None], seen.clamp(min=0)])  # (A, G, dim)
        q = self.q(h_all[rows, t0 + cols])  # (A, dim)
        score = (keys @ q[:, :, None]).squeeze(-1) / math.sqrt(q.shape[-1]) * (seen >= 0)  # (A, G)
        out[rows, cols] = torch.cat([score, score.new_ones(len(rows), 1)], -1)
        return out
