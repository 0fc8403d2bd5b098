"""The move read at the cells (``point_head``): the scores come from the latest cell naming each point, only at
``<act>`` queries; a zero query map is the plain Llama; the KV cache, left padding and sampling with and
without the cache give the full forward's numbers."""

import numpy as np
import pytest
import torch
from tests_support import act_targets, cached_forward, point_head_model, state_window

from videoworld.data.sequences import state_vocab
from videoworld.models.board_tokens import state_ids
from videoworld.models.sampling import Slot, generate, left_pad
from videoworld.models.transformer import Transformer, TransformerConfig

N = 5
VOCAB = state_vocab(N * N)
CFG = TransformerConfig(vocab_size=VOCAB.size, block_size=128, n_layer=2, n_head=4, dim=32, hidden=64,
                        board_bias=N, point_head=N)


def _model(seed: int, randomise: bool = True) -> Transformer:
    if randomise:
        return point_head_model(CFG, seed)
    torch.manual_seed(seed)
    return Transformer(CFG).eval()


def _window(seed: int, steps: int = 2) -> torch.Tensor:
    return state_window(N, seed, steps)


def test_state_ids_match_the_state_vocabulary():
    base, act = state_ids(N)
    assert act == VOCAB.special("<act>")
    assert base == VOCAB.codes_to_tokens(np.array([0]))[0]
    assert base + N * N == VOCAB.codes_to_tokens(np.array([N * N]))[0]  # the pass follows the points


def test_a_zero_query_map_is_the_plain_llama():
    m = _model(0, randomise=False)
    plain = Transformer(TransformerConfig(**{**CFG.__dict__, "point_head": 0})).eval()
    missing, unexpected = plain.load_state_dict(m.state_dict(), strict=False)
    assert not missing and all(k.startswith("point_head.") for k in unexpected)
    x = _window(1)[None]
    with torch.no_grad():
        torch.testing.assert_close(m(x), plain(x), rtol=1e-5, atol=1e-5)


def test_scores_read_the_latest_cell_of_each_point_at_act_queries_only():
    m = _model(2)
    x = _window(3)[None]  # (1, T)
    with torch.no_grad():
        h = m.hidden(x)
        scores = m.point_scores(h, x)[0]  # (T, N^2)
        plain = m.lm_head(h)[0]
        logits = m(x)[0]
    acts = (x[0] == VOCAB.special("<act>")).nonzero()[:, 0]
    assert len(acts) == 2
    others = torch.ones(x.shape[1], dtype=torch.bool)
    others[acts] = False
    assert (scores[others] == 0).all()
    torch.testing.assert_close(logits[others], plain[others])
    base = state_ids(N)[0]
    for t in acts.tolist():  # the board just before <act>: its cells sit at t-1-N^2 .. t-2
        keys = m.point_head.k(h[0, t - 1 - N * N : t - 1])  # (N^2, dim)
        want = keys @ m.point_head.q(h[0, t]) / CFG.dim ** 0.5
        torch.testing.assert_close(scores[t], want, rtol=1e-5, atol=1e-5)
        torch.testing.assert_close(logits[t, base : base + N * N], plain[t, base : base + N * N] + want,
                                   rtol=1e-5, atol=1e-5)
        torch.testing.assert_close(logits[t, base + N * N :], plain[t, base + N * N :])  # the pass and the rest


def test_the_training_loss_uses_the_point_scores():
    m = _model(4)
    x = _window(5)[None]
    targets, acts = act_targets(x, VOCAB.special("<act>"))  # the moves
    with torch.no_grad():
        nll = m(x, targets=targets)
        want = torch.nn.functional.cross_entropy(m(x)[0, acts], x[0, acts + 1], reduction="none")
    torch.testing.assert_close(nll[acts], want, rtol=1e-5, atol=1e-5)


def test_the_query_map_learns_from_zero():
    """At initialisation the scores are all zero; the loss's gradient must still reach the query map."""
    m = _model(4, randomise=False).train()
    x = _window(5)[None]
    targets, acts = act_targets(x, VOCAB.special("<act>"))
    m.loss(x, targets).backward()
    assert m.point_head.q.weight.grad.abs().sum() > 0


@pytest.mark.parametrize("chunks", [[87], [1] * 30 + [57], [27, 1, 1, 30, 28]])
def test_kv_cache_equals_full_forward_with_the_point_head(chunks):
    m = _model(6)
    x = torch.stack([_window(7), _window(8)])
    assert x.shape[1] == sum(chunks)
    torch.testing.assert_close(cached_forward(m, x, chunks), m(x), rtol=1e-4, atol=1e-4)


def test_left_padded_prompts_and_sampling_with_and_without_the_cache():
    m = _model(9)
    a, b = _window(10)[:-5], _window(11, steps=1)[:-5]  # prompts ending with <act> ... (cut inside a frame)
    toks, valid = left_pad([a, b], pad=VOCAB.special("<pad>"))
    with torch.no_grad():
        out = m(toks, key_valid=valid)
        torch.testing.assert_close(out[1, -len(b) :], m(b[None])[0], rtol=1e-4, atol=1e-4)
    act = VOCAB.special("<act>")
    lo, hi = VOCAB.code_range
    prompts = [_window(12, steps=1)[: 2 + N * N], _window(13, steps=2)[: 2 * (2 + N * N) + 3]]
    prompts = [torch.cat([p, torch.tensor([act])]) for p in prompts]  # each ends at the move's query
    template = [Slot(lo=lo, hi=hi - 1), Slot(forced=VOCAB.special("</act>")), Slot(forced=VOCAB.special("<im>")),
                Slot(lo=0, hi=3)]
    kw = dict(pad=VOCAB.special("<pad>"), temperature=0)
    with_cache = generate(m, prompts, template, use_cache=True, **kw)
    without = generate(m, prompts, template, use_cache=False, **kw)
    assert torch.equal(with_cache, without)
    with torch.no_grad():  # the greedy move is the point head's argmax at the query
        want = m(prompts[0][None])[0, -1, lo : hi - 1].argmax() + lo
    assert with_cache[0, 0] == want
