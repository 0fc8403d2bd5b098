"""The inverse dynamics model for Go (VideoWorld Sec. 3.3, "Inverse Dynamics Model"): a few MLP layers.

Input: the current frame ``x_t``, the predicted next frame ``x_{t+1}`` and (optionally) the H latent
codes of the step, as FSQ vectors; output: logits over the ``N*N + 1`` moves (pass last). The frames
enter as ``x_t`` and the change ``x_{t+1} - x_t``, average-pooled to ``pool x pool`` pixels and
flattened. Trained with cross-entropy on a small labelled subset of games.
"""

from __future__ import annotations

from dataclasses import dataclass

import torch
import torch.nn as nn
import torch.nn.functional as F

from .fsq import DEFAULT_LEVELS, FSQ


@dataclass(frozen=True)
class IDMConfig:
    image_size: int = 32
    pool: int = 32  # frames are pooled to pool x pool before the MLP
    board: int = 9
    horizon: int = 5  # latent codes per step (0: frames only)
    levels: tuple = DEFAULT_LEVELS
    hidden: int = 512
    layers: int = 3


class InverseDynamicsModel(nn.Module):
    def __init__(self, cfg: IDMConfig = IDMConfig()):
        super().__init__()
        self.cfg = cfg
        self.fsq = FSQ(cfg.levels)
        n_in = 2 * 3 * cfg.pool * cfg.pool + cfg.horizon * len(cfg.levels)
        dims = [n_in] + [cfg.hidden] * (cfg.layers - 1)
        self.mlp = nn.ModuleList(nn.Linear(a, b) for a, b in zip(dims[:-1], dims[1:]))
        self.out = nn.Linear(dims[-1], cfg.board * cfg.board + 1)

    def forward(self, frame: torch.Tensor, next_frame: torch.Tensor, codes: torch.Tensor | None = None):
        """Frames ``(B, 3, S, S)`` in [-1, 1], code indices ``(B, H)`` -> move logits ``(B, N*N+1)``."""
        p = self.cfg.pool
        x = torch.cat([frame, next_frame - frame], dim=1)  # (B, 6, S, S)
        x = F.adaptive_avg_pool2d(x, p).flatten(1)  # (B, 6*p*p)
        if self.cfg.horizon:
            c = self.fsq.indices_to_codes(codes).to(x.dtype)  # (B, H, d)
            x = torch.cat([x, c.flatten(1)], dim=1)  # (B, 6*p*p + H*d)
        for layer in self.mlp:
            x = F.gelu(layer(x))
        return self.out(x)


PRESETS = {"tiny": IDMConfig(image_size=32, pool=32, hidden=512, layers=3),
           "paper": IDMConfig(image_size=256, pool=64, hidden=1024, layers=3)}
