"""The inverse dynamics model for robots (VideoWorld Sec. 5, "CALVIN"): ResNet-18 + a shared MLP per latent code.

Input: the current frame ``x_t``, the predicted frame ``x_{t+H}`` and the H latent codes ``z_1..z_H`` of
the step (FSQ vectors); output: the H relative 7-D actions that lead from ``x_t`` through the H steps.
The two frames are stacked on the channel axis (6 channels) and encoded by a ResNet-18 (BasicBlocks
[2, 2, 2, 2], widths ``w, 2w, 4w, 8w``; ``w = 64`` is the standard ResNet-18); every code ``z_h``, with
its step index, goes through the same MLP together with the frame feature to give action ``h``. Loss:
mean squared error over the steps whose action is known (the labelled subset's mask).

``use_codes=False`` is the IDM of the video-only baseline (no LDM): the same network reads the two
frames and the step index only.

The predicted frame is imagined at the tokenizer's size, which may be below the camera frame's the IDM reads
(``future_size``: the CPU recipe reads the camera at 64 px, the tiny tokenizer imagines at 32): it is brought to
the frame's size by one bilinear resize (``stack``), the same in training, where it is the real ``x_{t+H}`` at
``future_size``, and at play, where it is the decoded prediction.
"""

from __future__ import annotations

from dataclasses import dataclass

import torch
import torch.nn as nn
import torch.nn.functional as F

from .fsq import DEFAULT_LEVELS


@dataclass(frozen=True)
class RobotIDMConfig:
    horizon: int = 10  # H codes per step (robots: 10)
    levels: tuple = DEFAULT_LEVELS  # FSQ levels of the codes (their vector length)
    width: int = 64  # ResNet-18 base width (64: the standard network)
    hidden: int = 256
    action_dim: int = 7
    use_codes: bool = True  # False: the video-only baseline's IDM (frames and step index only)
    future_size: int = 0  # the size x_{t+H} is seen at in training (the tokenizer's, as imagined); 0: the frame's


class BasicBlock(nn.Module):
    def __init__(self, c_in: int, c_out: int, stride: int):
        super().__init__()
        self.conv1 = nn.Conv2d(c_in, c_out, 3, stride, 1, bias=False)
        self.bn1 = nn.BatchNorm2d(c_out)
        self.conv2 = nn.Conv2d(c_out, c_out, 3, 1, 1, bias=False)
        self.bn2 = nn.BatchNorm2d(c_out)
        self.skip = (nn.Sequential(nn.Conv2d(c_in, c_out, 1, stride, bias=False), nn.BatchNorm2d(c_out))
                     if stride != 1 or c_in != c_out else nn.Identity())

    def forward(self, x):
        out = F.relu(self.bn1(self.conv1(x)))
        return F.relu(self.bn2(self.conv2(out)) + self.skip(x))


class ResNet18(nn.Module):
    """ResNet-18 on ``[B, c_in, S, S]`` -> ``[B, 8w]`` (global average pool)."""

    def __init__(self, c_in: int, width: int):
        super().__init__()
        self.stem = nn.Sequential(nn.Conv2d(c_in, width, 7, 2, 3, bias=False), nn.BatchNorm2d(width), nn.ReLU(),
                                  nn.MaxPool2d(3, 2, 1))
        widths = [width, 2 * width, 4 * width, 8 * width]
        layers, c = [], width
        for i, w in enumerate(widths):
            layers += [BasicBlock(c, w, 1 if i == 0 else 2), BasicBlock(w, w, 1)]
            c = w
        self.layers = nn.Sequential(*layers)
        self.dim = c

    def forward(self, x):
        return self.layers(self.stem(x)).mean(dim=(2, 3))


def resize_to(frames: torch.Tensor, size: int) -> torch.Tensor:
    """Frames ``[B, 3, s, s]`` at ``size`` (bilinear, the way an imagined frame reaches the IDM's size)."""
    if frames.shape[-1] == size:
        return frames
    return F.interpolate(frames, size=(size, size), mode="bilinear", align_corners=False)


def masked_mse(pred: torch.Tensor, target: torch.Tensor, mask: torch.Tensor) -> torch.Tensor:
    """MSE of actions ``[B, H, 7]`` over the steps with a known action (``mask [B, H]``); 0 when none is known."""
    err = ((pred - target) ** 2).mean(-1) * mask
    return err.sum() / mask.sum().clamp(min=1.0)


class RobotIDM(nn.Module):
    def __init__(self, cfg: RobotIDMConfig = RobotIDMConfig()):
        super().__init__()
        self.cfg = cfg
        self.encoder = ResNet18(6, cfg.width)
        self.step = nn.Embedding(cfg.horizon, cfg.hidden)
        self.code_in = nn.Linear(len(cfg.levels), cfg.hidden) if cfg.use_codes else None
        self.frame_in = nn.Linear(self.encoder.dim, cfg.hidden)
        self.mlp = nn.Sequential(nn.GELU(), nn.Linear(cfg.hidden, cfg.hidden), nn.GELU(),
                                 nn.Linear(cfg.hidden, cfg.action_dim))

    @staticmethod
    def stack(frame: torch.Tensor, predicted: torch.Tensor) -> torch.Tensor:
        """frame ``[B, 3, S, S]``, predicted ``[B, 3, s, s]`` (any size) -> ``[B, 6, S, S]``: the two frames on the
        channel axis, the prediction resized to the frame's size (bilinear) where it differs."""
        return torch.cat([frame, resize_to(predicted, frame.shape[-1])], dim=1)

    def forward(self, frame: torch.Tensor, predicted: torch.Tensor, codes: torch.Tensor | None) -> torch.Tensor:
        """frame ``[B, 3, S, S]``, predicted ``[B, 3, s, s]`` in [-1, 1]; codes ``[B, H, d]`` (None without codes)
        -> ``[B, H, 7]``."""
        return self.read(self.stack(frame, predicted), codes)

    def read(self, frames: torch.Tensor, codes: torch.Tensor | None) -> torch.Tensor:
        """The stacked frames ``[B, 6, S, S]`` (``stack``) and the codes -> the H actions ``[B, H, 7]``."""
        f = self.frame_in(self.encoder(frames))  # [B, hidden]
        H = codes.shape[1] if codes is not None else self.cfg.horizon
        h = self.step.weight[:H][None] + f[:, None, :]  # [B, H, hidden]
        if self.cfg.use_codes:
            if codes is None:
                raise ValueError("this IDM reads latent codes (use_codes=True); pass the step's H codes")
            h = h + self.code_in(codes)
        return self.mlp(h)  # the same MLP for every code

    loss = staticmethod(masked_mse)


PRESETS = {"tiny": RobotIDMConfig(width=8, hidden=64), "paper": RobotIDMConfig(width=64, hidden=512),
           # the BC reference's width on the 64 px camera, x_{t+H} at the tiny tokenizer's 32 px
           "cpu": RobotIDMConfig(width=32, hidden=256, future_size=32)}
