"""The auto-regressive transformer (VideoWorld Sec. 3.1 "Basic Framework" and Sec. 3.2): a Llama.

A decoder-only transformer, randomly initialised, over one vocabulary that is the union of the frame
tokenizer's codes, the LDM's codes and a few special tokens (``videoworld.data.sequences``). It is the
Llama architecture (Touvron et al. 2023): pre-norm RMSNorm, rotary position embeddings, SwiGLU MLP,
optional grouped-query attention (``n_kv_head < n_head``), no biases; attention through PyTorch's
``scaled_dot_product_attention``; a KV cache for generation. The parameter layout follows Hugging Face
``LlamaForCausalLM`` one-to-one, so weights convert by renaming (``hf_state_dict`` / tests).

Positions that know the board (``board_bias``, ``local_bias``), the move read at the cells (``point_head``) and
cells that share what they hold (``cell_embed``): the board's points as tokens name them (``models.board_tokens``).
The first latent code read at the frame (``code_pointer``, the video layouts): ``models.code_pointer``.
Each target scored among its slot's ids, as the sampler draws it (``slot_loss``): ``models.slot_loss``.

Frames read whole (``whole_frames``, with ``frame_ids`` the count of frame token ids, set from the vocabulary):
the tokens of one frame attend to each other, not only to the ones before them, as an encoder reads an observed
image; everything else stays causal. Only for models whose frames are context, never targets (the loss on the
codes alone): a frame token would otherwise see the tokens it must predict. A frame is fed whole (the KV cache
then gives the full forward's numbers; chunks must not cut a frame). The mask: ``models.board_tokens.same_frame``.

Robots (Sec. 5) condition on the language instruction: with ``cond_dim > 0`` a linear map turns the
instruction's sentence embedding into ``cond_tokens`` prefix embeddings that sit before the tokens
(positions ``0..cond_tokens-1``); logits are returned for the tokens only.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import torch
import torch.nn as nn
import torch.nn.functional as F

from .board_tokens import CellEmbedding, PointHead, local_prior, offset_index, same_frame, state_points
from .code_pointer import CodePointer
from .pixel_frames import CameraPlan, PixelFrames
from .frame_digits import FrameDigits, factorised_log_probs, factorised_nll
from .kv_cache import KVCache, visible_keys
from .slot_loss import slot_nll


@dataclass(frozen=True)
class TransformerConfig:
    vocab_size: int = 1024
    block_size: int = 256  # longest sequence (positions)
    n_layer: int = 4
    n_head: int = 4
    n_kv_head: int = 0  # 0: same as n_head (no grouped-query attention)
    dim: int = 128
    hidden: int = 0  # SwiGLU width; 0: Llama's rule (2/3 * 4 * dim rounded up to a multiple of 64)
    rope_theta: float = 10000.0
    norm_eps: float = 1e-5
    tie_embeddings: bool = False
    cond_dim: int = 0  # > 0: a conditioning vector (robots: the instruction's sentence embedding) ...
    cond_tokens: int = 1  # ... projected to this many prefix embeddings before the tokens
    frame_levels: tuple = ()  # FSQ levels: the first prod(levels) ids are frame codes, read and written by digit
    board_bias: int = 0  # > 0: the state layout's board side N: a learned attention bias per head and board offset
    local_bias: float = 0.0  # > 0: that bias starts at -s_h * distance, s_h = local_bias / 2^h (near points first)
    point_head: int = 0  # > 0: the state layout's board side N: the move's logits read at the board's cells
    cell_embed: int = 0  # > 0: the state layout's board side N: embeddings shared by value and by point
    board_moves: bool = True  # the tokens after the cells are moves naming a point (state); False: latent codes
    cell_values: int = 3  # tokens per cell: the state layout's 3 values, or a cells frame vocabulary's codes
    whole_frames: bool = False  # the tokens of a frame see each other (frames as context only)
    frame_ids: int = 0  # ids [0, frame_ids) are frame tokens (set from the vocabulary; whole_frames)
    plan_dim: int = 0  # > 0: a regression head reading this many continuous values (robots: a step's H x 7 actions)
    pixel_width: int = 0  # > 0: each step's camera frame read by a ResNet-18 of this width, added at its <act> (act_id)
    plan_camera: int = 0  # > 0 (pixel_width, plan_dim): the plan read by an MLP of this width from the state at <act>
    # beside that step's camera feature (``pixel_frames.CameraPlan``); 0: a linear head on the state alone
    hide_frames: bool = False  # pixel_width: every frame token read as one id (the scene seen through the pixels
    # alone; the frames keep their targets); frame_ids set from the vocabulary
    code_pointer: int = 0  # > 0: tokens per frame G: the first latent code's logits read at the frame's slots
    code_ids: tuple = ()  # code_pointer: the code token ids [lo, hi) (with the unknown code; set from the vocabulary)
    act_id: int = -1  # code_pointer: the <act> token, where the first code is written (set from the vocabulary)
    code_min_rate: float = 0.0  # code_pointer's table: > 0: the slots changing in at least this share of a code's steps
    slot_loss: bool = False  # each target's likelihood over the ids its slot samples from at play (``slot_starts``)
    slot_starts: tuple = ()  # slot_loss: the first id of each range a slot samples from, ascending (from the vocabulary)

    def validate(self) -> None:
        """Refuse options that do not combine (ValueError naming them)."""
        if self.point_head and (self.frame_levels or not self.board_moves or self.cell_values != 3):
            raise ValueError("point_head reads state cells and moves; it does not combine with frame_levels "
                             "or latent codes (board_moves False)")
        if (self.whole_frames or self.code_pointer) and not self.frame_ids:
            raise ValueError("whole_frames and code_pointer need frame_ids (the count of frame token ids)")
        if self.code_pointer and (self.point_head or len(self.code_ids) != 2 or self.act_id < 0):
            raise ValueError("code_pointer reads latent codes (code_ids, act_id from the vocabulary); a state "
                             "layout's move is read by point_head instead")
        if self.pixel_width and self.act_id < 0:
            raise ValueError("pixel_width adds each camera frame at its step's <act>: set act_id from the vocabulary")
        if self.plan_camera and not (self.pixel_width and self.plan_dim):
            raise ValueError("plan_camera reads the plan from the camera frame's feature: it needs pixel_width and plan_dim")
        if self.hide_frames and not (self.pixel_width and self.frame_ids):
            raise ValueError("hide_frames leaves the scene to the camera frames: it needs pixel_width and frame_ids")
        if self.cell_embed and self.frame_levels:
            raise ValueError("cell_embed reads state cells; it does not combine with frame_levels")

    @property
    def kv_heads(self) -> int:
        return self.n_kv_head or self.n_head

    @property
    def ffn_hidden(self) -> int:
        if self.hidden:
            return self.hidden
        h = int(2 * 4 * self.dim / 3)
        return 64 * ((h + 63) // 64)


def non_embedding_params(cfg: TransformerConfig) -> int:
    """Parameters outside the token embedding and the output head (how the 50M / 150M / 300M read)."""
    hd = cfg.dim // cfg.n_head
    attn = cfg.dim * cfg.dim * 2 + cfg.dim * cfg.kv_heads * hd * 2
    return cfg.n_layer * (attn + 3 * cfg.dim * cfg.ffn_hidden + 2 * cfg.dim) + cfg.dim


PRESETS = {  # vocab_size and block_size are set from the token data when training
    "tiny": TransformerConfig(n_layer=4, n_head=4, dim=128),
    "50m": TransformerConfig(n_layer=10, n_head=10, dim=640),
    "150m": TransformerConfig(n_layer=12, n_head=16, dim=1024),
    "300m": TransformerConfig(n_layer=24, n_head=16, dim=1024),
}


# ---------------------------------------------------------------------------------------------------
# Building blocks
# ---------------------------------------------------------------------------------------------------


class RMSNorm(nn.Module):
    def __init__(self, dim: int, eps: float):
        super().__init__()
        self.eps = eps
        self.weight = nn.Parameter(torch.ones(dim))

    def forward(self, x):
        xf = x.float()
        return (xf * torch.rsqrt(xf.pow(2).mean(-1, keepdim=True) + self.eps)).to(x.dtype) * self.weight


def rope_tables(cfg: TransformerConfig, device=None) -> tuple[torch.Tensor, torch.Tensor]:
    """cos/sin ``(block_size, head_dim)`` in Hugging Face's half-split layout."""
    hd = cfg.dim // cfg.n_head
    inv = 1.0 / (cfg.rope_theta ** (torch.arange(0, hd, 2, dtype=torch.float32, device=device) / hd))
    ang = torch.outer(torch.arange(cfg.block_size, dtype=torch.float32, device=device), inv)  # (T, hd/2)
    ang = torch.cat([ang, ang], dim=-1)  # (T, hd)
    return ang.cos(), ang.sin()


def apply_rope(x, cos, sin):  # x (B, h, T, hd), cos/sin (T, hd)
    x1, x2 = x.chunk(2, dim=-1)
    rotated = torch.cat([-x2, x1], dim=-1)
    return (x * cos + rotated * sin).to(x.dtype)


class Attention(nn.Module):
    def __init__(self, cfg: TransformerConfig, layer: int):
        super().__init__()
        self.layer, self.n_head, self.kv_heads = layer, cfg.n_head, cfg.kv_heads
        self.hd = cfg.dim // cfg.n_head
        self.q_proj = nn.Linear(cfg.dim, cfg.n_head * self.hd, bias=False)
        self.k_proj = nn.Linear(cfg.dim, self.kv_heads * self.hd, bias=False)
        self.v_proj = nn.Linear(cfg.dim, self.kv_heads * self.hd, bias=False)
        self.o_proj = nn.Linear(cfg.n_head * self.hd, cfg.dim, bias=False)

    def forward(self, x, cos, sin, cache: KVCache | None = None, key_valid: torch.Tensor | None = None,
                bias: torch.Tensor | None = None, see: torch.Tensor | None = None):
        """``bias (B, h, T, past+T)``: the attention logits' bias (``board_bias``), -inf where a key is hidden (the
        mask folded in); ``see (B, T, past+T)``: keys a query sees beyond the causal ones (``whole_frames``)."""
        b, t, _ = x.shape
        q = self.q_proj(x).view(b, t, self.n_head, self.hd).transpose(1, 2)  # (B, h, T, hd)
        k = self.k_proj(x).view(b, t, self.kv_heads, self.hd).transpose(1, 2)  # (B, kv_h, T, hd)
        v = self.v_proj(x).view(b, t, self.kv_heads, self.hd).transpose(1, 2)  # (B, kv_h, T, hd)
        q, k = apply_rope(q, cos, sin), apply_rope(k, cos, sin)
        past = 0
        if cache is not None:
            past = cache.pos
            k, v = cache.update(self.layer, k, v)  # (B, kv_h, past+T, hd)
        gqa = self.kv_heads != self.n_head
        if past == 0 and key_valid is None and bias is None and see is None:
            y = F.scaled_dot_product_attention(q, k, v, is_causal=True, enable_gqa=gqa)
        else:
            mask = bias.to(q.dtype) if bias is not None else visible_keys(t, past, x.device, see, key_valid)
            y = F.scaled_dot_product_attention(q, k, v, attn_mask=mask, enable_gqa=gqa)
        return self.o_proj(y.transpose(1, 2).reshape(b, t, -1))  # (B, T, dim)


class MLP(nn.Module):
    def __init__(self, cfg: TransformerConfig):
        super().__init__()
        self.gate_proj = nn.Linear(cfg.dim, cfg.ffn_hidden, bias=False)
        self.up_proj = nn.Linear(cfg.dim, cfg.ffn_hidden, bias=False)
        self.down_proj = nn.Linear(cfg.ffn_hidden, cfg.dim, bias=False)

    def forward(self, x):
        return self.down_proj(F.silu(self.gate_proj(x)) * self.up_proj(x))  # SwiGLU


class Block(nn.Module):
    fsdp_unit = True  # FSDP shards each block on its own

    def __init__(self, cfg: TransformerConfig, layer: int):
        super().__init__()
        self.input_layernorm = RMSNorm(cfg.dim, cfg.norm_eps)
        self.self_attn = Attention(cfg, layer)
        self.post_attention_layernorm = RMSNorm(cfg.dim, cfg.norm_eps)
        self.mlp = MLP(cfg)
        if cfg.board_bias:  # a bias per head and board offset (dr, dc), dr, dc in -(N-1)..N-1
            self.offset_bias = nn.Parameter(local_prior(cfg.n_head, cfg.board_bias, cfg.local_bias))

    def forward(self, x, cos, sin, cache=None, key_valid=None, offsets=None, see=None):
        """``offsets``: index ``(B, T, S)`` into the board-offset table, then two constant columns: no bias (a
        query or key names no point) and -inf (a hidden key: the mask folded in); ``see (B, T, S)``: keys seen
        beyond the causal ones."""
        bias = None
        if offsets is not None:  # one gather gives the bias and the mask
            w = self.offset_bias
            table = torch.cat([w, w.new_zeros(w.shape[0], 1), w.new_full((w.shape[0], 1), float("-inf"))], 1)
            bias = table[:, offsets].transpose(0, 1)  # (B, h, T, S)
        x = x + self.self_attn(self.input_layernorm(x), cos, sin, cache, key_valid, bias, see)
        return x + self.mlp(self.post_attention_layernorm(x))


# ---------------------------------------------------------------------------------------------------
# The model
# ---------------------------------------------------------------------------------------------------


class Transformer(nn.Module):
    def __init__(self, cfg: TransformerConfig = TransformerConfig()):
        super().__init__()
        cfg.validate()
        self.cfg = cfg
        # with frame_levels, ids [0, F) are frame codes (FrameDigits); the table and the head cover ids >= F,
        # where id F (the frame range's "unknown", never a token then) stands for "some frame code"
        self.frame_codes = math.prod(cfg.frame_levels) if cfg.frame_levels else 0
        self.frame_digits = FrameDigits(cfg.frame_levels, cfg.dim) if cfg.frame_levels else None
        self.embed_tokens = nn.Embedding(cfg.vocab_size - self.frame_codes, cfg.dim)
        self.layers = nn.ModuleList(Block(cfg, i) for i in range(cfg.n_layer))
        self.norm = RMSNorm(cfg.dim, cfg.norm_eps)
        self.lm_head = nn.Linear(cfg.dim, cfg.vocab_size - self.frame_codes, bias=False)
        self.cond_proj = nn.Linear(cfg.cond_dim, cfg.cond_tokens * cfg.dim) if cfg.cond_dim else None
        self.point_head = PointHead(cfg) if cfg.point_head else None
        self.code_pointer = CodePointer(cfg) if cfg.code_pointer else None
        self.pixel_frames = PixelFrames(cfg.pixel_width, cfg.dim) if cfg.pixel_width else None
        self.plan_head = None  # ``plan``
        if cfg.plan_camera:
            self.plan_head = CameraPlan(cfg.dim, self.pixel_frames.encoder.dim, cfg.plan_camera, cfg.plan_dim)
        elif cfg.plan_dim:
            self.plan_head = nn.Linear(cfg.dim, cfg.plan_dim)
        self.cell_embed = CellEmbedding(cfg) if cfg.cell_embed else None
        if cfg.tie_embeddings:
            self.lm_head.weight = self.embed_tokens.weight
        cos, sin = rope_tables(cfg)
        self.register_buffer("rope_cos", cos, persistent=False)
        self.register_buffer("rope_sin", sin, persistent=False)
        self.apply(self._init)
        if self.pointer is not None:
            nn.init.zeros_(self.pointer.q.weight)  # no point scores at initialisation: the plain Llama

    @property
    def pointer(self) -> PointHead | CodePointer | None:
        """The head that adds scores read at earlier tokens to a range of logits (``point_head`` for the state
        layout's moves, ``code_pointer`` for the first latent code), or None."""
        return self.point_head if self.point_head is not None else self.code_pointer

    def _init(self, m):
        if isinstance(m, nn.Linear):
            nn.init.normal_(m.weight, std=0.02)
        elif isinstance(m, nn.Embedding):
            nn.init.normal_(m.weight, std=0.02)

    def embed(self, idx: torch.Tensor) -> torch.Tensor:
        """Tokens ``(B, T)`` -> ``(B, T, dim)`` (``hide_frames``: every frame token as id 0)."""
        if self.cfg.hide_frames:
            idx = idx.masked_fill(idx < self.cfg.frame_ids, 0)
        if self.cell_embed is not None:
            return self.embed_tokens(idx) + self.cell_embed(idx)
        if self.frame_digits is None:
            return self.embed_tokens(idx)
        f = self.frame_codes
        x = self.embed_tokens((idx - f).clamp(min=0))
        return torch.where((idx < f)[..., None], self.frame_digits.embedding(idx.clamp(max=f - 1)).to(x.dtype), x)

    def forward(self, idx: torch.Tensor, cache: KVCache | None = None, key_valid: torch.Tensor | None = None,
                cond: torch.Tensor | None = None, targets: torch.Tensor | None = None):
        """Tokens ``(B, T)`` -> logits ``(B, T, vocab)``; with a cache, ``idx`` continues its positions.
        With ``frame_levels`` the logits are log-probabilities (frame codes factorised by digit). With
        ``targets (B, T)`` (-100: no loss): the next-token negative log-likelihood per position ``(B*T,)``
        instead (0 where ignored), without the whole frame vocabulary's log-probabilities.

        ``key_valid (B, T_total)`` (bool) marks real tokens when prompts are left-padded: rotary
        embeddings are relative, so a left-padded row gives the same logits as the unpadded one.
        ``cond (B, cond_dim)`` (models with ``cond_dim``): the prefix, given with the first tokens only
        (with a cache: at position 0); ``key_valid`` then counts the prefix positions too.
        """
        h = self.hidden(idx, cache, key_valid, cond)  # (B, T, dim)
        points = self.point_scores(h, idx, cache)  # (B, T, N^2 or G + 1) or None
        if targets is not None:
            return self.target_nll(h, targets, points)
        return self.logits(h, points)

    def target_nll(self, h: torch.Tensor, targets: torch.Tensor, points: torch.Tensor | None = None) -> torch.Tensor:
        """The next-token negative log-likelihood ``(B*T,)`` of ``targets (B, T)`` (-100: none, 0 there) from the
        states ``h (B, T, dim)``: the head runs only where a loss is taken (play windows: the last step)."""
        h, targets = h.flatten(0, 1), targets.flatten()  # (B*T, dim), (B*T,)
        keep = (targets != -100).nonzero()[:, 0]
        hk, tk = h[keep], targets[keep]
        pk = None if points is None else points.flatten(0, 1)[keep]
        if self.cfg.slot_loss:
            nll = self.slot_nll(hk, tk, pk)
        elif self.frame_digits is None:
            nll = F.cross_entropy(self.logits(hk, pk).float(), tk, reduction="none")
        else:
            nll = factorised_nll(self.rest_logits(hk, pk), self.frame_digits, hk, tk)
        return torch.zeros(len(targets), dtype=nll.dtype, device=nll.device).index_copy(0, keep, nll)

    def slot_nll(self, h: torch.Tensor, targets: torch.Tensor, points: torch.Tensor | None = None) -> torch.Tensor:
        """``slot_loss``: each target's NLL among its own slot's ids (``models.slot_loss``)."""
        return slot_nll(self, h, targets, points)

    def plan(self, h: torch.Tensor, camera: torch.Tensor | None = None) -> torch.Tensor:
        """States ``(..., dim)`` at ``<act>`` tokens -> the plan head's continuous values ``(..., plan_dim)``
        (``cfg.plan_dim``); with ``plan_camera``, ``camera (..., F)`` holds those steps' frame features (``camera``)."""
        if self.plan_head is None:
            raise ValueError("this transformer has no plan head (plan_dim = 0)")
        if not self.cfg.plan_camera:
            return self.plan_head(h)
        if camera is None:
            raise ValueError("plan_camera reads each <act>'s camera feature beside its state: pass camera=...")
        return self.plan_head(h, camera)

    def plans(self, idx: torch.Tensor, at: torch.Tensor, cond: torch.Tensor | None = None,
              pixels: torch.Tensor | None = None) -> tuple[torch.Tensor, torch.Tensor]:
        """The plan at each ``<act>``: tokens ``idx (B, T)``, the positions ``at (B, K)`` of its K ``<act>`` tokens in
        order, ``pixels (B, K, 3, S, S)`` their camera frames (``pixel_width``) -> the states ``(B, T, dim)`` and
        the plans ``(B, K, plan_dim)``; the frames pass the ResNet once for both reads."""
        camera = None if pixels is None else self.camera(pixels)  # (B, K, F)
        h = self.hidden(idx, cond=cond, camera=camera)  # (B, T, dim)
        return h, self.plan(h[torch.arange(len(h), device=h.device)[:, None], at], camera)

    def camera(self, pixels: torch.Tensor) -> torch.Tensor:
        """Camera frames ``(B, K, 3, S, S)`` (``pixel_width``) -> their ResNet features ``(B, K, F)``, read by
        ``hidden`` at the K ``<act>`` tokens and, with ``plan_camera``, by ``plan``."""
        if self.pixel_frames is None:
            raise ValueError("this transformer reads no camera frames (pixel_width = 0)")
        return self.pixel_frames.features(pixels.to(self.embed_tokens.weight.dtype))

    def logits(self, h: torch.Tensor, points: torch.Tensor | None = None) -> torch.Tensor:
        """Hidden states ``(..., dim)`` -> logits ``(..., vocab)`` (log-probabilities with ``frame_levels``);
        ``points``: the pointer's scores (``point_scores``), added to the logits it scores."""
        if self.frame_digits is None:
            return self.rest_logits(h, points)
        return factorised_log_probs(self.rest_logits(h, points), self.frame_digits, h)

    def rest_logits(self, h: torch.Tensor, points: torch.Tensor | None = None, lo: int | None = None,
                    hi: int | None = None) -> torch.Tensor:
        """The output head's logits ``(..., vocab - frame codes)`` (with ``frame_levels``, entry 0 is "some frame
        code"), the pointer's scores ``points`` (``point_scores``) added to the ids it scores. ``lo, hi``: the
        logits of ids ``lo .. hi-1`` only ``(..., hi - lo)`` (ids past the frame codes), the head run on them alone."""
        f = self.frame_codes
        lo, hi = f if lo is None else lo, self.cfg.vocab_size if hi is None else hi
        out = F.linear(h, self.lm_head.weight[lo - f : hi - f])  # (..., hi - lo)
        if points is None:
            return out
        a, b = max(lo, self.pointer.base), min(hi, self.pointer.base + self.pointer.width)  # the scored ids here
        if a >= b:
            return out
        rows = self.pointer.queries(points)

        def window(scores):  # the pointer's scores of ids a..b-1, placed among lo..hi-1
            add = self.pointer.spread(scores)[..., a - self.pointer.base : b - self.pointer.base].to(out.dtype)
            return F.pad(add, (a - lo, hi - b))

        if rows is None:  # every row (a cat's backward would fill three zeros of the logits' size)
            return out + window(points)
        flat, rows = out.reshape(-1, out.shape[-1]), rows.reshape(-1).nonzero()[:, 0]  # only the queries' rows
        return flat.index_add(0, rows, window(points.reshape(-1, points.shape[-1])[rows])).view_as(out)

    def point_scores(self, h: torch.Tensor, idx: torch.Tensor, cache: KVCache | None = None) -> torch.Tensor | None:
        """The pointer's scores ``(B, T, N^2 or G + 1)`` (per point or frame slot; ``logits`` spreads them over the ids
        they score) for the states ``h (B, T, dim)`` of the tokens ``idx`` just fed (``hidden``; with a cache,
        after it), or None without a pointer."""
        head = self.pointer
        if head is None:
            return None
        if cache is None:
            return head(h, idx, 0)
        return head(cache.hidden[:, : cache.pos], cache.ids[:, : cache.pos], cache.pos - idx.shape[1])

    def hidden(self, idx: torch.Tensor, cache: KVCache | None = None, key_valid: torch.Tensor | None = None,
               cond: torch.Tensor | None = None, pixels: torch.Tensor | None = None,
               camera: torch.Tensor | None = None) -> torch.Tensor:
        """The last layer's normalised states ``(B, T, dim)`` of the tokens (the prefix left out). ``pixels (B, K,
        3, S, S)`` (models with ``pixel_width``): the camera frame of each of the K ``<act>`` tokens in ``idx``, or
        ``camera (B, K, F)`` their features (``camera``) when the caller reads them again."""
        x = self.embed(idx)  # (B, T, dim)
        if pixels is not None:
            camera = self.camera(pixels)
        if (camera is None) != (self.pixel_frames is None):
            raise ValueError("a transformer with pixel_width reads the camera frames (pixels=...), one without does not")
        if camera is not None:
            x = self.pixel_frames.add_at(x, idx == self.cfg.act_id, camera)
        b, t = idx.shape
        n_cond = 0
        if cond is not None:
            if self.cond_proj is None:
                raise ValueError("this transformer has no conditioning input (cond_dim = 0)")
            if cache is not None and cache.pos:
                raise ValueError("the conditioning prefix goes first: pass cond with the prompt, not later")
            n_cond = self.cfg.cond_tokens
            prefix = self.cond_proj(cond.to(x.dtype)).view(b, n_cond, self.cfg.dim)  # (B, n_cond, dim)
            x = torch.cat([prefix, x], dim=1)  # (B, n_cond + T, dim)
            t += n_cond
        start = cache.pos if cache is not None else 0
        if start + t > self.cfg.block_size:
            raise ValueError(f"sequence of {start + t} positions exceeds block_size {self.cfg.block_size}")
        cos, sin = self.rope_cos[start : start + t], self.rope_sin[start : start + t]  # (T, hd)
        see = None
        if self.cfg.whole_frames:
            past = cache.ids[:, : cache.pos] if cache is not None else idx[:, :0]
            see = same_frame(idx, past, n_cond, self.cfg.frame_ids)
        offsets = None
        if self.cfg.board_bias:  # the mask folded into the offsets: the table's last column is -inf
            offsets = self.board_offsets(idx, cache, n_cond)
            visible = visible_keys(t, start, idx.device, see, key_valid)
            offsets = offsets.masked_fill(~visible.reshape(-1, *offsets.shape[1:]), (2 * self.cfg.board_bias - 1) ** 2 + 1)
        for block in self.layers:
            x = block(x, cos, sin, cache, key_valid, offsets, see)
        out = self.norm(x[:, n_cond:])  # (B, T, dim)
        if cache is not None:
            if hasattr(cache, "ids"):
                cache.ids[:, start + n_cond : start + t] = idx
            if self.pointer is not None:
                cache.hidden[:, start + n_cond : start + t] = out
            cache.pos += t
        return out

    def token_points(self, idx: torch.Tensor) -> torch.Tensor:
        """The board point each token names ``(B, T)`` (state vocabulary: cells and moves), -1 for the rest."""
        return state_points(idx, self.cfg.board_bias, self.cfg.board_moves, self.cfg.cell_values)

    def board_offsets(self, idx: torch.Tensor, cache: KVCache | None, n_cond: int) -> torch.Tensor:
        """For the queries ``idx`` and every key (cached ones first): each pair's index into the offset table
        ``(B, T, S)``, ``(2N-1)^2`` (one past the table) where either names no point (a conditioning prefix
        names none)."""
        q = self.token_points(idx)
        if n_cond:
            q = torch.cat([q.new_full((q.shape[0], n_cond), -1), q], dim=1)
        k = q
        if cache is not None:
            cache.points[:, cache.pos : cache.pos + q.shape[1]] = q
            k = cache.points[:, : cache.pos + q.shape[1]]
        return offset_index(q, k, self.cfg.board_bias)

    def loss(self, idx: torch.Tensor, targets: torch.Tensor, cond: torch.Tensor | None = None) -> torch.Tensor:
        """Next-token cross-entropy; ``targets (B, T)`` hold -100 where no loss is taken."""
        return self(idx, cond=cond, targets=targets).sum() / (targets != -100).sum().clamp(min=1)

    def new_cache(self, batch: int, max_len: int | None = None) -> KVCache:
        p = self.embed_tokens.weight
        return KVCache(self.cfg, batch, max_len or self.cfg.block_size, p.device, p.dtype)

    def flops_per_token(self, seq_len: int) -> float:
        """Training FLOPs per token (6N + attention), as in the PaLM appendix, for MFU."""
        n = sum(p.numel() for p in self.parameters()) - self.embed_tokens.weight.numel()
        return 6 * n + 12 * self.cfg.n_layer * self.cfg.dim * seq_len


def hf_state_dict(model: Transformer) -> dict:
    """Our weights under Hugging Face ``LlamaForCausalLM`` names."""
    out = {}
    for k, v in model.state_dict().items():
        out[k if k == "lm_head.weight" else f"model.{k}"] = v
    return out
