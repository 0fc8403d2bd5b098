"""KataGo's policy/value network as a PyTorch module, built from a parsed KataGo model file.

Implements the network of "Accelerating Self-Play Learning in Go" (Wu, 2019; Sec. 3 and App. A:
residual trunk with global pooling, policy head with a pass logit from pooled features, value head
with win/loss/no-result, score and ownership outputs) and the later KataGo blocks the shipped
``b10c384h6nbttflrs`` net uses: nested bottleneck residual blocks (a 1x1 conv down to ``mid``
channels, a stack of inner residual blocks, a 1x1 conv back up) whose inner blocks are transformer
blocks (pre-RMSNorm self-attention over the board points with 2-D rotary position embeddings
``angle = x * f_x + y * f_y``, and pre-RMSNorm SwiGLU feed-forward), and a spatial RMSNorm at the trunk tip.

The board mask (input plane 0: 1 on the board) makes one module serve every board size up to the
tensor size: pools and attention ignore off-board points. ``KataNet(desc)`` takes the plain-data
description that ``videoworld.go.katanet.read_model`` returns (dicts of arrays); this file imports
only torch. Shapes: B batch, C channels, H x W board, N = H * W points.
"""

from __future__ import annotations

import torch
import torch.nn.functional as F
from torch import nn


def _t(a) -> torch.Tensor:
    """A weight tensor with denormal values flushed to zero (trained nets hold some; CPU matmuls over
    denormals run ~10x slower, and the values are below float32's normal range anyway)."""
    t = torch.as_tensor(a, dtype=torch.float32).clone()
    return t.masked_fill(t.abs() < torch.finfo(torch.float32).tiny, 0.0)


def _act(fn: str):
    return {"silu": F.silu, "mish": F.mish, "relu": F.relu, "identity": lambda x: x}[fn]


class Conv(nn.Module):
    def __init__(self, d: dict):
        super().__init__()
        self.weight = nn.Parameter(_t(d["weight"]), requires_grad=False)  # [out, in, ky, kx]
        self.dilation = tuple(d["dilation"])
        ky, kx = self.weight.shape[2:]
        self.padding = (self.dilation[0] * (ky // 2), self.dilation[1] * (kx // 2))

    def forward(self, x):
        return F.conv2d(x, self.weight.to(x.dtype), padding=self.padding, dilation=self.dilation)


class Linear(nn.Module):
    def __init__(self, d: dict, bias: dict | None = None):
        super().__init__()
        self.weight = nn.Parameter(_t(d["weight"]), requires_grad=False)  # [out, in]
        self.bias = None if bias is None else nn.Parameter(_t(bias["weight"]), requires_grad=False)

    def forward(self, x):
        b = None if self.bias is None else self.bias.to(x.dtype)
        flat = x.reshape(-1, x.shape[-1])  # [B*N, in]: one GEMM (a strided 3-D input would take a slow bmm)
        return F.linear(flat, self.weight.to(x.dtype), b).view(*x.shape[:-1], -1)


class NormAct(nn.Module):
    """Folded batch norm (``x * scale + shift``), activation, then zero off the board."""

    def __init__(self, norm: dict, act: dict):
        super().__init__()
        self.scale = nn.Parameter(_t(norm["scale"]).view(1, -1, 1, 1), requires_grad=False)
        self.shift = nn.Parameter(_t(norm["shift"]).view(1, -1, 1, 1), requires_grad=False)
        self.act = _act(act["fn"])

    def forward(self, x, mask):
        return self.act(x * self.scale.to(x.dtype) + self.shift.to(x.dtype)) * mask


class SpatialRMSNormAct(nn.Module):
    """RMSNorm over channels and board points together (``spatial``) or over channels per point."""

    def __init__(self, norm: dict, act: dict):
        super().__init__()
        self.gamma = nn.Parameter(_t(norm["gamma"]).view(1, -1, 1, 1), requires_grad=False)
        self.beta = nn.Parameter(_t(norm["beta"]).view(1, -1, 1, 1), requires_grad=False)
        self.eps, self.spatial = norm["eps"], norm["spatial"]
        self.act = _act(act["fn"])

    def forward(self, x, mask):
        sq = (x.float() ** 2) * mask
        if self.spatial:  # one mean square per board: [B, 1, 1, 1]
            ms = sq.sum(dim=(1, 2, 3), keepdim=True) / (x.shape[1] * mask.sum(dim=(1, 2, 3), keepdim=True))
        else:  # per point: [B, 1, H, W]
            ms = sq.mean(dim=1, keepdim=True)
        y = (x.float() * torch.rsqrt(ms + self.eps)).to(x.dtype)
        return self.act(y * self.gamma.to(x.dtype) + self.beta.to(x.dtype)) * mask


def gpool(x, mask, mask_sum):
    """KataGo's global pooling: mean, mean scaled by board width, max -> [B, 3C]."""
    mean = x.sum(dim=(2, 3)) / mask_sum  # [B, C]
    width = torch.sqrt(mask_sum) - 14.0  # [B, 1]
    mx = (x + (mask - 1.0)).amax(dim=(2, 3))  # off-board points pushed below any activation
    return torch.cat([mean, mean * width / 10.0, mx], dim=1)


def value_gpool(x, mask_sum):
    """The value head's pooling: mean, and the mean scaled by (width) and (width^2) -> [B, 3C]."""
    mean = x.sum(dim=(2, 3)) / mask_sum
    width = torch.sqrt(mask_sum) - 14.0
    return torch.cat([mean, mean * width / 10.0, mean * (width * width / 100.0 - 0.1)], dim=1)


# ------------------------------------------------------------------------------------------- blocks
class OrdinaryBlock(nn.Module):
    def __init__(self, d: dict):
        super().__init__()
        self.pre, self.conv1 = NormAct(d["pre_norm"], d["pre_act"]), Conv(d["conv1"])
        self.mid, self.conv2 = NormAct(d["mid_norm"], d["mid_act"]), Conv(d["conv2"])

    def forward(self, x, ctx):
        out = self.conv1(self.pre(x, ctx["mask"]))
        return x + self.conv2(self.mid(out, ctx["mask"]))


class GPoolBlock(nn.Module):
    def __init__(self, d: dict):
        super().__init__()
        self.pre = NormAct(d["pre_norm"], d["pre_act"])
        self.conv_regular, self.conv_gpool = Conv(d["conv_regular"]), Conv(d["conv_gpool"])
        self.gnorm = NormAct(d["gpool_norm"], d["gpool_act"])
        self.to_bias = Linear(d["gpool_to_bias"])
        self.mid, self.conv2 = NormAct(d["mid_norm"], d["mid_act"]), Conv(d["conv2"])

    def forward(self, x, ctx):
        mask = ctx["mask"]
        out = self.pre(x, mask)
        regular = self.conv_regular(out)  # [B, Cr, H, W]
        g = self.gnorm(self.conv_gpool(out), mask)  # [B, Cg, H, W]
        regular = regular + self.to_bias(gpool(g, mask, ctx["mask_sum"]))[:, :, None, None]
        return x + self.conv2(self.mid(regular, mask))


class RMSNorm(nn.Module):
    """Per-point RMSNorm over the last (channel) axis of [B, N, C] tokens."""

    def __init__(self, d: dict):
        super().__init__()
        self.weight = nn.Parameter(_t(d["weight"]), requires_grad=False)
        self.eps = d["eps"]

    def forward(self, x):
        x32 = x.float()
        return (x32 * torch.rsqrt(x32.pow(2).mean(-1, keepdim=True) + self.eps)).to(x.dtype) * self.weight.to(x.dtype)


class Attention(nn.Module):
    """Pre-norm multi-head self-attention over board points with 2-D rotary embeddings (GQA-ready)."""

    def __init__(self, d: dict):
        super().__init__()
        self.heads, self.kv_heads, self.q_dim, self.v_dim = d["heads"], d["kv_heads"], d["q_dim"], d["v_dim"]
        self.norm = RMSNorm(d["norm"])
        self.q, self.k, self.v, self.out = (Linear(d[n]) for n in ("q", "k", "v", "out"))
        rope = d["rope"]
        self.rope_kind = None if rope is None else rope["kind"]
        if self.rope_kind == "learnable":
            self.freqs = nn.Parameter(_t(rope["freqs"]), requires_grad=False)  # [kv_heads, q_dim/2, 2]
        elif self.rope_kind == "theta":
            pairs, half = self.q_dim // 2, self.q_dim // 2
            per_axis = pairs // 2
            f = 1.0 / rope["theta"] ** (2.0 * torch.arange(per_axis).float() / half)
            fy = torch.cat([f, torch.zeros(pairs - per_axis)])  # first pairs rotate with the row
            fx = torch.cat([torch.zeros(per_axis), f[: pairs - per_axis]])  # the rest with the column
            self.freqs = nn.Parameter(torch.stack([fx, fy], -1)[None].expand(self.kv_heads, -1, -1).clone(),
                                      requires_grad=False)

    def _rotate(self, t, cos, sin):
        # t: [B, h, N, D] with pairs (2p, 2p+1); cos/sin: [h, N, D/2]
        t2 = t.view(*t.shape[:-1], -1, 2)  # [B, h, N, D/2, 2]
        a, b = t2[..., 0], t2[..., 1]
        return torch.stack([a * cos - b * sin, a * sin + b * cos], dim=-1).flatten(-2)

    def forward(self, x, ctx):
        B, C, H, W = x.shape
        N = H * W
        tok = x.flatten(2).transpose(1, 2)  # [B, N, C]
        h = self.norm(tok)
        q = self.q(h).view(B, N, self.heads, self.q_dim).transpose(1, 2)  # [B, heads, N, Dq]
        k = self.k(h).view(B, N, self.kv_heads, self.q_dim).transpose(1, 2)  # [B, kv, N, Dq]
        v = self.v(h).view(B, N, self.kv_heads, self.v_dim).transpose(1, 2)  # [B, kv, N, Dv]
        if self.rope_kind is not None:
            ang = ctx["xs"][None, :, None] * self.freqs[:, None, :, 0] + ctx["ys"][None, :, None] * self.freqs[:, None, :, 1]
            cos, sin = ang.cos().to(x.dtype), ang.sin().to(x.dtype)  # [kv, N, Dq/2]
            group = self.heads // self.kv_heads
            k = self._rotate(k, cos, sin)
            q = self._rotate(q, cos.repeat_interleave(group, 0), sin.repeat_interleave(group, 0))
        if self.kv_heads != self.heads:
            k = k.repeat_interleave(self.heads // self.kv_heads, 1)
            v = v.repeat_interleave(self.heads // self.kv_heads, 1)
        keep = ctx["mask"].flatten(1).bool()[:, None, None, :]  # [B, 1, 1, N]: off-board keys ignored
        att = F.scaled_dot_product_attention(q, k, v, attn_mask=keep)  # [B, heads, N, Dv]
        out = self.out(att.transpose(1, 2).reshape(B, N, self.heads * self.v_dim))  # [B, N, C]
        return x + out.transpose(1, 2).reshape(B, C, H, W) * ctx["mask"]


class FeedForward(nn.Module):
    """Pre-norm SwiGLU: ``linear2(silu(linear1(h)) * gate(h))`` (plain SiLU MLP without a gate)."""

    def __init__(self, d: dict):
        super().__init__()
        self.norm, self.linear1, self.linear2 = RMSNorm(d["norm"]), Linear(d["linear1"]), Linear(d["linear2"])
        self.gate = None if d["gate"] is None else Linear(d["gate"])

    def forward(self, x, ctx):
        B, C, H, W = x.shape
        h = self.norm(x.flatten(2).transpose(1, 2))  # [B, N, C]
        a = F.silu(self.linear1(h))
        if self.gate is not None:
            a = a * self.gate(h)
        out = self.linear2(a)  # [B, N, C]
        return x + out.transpose(1, 2).reshape(B, C, H, W) * ctx["mask"]


class NestedBottleneck(nn.Module):
    def __init__(self, d: dict):
        super().__init__()
        self.pre, self.pre_conv = NormAct(d["pre_norm"], d["pre_act"]), Conv(d["pre_conv"])
        self.blocks = nn.ModuleList(make_block(b) for b in d["blocks"])
        self.post, self.post_conv = NormAct(d["post_norm"], d["post_act"]), Conv(d["post_conv"])

    def forward(self, x, ctx):
        out = self.pre_conv(self.pre(x, ctx["mask"]))  # [B, mid, H, W]
        for b in self.blocks:
            out = b(out, ctx)
        return x + self.post_conv(self.post(out, ctx["mask"]))


BLOCKS = {"ordinary_block": OrdinaryBlock, "gpool_block": GPoolBlock, "nested_bottleneck_block": NestedBottleneck,
          "transformer_attention_block": Attention, "transformer_ffn_block": FeedForward}


def make_block(d: dict) -> nn.Module:
    return BLOCKS[d["kind"]](d)


# ---------------------------------------------------------------------------------------- the net
class KataNet(nn.Module):
    """``forward(spatial [B, F, H, W], global [B, G])`` -> policy logits [B, H*W+1] (pass last), value
    logits [B, 3] (win, loss, no result for the side to move), misc [B, M] (score mean, score stdev, lead,
    ... before the multipliers) and ownership [B, H, W] (+1: the side to move's)."""

    def __init__(self, desc):
        super().__init__()
        self.name, self.version = desc.name, desc.version
        self.multipliers = tuple(desc.multipliers)
        t, p, v = desc.trunk, desc.policy, desc.value
        self.conv_spatial, self.linear_global = Conv(t["conv"]), Linear(t["global"])
        self.blocks = nn.ModuleList(make_block(b) for b in t["blocks"])
        tip = t["tip_norm"]
        self.tip = NormAct(tip, t["tip_act"]) if tip["kind"] == "norm" else SpatialRMSNormAct(tip, t["tip_act"])
        # policy head
        self.conv1p, self.conv1g = Conv(p["conv1p"]), Conv(p["conv1g"])
        self.g_norm, self.g_to_bias = NormAct(p["g_norm"], p["g_act"]), Linear(p["g_to_bias"])
        self.p_norm, self.conv2p = NormAct(p["p_norm"], p["p_act"]), Conv(p["conv2p"])
        self.pass1, self.pass_act = Linear(p["pass1"], p["pass_bias"]), _act(p["pass_act"]["fn"])
        self.pass2 = Linear(p["pass2"])
        # value head
        self.v_conv1, self.v_norm1 = Conv(v["conv1"]), NormAct(v["norm1"], v["act1"])
        self.v_linear2, self.v_act2 = Linear(v["linear2"], v["bias2"]), _act(v["act2"]["fn"])
        self.v_value, self.v_misc = Linear(v["value"], v["value_bias"]), Linear(v["misc"], v["misc_bias"])
        self.v_ownership = Conv(v["ownership"])

    def forward(self, spatial: torch.Tensor, global_: torch.Tensor) -> dict:
        B, _, H, W = spatial.shape
        mask = spatial[:, :1]  # [B, 1, H, W]
        ys, xs = torch.meshgrid(torch.arange(H, device=spatial.device), torch.arange(W, device=spatial.device),
                                indexing="ij")
        ctx = {"mask": mask, "mask_sum": mask.sum(dim=(2, 3)),  # mask_sum: [B, 1]
               "xs": xs.flatten().float(), "ys": ys.flatten().float()}
        x = self.conv_spatial(spatial) + self.linear_global(global_)[:, :, None, None]  # [B, C, H, W]
        for b in self.blocks:
            x = b(x, ctx)
        x = self.tip(x, mask)
        # policy: per-point logits biased by pooled features; the pass logit from the pooled features alone
        g = gpool(self.g_norm(self.conv1g(x), mask), mask, ctx["mask_sum"])  # [B, 3 Cg]
        p = self.conv1p(x) + self.g_to_bias(g)[:, :, None, None]
        p = self.conv2p(self.p_norm(p, mask))  # [B, P, H, W]; channel 0 is the policy
        pass_logit = self.pass2(self.pass_act(self.pass1(g)))  # [B, P]
        policy = torch.cat([p[:, 0].flatten(1), pass_logit[:, :1]], dim=1)  # [B, N + 1]
        policy = policy.masked_fill(torch.cat([mask.flatten(1), mask.new_ones(B, 1)], 1) == 0, float("-inf"))
        # value
        v1 = self.v_norm1(self.v_conv1(x), mask)  # [B, Cv, H, W]
        v2 = self.v_act2(self.v_linear2(value_gpool(v1, ctx["mask_sum"])))  # [B, Cv2]
        return {"policy": policy, "value": self.v_value(v2), "misc": self.v_misc(v2),
                "ownership": torch.tanh(self.v_ownership(v1)[:, 0])}

    @property
    def n_params(self) -> int:
        return sum(p.numel() for p in self.parameters())

