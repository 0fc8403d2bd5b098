"""The Latent Dynamics Model (VideoWorld Sec. 3.2, "Latent Dynamics Model"; supplementary Algorithm 1).

Input: a clip ``x_t .. x_{t+H}`` (``H + 1`` frames; past the end of a game the last frame is repeated).

1. A causal 3D CNN (MAGVIT-v2 style: convolutions left-padded in time, no temporal downsampling)
   turns the clip into unquantized features ``f_t .. f_{t+H}``, one ``g x g`` map per frame. The
   feature of frame ``j`` depends on frames ``<= j`` only (normalisation is per frame).
2. ``H`` learnable queries. Query ``h`` (``h = 1..H``) cross-attends over the features of frames
   ``t .. t+h`` (keys carry an image position and a frame embedding, and the change ``f_j - f_t``,
   which lets attention find the new stone from the start), then an MLP gives the continuous
   ``z_t^h``; FSQ turns it into one discrete code. Code ``h`` therefore sees nothing after ``x_{t+h}``.
   (The authors' release runs one small QFormer per query; here the queries share one cross-attention
   stack and an attention mask keeps each to its frames, which is the same function class per query
   up to weight sharing and runs as one batched attention.)
3. The decoder takes the features of frame ``t`` and, for target ``x_{t+h}``, codes ``1..h`` only
   (later codes are masked out), broadcast over space, mapped to a spatial map by a linear layer (so a
   code can name a board point; convolutions are translation-equivariant) and injected by adaptive
   group norm; it
   reconstructs ``x_{t+1} .. x_{t+H}`` causally. Loss: MSE. With ``residual=True`` the decoder
   predicts the change ``x_{t+h} - x_t`` (an option for small models; the paper's decoder predicts
   the frame).

In code, clip frames are indexed ``0..H`` and codes ``0..H-1``: code ``h`` summarises frames ``0..h+1``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import torch
import torch.nn as nn
import torch.nn.functional as F

from ..errors import BadValue
from .fsq import DEFAULT_LEVELS, FSQ


@dataclass(frozen=True)
class LDMConfig:
    image_size: int = 64
    horizon: int = 5  # H: codes per clip (Go 5, robots 10)
    width: int = 32
    channel_mult: tuple = (1, 2, 4)  # one entry per resolution; len - 1 stride-2 spatial downsamplings
    stem_kernel: tuple = (3, 3, 3)  # (time, height, width) of the first causal conv; the paper: 7x7x7
    kernel_t: int = 3  # temporal kernel of the residual blocks
    dim: int = 128  # query / attention width
    heads: int = 4
    depth: int = 2  # cross-attention layers
    levels: tuple = DEFAULT_LEVELS
    residual: bool = True
    # > 0: a pixel that differs between x_t and the target x_{t+h} weighs 1 + change_weight in the loss (the
    # move is ~1% of a frame's pixels; plain MSE, the paper's, is 0)
    change_weight: float = 0.0
    # which pixels weigh 1 + change_weight: "target", those that change between x_t and x_{t+h}; "either", those
    # or the ones the reconstruction changes (a stone drawn where none came weighs as much as one missed)
    change_mask: str = "target"
    # the queries' values carry the key's image position too (by default only the keys do, so a code learns
    # what changed, and where only as far as the features show it)
    value_position: bool = False
    # the encoder also reads where each frame differs from frame t whatever the colour (the mean over channels of
    # |x_j - x_t|): a white stone on the orange board moves blue up, a black one red and green down (measured at
    # 36 px: it does not open black's moves, RESULTS.md; the 72 px frames of ``cpu-points72-move`` do)
    change_input: bool = False
    # how the queries' outputs are scaled before FSQ: "batch", standardised over the batch (per code position and
    # channel); "batch+clip", then each code's vector to unit RMS, so a clip whose change the encoder sees only
    # faintly (a black stone) still spans the codebook instead of sharing the code of clips where nothing changed
    # (measured at 36 px: black's codes collapse more slowly, none is drawn by step 1,200)
    code_scale: str = "batch"
    # each query h starts from where frame h+1 differs from frame h: the positions and the change features pooled
    # with weights proportional to each key's squared change, normalised over the frame (``change_pooling``), so a
    # faint change (a black stone) points at its place as strongly as a bright one (measured at 36 px: white's
    # moves learnt fastest of any run, black's not at all by step 1,200)
    change_pool: bool = False
    # how its clips are drawn (``data.clips.PERSPECTIVES``): "played", or "mover", the side to move at the clip's
    # first frame drawn white (each clip's first move a white stone, the colour a 36 px frame shows whole); every
    # producer of clips for this LDM (training, tokens, players, IDMs) draws them so from the boards it has seen
    perspective: str = "played"

    @property
    def feature_grid(self) -> int:
        return self.image_size // 2 ** (len(self.channel_mult) - 1)


def _groups(c: int) -> int:
    return math.gcd(32, c) if c >= 8 else 1


# ---------------------------------------------------------------------------------------------------
# 1. Causal 3D CNN encoder
# ---------------------------------------------------------------------------------------------------


# clips per call up to which a causal convolution runs as 2D convolutions over stacked frames (a player's context)
SMALL_BATCH = 2


class CausalConv3d(nn.Module):
    """3D convolution padded only on the left in time (replicating the first frame), 'same' in space."""

    def __init__(self, cin: int, cout: int, kernel=(3, 3, 3), stride=(1, 1, 1)):
        super().__init__()
        kt, kh, kw = kernel
        self.pad = (kw // 2, kw // 2, kh // 2, kh // 2, kt - 1, 0)  # (W, W, H, H, T_left, T_right)
        self.conv = nn.Conv3d(cin, cout, kernel, stride=stride)

    def forward(self, x):  # (B, C, T, H, W) -> (B, C', T, H', W')
        if self.pad[4]:  # time: replicate frame 0 on the left
            x = torch.cat([x[:, :, :1].expand(-1, -1, self.pad[4], -1, -1), x], dim=2)  # (B, C, T+kt-1, H, W)
        x = F.pad(x, self.pad[:4])  # space: zeros
        if x.shape[0] <= SMALL_BATCH and self.conv.stride[0] == 1:
            return self._as_frames(x)
        return self.conv(x)

    def _as_frames(self, x):  # (B, C, T+kt-1, H, W) padded -> (B, C', T, H', W'): the same convolution
        """One 2D convolution per output frame over the ``kt`` frames it reads stacked as channels: the same
        function as the 3D convolution, ~3x faster on a CPU for one clip (a player's context), slower for
        training batches (``benchmarks/genmove.py``)."""
        w = self.conv.weight  # (C', C, kt, kh, kw)
        b, c, tp, h, wd = x.shape
        kt = w.shape[2]
        t = tp - kt + 1
        frames = torch.cat([x[:, :, i : i + t] for i in range(kt)], 1)  # (B, kt*C, T, H, W): frame t-kt+1+i at i*C
        frames = frames.transpose(1, 2).reshape(b * t, kt * c, h, wd)  # (B*T, kt*C, H, W)
        y = F.conv2d(frames, w.transpose(1, 2).reshape(w.shape[0], kt * c, *w.shape[3:]), self.conv.bias,
                     stride=self.conv.stride[1:])  # (B*T, C', H', W')
        return y.view(b, t, *y.shape[1:]).transpose(1, 2)  # (B, C', T, H', W')


class FrameNorm(nn.Module):
    """GroupNorm applied to each frame alone, so normalisation never mixes time steps."""

    def __init__(self, c: int):
        super().__init__()
        self.norm = nn.GroupNorm(_groups(c), c)

    def forward(self, x):  # (B, C, T, H, W)
        b, c, t, h, w = x.shape
        y = self.norm(x.transpose(1, 2).reshape(b * t, c, h, w))  # (B*T, C, H, W)
        return y.view(b, t, c, h, w).transpose(1, 2)  # (B, C, T, H, W)


class CausalResBlock3d(nn.Module):
    def __init__(self, cin: int, cout: int, kernel_t: int):
        super().__init__()
        self.norm1, self.conv1 = FrameNorm(cin), CausalConv3d(cin, cout, (kernel_t, 3, 3))
        self.norm2, self.conv2 = FrameNorm(cout), CausalConv3d(cout, cout, (kernel_t, 3, 3))
        self.skip = nn.Conv3d(cin, cout, 1) if cin != cout else nn.Identity()

    def forward(self, x):
        h = self.conv1(F.silu(self.norm1(x)))
        h = self.conv2(F.silu(self.norm2(h)))
        return self.skip(x) + h


class CausalEncoder3d(nn.Module):
    def __init__(self, cfg: LDMConfig):
        super().__init__()
        w = [cfg.width * m for m in cfg.channel_mult]
        self.change_input = cfg.change_input
        # each frame and its change since frame t (and where it changed, if asked)
        self.stem = CausalConv3d(6 + int(cfg.change_input), w[0], cfg.stem_kernel)
        layers = []
        for i in range(len(w) - 1):
            layers.append(CausalResBlock3d(w[i], w[i], cfg.kernel_t))
            layers.append(nn.Conv3d(w[i], w[i + 1], (1, 4, 4), stride=(1, 2, 2), padding=(0, 1, 1)))  # space / 2
        layers.append(CausalResBlock3d(w[-1], w[-1], cfg.kernel_t))
        self.body = nn.Sequential(*layers)
        self.norm = FrameNorm(w[-1])
        self.out_channels = w[-1]

    def forward(self, x):  # (B, 3, T, S, S) -> (B, C, T, g, g)
        d = x - x[:, :, :1]  # (B, 3, T, S, S): x_j - x_t, still causal
        parts = [x, d, d.abs().mean(1, keepdim=True)] if self.change_input else [x, d]
        x = torch.cat(parts, dim=1)  # (B, 6 or 7, T, S, S)
        return F.silu(self.norm(self.body(self.stem(x))))


# ---------------------------------------------------------------------------------------------------
# 2. H queries, masked cross-attention, FSQ
# ---------------------------------------------------------------------------------------------------


class CrossAttentionLayer(nn.Module):
    def __init__(self, dim: int, heads: int, value_position: bool = False):
        super().__init__()
        self.heads, self.value_position = heads, value_position
        self.norm_q, self.norm_k, self.norm_mlp = nn.LayerNorm(dim), nn.LayerNorm(dim), nn.LayerNorm(dim)
        self.q, self.k, self.v, self.proj = nn.Linear(dim, dim), nn.Linear(dim, dim), nn.Linear(dim, dim), nn.Linear(dim, dim)
        self.mlp = nn.Sequential(nn.Linear(dim, 4 * dim), nn.GELU(), nn.Linear(4 * dim, dim))

    def forward(self, q, feat, pos, mask):  # q (B, H, D), feat (B, N, D), pos (N, D), mask (H, N): True = may attend
        b, nq, d = q.shape
        hd = d // self.heads
        qh = self.q(self.norm_q(q)).view(b, nq, self.heads, hd).transpose(1, 2)  # (B, heads, H, hd)
        k = self.k(self.norm_k(feat) + pos).view(b, -1, self.heads, hd).transpose(1, 2)  # (B, heads, N, hd)
        v = self.v(feat + pos if self.value_position else feat)  # (B, N, D): no norm; the position if asked
        v = v.view(b, -1, self.heads, hd).transpose(1, 2)  # (B, heads, N, hd)
        a = F.scaled_dot_product_attention(qh, k, v, attn_mask=mask)  # (B, heads, H, hd)
        q = q + self.proj(a.transpose(1, 2).reshape(b, nq, d))  # (B, H, D)
        return q + self.mlp(self.norm_mlp(q))


CODE_SCALES = ("batch", "batch+clip")


def change_pooling(f: torch.Tensor, pos: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
    """Where and what changed between consecutive frames, whatever the change's size: features ``f (B, T, N, C)``
    and key positions ``pos (N, D)`` -> for each step h = 0..T-2 the positions ``(B, T-1, D)`` and the changes
    ``(B, T-1, C)`` of ``f_{h+1} - f_h`` pooled with weights ``|change at n|^2 / sum over n`` (the change pooled
    is then scaled to unit RMS by those weights). Step h reads frames h and h+1 only; no change pools to zero."""
    d = f[:, 1:] - f[:, :-1]  # (B, T-1, N, C)
    e = d.pow(2).sum(-1)  # (B, T-1, N)
    w = e / (e.sum(-1, keepdim=True) + 1e-12)  # (B, T-1, N): sums to 1 where anything changed
    where = w @ pos  # (B, T-1, D)
    what = (w[..., None] * d).sum(2) * torch.rsqrt((w * e).sum(-1, keepdim=True) / d.shape[-1] + 1e-12)  # (B, T-1, C)
    return where, what


class LatentQueries(nn.Module):
    """Features ``(B, C, T, g, g)`` -> continuous ``z (B, H, d)``, code h from frames ``0..h+1``."""

    def __init__(self, cfg: LDMConfig, channels: int):
        super().__init__()
        g, t = cfg.feature_grid, cfg.horizon + 1
        self.horizon = cfg.horizon
        self.inp = nn.Linear(channels, cfg.dim)
        self.inp_change = nn.Linear(channels, cfg.dim)  # f_j - f_t: what changed since frame t (still causal)
        self.pos = nn.Parameter(torch.randn(g * g, cfg.dim))  # image position embedding (in the keys)
        self.frame = nn.Parameter(torch.randn(t, cfg.dim))  # which frame of the clip (in the keys)
        self.queries = nn.Parameter(torch.randn(cfg.horizon, cfg.dim) * 0.02)
        self.change_pool = cfg.change_pool
        if cfg.change_pool:
            self.pool_pos, self.pool_change = nn.Linear(cfg.dim, cfg.dim), nn.Linear(channels, cfg.dim)
        self.layers = nn.ModuleList(CrossAttentionLayer(cfg.dim, cfg.heads, cfg.value_position) for _ in range(cfg.depth))
        self.norm = nn.LayerNorm(cfg.dim)
        self.head = nn.Linear(cfg.dim, len(cfg.levels))
        # z standardised over the batch (per code position and channel): at the start the clips differ
        # by far less than one FSQ step, so without it every clip gets the same code and stays there
        self.z_norm = nn.BatchNorm1d(cfg.horizon * len(cfg.levels), affine=False)
        if cfg.code_scale not in CODE_SCALES:
            raise BadValue(f"code_scale must be one of {CODE_SCALES}, got {cfg.code_scale!r}")
        self.code_scale = cfg.code_scale
        frame_of_key = torch.arange(t).repeat_interleave(g * g)  # (T*g*g,)
        mask = frame_of_key[None, :] <= torch.arange(cfg.horizon)[:, None] + 1  # (H, T*g*g)
        self.register_buffer("mask", mask, persistent=False)

    def forward(self, feats):
        b, c, t, g, _ = feats.shape
        f = feats.permute(0, 2, 3, 4, 1).reshape(b, t, g * g, c)  # (B, T, g*g, C)
        kv = self.inp(f) + self.inp_change(f - f[:, :1])  # (B, T, g*g, D)
        kv = kv.reshape(b, t * g * g, -1)  # (B, T*g*g, D)
        pos = (self.pos + self.frame[:t, None]).reshape(t * g * g, -1)  # (T*g*g, D): image position + frame
        q = self.queries.expand(b, -1, -1)  # (B, H, D)
        if self.change_pool:
            where, what = change_pooling(f, self.pos)  # (B, H, D), (B, H, C)
            q = q + self.pool_pos(where) + self.pool_change(what)
        for layer in self.layers:
            q = layer(q, kv, pos, self.mask[:, : t * g * g])
        z = self.head(self.norm(q))  # (B, H, d)
        z = self.z_norm(z.flatten(1)).view_as(z)  # (B, H*d) normalised over B, back to (B, H, d)
        if self.code_scale == "batch+clip":
            z = z * torch.rsqrt(z.pow(2).mean(-1, keepdim=True) + 1e-6)  # each code (B, H, d) at unit RMS
        return z


# ---------------------------------------------------------------------------------------------------
# 3. Decoder: features of frame t + codes 1..h -> x_{t+h}
# ---------------------------------------------------------------------------------------------------


class AdaResBlock(nn.Module):
    """2D residual block whose group norms are scaled and shifted by a conditioning vector."""

    def __init__(self, cin: int, cout: int, cond: int):
        super().__init__()
        self.norm1 = nn.GroupNorm(_groups(cin), cin, affine=False)
        self.conv1 = nn.Conv2d(cin, cout, 3, padding=1)
        self.norm2 = nn.GroupNorm(_groups(cout), cout, affine=False)
        self.conv2 = nn.Conv2d(cout, cout, 3, padding=1)
        self.mod = nn.Linear(cond, 2 * cin + 2 * cout)
        self.skip = nn.Conv2d(cin, cout, 1) if cin != cout else nn.Identity()
        self.cin = cin

    def forward(self, x, c):  # x (N, C, h, w), c (N, cond)
        cout = self.conv1.out_channels
        s1, b1, s2, b2 = self.mod(c)[:, :, None, None].split([self.cin, self.cin, cout, cout], dim=1)  # (N, *, 1, 1)
        h = self.conv1(F.silu(self.norm1(x) * (1 + s1) + b1))
        h = self.conv2(F.silu(self.norm2(h) * (1 + s2) + b2))
        return self.skip(x) + h


class CodeDecoder(nn.Module):
    def __init__(self, cfg: LDMConfig, channels: int):
        super().__init__()
        self.horizon, self.code_dim = cfg.horizon, len(cfg.levels)
        self.cond = nn.Sequential(nn.Linear(cfg.horizon * self.code_dim, cfg.dim), nn.SiLU(), nn.Linear(cfg.dim, cfg.dim))
        self.step = nn.Parameter(torch.zeros(cfg.horizon, cfg.dim))  # which target frame
        g, r = cfg.feature_grid, 16
        self.grid, self.map_rank = g, r
        self.code_proj = nn.Linear(cfg.dim, channels)  # codes broadcast over space
        # ... and as a spatial map: convolutions alone cannot turn a global vector into a board point
        self.code_map = nn.Linear(cfg.dim, g * g * r)
        self.code_map_conv = nn.Conv2d(r, channels, 1)
        w = [cfg.width * m for m in cfg.channel_mult][::-1]
        self.blocks = nn.ModuleList()
        self.ups = nn.ModuleList()
        for i in range(len(w) - 1):
            self.blocks.append(AdaResBlock(w[i] if i else channels, w[i], cfg.dim))
            self.ups.append(nn.Conv2d(w[i], w[i + 1], 3, padding=1))
        self.last = AdaResBlock(w[-1], w[-1], cfg.dim)
        self.norm = nn.GroupNorm(_groups(w[-1]), w[-1])
        self.out = nn.Conv2d(w[-1], 3, 3, padding=1)
        # causal_mask[h, j]: target x_{t+h+1} may use code j
        self.register_buffer("causal_mask", torch.tril(torch.ones(cfg.horizon, cfg.horizon)), persistent=False)
        # every path from the codes starts at zero (as adaLN-zero): random codes would be noise to the
        # decoder at first, and the fastest cure for noise is codes that say nothing (collapse)
        for m in [self.code_proj, self.code_map_conv] + [b.mod for b in [*self.blocks, self.last]]:
            nn.init.zeros_(m.weight)
            nn.init.zeros_(m.bias)

    def forward(self, feat0, codes):  # feat0 (B, C, g, g) of frame t, codes (B, H, d) -> (B, H, 3, S, S)
        b, h, d = codes.shape
        masked = codes[:, None, :, :] * self.causal_mask[:h, :h, None].to(codes.dtype)  # (B, H, H, d)
        masked = F.pad(masked, (0, 0, 0, self.horizon - h)).reshape(b * h, self.horizon * d)  # (B*H, H_max*d)
        c = self.cond(masked) + self.step[:h].repeat(b, 1)  # (B*H, D)
        x = feat0.repeat_interleave(h, dim=0)  # (B*H, C, g, g)
        m = self.code_map(c).view(-1, self.map_rank, self.grid, self.grid)  # (B*H, r, g, g)
        x = x + self.code_proj(c)[:, :, None, None] + self.code_map_conv(m)
        for block, up in zip(self.blocks, self.ups):
            x = block(x, c)
            x = up(F.interpolate(x, scale_factor=2, mode="nearest"))
        x = self.last(x, c)
        y = self.out(F.silu(self.norm(x)))  # (B*H, 3, S, S)
        return y.view(b, h, *y.shape[1:])  # (B, H, 3, S, S)


# ---------------------------------------------------------------------------------------------------
# The model
# ---------------------------------------------------------------------------------------------------


class LatentDynamicsModel(nn.Module):
    def __init__(self, cfg: LDMConfig = LDMConfig()):
        super().__init__()
        self.cfg = cfg
        self.encoder = CausalEncoder3d(cfg)
        self.queries = LatentQueries(cfg, self.encoder.out_channels)
        self.fsq = FSQ(cfg.levels)
        self.decoder = CodeDecoder(cfg, self.encoder.out_channels)

    @property
    def codebook_size(self) -> int:
        return self.fsq.codebook_size

    def features(self, clip):  # (B, T, 3, S, S) -> (B, C, T, g, g)
        return self.encoder(clip.transpose(1, 2))  # (B, 3, T, S, S) in

    def quantize(self, feats) -> tuple[torch.Tensor, torch.Tensor]:
        return self.fsq(self.queries(feats))  # codes (B, H, d), indices (B, H)

    def encode(self, clip: torch.Tensor) -> torch.Tensor:
        """Clip ``(B, H+1, 3, S, S)`` in [-1, 1] -> latent codes ``(B, H)`` (integer indices)."""
        return self.quantize(self.features(clip))[1]

    def decode(self, frame: torch.Tensor, codes: torch.Tensor) -> torch.Tensor:
        """Frame ``x_t (B, 3, S, S)`` + code indices ``(B, h)``, ``h <= H`` -> ``x_{t+1..t+h} (B, h, 3, S, S)``."""
        feat0 = self.features(frame[:, None])[:, :, 0]  # (B, C, g, g); causal, so as inside a clip
        c = self.fsq.indices_to_codes(codes).to(feat0.dtype)  # (B, h, d)
        return self._reconstruct(frame, feat0, c)

    def _reconstruct(self, frame, feat0, codes):
        y = self.decoder(feat0, codes)  # (B, h, 3, S, S)
        return frame[:, None] + y if self.cfg.residual else y

    def forward(self, clip: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
        """Clip ``(B, H+1, 3, S, S)`` -> (reconstruction of frames 1..H, code indices ``(B, H)``, MSE)."""
        return self.from_features(clip, self.features(clip))

    def from_features(self, clip, feats):
        """``forward`` given the clip's encoder features ``(B, C, H+1, g, g)`` (computed once by a caller that
        also reads them)."""
        codes, idx = self.quantize(feats)
        recon = self._reconstruct(clip[:, 0], feats[:, :, 0], codes)  # (B, H, 3, S, S)
        return recon, idx, reconstruction_loss(recon, clip, self.cfg.change_weight, self.cfg.change_mask)


CHANGE_MASKS = ("target", "either", "move")
DRAWN = 0.25  # a reconstructed pixel this far from frame 0 (in [-1, 1], any channel) counts as drawn ("either")


def reconstruction_loss(recon: torch.Tensor, clip: torch.Tensor, change_weight: float = 0.0,
                        change_mask: str = "target") -> torch.Tensor:
    """MSE of ``recon (B, H, 3, S, S)`` against frames ``1..H`` of ``clip``; with ``change_weight`` a weighted
    mean where the pixels that changed since frame 0 (new stones, captures) weigh ``1 + change_weight``, and with
    ``change_mask="either"`` also the pixels the reconstruction changes by more than ``DRAWN`` (weights, no
    gradient through the mask). At 36 px a black stone on an intersection changes 4 pixels (the grid lines'
    cross is already black), a white one 9: plain MSE hardly sees a black move.
    ``change_mask="move"``: the MSE plus ``change_weight`` x each target frame's squared error over the pixels
    that changed or were drawn, divided by the number that changed (``move_loss``): every move weighs the same
    whatever its colour, and a stone drawn where none came costs what a missed one costs."""
    if change_mask not in CHANGE_MASKS:
        raise BadValue(f"change_mask must be one of {CHANGE_MASKS}, got {change_mask!r}")
    target = clip[:, 1:]
    if not change_weight:
        return F.mse_loss(recon, target)
    changed = (target - clip[:, :1]).abs().amax(dim=2, keepdim=True) > 0  # (B, H, 1, S, S)
    drawn = (recon.detach() - clip[:, :1]).abs().amax(dim=2, keepdim=True) > DRAWN
    if change_mask == "move":
        return F.mse_loss(recon, target) + change_weight * move_loss(recon, target, changed, drawn)
    if change_mask == "either":
        changed = changed | drawn
    w = 1.0 + change_weight * changed.to(recon.dtype)
    return ((recon - target) ** 2 * w).sum() / (w.sum() * recon.shape[2])


def move_loss(recon, target, changed, drawn) -> torch.Tensor:
    """Mean over target frames of the squared error (per channel) summed over the pixels that ``changed``
    (``(B, H, 1, S, S)``) or were ``drawn``, divided by how many changed (at least one): a frame's move costs the
    same whether its stone changes 4 pixels or 9, and on a frame where nothing changed every drawn pixel counts."""
    err = ((recon - target) ** 2).mean(dim=2, keepdim=True) * (changed | drawn)  # (B, H, 1, S, S)
    n = changed.flatten(2).sum(-1).clamp(min=1)  # (B, H)
    return (err.flatten(2).sum(-1) / n).mean()


PRESETS = {
    "tiny": LDMConfig(image_size=32, horizon=5, width=16, channel_mult=(1, 2, 4), dim=64, heads=4, depth=2),
    "small": LDMConfig(image_size=64, horizon=5, width=32, channel_mult=(1, 2, 4, 4), dim=256, heads=4, depth=2),
    # the release: 256 px, 7x7x7 causal stem, QFormer depth 2 / dim 512 / 4 heads, FSQ [8,8,8,5,5,5]
    "paper": LDMConfig(image_size=256, horizon=5, width=64, channel_mult=(1, 2, 2, 4, 4), stem_kernel=(7, 7, 7),
                       dim=512, heads=4, depth=2, residual=False),
}
