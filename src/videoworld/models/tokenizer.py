"""The frame tokenizer (VideoWorld Sec. 3.1, "Basic Framework"; SPEC: MAGVIT-v2-style 2D VQ with FSQ).

A 2D convolutional encoder maps a frame ``[3, S, S]`` to a ``g x g`` grid of ``d``-dim latents
(``d = len(levels)``), FSQ turns each into one of ``prod(levels)`` tokens (16 tokens per frame for a
4x4 grid), and a mirrored decoder reconstructs the frame. The number of stride-2 downsamplings is
``log2(S / g)``; widths follow ``channel_mult`` (the authors' 256 px setting: width 128,
mults (1, 1, 1, 2, 2, 4, 4), six downsamplings -> 4x4).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import torch
import torch.nn as nn
import torch.nn.functional as F

from .fsq import DEFAULT_LEVELS, FSQ


@dataclass(frozen=True)
class TokenizerConfig:
    image_size: int = 64
    grid: int = 4  # tokens per side: grid * grid tokens per frame
    width: int = 32
    channel_mult: tuple = (1, 2, 2, 4)  # one entry per resolution, the first at full size
    blocks: int = 1  # residual blocks per resolution
    levels: tuple = DEFAULT_LEVELS

    @property
    def downsamples(self) -> int:
        n = int(round(math.log2(self.image_size / self.grid)))
        if self.grid * 2**n != self.image_size:
            raise ValueError(f"image_size {self.image_size} is not grid {self.grid} times a power of two")
        return n


class ResBlock(nn.Module):
    def __init__(self, cin: int, cout: int):
        super().__init__()
        self.norm1 = nn.GroupNorm(min(32, cin // 4 or 1), cin)
        self.conv1 = nn.Conv2d(cin, cout, 3, padding=1)
        self.norm2 = nn.GroupNorm(min(32, cout // 4 or 1), cout)
        self.conv2 = nn.Conv2d(cout, cout, 3, padding=1)
        self.skip = nn.Conv2d(cin, cout, 1) if cin != cout else nn.Identity()

    def forward(self, x):
        h = self.conv1(F.silu(self.norm1(x)))
        h = self.conv2(F.silu(self.norm2(h)))
        return self.skip(x) + h


def _widths(cfg: TokenizerConfig) -> list[int]:
    """Channel width at each of the ``downsamples + 1`` resolutions (the last mult repeats)."""
    n = cfg.downsamples + 1
    mults = list(cfg.channel_mult) + [cfg.channel_mult[-1]] * max(0, n - len(cfg.channel_mult))
    return [cfg.width * m for m in mults[:n]]


class Encoder(nn.Module):
    def __init__(self, cfg: TokenizerConfig):
        super().__init__()
        w = _widths(cfg)
        self.stem = nn.Conv2d(3, w[0], 3, padding=1)
        layers = []
        for i in range(cfg.downsamples):
            layers += [ResBlock(w[i], w[i]) for _ in range(cfg.blocks)]
            layers.append(nn.Conv2d(w[i], w[i + 1], 4, stride=2, padding=1))  # halve the resolution
        layers += [ResBlock(w[-1], w[-1]) for _ in range(cfg.blocks)]
        self.body = nn.Sequential(*layers)
        self.norm = nn.GroupNorm(min(32, w[-1] // 4), w[-1])
        self.out = nn.Conv2d(w[-1], len(cfg.levels), 1)

    def forward(self, x):  # (B, 3, S, S) -> (B, d, g, g)
        return self.out(F.silu(self.norm(self.body(self.stem(x)))))


class Decoder(nn.Module):
    def __init__(self, cfg: TokenizerConfig):
        super().__init__()
        w = _widths(cfg)[::-1]
        self.stem = nn.Conv2d(len(cfg.levels), w[0], 3, padding=1)
        layers = []
        for i in range(cfg.downsamples):
            layers += [ResBlock(w[i], w[i]) for _ in range(cfg.blocks)]
            layers += [nn.Upsample(scale_factor=2, mode="nearest"), nn.Conv2d(w[i], w[i + 1], 3, padding=1)]
        layers += [ResBlock(w[-1], w[-1]) for _ in range(cfg.blocks)]
        self.body = nn.Sequential(*layers)
        self.norm = nn.GroupNorm(min(32, w[-1] // 4), w[-1])
        self.out = nn.Conv2d(w[-1], 3, 3, padding=1)

    def forward(self, z):  # (B, d, g, g) -> (B, 3, S, S)
        return self.out(F.silu(self.norm(self.body(self.stem(z)))))


class FrameTokenizer(nn.Module):
    def __init__(self, cfg: TokenizerConfig = TokenizerConfig()):
        super().__init__()
        self.cfg = cfg
        self.encoder = Encoder(cfg)
        self.fsq = FSQ(cfg.levels)
        self.decoder = Decoder(cfg)

    @property
    def vocab_size(self) -> int:
        return self.fsq.codebook_size

    def encode(self, x: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        """Frames ``(B, 3, S, S)`` in [-1, 1] -> (codes ``(B, g, g, d)``, tokens ``(B, g*g)``)."""
        z = self.encoder(x).permute(0, 2, 3, 1)  # (B, g, g, d)
        codes, idx = self.fsq(z)
        return codes, idx.flatten(1)  # tokens in raster order: (B, g*g)

    def decode_codes(self, codes: torch.Tensor) -> torch.Tensor:
        return self.decoder(codes.permute(0, 3, 1, 2))  # (B, g, g, d) -> (B, 3, S, S)

    def decode(self, tokens: torch.Tensor) -> torch.Tensor:
        """Tokens ``(B, g*g)`` -> frames ``(B, 3, S, S)``."""
        g = self.cfg.grid
        codes = self.fsq.indices_to_codes(tokens).view(tokens.shape[0], g, g, -1)  # (B, g, g, d)
        return self.decode_codes(codes.to(next(self.decoder.parameters()).dtype))

    def forward(self, x: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
        """Returns (reconstruction, tokens, L2 loss)."""
        codes, tokens = self.encode(x)
        recon = self.decode_codes(codes)
        return recon, tokens, F.mse_loss(recon, x)


PRESETS = {
    "tiny": TokenizerConfig(image_size=32, grid=4, width=16, channel_mult=(1, 2, 4, 4)),
    "small": TokenizerConfig(image_size=64, grid=4, width=32, channel_mult=(1, 2, 2, 4, 4)),
    # the authors' 256 px setting: width 128, mults (1, 1, 1, 2, 2, 4, 4), six downsamplings -> 4x4
    "paper": TokenizerConfig(image_size=256, grid=4, width=128, channel_mult=(1, 1, 1, 2, 2, 4, 4), blocks=2),
    # a token on every intersection of a 9x9 board (36 px, two downsamplings -> 9x9) from a 3-code book: a
    # frame reads as the board's cells, still learned from pixels alone (the 4x4 x 64,000 grid straddles them)
    "points": TokenizerConfig(image_size=36, grid=9, width=16, channel_mult=(1, 2, 4), levels=(3,)),
    "points9": TokenizerConfig(image_size=36, grid=9, width=16, channel_mult=(1, 2, 4), levels=(3, 3)),  # 9 codes
}
