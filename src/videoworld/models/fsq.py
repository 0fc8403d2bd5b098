"""Finite Scalar Quantization (Mentzer et al., "Finite Scalar Quantization: VQ-VAE Made Simple", Sec. 3).

Each of the ``d = len(levels)`` channels is bounded to ``L_i`` values and rounded, with a
straight-through gradient; the implicit codebook is the product of the levels (default
[8, 8, 8, 5, 5, 5] = 64,000 codes, the VideoWorld tokenizer's and LDM's). No codebook parameters, no
commitment loss. Always computed in float32 (also under bf16 autocast): rounding must be exact.
"""

from __future__ import annotations

import math

import torch
import torch.nn as nn

DEFAULT_LEVELS = (8, 8, 8, 5, 5, 5)


def round_ste(z: torch.Tensor) -> torch.Tensor:
    """Round with a straight-through gradient."""
    return z + (z.round() - z).detach()


class FSQ(nn.Module):
    def __init__(self, levels=DEFAULT_LEVELS, eps: float = 1e-3):
        super().__init__()
        self.levels_list = tuple(int(x) for x in levels)
        self.eps = eps
        self.register_buffer("levels", torch.tensor(self.levels_list, dtype=torch.int64), persistent=False)
        basis = torch.cumprod(torch.tensor((1,) + self.levels_list[:-1], dtype=torch.int64), 0)
        self.register_buffer("basis", basis, persistent=False)

    @property
    def dim(self) -> int:
        return len(self.levels_list)

    @property
    def codebook_size(self) -> int:
        return math.prod(self.levels_list)

    def bound(self, z: torch.Tensor) -> torch.Tensor:
        """Squash each channel into ``L_i`` buckets (even levels shifted by half a step)."""
        levels = self.levels.to(z.dtype)
        half_l = (levels - 1) * (1 + self.eps) / 2
        offset = torch.where(self.levels % 2 == 0, 0.5, 0.0).to(z.dtype)
        shift = torch.atanh(offset / half_l)
        return torch.tanh(z + shift) * half_l - offset

    def quantize(self, z: torch.Tensor) -> torch.Tensor:
        """``z [..., d]`` -> codes ``[..., d]`` on the grid, normalised to [-1, 1]."""
        half_width = (self.levels // 2).to(z.dtype)
        return round_ste(self.bound(z)) / half_width

    def codes_to_indices(self, codes: torch.Tensor) -> torch.Tensor:
        """Codes ``[..., d]`` -> integer indices ``[...]`` in ``[0, codebook_size)``."""
        half_width = self.levels // 2
        digits = (codes * half_width + half_width).round().long()  # (..., d) in [0, L_i)
        return (digits * self.basis).sum(-1)

    def indices_to_codes(self, indices: torch.Tensor) -> torch.Tensor:
        """Integer indices ``[...]`` -> codes ``[..., d]`` (float32)."""
        digits = (indices.long()[..., None] // self.basis) % self.levels  # (..., d)
        half_width = self.levels // 2
        return (digits - half_width).float() / half_width.float()

    def forward(self, z: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        """``z [..., d]`` -> (codes ``[..., d]`` with straight-through gradients, indices ``[...]``)."""
        if z.shape[-1] != self.dim:
            raise ValueError(f"FSQ with {self.dim} levels got last dimension {z.shape[-1]}")
        dtype = z.dtype
        with torch.autocast(device_type=z.device.type, enabled=False):
            codes = self.quantize(z.float())
            indices = self.codes_to_indices(codes)
        return codes.to(dtype), indices
