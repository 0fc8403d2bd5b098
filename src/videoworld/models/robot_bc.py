"""Behaviour cloning, the robots' reference learner (not a method of the paper): the IDM's backbone as a policy.

What the demonstrations buy when their actions are given: a ResNet-18 (``robot_idm.ResNet18``) reads the
current camera frame ``x_t``, a linear map reads the instruction's sentence embedding, and the IDM's shared
MLP, given each step's index, regresses the next H relative 7-D actions (a plan, executed in closed loop like
the other policies' plans). Loss: mean squared error over the steps whose action is known
(``robot_idm.masked_mse``). Trained on the labelled subset the other policies get, or on every demonstration
(the data's ceiling).
"""

from __future__ import annotations

from dataclasses import dataclass

import torch
import torch.nn as nn
import torch.nn.functional as F

from .robot_idm import ResNet18, masked_mse


@dataclass(frozen=True)
class RobotBCConfig:
    horizon: int = 10  # H actions planned per frame
    width: int = 64  # ResNet-18 base width (64: the standard network)
    hidden: int = 256
    action_dim: int = 7
    cond_dim: int = 384  # the instruction's sentence embedding (MiniLM: 384)


class RobotBC(nn.Module):
    def __init__(self, cfg: RobotBCConfig = RobotBCConfig()):
        super().__init__()
        self.cfg = cfg
        self.encoder = ResNet18(3, cfg.width)
        self.frame_in = nn.Linear(self.encoder.dim, cfg.hidden)
        self.goal_in = nn.Linear(cfg.cond_dim, cfg.hidden)
        self.step = nn.Embedding(cfg.horizon, cfg.hidden)
        self.mlp = nn.Sequential(nn.GELU(), nn.Linear(cfg.hidden, cfg.hidden), nn.GELU(),
                                 nn.Linear(cfg.hidden, cfg.action_dim))

    def forward(self, frame: torch.Tensor, instruction: torch.Tensor) -> torch.Tensor:
        """frame ``[B, 3, S, S]`` in [-1, 1], instruction ``[B, cond_dim]`` -> the next H actions ``[B, H, 7]``."""
        f = self.frame_in(self.encoder(frame)) + self.goal_in(instruction)  # [B, hidden]
        return self.mlp(self.step.weight[None] + f[:, None, :])  # the same MLP for every step

    loss = staticmethod(masked_mse)


def random_shift(frames: torch.Tensor, pad: int, generator: torch.Generator | None = None) -> torch.Tensor:
    """Each frame of ``[B, C, S, S]`` shifted by up to ``pad`` pixels along each axis (edges replicated; DrQ's
    augmentation for policies learnt from pixels): the same scene, the camera a few pixels off."""
    if pad <= 0:
        return frames
    b, _, s, _ = frames.shape
    padded = F.pad(frames, (pad, pad, pad, pad), mode="replicate")  # [B, C, S+2p, S+2p]
    dy, dx = torch.randint(0, 2 * pad + 1, (2, b), generator=generator)  # [B] each
    rows = (dy[:, None] + torch.arange(s))[:, None, :, None]  # [B, 1, S, 1]
    cols = (dx[:, None] + torch.arange(s))[:, None, None, :]  # [B, 1, 1, S]
    return padded[torch.arange(b)[:, None, None, None], torch.arange(frames.shape[1])[None, :, None, None], rows, cols]


PRESETS = {"tiny": RobotBCConfig(width=8, hidden=64), "cpu": RobotBCConfig(width=32, hidden=256),
           "paper": RobotBCConfig(width=64, hidden=512)}
