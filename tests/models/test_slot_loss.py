"""The loss over each slot's own ids (``slot_loss``): a target's NLL is the one of the distribution the sampler draws
that slot from (the full logits restricted to the slot's range, renormalised), for cells, frames by digit and the
state layout, with either pointer; the ranges partition the vocabulary and each generated slot draws from exactly one
of them (train as the sampler plays); the head run on a range alone gives the full head's numbers there."""

from dataclasses import replace

import numpy as np
import pytest
import torch
from tests_support import point_head_model, state_window

from videoworld.data.sequences import Vocab, encode_window, state_vocab
from videoworld.models.sampling import slot_logits
from videoworld.models.transformer import Transformer, TransformerConfig

G, H, K = 9, 2, 4  # cells a frame (3x3), codes a step, codes a cell
CELLS = Vocab((), tuple(range(12)), G * K, 12, cell_values=K)  # cell tokens slot * 4 + value, 12 latent codes
DIGITS = Vocab.build(60, 12)  # frames 0..59 by digit (4 x 3 x 5)


def _cfg(vocab: Vocab, **kw) -> TransformerConfig:
    return TransformerConfig(vocab_size=vocab.size, block_size=96, n_layer=2, n_head=4, dim=32, hidden=64,
                             slot_loss=True, slot_starts=vocab.slot_starts(), **kw)


def _pointer(vocab: Vocab) -> dict:
    return {"code_pointer": G, "code_ids": vocab.code_range, "act_id": vocab.special("<act>"),
            "frame_ids": vocab.frame_range[1]}


def _window(vocab: Vocab, seed: int, values: int, steps: int = 3) -> torch.Tensor:
    rng = np.random.default_rng(seed)
    frames, codes = rng.integers(0, values, (steps + 1, G)), rng.integers(0, 12, (steps, H))
    return torch.as_tensor(encode_window(vocab, "videoworld", frames, codes)[0])[None]


def _model(cfg: TransformerConfig, seed: int) -> Transformer:
    m = point_head_model(cfg, seed) if (cfg.code_pointer or cfg.point_head) else Transformer(cfg).eval()
    if cfg.code_pointer:
        with torch.no_grad():
            m.code_pointer.table.copy_(torch.rand(m.code_pointer.table.shape, generator=torch.Generator().manual_seed(seed)))
    return m


def _restricted_nll(model: Transformer, x: torch.Tensor, starts: tuple) -> torch.Tensor:
    """The reference: the full forward's log-probabilities, each target's renormalised over its range."""
    lp = model(x)[0, :-1].float()  # (T-1, V)
    t = x[0, 1:]
    bounds = list(starts) + [model.cfg.vocab_size]
    out = []
    for row, tok in zip(lp, t.tolist()):
        g = max(i for i, s in enumerate(starts) if s <= tok)
        seg = row[bounds[g] : bounds[g + 1]]
        out.append(-(seg[tok - bounds[g]] - seg.logsumexp(0)))
    return torch.stack(out)


CASES = {
    "cells": (CELLS, K, {}),
    "cells + code pointer": (CELLS, K, _pointer(CELLS)),
    "digits": (DIGITS, 60, {"frame_levels": (4, 3, 5)}),
    "digits + code pointer": (DIGITS, 60, {"frame_levels": (4, 3, 5), **_pointer(DIGITS)}),
}


def _case(case: str, model_seed: int, window_seed: int):
    """A case's vocabulary, a model with random weights (and pointer) and a window ``(1, T)``."""
    vocab, values, kw = CASES[case]
    torch.manual_seed(0)
    return vocab, _model(_cfg(vocab, **kw), model_seed), _window(vocab, window_seed, values)


@pytest.mark.parametrize("case", CASES)
def test_the_slot_loss_is_the_full_distribution_renormalised_over_each_range(case):
    vocab, model, x = _case(case, 3, 1)
    targets = x[:, 1:]
    with torch.no_grad():
        got = model(x[:, :-1], targets=targets)
        want = _restricted_nll(model, x, vocab.slot_starts())
    torch.testing.assert_close(got, want, atol=2e-4, rtol=1e-4)
    assert (got > 0).sum() > G  # frame cells and codes carry a loss ...
    specials = targets[0] >= vocab.code_range[1]
    assert specials.any() and torch.all(got[specials] == 0)  # ... forced tokens none (their range is themselves)
    plain = Transformer(replace(model.cfg, slot_loss=False)).eval()
    plain.load_state_dict(model.state_dict())
    with torch.no_grad():
        full = plain(x[:, :-1], targets=targets)
    assert torch.all(got <= full + 1e-5) and (got < full - 1e-3).any()  # a range's share of the mass, at most all


def test_the_state_layout_with_the_point_head():
    n = 3
    vocab = state_vocab(n * n)
    torch.manual_seed(0)
    model = _model(_cfg(vocab, board_bias=n, point_head=n), 2)
    x = state_window(n, 4, 3)[None]
    with torch.no_grad():
        torch.testing.assert_close(model(x[:, :-1], targets=x[:, 1:]), _restricted_nll(model, x, vocab.slot_starts()),
                                   atol=2e-4, rtol=1e-4)


def test_the_loss_trains_the_head_through_gathered_rows():
    torch.manual_seed(0)
    model = _model(_cfg(CELLS, **_pointer(CELLS)), 5).train()
    x = _window(CELLS, 2, K)
    model.loss(x[:, :-1], x[:, 1:]).backward()
    grad = model.lm_head.weight.grad
    cells, codes = grad[: G * K].abs().sum(1), grad[CELLS.code_range[0] : CELLS.code_range[1] - 1].abs().sum(1)
    assert torch.all(cells > 0) and torch.all(codes > 0)  # every cell value and every code is in some target's range
    assert model.code_pointer.q.weight.grad.abs().sum() > 0
    assert torch.all(grad[CELLS.code_range[1] :] == 0)  # forced tokens: nothing to learn
    bare = Transformer(replace(model.cfg, slot_starts=()))
    with pytest.raises(ValueError, match="slot_starts"):  # no ranges: refused, not a loss over nonsense ranges
        bare.loss(x[:, :-1], x[:, 1:])


@pytest.mark.parametrize("vocab", [CELLS, DIGITS, state_vocab(9), Vocab.build(60, 12, np.arange(0, 60, 3))],
                         ids=["cells", "digits", "state", "compact"])
def test_the_ranges_partition_the_vocabulary_and_hold_each_slot_a_sampler_draws(vocab):
    starts = vocab.slot_starts()
    assert starts[0] == 0 and list(starts) == sorted(set(starts)) and starts[-1] < vocab.size
    bounds = list(starts) + [vocab.size]
    ranges = set(zip(bounds[:-1], bounds[1:]))
    slots = vocab.frame_size // vocab.cell_values if vocab.cell_values else 1
    draws = [vocab.frame_slot_range(s) for s in range(slots)] + [(vocab.code_range[0], vocab.code_range[1] - 1)]
    assert set(draws) <= ranges  # each slot the generator fills (``agent.generator``) is one range, whole
    singles = {lo for lo, hi in ranges if hi - lo == 1}
    assert set(range(vocab.code_range[1], vocab.size)) <= singles  # specials: forced at play
    assert {vocab.frame_range[1] - 1, vocab.code_range[1] - 1} <= singles  # the unknown tokens: never drawn


@pytest.mark.parametrize("case", CASES)
def test_the_head_on_one_range_gives_the_full_heads_numbers(case):
    vocab, model, x = _case(case, 4, 3)
    with torch.no_grad():
        h = model.hidden(x)
        points = model.point_scores(h, x)
        full = model.logits(h[0], None if points is None else points[0])
        for lo, hi in [vocab.code_range, (vocab.code_range[0], vocab.code_range[1] - 1), (vocab.special("<im>"),
                                                                                          vocab.size)]:
            got = slot_logits(model, h[0], None if points is None else points[0], lo, hi)
            want = full[:, lo:hi]
            if model.frame_digits is not None:  # log-probabilities there: the same up to a constant per row
                got, want = got.log_softmax(-1), want.log_softmax(-1)
            torch.testing.assert_close(got, want, atol=1e-5, rtol=1e-5)
