"""The transformer's memory for generation: every layer's keys and values, and which keys a query sees.

``KVCache`` holds, per layer, the keys and values of the positions fed so far (preallocated to ``max_len``), and
beside them what the board-aware heads read of earlier tokens (their board points, ids, last-layer states).
``visible_keys`` is the attention mask of new queries over the cached and new keys: causal, widened where a
frame is read whole, narrowed by left padding. Feeding a sequence in chunks through the cache gives the full
forward's numbers (``tests/models``).
"""

from __future__ import annotations

import torch


class KVCache:
    """Keys and values of every layer for a batch, preallocated to ``max_len`` positions."""

    def __init__(self, cfg, batch: int, max_len: int, device, dtype):  # cfg: the model's TransformerConfig
        hd = cfg.dim // cfg.n_head
        shape = (batch, cfg.kv_heads, max_len, hd)
        self.k = [torch.zeros(shape, device=device, dtype=dtype) for _ in range(cfg.n_layer)]
        self.v = [torch.zeros(shape, device=device, dtype=dtype) for _ in range(cfg.n_layer)]
        self.points = torch.full((batch, max_len), -1, dtype=torch.long, device=device)  # board_bias: key points
        if cfg.point_head or cfg.whole_frames or cfg.code_pointer:  # the tokens (which frame, cell or slot a key is)
            self.ids = torch.full((batch, max_len), -1, dtype=torch.long, device=device)
        if cfg.point_head or cfg.code_pointer:  # the last-layer states (the pointers read earlier cells or slots)
            self.hidden = torch.zeros((batch, max_len, cfg.dim), device=device, dtype=dtype)
        self.pos = 0  # positions filled

    def update(self, layer: int, k, v):  # k, v (B, kv_h, t, hd) at positions pos..pos+t
        t = k.shape[2]
        self.k[layer][:, :, self.pos : self.pos + t] = k
        self.v[layer][:, :, self.pos : self.pos + t] = v
        return self.k[layer][:, :, : self.pos + t], self.v[layer][:, :, : self.pos + t]


def visible_keys(t: int, past: int, device, see: torch.Tensor | None = None,
                 key_valid: torch.Tensor | None = None) -> torch.Tensor:
    """Which keys ``t`` new queries see ``(T, past+T)`` or ``(B, 1, T, past+T)`` (bool): the cached positions and
    the causal part of their own block, ``see (B, T, past+T)`` beyond them, none of the left padding's keys
    (``key_valid (B, past+T)``; a pad query sees itself)."""
    mask = torch.ones(t, past + t, dtype=torch.bool, device=device).tril(past)  # (T, past+T)
    if see is not None:
        mask = mask | see[:, None]  # (B, 1, T, past+T)
    if key_valid is not None:
        own = torch.zeros(t, past + t, dtype=torch.bool, device=device)
        own[:, past:] = torch.eye(t, dtype=torch.bool, device=device)
        mask = mask & (key_valid[:, None, None, : past + t] | own)  # (B, 1, T, past+T)
    return mask
