"""The board's points as the transformer's tokens name them (options of ``models.transformer``).

Positions that know the board (``board_bias = N``, the ``state`` layout only): its tokens name their point
(a cell token is ``point * 3 + value``, a move token ``3 N^2 + 1 + point``), so each layer adds to the
attention logits a learned bias per head and board offset ``(dr, dc)`` between a query and a key that both
name a point (zero at initialisation, so the model starts as the plain Llama); rotary positions stay.
With ``local_bias = s`` the bias starts instead at ``-s / 2^h`` times the offset's length for head ``h``
(``local_prior``): near points weigh more from the first step, as a convolution's neighbourhood, still learned.
The point of each cached key is kept in the KV cache. The same options read the frames of a tokenizer with a
token on every intersection (``--vocab cells``, a token per slot and code, written as the state layout writes
its cells): ``board_moves = False`` then says that the ids after the cells are latent codes, naming no point.

The move read at the cells (``point_head = N``, the ``state`` layout only): at a ``<act>`` query, where the
move is written, the logit of playing point ``p`` gains ``q . k_p / sqrt(dim)``, with ``q`` from the query's
last-layer state and ``k_p`` from the last-layer state of the latest cell token naming ``p`` (the board the
player has just seen), like a policy network's per-point head; the pass keeps the plain head's logit. The query
map starts at zero, so the model starts as the plain Llama. The last layer's states are kept in the KV cache.

Cells that share what they hold (``cell_embed = N``, the ``state`` layout only): a token's embedding gains a
row for what its cell holds (one of the three cell values, or "a move") and a row for the point it names (a
cell and the move at the same point share it), each learned once for the whole board, as a policy network's
planes are read by one filter everywhere; the token's own row stays (``N^2`` separate "empty" rows
otherwise have to learn one by one that they mean the same thing).

Frames read whole (``whole_frames``, described in ``models.transformer``): ``same_frame`` marks which query and
key belong to one frame.
"""

from __future__ import annotations

import math

import torch
import torch.nn as nn
import torch.nn.functional as F


def local_prior(heads: int, n: int, slope: float) -> torch.Tensor:
    """The board-offset bias at initialisation ``(heads, (2n-1)^2)``: ``-slope / 2^h`` times the Euclidean length
    of the offset ``(dr, dc)`` for head ``h`` (ALiBi's geometric slopes over the board: the first head looks
    at the neighbours, the last one far), all zeros for ``slope = 0`` (the plain Llama)."""
    d = torch.arange(-(n - 1), n, dtype=torch.float32)
    dist = (d[:, None] ** 2 + d[None, :] ** 2).sqrt().reshape(-1)  # row-major (dr, dc), as board_offsets indexes
    slopes = slope / 2.0 ** torch.arange(heads, dtype=torch.float32)
    return -slopes[:, None] * dist[None, :]


def state_points(idx: torch.Tensor, n: int, moves: bool = True, values: int = 3) -> torch.Tensor:
    """The board point each token of an ``n x n`` state vocabulary names ``(B, T)`` (cells and moves), -1 for the
    rest (the pass, specials); ``moves`` False: the ids after the cells are latent codes (a ``cells`` frame
    vocabulary of ``values`` codes per cell, ``data.sequences.cells_vocab``), which name no point."""
    n2 = n * n
    move = idx - state_ids(n)[0]
    named = (move >= 0) & (move < n2) if moves else torch.zeros_like(idx, dtype=torch.bool)
    return torch.where(idx < values * n2, idx // values, torch.where(named, move, -1))


def offset_index(q: torch.Tensor, k: torch.Tensor, n: int) -> torch.Tensor:
    """Each (query, key) pair's index into the board-offset table ``(B, T, S)`` for the points ``q (B, T)`` and
    ``k (B, S)`` the tokens name (``state_points``, -1 for none): row-major ``(dr, dc)`` as ``local_prior``
    lays the table out, ``(2n-1)^2`` (one past the table) where either names no point."""
    qr, qc, kr, kc = q.clamp(min=0) // n, q.clamp(min=0) % n, k.clamp(min=0) // n, k.clamp(min=0) % n
    index = (qr[:, :, None] - kr[:, None] + n - 1) * (2 * n - 1) + (qc[:, :, None] - kc[:, None] + n - 1)
    named = (q >= 0)[:, :, None] & (k >= 0)[:, None]
    return index.masked_fill(~named, (2 * n - 1) ** 2)


def same_frame(idx: torch.Tensor, past: torch.Tensor, n_cond: int, frame_ids: int) -> torch.Tensor:
    """Boards read whole (``whole_frames``): ``(B, T, S)``, whether query and key are tokens of the same frame
    (ids below ``frame_ids``), for the queries ``idx (B, T)`` after the cached ids ``past (B, P)``; S = P +
    ``n_cond`` + T counts the cached keys first, and a conditioning prefix of ``n_cond`` belongs to no frame."""
    new = torch.cat([idx.new_full((idx.shape[0], n_cond), -1), idx], 1)  # (B, n_cond + T)
    ids = torch.cat([past, new], 1)  # (B, S)
    frame = (ids >= 0) & (ids < frame_ids)
    opens = frame & ~F.pad(frame, (1, 0))[:, :-1]  # a frame's first token
    block = torch.where(frame, opens.long().cumsum(1), -1)  # (B, S) which frame, -1 for none
    q = block[:, past.shape[1] :]  # (B, n_cond + T)
    return (q[:, :, None] == block[:, None]) & (q >= 0)[:, :, None]


class CellEmbedding(nn.Module):
    """What a state token's cell holds and where it is, each learned once for the whole board."""

    def __init__(self, cfg):  # a models.transformer.TransformerConfig
        super().__init__()
        self.n, self.moves, self.values = cfg.cell_embed, cfg.board_moves, cfg.cell_values
        self.value = nn.Embedding(cfg.cell_values + 1, cfg.dim)  # empty / black / white (or own / other), "a move"
        self.point = nn.Embedding(self.n * self.n, cfg.dim)

    def forward(self, idx: torch.Tensor) -> torch.Tensor:
        """Tokens ``(B, T)`` -> the shared part of their embeddings ``(B, T, dim)`` (zero where no point is named)."""
        p = state_points(idx, self.n, self.moves, self.values)
        value = torch.where(idx < self.values * self.n ** 2, idx % self.values, self.values)
        x = self.value(value) + self.point(p.clamp(min=0))
        return x * (p >= 0)[..., None].to(x.dtype)


def state_ids(n: int) -> tuple[int, int]:
    """The state vocabulary of an ``n x n`` board (``data.sequences.state_vocab``): the first move token (point 0;
    the moves of points ``0..n^2-1`` follow, then the pass) and the ``<act>`` token."""
    n2 = n * n
    return 3 * n2 + 1, 3 * n2 + 1 + (n2 + 2) + 3  # cells [0, 3n^2] (+ unknown), moves (+ pass, unknown), specials


class PointHead(nn.Module):
    """The move read at the cells: a score per point from the query and the latest cell naming it."""

    def __init__(self, cfg):  # a models.transformer.TransformerConfig
        super().__init__()
        self.n2, (self.base, self.act) = cfg.point_head ** 2, state_ids(cfg.point_head)  # base: the first move token
        self.width = self.n2  # the moves it scores: ids base .. base + width - 1
        self.q = nn.Linear(cfg.dim, cfg.dim, bias=False)
        self.k = nn.Linear(cfg.dim, cfg.dim, bias=False)

    def spread(self, scores: torch.Tensor) -> torch.Tensor:
        """Scores ``(..., N^2)`` -> the moves' scores: one move a point."""
        return scores

    def queries(self, scores: torch.Tensor) -> None:
        """Every row (the state vocabulary is small: no need to pick the ``<act>`` rows out)."""
        return None

    def forward(self, h_all: torch.Tensor, ids_all: torch.Tensor, t0: int) -> torch.Tensor:
        """Last-layer states ``(B, S, dim)`` and tokens ``(B, S)`` of every position so far -> scores
        ``(B, S - t0, N^2)`` of the positions from ``t0`` on (zero except at ``<act>`` queries)."""
        b, s = ids_all.shape
        out = h_all.new_zeros(b, s - t0, self.n2)
        rows, cols = (ids_all[:, t0:] == self.act).nonzero(as_tuple=True)  # the <act> queries (A,)
        if not len(rows):  # most generated tokens: no move is read here
            return out
        cell = torch.where((ids_all >= 0) & (ids_all < 3 * self.n2), ids_all // 3, -1)  # (B, S) point named
        at = torch.arange(s, device=ids_all.device)
        mark = torch.where(cell[..., None] == torch.arange(self.n2, device=ids_all.device), at[:, None], -1)
        latest = mark.cummax(1).values[:, t0:]  # (B, T, N^2) position of the latest cell naming p
        keys = self.k(h_all[rows[:, None], latest[rows, cols].clamp(min=0)])  # (A, N^2, dim)
        q = self.q(h_all[rows, t0 + cols])  # (A, dim)
        score = (keys @ q[:, :, None]).squeeze(-1) / math.sqrt(q.shape[-1])  # (A, N^2)
        out[rows, cols] = score * (latest[rows, cols] >= 0)
        return out
