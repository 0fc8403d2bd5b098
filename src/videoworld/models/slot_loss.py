"""Each target scored among its slot's ids (``TransformerConfig.slot_loss``): the likelihood the sampler draws from.

At play a slot is drawn from its own range of ids (``models.sampling``): a frame cell from its cell's codes, a
frame code by its FSQ digits, a latent code from the codes; specials are forced. Training on the same distribution
(the full logits restricted to the target's range and renormalised) is train as you play, and it runs the output
head on each range alone: a cell's 9 rows instead of ~24,000. The ranges partition the vocabulary
(``data.sequences.Vocab.slot_starts``, set by the trainer).
"""

from __future__ import annotations

import torch
import torch.nn.functional as F

NARROW_SLOT = 32  # ranges of at most this many ids are scored by gathered rows of the head


def slot_nll(model, h: torch.Tensor, targets: torch.Tensor, points: torch.Tensor | None = None) -> torch.Tensor:
    """``slot_loss``: the NLL ``(N,)`` of each target ``(N,)`` among the ids of its own slot's range (``slot_starts``),
    the distribution the sampler draws that slot from (``models.sampling``: a frame cell from its cell's
    values, a latent code from the codes; a forced token's range is itself: NLL 0). The head runs on each
    range alone: a cell's 9 values instead of ~24,000 ids."""
    if not model.cfg.slot_starts or model.cfg.slot_starts[0] != 0:
        raise ValueError("slot_loss needs slot_starts from 0, the vocabulary's ranges (Vocab.slot_starts: the "
                         "trainer sets them)")
    starts = torch.tensor(model.cfg.slot_starts + (model.cfg.vocab_size,), device=targets.device)
    g = torch.searchsorted(starts, targets, right=True) - 1  # (N,) the range of each target
    lo, hi = starts[g], starts[g + 1]
    nll = torch.zeros(len(targets), dtype=torch.float32, device=targets.device)
    f = model.frame_codes
    digit = targets < f  # frames by digit: the digits alone score a frame code
    if digit.any():
        nll[digit] = -model.frame_digits.log_prob(h[digit], targets[digit]).float()
    p = model.pointer
    scored = (hi > p.base) & (lo < p.base + p.width) if p is not None else torch.zeros_like(digit)
    narrow = ~digit & ~scored & (hi - lo <= NARROW_SLOT)
    if narrow.any():  # a few ids each: their rows of the head gathered, one small product per target
        k = int((hi - lo)[narrow].max())
        ids = lo[narrow, None] + torch.arange(k, device=lo.device)  # (n, k)
        w = model.lm_head.weight[(ids - f).clamp(max=model.lm_head.weight.shape[0] - 1)]  # (n, k, dim)
        logits = torch.einsum("nd,nkd->nk", h[narrow], w).float()
        logits = logits.masked_fill(ids >= hi[narrow, None], float("-inf"))
        nll[narrow] = F.cross_entropy(logits, targets[narrow] - lo[narrow], reduction="none")
    wide = ~digit & ~narrow
    for a, b in torch.unique(torch.stack([lo[wide], hi[wide]], 1), dim=0).tolist():  # a few ranges (the codes)
        rows = wide & (lo == a)
        logits = model.rest_logits(h[rows], None if points is None else points[rows], a, b).float()
        nll[rows] = F.cross_entropy(logits, targets[rows] - a, reduction="none")
    return nll
