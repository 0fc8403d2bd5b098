"""Frame codes read and written digit by digit (an option of the transformer).

An FSQ frame code is a vector of ``d`` digits (``levels``, e.g. 8, 8, 8, 5, 5, 5: 64,000 codes). A table
embedding knows only the codes it saw in training: every other code is "unknown", never trained, and
on a new board most regions are new. Here a code's embedding is the sum of one embedding per digit
(``sum(levels)`` rows), so a code never seen still has a meaningful input, and the next code is predicted
as ``d`` independent per-digit distributions given the context (MAGVIT-v2's factorised codebook for its
transformer): ``log p(code) = sum_d log p_d(digit_d)``, so every code can be generated.
"""

from __future__ import annotations

import math

import torch
import torch.nn as nn

from .sampling import draw


class FrameDigits(nn.Module):
    def __init__(self, levels: tuple, dim: int):
        super().__init__()
        self.levels = tuple(int(x) for x in levels)
        self.codes = math.prod(self.levels)
        basis = torch.cumprod(torch.tensor((1,) + self.levels[:-1], dtype=torch.int64), 0)  # FSQ's index order
        self.register_buffer("basis", basis, persistent=False)
        self.register_buffer("level", torch.tensor(self.levels, dtype=torch.int64), persistent=False)
        offsets = torch.cumsum(torch.tensor((0,) + self.levels[:-1], dtype=torch.int64), 0)
        self.register_buffer("offsets", offsets, persistent=False)
        # every code's rows in the digit table, computed once: (codes, d)
        self.register_buffer("table", self.digits(torch.arange(self.codes)) + offsets, persistent=False)
        # the head's outputs laid out as one row per digit, padded to the largest level: (d, max level)
        width = max(self.levels)
        rows = offsets[:, None] + torch.arange(width)[None]  # (d, width)
        real = torch.arange(width)[None] < torch.tensor(self.levels)[:, None]  # (d, width)
        self.register_buffer("digit_rows", torch.where(real, rows, 0), persistent=False)
        self.register_buffer("digit_real", real, persistent=False)
        self.embed = nn.Embedding(sum(self.levels), dim)
        self.head = nn.Linear(dim, sum(self.levels), bias=False)

    def digits(self, codes: torch.Tensor) -> torch.Tensor:
        """Codes ``(...)`` -> digits ``(..., d)`` (the inverse of FSQ's ``codes_to_indices``)."""
        return (codes.long()[..., None] // self.basis) % self.level

    def embedding(self, codes: torch.Tensor) -> torch.Tensor:
        """Codes ``(...)`` -> ``(..., dim)``: the sum of the digits' embeddings."""
        return self.embed(self.digits(codes) + self.offsets).sum(-2)

    def digit_log_probs(self, h: torch.Tensor, temperature: float = 1.0) -> torch.Tensor:
        """Hidden states ``(..., dim)`` -> per-digit log-probabilities, concatenated ``(..., sum(levels))``; at
        ``temperature`` (> 0) each digit's logits divided by it first (what ``sample`` draws from)."""
        return torch.cat([(x / temperature).log_softmax(-1) for x in self.head(h).float().split(self.levels, -1)], -1)

    def log_prob(self, h: torch.Tensor, codes: torch.Tensor, temperature: float = 1.0) -> torch.Tensor:
        """``log p(code | h)`` for the given codes ``(...)`` (hidden ``(..., dim)``), tempered as ``digit_log_probs``."""
        return self.digit_log_probs(h, temperature).gather(-1, self.digits(codes) + self.offsets).sum(-1)

    def sample(self, h: torch.Tensor, temperature: float = 1.0, generator: torch.Generator | None = None):
        """A frame code per hidden state ``(B, dim)`` -> ``(B,)``, digit by digit. Exact: given the context the
        digits are independent, so (tempered) ``p(code)`` over the frame codes is the product of the (tempered)
        per-digit distributions; temperature 0 is the most likely code."""
        x = self.head(h).float()[:, self.digit_rows].masked_fill(~self.digit_real, float("-inf"))  # (B, d, width)
        if temperature <= 0:
            digits = x.argmax(-1)  # (B, d)
        else:
            b, d, w = x.shape
            u = torch.rand(b * d, generator=generator, device=h.device)
            digits = draw((x / temperature).softmax(-1).reshape(b * d, w), u).view(b, d)  # every digit in one draw
        return (digits * self.basis).sum(-1)  # (B,)

    @torch.no_grad()
    def sample_except(self, h: torch.Tensor, code: int, temperature: float,
                      generator: torch.Generator | None = None) -> int:
        """One frame code for the hidden state ``(1, dim)`` drawn from ``sample``'s distribution at ``temperature``
        without ``code``, renormalised (a rejected draft's replacement), digit by digit and exactly: while the digits
        drawn equal the excluded code's, digit ``i`` takes value ``a`` with mass ``p_i(a)``, times ``1 - prod_{j>i}
        p_j(c_j)`` where ``a`` is the code's own digit ``c_i`` (the codes left with that prefix); after the first
        digit that differs, the others are free."""
        probs = self.digit_log_probs(h[0], temperature).exp().split(self.levels)  # each digit's (L_i,)
        own = self.digits(torch.tensor(code, device=h.device)).tolist()  # (d,)
        mine = torch.stack([p[c] for p, c in zip(probs, own)])  # (d,): p_i(c_i)
        tail = mine.flip(0).cumprod(0).flip(0).tolist()[1:] + [1.0]  # tail[i]: digits past i all the code's
        u = torch.rand(len(probs), generator=generator, device=h.device)
        out, same = 0, True
        for i, p in enumerate(probs):
            if same:
                p = p.clone()
                p[own[i]] *= 1.0 - tail[i]
            digit = int(draw(p[None], u[i : i + 1])[0])
            same &= digit == own[i]
            out += digit * int(self.basis[i])
        return out

    def all_log_probs(self, h: torch.Tensor) -> torch.Tensor:
        """``log p(code | h)`` of every code ``(..., codes)``: for sampling one position at a time."""
        lp = self.digit_log_probs(h)  # (..., sum L)
        return sum(lp[..., self.table[:, k]] for k in range(len(self.levels)))


def factorised_nll(rest_logits: torch.Tensor, digits: FrameDigits, h: torch.Tensor,
                   targets: torch.Tensor) -> torch.Tensor:
    """Per-position NLL ``(N,)`` over a vocabulary whose first ``digits.codes`` ids are frame codes and whose
    other ids are scored by ``rest_logits (N, V - codes)``, entry 0 of which is "some frame code".
    ``targets (N,)``: ids, -100 ignored (NLL 0)."""
    lp_rest = rest_logits.float().log_softmax(-1)  # (N, V - codes)
    is_frame = (targets >= 0) & (targets < digits.codes)
    rest_t = (targets - digits.codes).clamp(min=0)
    nll = -lp_rest.gather(-1, rest_t[:, None])[:, 0]
    frame = -(lp_rest[:, 0] + digits.log_prob(h, targets.clamp(0, digits.codes - 1)))
    nll = torch.where(is_frame, frame, nll)
    return torch.where(targets == -100, torch.zeros_like(nll), nll)


def factorised_log_probs(rest_logits: torch.Tensor, digits: FrameDigits, h: torch.Tensor) -> torch.Tensor:
    """Log-probabilities of the whole vocabulary ``(..., V)``: frame codes, then the other ids (the
    "some frame code" entry itself is never a token: -inf)."""
    lp_rest = rest_logits.float().log_softmax(-1)
    frames = lp_rest[..., :1] + digits.all_log_probs(h)
    rest = torch.cat([torch.full_like(lp_rest[..., :1], float("-inf")), lp_rest[..., 1:]], -1)
    return torch.cat([frames, rest], -1)

