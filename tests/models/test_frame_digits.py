"""Frame codes by FSQ digit: the embedding, the factorised distribution, and the transformer with them."""

import pytest
import torch

from videoworld.models.frame_digits import FrameDigits
from videoworld.models.fsq import FSQ
from videoworld.models.transformer import Transformer, TransformerConfig

LEVELS = (4, 3, 5)  # 60 frame codes
CFG = TransformerConfig(vocab_size=60 + 1 + 12 + 5, block_size=48, n_layer=2, n_head=4, dim=32, hidden=64,
                        frame_levels=LEVELS)


def test_digits_invert_fsq_indices_and_embed_by_sum():
    d = FrameDigits(LEVELS, 8)
    codes = torch.arange(60)
    fsq = FSQ(LEVELS)
    assert torch.equal(fsq.codes_to_indices(fsq.indices_to_codes(codes)), codes)
    dig = d.digits(codes)
    assert dig.shape == (60, 3) and torch.equal((dig * d.basis).sum(-1), codes)  # FSQ's index order
    assert torch.allclose(d.embedding(codes[7]), d.embed.weight[dig[7] + d.offsets].sum(0))
    # two codes that share digits share those digits' embeddings: an unseen code is not blind
    assert torch.allclose(d.embedding(torch.tensor(0)) - d.embedding(torch.tensor(1)),
                          d.embed.weight[0] - d.embed.weight[1])


def test_factorised_vocabulary_is_one_distribution_and_nll_matches_it():
    torch.manual_seed(0)
    m = Transformer(CFG).eval()
    x = torch.randint(0, CFG.vocab_size, (2, 10))
    x[:, 3] = 60  # the "some frame code" id never appears as a token, but the model must take any input
    lp = m(x)  # (2, 10, V) log-probabilities
    assert lp.shape == (2, 10, CFG.vocab_size)
    assert torch.allclose(lp.logsumexp(-1), torch.zeros(2, 10), atol=1e-5)
    assert torch.isinf(lp[..., 60]).all()
    t = torch.randint(0, CFG.vocab_size, (2, 10))
    t[t == 60] = 3
    t[0, :2] = -100
    nll = m(x, targets=t)
    want = -lp.flatten(0, 1).gather(-1, t.flatten().clamp(min=0)[:, None])[:, 0]
    want[t.flatten() == -100] = 0
    assert torch.allclose(nll, want, atol=1e-5)
    assert torch.isclose(m.loss(x, t), want.sum() / (t != -100).sum(), atol=1e-6)


@pytest.mark.parametrize("chunks", [[12], [1] * 12, [5, 1, 6]])
def test_kv_cache_equals_full_forward_with_digits(chunks):
    torch.manual_seed(1)
    m = Transformer(CFG).eval()
    x = torch.randint(0, CFG.vocab_size, (2, sum(chunks)))
    full = m(x)
    cache, outs, pos = m.new_cache(2), [], 0
    with torch.no_grad():
        for c in chunks:
            outs.append(m(x[:, pos : pos + c], cache=cache))
            pos += c
    assert torch.allclose(torch.cat(outs, 1), full, atol=1e-4)


def test_a_code_never_seen_as_a_target_is_learned_from_its_digits():
    """Train on frame codes whose digits vary one at a time; a held-out combination gains probability."""
    torch.manual_seed(0)
    m = Transformer(CFG)
    opt = torch.optim.AdamW(m.parameters(), lr=3e-3)
    held = 1 * 1 + 2 * 4 + 3 * 12  # digits (1, 2, 3)
    seen = [c for c in (1 + 2 * 4 + 0 * 12, 1 + 0 * 4 + 3 * 12, 0 + 2 * 4 + 3 * 12)]  # share two digits each
    prompt = torch.full((len(seen), 1), 65)
    target = torch.tensor(seen)[:, None]
    before = m(prompt[:1])[0, 0, held].item()
    for _ in range(150):
        opt.zero_grad()
        m.loss(prompt, target).backward()
        opt.step()
    after = m(prompt[:1])[0, 0, held].item()
    assert after > before + 1.0  # log-probability up by more than one nat without ever being a target


@pytest.mark.parametrize("temperature", [1.0, 0.5, 0.0])
def test_sampling_digit_by_digit_draws_from_the_frame_code_distribution(temperature):
    """``FrameDigits.sample``: the (tempered) factorised distribution restricted to frame codes, exactly."""
    torch.manual_seed(2)
    m = Transformer(CFG).eval()
    h = torch.randn(1, CFG.dim)
    lp = m.logits(h)[0, :60]  # log p over the frame codes (before restricting)
    if temperature == 0:
        assert int(m.frame_digits.sample(h, 0.0)) == int(lp.argmax())
        return
    want = (lp / temperature).softmax(-1)
    n = 30000
    draws = m.frame_digits.sample(h.expand(n, -1), temperature, torch.Generator().manual_seed(0))
    freq = torch.bincount(draws, minlength=60).float() / n
    assert (freq - want).abs().max() < 4 * (want.max() / n) ** 0.5 + 1e-3


def test_generate_samples_frame_slots_by_digit_and_the_rest_from_the_vocabulary():
    from videoworld.models.sampling import Slot, generate

    torch.manual_seed(3)
    m = Transformer(CFG).eval()
    template = [Slot(lo=61, hi=73), Slot(lo=0, hi=60), Slot(forced=75), Slot(lo=0, hi=60)]
    g = torch.Generator().manual_seed(0)
    a = generate(m, [torch.tensor([61, 3, 75])], template, pad=76, generator=g)
    b = generate(m, [torch.tensor([61, 3, 75])], template, pad=76, use_cache=False,
                 generator=torch.Generator().manual_seed(0))
    assert torch.equal(a, b) and 61 <= int(a[0, 0]) < 73 and int(a[0, 2]) == 75
    assert all(0 <= int(a[0, k]) < 60 for k in (1, 3))


def test_code_slots_skip_the_frame_digits_and_sample_the_same():
    """A code or special slot of a digits model reads only the non-frame head over its own range: the same
    distribution as the whole vocabulary's there, so generation with and without the shortcut draws the same
    tokens."""
    from videoworld.models import sampling

    torch.manual_seed(2)
    m = Transformer(CFG).eval()
    h = torch.randn(3, CFG.dim)
    fast, full = sampling.slot_logits(m, h, None, 61, 73), m.logits(h)[:, 61:73]
    torch.testing.assert_close(fast.log_softmax(-1), full.log_softmax(-1))
    template = [sampling.Slot(None, 0, 60), sampling.Slot(None, 61, 73), sampling.Slot(75), sampling.Slot(None, 61, 73)]
    prompt = [torch.randint(0, 73, (6,)), torch.randint(0, 73, (4,))]
    fast_fn = sampling.slot_logits
    try:
        outs = []
        for fn in (fast_fn, lambda model, h, points, lo, hi: model.logits(h)[:, lo:hi]):
            sampling.slot_logits = fn
            g = torch.Generator().manual_seed(5)
            outs.append(sampling.generate(m, prompt, template, pad=77, temperature=1.0, generator=g))
    finally:
        sampling.slot_logits = fast_fn
    assert torch.equal(outs[0], outs[1]) and ((outs[0][:, 1] >= 61) & (outs[0][:, 1] < 73)).all()
