"""The camera frame read as the behaviour-cloning reference reads it, given to the transformer at each step's ``<act>``.

The action-oracle sees the scene through the frame tokenizer's 16 tokens; the reference (``robot_bc``) reads the
camera's pixels with a ResNet-18 and learns CALVIN's tasks from the same demonstrations. With
``TransformerConfig.pixel_width > 0`` the transformer gets both: each step's camera frame ``x_t`` passes a
ResNet-18 (``robot_idm.ResNet18``, the reference's encoder) whose feature, projected to the model width, is added
to the input embedding of that step's ``<act>`` token (the k-th ``<act>`` of a sequence gets the k-th frame).
The frame tokens stay the sequence; the state at ``<act>``, which has also attended to them and to the executed
actions, regresses the plan (``plan_dim``).
"""

from __future__ import annotations

import torch
import torch.nn as nn

from .robot_idm import ResNet18


class PixelFrames(nn.Module):
    def __init__(self, width: int, dim: int):
        super().__init__()
        self.encoder = ResNet18(3, width)
        self.proj = nn.Linear(self.encoder.dim, dim)

    def forward(self, pixels: torch.Tensor) -> torch.Tensor:
        """Frames ``(B, K, 3, S, S)`` in [-1, 1] -> features ``(B, K, dim)``."""
        b, k = pixels.shape[:2]
        return self.proj(self.encoder(pixels.flatten(0, 1))).view(b, k, -1)

    def add_at(self, x: torch.Tensor, at: torch.Tensor, pixels: torch.Tensor) -> torch.Tensor:
        """Embeddings ``x (B, T, dim)`` plus the k-th frame's feature at the k-th True of ``at (B, T)``; every row
        must hold as many marked tokens as ``pixels (B, K, 3, S, S)`` has frames."""
        n = at.sum(1)
        if bool((n != pixels.shape[1]).any()):
            raise ValueError(f"{pixels.shape[1]} camera frames per sequence, but {n.tolist()} <act> tokens")
        feat = self(pixels).to(x.dtype)  # (B, K, dim)
        return x + torch.zeros_like(x).masked_scatter(at[..., None].expand_as(x), feat)
