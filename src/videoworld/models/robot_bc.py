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


PRESETS = {"tiny": RobotBCConfig(width=8, hidden=64), "paper": RobotBCConfig(width=64, hidden=512)}
