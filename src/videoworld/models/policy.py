"""The reference learner: a supervised policy network over board planes (not a method of the paper).

The kind of network AlphaGo's supervised policy was, at our scale: the true board as planes seen from
the side to move (own stones, the other side's stones, empty points, a plane of ones that marks the
board's edge under zero padding), a 3x3 convolution stem, residual blocks of two 3x3 convolutions with
batch norm, and a head that gives each point its logit by a 1x1 convolution and the pass one from the
board's pooled features (``head="linear"``: AlphaGo Zero's 2-channel head and a linear layer to the
``N*N + 1`` moves; on the `cpu` benchmark it put 9% of its mass on occupied points after 1,000 steps).
Trained with cross-entropy on the moves played, one random board symmetry per batch. It says how much
skill a given compute buys when the board is given; the video models must infer it.
"""

from __future__ import annotations

from dataclasses import dataclass

import torch
import torch.nn as nn
import torch.nn.functional as F

PLANES = 4  # own, other, empty, ones


@dataclass(frozen=True)
class PolicyConfig:
    board: int = 9
    blocks: int = 6
    channels: int = 64
    head: str = "conv"  # conv: a 1x1 convolution gives each point its logit | linear: AlphaGo Zero's 2-channel FC head
    head_channels: int = 2  # linear head only


def board_planes(boards: torch.Tensor, to_play: torch.Tensor) -> torch.Tensor:
    """Boards ``(B, N, N)`` (0 empty, 1 black, 2 white) and the side to move ``(B,)`` (1 or 2) ->
    float planes ``(B, 4, N, N)``: own stones, the other side's, empty points, ones."""
    own = boards == to_play[:, None, None]
    other = (boards != 0) & ~own
    empty = boards == 0
    return torch.stack([own, other, empty, torch.ones_like(empty)], dim=1).float()


class ResBlock(nn.Module):
    def __init__(self, c: int):
        super().__init__()
        self.conv1, self.bn1 = nn.Conv2d(c, c, 3, padding=1, bias=False), nn.BatchNorm2d(c)
        self.conv2, self.bn2 = nn.Conv2d(c, c, 3, padding=1, bias=False), nn.BatchNorm2d(c)

    def forward(self, x: torch.Tensor) -> torch.Tensor:  # (B, C, N, N) -> (B, C, N, N)
        y = F.relu(self.bn1(self.conv1(x)))
        return F.relu(x + self.bn2(self.conv2(y)))


class PolicyNet(nn.Module):
    def __init__(self, cfg: PolicyConfig = PolicyConfig()):
        super().__init__()
        self.cfg = cfg
        c, n = cfg.channels, cfg.board
        self.stem = nn.Sequential(nn.Conv2d(PLANES, c, 3, padding=1, bias=False), nn.BatchNorm2d(c), nn.ReLU())
        self.blocks = nn.Sequential(*[ResBlock(c) for _ in range(cfg.blocks)])
        if cfg.head == "conv":  # each point's logit from its own features; the pass from the pooled board
            self.point = nn.Conv2d(c, 1, 1)
            self.pass_logit = nn.Linear(c, 1)
        elif cfg.head == "linear":
            self.head = nn.Sequential(nn.Conv2d(c, cfg.head_channels, 1, bias=False),
                                      nn.BatchNorm2d(cfg.head_channels), nn.ReLU())
            self.out = nn.Linear(cfg.head_channels * n * n, n * n + 1)
        else:
            raise ValueError(f"policy head must be conv or linear, got {cfg.head!r}")

    def forward(self, planes: torch.Tensor) -> torch.Tensor:
        """Planes ``(B, 4, N, N)`` -> move logits ``(B, N*N + 1)`` (pass last)."""
        x = self.blocks(self.stem(planes))  # (B, C, N, N)
        if self.cfg.head == "linear":
            return self.out(self.head(x).flatten(1))
        points = self.point(x).flatten(1)  # (B, N*N)
        return torch.cat([points, self.pass_logit(x.mean((2, 3)))], dim=1)  # (B, N*N + 1)

    def logits(self, boards: torch.Tensor, to_play: torch.Tensor) -> torch.Tensor:
        return self(board_planes(boards, to_play))


def symmetry_index(n: int, k: int) -> torch.Tensor:
    """The flat-point map of board symmetry ``k`` (0..7: ``k & 4`` transposes, then ``k & 3`` quarter turns)
    as an index over the ``N*N + 1`` moves: ``moves_after[j] = moves_before[index[j]]`` (pass stays last)."""
    grid = torch.arange(n * n).reshape(n, n)
    if k & 4:
        grid = grid.T
    grid = torch.rot90(grid, k & 3, dims=(0, 1))
    return torch.cat([grid.reshape(-1), torch.tensor([n * n])])


def symmetry_inverse(index: torch.Tensor) -> torch.Tensor:
    """The map of a symmetry's moves: ``inverse[m]`` is where move ``m`` goes (``index[inverse[m]] == m``)."""
    inverse = torch.empty_like(index)
    inverse[index] = torch.arange(len(index))
    return inverse


def apply_symmetry(boards: torch.Tensor, moves: torch.Tensor, k: int) -> tuple[torch.Tensor, torch.Tensor]:
    """Symmetry ``k`` of boards ``(B, N, N)`` and of the flat moves ``(B,)`` played on them (pass = ``N*N``)."""
    n = boards.shape[-1]
    if k & 4:
        boards = boards.transpose(-1, -2)
    boards = torch.rot90(boards, k & 3, dims=(-2, -1))
    return boards.contiguous(), symmetry_inverse(symmetry_index(n, k))[moves]


PRESETS = {"tiny": PolicyConfig(blocks=2, channels=16), "cpu": PolicyConfig(blocks=6, channels=64),
           "cpu-linear": PolicyConfig(blocks=6, channels=64, head="linear")}
