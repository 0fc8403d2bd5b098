"""The first latent code read at the frame (``code_pointer``): the slot table counts the frame tokens that change under
each first code; the scores read the latest frame's slots at ``<act>`` queries only and reach the code logits
through the table; a zero query map is the plain Llama; the KV cache, left padding, sampling (by digit or not) and
the training loss give the full forward's numbers."""

import numpy as np
import pytest
import torch
from tests_support import act_targets, cached_forward, point_head_model

from videoworld.data.sequences import Vocab, encode_window
from videoworld.models.code_pointer import code_slot_table
from videoworld.models.sampling import Slot, generate, slot_logits
from videoworld.models.transformer import Transformer, TransformerConfig

G, H = 4, 2  # tokens a frame, codes a step
VOCAB = Vocab.build(60, 12)  # frames 0..59 (+ unknown), codes 61..72 (+ unknown), specials


def _cfg(digits: bool) -> TransformerConfig:
    return TransformerConfig(vocab_size=VOCAB.size, block_size=64, n_layer=2, n_head=4, dim=32, hidden=64,
                             frame_levels=(4, 3, 5) if digits else (), code_pointer=G, code_ids=VOCAB.code_range,
                             act_id=VOCAB.special("<act>"), frame_ids=VOCAB.frame_range[1])


def _window(seed: int, steps: int = 3) -> torch.Tensor:
    rng = np.random.default_rng(seed)
    frames, codes = rng.integers(0, 60, (steps + 1, G)), rng.integers(0, 12, (steps, H))
    return torch.as_tensor(encode_window(VOCAB, "videoworld", frames, codes)[0])


def _model(seed: int, digits: bool = False) -> Transformer:
    m = point_head_model(_cfg(digits), seed)
    with torch.no_grad():
        m.code_pointer.table.copy_(torch.rand(m.code_pointer.table.shape, generator=torch.Generator().manual_seed(seed)))
    return m


def test_the_table_counts_the_slots_that_change_under_each_first_code():
    frames = np.array([[1, 2, 3, 4], [1, 9, 3, 4], [1, 9, 7, 8], [1, 9, 7, 8]])  # changes: slot 1, slots 2+3, none
    codes = np.array([[5, 0], [6, 0], [5, 1]])
    table = code_slot_table([{"frame_tokens": frames, "codes": codes}] * 2, VOCAB, G)
    lo = VOCAB.code_range[0]
    assert table.shape == (VOCAB.code_range[1] - lo, G)
    row5, row6 = VOCAB.codes_to_tokens(np.array([5, 6])) - lo
    np.testing.assert_allclose(table[row5], [0, 1, 0, 0])  # its second step changed nothing: not counted
    np.testing.assert_allclose(table[row6], [0, 0, 0.5, 0.5])
    assert table.sum() == 2  # every other code (never first) scores nothing
    games = [{"frame_tokens": np.array([[1, 2, 3, 4], [5, 2, 3, 9], [5, 6, 3, 8], [5, 6, 7, 9]]),
              "codes": np.array([[5, 0], [5, 0], [5, 0]])}]  # code 5: slot 3 changes in 3 of 3 steps, the rest in 1
    np.testing.assert_allclose(code_slot_table(games, VOCAB, G)[row5], [1 / 6, 1 / 6, 1 / 6, 1 / 2])
    np.testing.assert_allclose(code_slot_table(games, VOCAB, G, min_rate=0.9)[row5], [0, 0, 0, 1])
    np.testing.assert_allclose(code_slot_table(games, VOCAB, G, min_rate=0.3)[row5], [0.25] * 4)
    assert code_slot_table(games, VOCAB, G, min_rate=0.9).sum() == 1  # codes never first: still zero rows
    with pytest.raises(ValueError, match="slots"):
        code_slot_table([{"frame_tokens": frames, "codes": codes}], VOCAB, 16)


def test_a_zero_query_map_is_the_plain_llama():
    torch.manual_seed(0)
    m = Transformer(_cfg(False)).eval()
    plain = Transformer(TransformerConfig(**{**_cfg(False).__dict__, "code_pointer": 0})).eval()
    missing, unexpected = plain.load_state_dict(m.state_dict(), strict=False)
    assert not missing and all(k.startswith("code_pointer.") for k in unexpected)
    x = _window(1)[None]
    with torch.no_grad():
        torch.testing.assert_close(m(x), plain(x), rtol=1e-5, atol=1e-5)


@pytest.mark.parametrize("digits", [False, True])
def test_scores_read_the_latest_frame_at_act_queries_through_the_table(digits):
    m = _model(2, digits)
    x = _window(3)[None]  # (1, T)
    with torch.no_grad():
        h = m.hidden(x)
        scores = m.point_scores(h, x)[0]  # (T, G + 1): the last entry marks the queries
        plain, rest = m.lm_head(h)[0], m.rest_logits(h, scores[None])[0]
    acts = (x[0] == VOCAB.special("<act>")).nonzero()[:, 0]
    assert len(acts) == 3
    others = torch.ones(x.shape[1], dtype=torch.bool)
    others[acts] = False
    assert (scores[others] == 0).all() and (scores[acts, G] == 1).all()
    lo, hi = VOCAB.code_range
    col = lo - m.frame_codes  # the output head's column of the first code
    for t in acts.tolist():  # the frame just before <act>: its tokens sit at t-1-G .. t-2
        keys = m.code_pointer.k(h[0, t - 1 - G : t - 1])  # (G, dim)
        slots = keys @ m.code_pointer.q(h[0, t]) / 32 ** 0.5  # (G,)
        torch.testing.assert_close(scores[t, :G], slots, rtol=1e-5, atol=1e-5)
        want = m.code_pointer.table @ slots  # (codes,)
        torch.testing.assert_close(rest[t, col : col + hi - lo], plain[t, col : col + hi - lo] + want,
                                   rtol=1e-5, atol=1e-5)
        torch.testing.assert_close(rest[t, col + hi - lo :], plain[t, col + hi - lo :])  # the specials
        torch.testing.assert_close(rest[t, :col], plain[t, :col])


@pytest.mark.parametrize("digits", [False, True])
def test_the_training_loss_uses_the_pointer(digits):
    m = _model(4, digits)
    x = _window(5)[None]
    targets, acts = act_targets(x, VOCAB.special("<act>"))  # the first codes
    with torch.no_grad():
        nll = m(x, targets=targets)
        want = -m(x)[0, acts].log_softmax(-1).gather(-1, x[0, acts + 1, None])[:, 0]
        plain = Transformer(TransformerConfig(**{**_cfg(digits).__dict__, "code_pointer": 0})).eval()
        plain.load_state_dict(m.state_dict(), strict=False)
        without = plain(x, targets=targets)
    torch.testing.assert_close(nll[acts], want, rtol=1e-5, atol=1e-5)
    assert not torch.allclose(nll[acts], without[acts])


@pytest.mark.parametrize("digits", [False, True])
@pytest.mark.parametrize("chunks", [[36], [1] * 36, [7, 1, 1, 16, 11]])
def test_kv_cache_equals_full_forward_with_the_pointer(chunks, digits):
    m = _model(6, digits)
    x = torch.stack([_window(7), _window(8)])
    assert x.shape[1] == sum(chunks) == 36
    torch.testing.assert_close(cached_forward(m, x, chunks), m(x), rtol=1e-4, atol=1e-4)


@pytest.mark.parametrize("digits", [False, True])
def test_sampling_with_and_without_the_cache_and_padding(digits):
    m = _model(9, digits)
    act, lo, hi = VOCAB.special("<act>"), *VOCAB.code_range
    prompts = [_window(10, steps=1)[:2 + G + 3 + H + 2 + G + 1], _window(11, steps=2)[: 2 + G]]  # ... </im>
    prompts = [torch.cat([p, torch.tensor([act])]) for p in prompts]  # each ends at the first code's query
    template = [Slot(lo=lo, hi=hi - 1), Slot(lo=lo, hi=hi - 1), Slot(forced=VOCAB.special("</act>")),
                Slot(forced=VOCAB.special("<im>")), Slot(lo=0, hi=60)]
    kw = dict(pad=VOCAB.special("<pad>"), temperature=0)
    with_cache = generate(m, prompts, template, use_cache=True, **kw)
    assert torch.equal(with_cache, generate(m, prompts, template, use_cache=False, **kw))
    with torch.no_grad():  # the greedy first code is the full logits' argmax at the query, pointer included
        h = m.hidden(prompts[0][None])
        points = m.point_scores(h, prompts[0][None])[:, -1]
        full = m(prompts[0][None])[0, -1, lo : hi - 1]
        torch.testing.assert_close(slot_logits(m, h[:, -1], points, lo, hi - 1)[0].log_softmax(-1), full.log_softmax(-1),
                                   rtol=1e-4, atol=1e-4)
    assert with_cache[0, 0] == full.argmax() + lo
    drafted = template[:-1] + [Slot(lo=0, hi=60, draft=d) for d in (int(with_cache[0, -1]), 3)]  # kept, then not
    alone = generate(m, prompts[:1], drafted, use_cache=True, **kw)  # one prompt: the frame's slots are drafted
    assert torch.equal(alone[0], generate(m, prompts[:1], drafted, use_cache=False, **kw)[0])
    assert torch.equal(alone[0, :-1], with_cache[0])


def test_the_pointer_needs_the_vocabularys_ids():
    with pytest.raises(ValueError, match="code_ids"):
        Transformer(TransformerConfig(vocab_size=VOCAB.size, code_pointer=G, frame_ids=61))


def test_the_query_map_learns_from_zero():
    """At initialisation the scores are all zero; the loss's gradient must still reach the query map."""
    torch.manual_seed(0)
    m = Transformer(_cfg(False))
    with torch.no_grad():
        m.code_pointer.table.fill_(0.25)
    x = _window(14)[None]
    targets, acts = act_targets(x, VOCAB.special("<act>"))
    m.loss(x, targets).backward()
    assert m.code_pointer.q.weight.grad.abs().sum() > 0
