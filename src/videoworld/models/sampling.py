"""Sampling from the transformer (VideoWorld Sec. 3.2, inference): batched, with the KV cache.

A step is a *template*: each slot either forces a token or samples one from an allowed token range
(latent codes only where codes belong, frame codes only inside a frame). Prompts of different lengths
are left-padded and their padding hidden from attention.

Drafted slots (``Slot.draft``, speculative sampling with a draft that is one token for sure, Leviathan et al.
2023, Sec. 2.3): a run of slots each proposing a token (the next frame's cells proposed as copies of the current
frame's) is fed in one forward; slot ``j``'s draft is kept with probability ``p_j(draft)``, else the slot samples
from ``p_j`` without the draft, renormalised, and the run stops there (the KV cache rolled back to it). Every
token is then distributed exactly as one-by-one sampling draws it (greedy: the same tokens); a frame that mostly
copies the last one costs a few forwards instead of one per cell. One prompt at a time; otherwise slot by slot.
"""

from __future__ import annotations

from dataclasses import dataclass

import torch


@dataclass(frozen=True)
class Slot:
    forced: int | None = None  # this token, or
    lo: int = 0  # sample from [lo, hi)
    hi: int = 0
    draft: int | None = None  # a proposed token in [lo, hi), checked against the model's distribution


def filter_logits(logits: torch.Tensor, top_k: int = 0, top_p: float = 1.0) -> torch.Tensor:
    """Keep the ``top_k`` largest and the smallest set with probability >= ``top_p``; others -> -inf."""
    if top_k and top_k < logits.shape[-1]:
        kth = logits.topk(top_k, dim=-1).values[..., -1:]
        logits = logits.masked_fill(logits < kth, float("-inf"))
    if top_p < 1.0:
        sorted_l, order = logits.sort(dim=-1, descending=True)
        cum = sorted_l.softmax(-1).cumsum(-1)
        drop = cum - sorted_l.softmax(-1) > top_p  # keep the first token past the threshold
        logits = logits.masked_fill(drop.scatter(-1, order, drop), float("-inf"))
    return logits


def draw(probs: torch.Tensor, u: torch.Tensor) -> torch.Tensor:
    """Categorical draws by the inverse CDF: ``probs (B, V)`` (rows summing to 1, or any positive total),
    uniforms ``u (B,)`` in [0, 1) -> ``(B,)``, the first index whose cumulative mass exceeds ``u`` times the total.
    A token of probability 0 is never drawn (not even at ``u`` = 0 or by the last bin's rounding)."""
    c = probs.cumsum(-1)  # (B, V)
    idx = (c <= u[:, None] * c[:, -1:]).sum(-1)  # (B,)
    last = probs.shape[-1] - 1 - (probs > 0).flip(-1).to(torch.int8).argmax(-1)  # the last token with mass
    return torch.minimum(idx, last)


def sample(logits: torch.Tensor, temperature: float = 1.0, top_k: int = 0, top_p: float = 1.0,
           generator: torch.Generator | None = None) -> torch.Tensor:
    """``logits (B, V)`` -> tokens ``(B,)``; temperature 0 is greedy."""
    if temperature <= 0:
        return logits.argmax(-1)
    probs = filter_logits(logits.float() / temperature, top_k, top_p).softmax(-1)
    return draw(probs, torch.rand(probs.shape[0], generator=generator, device=probs.device))


def left_pad(prompts: list[torch.Tensor], pad: int) -> tuple[torch.Tensor, torch.Tensor]:
    """1D prompts -> (tokens ``(B, L)``, valid ``(B, L)``), left-padded."""
    n = max(len(p) for p in prompts)
    toks = torch.full((len(prompts), n), pad, dtype=torch.long)
    valid = torch.zeros(len(prompts), n, dtype=torch.bool)
    for i, p in enumerate(prompts):
        toks[i, n - len(p) :] = p
        valid[i, n - len(p) :] = True
    return toks, valid


def slot_logits(model, h: torch.Tensor, points: torch.Tensor | None, lo: int, hi: int) -> torch.Tensor:
    """The logits of ids ``lo .. hi-1`` only ``(B, hi - lo)``: a slot samples from its own range, so the rest
    of the vocabulary (64,000 frame codes beside a latent code's slot) is neither normalised nor drawn from.
    The head runs on those ids alone (a frame cell's values, not the ~24,000 codes beside them); a model reading
    frames by digit scores ids past its frame codes by its head alone (entry 0, "some frame code", is never a
    slot's token): the same values, up to a constant, as ``model.logits`` there."""
    if lo >= getattr(model, "frame_codes", 0) and hasattr(model, "rest_logits"):
        return model.rest_logits(h, points, lo, hi)  # (B, hi - lo): the head on those ids alone
    logits = model.logits(h) if points is None else model.logits(h, points)
    return logits[:, lo:hi]


def _read_last(model, toks, cache, key_valid, cond=None) -> tuple[torch.Tensor, torch.Tensor | None]:
    """Feed ``toks (B, T)``; the last position's state ``(B, dim)`` and point scores ``(B, N^2)`` (or None)."""
    h = model.hidden(toks, cache=cache, key_valid=key_valid, cond=cond)  # (B, T, dim)
    points = model.point_scores(h, toks, cache) if getattr(model, "pointer", None) is not None else None
    return h[:, -1], None if points is None else points[:, -1]


def accept_drafts(logits: torch.Tensor, drafts: torch.Tensor, temperature: float, top_k: int = 0, top_p: float = 1.0,
                  generator: torch.Generator | None = None) -> tuple[int, int | None]:
    """A run of drafted slots: ``logits (m, V)`` (each slot's disallowed ids already -inf), ``drafts (m,)``. Slot
    ``j``'s draft is kept with probability ``p_j(draft)`` (greedy: when it is the argmax); at the first one not kept
    the slot draws from ``p_j`` without its draft, renormalised, so its token is distributed as ``sample`` draws
    it. Returns (drafts kept, the first slot's replacing token or None when all are kept)."""
    m = len(drafts)
    if temperature <= 0:
        best = logits.argmax(-1)  # (m,)
        miss = (best != drafts).nonzero()
        return (m, None) if not len(miss) else (int(miss[0]), int(best[int(miss[0])]))
    probs = filter_logits(logits.float() / temperature, top_k, top_p).softmax(-1)  # (m, V)
    u = torch.rand(m, generator=generator, device=probs.device)
    miss = (u >= probs.gather(1, drafts[:, None])[:, 0]).nonzero()
    if not len(miss):
        return m, None
    j = int(miss[0])
    rest = probs[j].clone()
    rest[drafts[j]] = 0.0
    return j, int(draw(rest[None], torch.rand(1, generator=generator, device=probs.device))[0])


def accept_digit_drafts(digits, h: torch.Tensor, drafts: torch.Tensor, temperature: float,
                        generator: torch.Generator | None = None) -> tuple[int, int | None]:
    """``accept_drafts`` for frame-code slots of a model reading frames by digit (``FrameDigits``): slot ``j``'s
    draft is kept with probability ``p_j(draft)``, the product of its digits' (tempered) probabilities, so no slot
    needs all 64,000 codes' probabilities; only a rejected draft's replacement does (``sample_except``).
    ``h (m, dim)``: the states predicting the slots, ``drafts (m,)``."""
    m = len(drafts)
    if temperature <= 0:
        best = digits.sample(h, 0.0)  # (m,): each digit's argmax
        miss = (best != drafts).nonzero()
        return (m, None) if not len(miss) else (int(miss[0]), int(best[int(miss[0])]))
    p = digits.log_prob(h, drafts, temperature).exp()  # (m,)
    miss = (torch.rand(m, generator=generator, device=h.device) >= p).nonzero()
    if not len(miss):
        return m, None
    j = int(miss[0])
    return j, digits.sample_except(h[j : j + 1], int(drafts[j]), temperature, generator)


def _drafted_run(model, cache, h, pending: list, slots: list[Slot], temperature, top_k, top_p, generator):
    """Feed the pending tokens and the drafts of ``slots`` (one prompt) in one forward. Returns the run's tokens
    (the drafts kept, then the token replacing the first one not kept), the state after the last token fed
    ``(1, dim)`` and the tokens chosen but not fed (the replacing token, or none); the cache ends after the last
    draft kept."""
    dev, n, m = h.device, len(pending), len(slots)
    drafts = torch.tensor([sl.draft for sl in slots], dtype=torch.long, device=dev)
    feed = torch.cat([torch.stack(pending, 1)[0] if pending else drafts[:0], drafts])[None]  # (1, n + m)
    start = cache.pos
    states = model.hidden(feed, cache=cache)[0]  # (n + m, dim)
    before = states[n - 1 : n - 1 + m] if n else torch.cat([h, states[: m - 1]])  # (m, dim): the state predicting slot j
    digits = getattr(model, "frame_digits", None)
    if digits is not None and all((sl.lo, sl.hi) == (0, digits.codes) for sl in slots):  # frame codes by digit
        kept, tok = accept_digit_drafts(digits, before, drafts, temperature, generator)
    else:
        logits = model.logits(before)  # (m, V)
        allowed = torch.full_like(logits, float("-inf"))
        for j, sl in enumerate(slots):
            allowed[j, sl.lo : sl.hi] = 0
        kept, tok = accept_drafts(logits + allowed, drafts, temperature, top_k, top_p, generator)
    toks = drafts[:kept].tolist()
    if tok is None:  # every draft kept: the last one's state predicts what follows
        return toks, states[-1:], []
    cache.pos = start + n + kept  # the keys of the drafts from the first one not kept on are discarded
    return toks + [tok], before[kept][None], [torch.tensor([tok], device=dev)]


@torch.no_grad()
def generate(model, prompts: list[torch.Tensor], template: list[Slot], pad: int, temperature: float = 1.0,
             top_k: int = 0, top_p: float = 1.0, use_cache: bool = True,
             generator: torch.Generator | None = None, cond: torch.Tensor | None = None) -> torch.Tensor:
    """Continue each prompt by the template; returns the generated tokens ``(B, len(template))``.

    ``cond (B, cond_dim)``: the conditioning prefix of a model with ``cond_dim`` (robots' instructions)."""
    dev = model.embed_tokens.weight.device
    toks, valid = left_pad(prompts, pad)
    toks, valid = toks.to(dev), valid.to(dev)
    b = len(prompts)
    n_cond = model.cfg.cond_tokens if cond is not None else 0
    if cond is not None:
        cond = cond.to(dev)
        valid = torch.cat([torch.ones(b, n_cond, dtype=torch.bool, device=dev), valid], 1)  # the prefix is real
    cache = model.new_cache(b, n_cond + toks.shape[1] + len(template)) if use_cache else None
    padded = not bool(valid.all())
    h, points = _read_last(model, toks, cache, valid if padded else None, cond)  # (B, dim), (B, N^2) or None
    digits = getattr(model, "frame_digits", None)  # frame codes by digit: a whole-frame slot samples digits
    direct = digits is not None and top_k == 0 and top_p >= 1.0
    # drafts fed together must not see each other: not with a frame read whole (its cells attend both ways); frame
    # codes by digit are checked by their digits' probabilities (accept_digit_drafts), so only without top-k / top-p;
    # the code pointer scores only the first code after <act>, never a drafted frame slot
    drafting = (use_cache and b == 1 and not padded and (digits is None or direct)
                and (points is None or getattr(model, "code_pointer", None) is not None)
                and not getattr(model.cfg, "whole_frames", False))
    out, pending = [], []  # tokens chosen but not yet fed: a forced token is only read when a sample follows
    i = 0
    while i < len(template):
        slot = template[i]
        if drafting and slot.forced is None and slot.draft is not None:
            end = i
            while end < len(template) and template[end].forced is None and template[end].draft is not None:
                end += 1
            run, h, pending = _drafted_run(model, cache, h, pending, template[i:end], temperature, top_k, top_p,
                                           generator)
            out += [torch.tensor([t], device=dev) for t in run]
            i += len(run)
            continue
        if slot.forced is None and pending:
            step = torch.stack(pending, 1)  # (B, n): the last sample and the forced tokens after it, one forward
            valid = torch.cat([valid, torch.ones(b, step.shape[1], dtype=torch.bool, device=dev)], 1)
            if use_cache:
                h, points = _read_last(model, step, cache, valid if padded else None)
            else:
                toks = torch.cat([toks, step], 1)
                h, points = _read_last(model, toks, None, valid if padded else None, cond)
            pending = []
        if slot.forced is not None:
            nxt = torch.full((b,), slot.forced, dtype=torch.long, device=dev)
        elif direct and (slot.lo, slot.hi) == (0, digits.codes):
            nxt = digits.sample(h, temperature, generator)
        else:
            nxt = slot.lo + sample(slot_logits(model, h, points, slot.lo, slot.hi), temperature, top_k, top_p, generator)
        out.append(nxt)
        pending.append(nxt)
        i += 1
    return torch.stack(out, 1)
