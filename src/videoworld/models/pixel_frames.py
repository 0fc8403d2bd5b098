"""The camera frame read as the behaviour-cloning reference reads it, given to the transformer at each step's ``<act>``.

The action-oracle sees the scene through the frame tokenizer's 16 tokens; the reference (``robot_bc``) reads the
camera's pixels with a ResNet-18 and learns CALVIN's tasks from the same demonstrations. With
``TransformerConfig.pixel_width > 0`` the transformer gets both: each step's camera frame ``x_t`` passes a
ResNet-18 (``robot_idm.ResNet18``, the reference's encoder) whose feature, projected to the model width, is added
to the input embedding of that step's ``<act>`` token (the k-th ``<act>`` of a sequence gets the k-th frame).
The frame tokens stay the sequence; the state at ``<act>``, which has also attended to them and to the executed
actions, regresses the plan (``plan_dim``). With ``plan_camera > 0`` the plan is read by ``CameraPlan`` from that
state beside the frame's ResNet feature, the very input the reference regresses its plan from, so the frame's
feature reaches the plan without passing through the transformer's layers.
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

    def features(self, pixels: torch.Tensor) -> torch.Tensor:
        """Frames ``(B, K, 3, S, S)`` in [-1, 1] -> the ResNet's features ``(B, K, F)`` (``F = encoder.dim``)."""
        b, k = pixels.shape[:2]
        return self.encoder(pixels.flatten(0, 1)).view(b, k, -1)

    def forward(self, pixels: torch.Tensor) -> torch.Tensor:
        """Frames ``(B, K, 3, S, S)`` in [-1, 1] -> features at the model width ``(B, K, dim)``."""
        return self.proj(self.features(pixels))

    def add_at(self, x: torch.Tensor, at: torch.Tensor, camera: torch.Tensor) -> torch.Tensor:
        """Embeddings ``x (B, T, dim)`` plus the k-th frame's projected feature at the k-th True of ``at (B, T)``,
        ``camera (B, K, F)`` the frames' ResNet features (``features``); every row must hold K marked tokens."""
        n = at.sum(1)
        if bool((n != camera.shape[1]).any()):
            raise ValueError(f"{camera.shape[1]} camera frames per sequence, but {n.tolist()} <act> tokens")
        feat = self.proj(camera).to(x.dtype)  # (B, K, dim)
        return x + torch.zeros_like(x).masked_scatter(at[..., None].expand_as(x), feat)


class CameraPlan(nn.Module):
    """The plan read from the state at ``<act>`` beside that step's camera feature: both mapped to ``hidden``,
    summed, then the reference's MLP head (GELU, linear, GELU, linear) to the ``plan_dim`` values."""

    def __init__(self, dim: int, feat_dim: int, hidden: int, plan_dim: int):
        super().__init__()
        self.state_in = nn.Linear(dim, hidden)
        self.frame_in = nn.Linear(feat_dim, hidden)
        self.mlp = nn.Sequential(nn.GELU(), nn.Linear(hidden, hidden), nn.GELU(), nn.Linear(hidden, plan_dim))

    def forward(self, h: torch.Tensor, camera: torch.Tensor) -> torch.Tensor:
        """States ``(..., dim)`` and their steps' features ``(..., F)`` -> plans ``(..., plan_dim)``."""
        return self.mlp(self.state_in(h) + self.frame_in(camera.to(h.dtype)))
