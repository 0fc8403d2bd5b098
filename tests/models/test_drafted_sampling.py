"""Drafted slots (speculative sampling with a one-token draft): greedy decoding gives the tokens of one-by-one
decoding whatever the drafts, the KV cache rolled back at a rejected draft included; each drafted slot's token is
distributed as plain sampling draws it."""

import pytest
import torch

from videoworld.data.sequences import cells_vocab
from videoworld.models.sampling import Slot, accept_drafts, generate
from videoworld.models.transformer import Transformer, TransformerConfig

N = 5
VOCAB = cells_vocab({"grid_tokens": N * N, "frame_codebook": 9, "code_codebook": 30}, N * N)


def _model(seed: int, **kw) -> Transformer:
    torch.manual_seed(seed)
    cfg = TransformerConfig(vocab_size=VOCAB.size, block_size=160, n_layer=2, n_head=4, dim=32, hidden=64, **kw)
    return Transformer(cfg).eval()


def _template(drafts):
    codes = [Slot(lo=VOCAB.code_range[0], hi=VOCAB.code_range[1] - 1)] * 3
    frame = [Slot(lo=lo, hi=hi, draft=d) for (lo, hi), d in zip(map(VOCAB.frame_slot_range, range(N * N)), drafts)]
    return codes + [Slot(forced=VOCAB.special("</act>")), Slot(forced=VOCAB.special("<im>"))] + frame + \
        [Slot(forced=VOCAB.special("</im>"))]


@pytest.mark.parametrize("kw", [{}, {"board_bias": N, "board_moves": False, "cell_values": 9, "local_bias": 1.0}])
@pytest.mark.parametrize("seed", [0, 1, 2])
def test_greedy_drafted_decoding_gives_the_one_by_one_tokens(kw, seed):
    m = _model(seed, **kw)
    g = torch.Generator().manual_seed(seed)
    frame = torch.randint(0, 9, (1, N * N), generator=g).numpy()
    prompt = torch.cat([torch.tensor([VOCAB.special("<im>")]), torch.as_tensor(VOCAB.frames_to_tokens(frame)[0]),
                        torch.tensor([VOCAB.special("</im>"), VOCAB.special("<act>")])])
    plain = generate(m, [prompt], _template([None] * N * N), VOCAB.special("<pad>"), temperature=0)
    copies = VOCAB.frames_to_tokens(frame)[0].tolist()  # the previous frame proposed: most drafts rejected here
    drafted = generate(m, [prompt], _template(copies), VOCAB.special("<pad>"), temperature=0)
    assert torch.equal(drafted, plain)
    exact = plain[0, 5:-1].tolist()  # the model's own greedy frame proposed: every draft kept
    assert torch.equal(generate(m, [prompt], _template(exact), VOCAB.special("<pad>"), temperature=0), plain)
    half = exact[:12] + copies[12:]  # kept, then rejected, then kept again after the cache is rolled back
    assert torch.equal(generate(m, [prompt], _template(half), VOCAB.special("<pad>"), temperature=0), plain)


def test_a_drafted_slot_draws_its_token_from_the_models_distribution():
    """P(token) = p(draft) for the draft, and (1 - p(draft)) * p(x) / (1 - p(draft)) = p(x) for every other x."""
    logits = torch.tensor([[1.0, 0.2, -0.5, 2.0, float("-inf")]])
    p = logits.softmax(-1)[0]
    g = torch.Generator().manual_seed(0)
    counts = torch.zeros(5)
    draws = 20_000
    for _ in range(draws):
        kept, tok = accept_drafts(logits, torch.tensor([0]), 1.0, generator=g)
        counts[0 if tok is None else tok] += 1
    torch.testing.assert_close(counts / draws, p, atol=0.012, rtol=0)
    assert counts[4] == 0  # a disallowed id is never drawn
    kept, tok = accept_drafts(torch.tensor([[0.0, 3.0], [5.0, 0.0]]), torch.tensor([1, 1]), 0.0)
    assert (kept, tok) == (1, 0)  # greedy: the first draft is the argmax, the second is replaced by it


def test_inverse_cdf_draws_match_the_probabilities_and_never_a_token_without_mass():
    """``draw``, the sampler's categorical: frequencies within 4 standard errors of the probabilities, and a
    token of probability 0 is never drawn, at either end of the uniforms' range or in the middle."""
    from videoworld.models.sampling import draw

    p = torch.tensor([0.0, 0.5, 0.0, 0.2, 0.3, 0.0])
    n = 40_000
    got = draw(p.expand(n, -1), torch.rand(n, generator=torch.Generator().manual_seed(0)))
    freq = torch.bincount(got, minlength=6).float() / n
    assert (freq[p == 0] == 0).all()
    assert ((freq - p).abs() <= 4 * (p * (1 - p) / n).sqrt() + 1e-9).all()
    edges = draw(p.expand(4, -1), torch.tensor([0.0, 0.49, 0.5, 1.0 - 2.0 ** -24]))
    assert edges.tolist() == [1, 1, 3, 4]
    unnormalised = draw(torch.tensor([[0.0, 3.0, 1.0]]), torch.tensor([0.74]))
    assert unnormalised.tolist() == [1]


LEVELS = (4, 3, 5)  # frame codes by digit: 60 codes, then 1 "some frame code", 12 latent codes, specials


def _digits_model(seed: int) -> Transformer:
    torch.manual_seed(seed)
    cfg = TransformerConfig(vocab_size=60 + 1 + 12 + 5, block_size=64, n_layer=2, n_head=4, dim=32, hidden=64,
                            frame_levels=LEVELS)
    return Transformer(cfg).eval()


@pytest.mark.parametrize("seed", [0, 1])
def test_greedy_drafted_frame_codes_by_digit_give_the_one_by_one_tokens(seed):
    m = _digits_model(seed)
    g = torch.Generator().manual_seed(seed)
    frame = torch.randint(0, 60, (8,), generator=g).tolist()
    prompt = torch.tensor([76] + frame + [77, 75])
    codes, end = [Slot(lo=61, hi=73)] * 2 + [Slot(forced=74), Slot(forced=76)], [Slot(forced=77)]

    def run(drafts):
        template = codes + [Slot(lo=0, hi=60, draft=d) for d in drafts] + end
        return generate(m, [prompt], template, pad=73, temperature=0)

    plain = run([None] * 8)
    assert torch.equal(run(frame), plain)  # the copies proposed: most rejected
    exact = plain[0, 4:-1].tolist()
    assert torch.equal(run(exact), plain)  # every draft kept
    assert torch.equal(run(exact[:4] + frame[4:]), plain)  # kept, rejected, the cache rolled back, kept


def test_a_drafted_frame_code_by_digit_is_drawn_from_the_factorised_distribution(temperature=0.7):
    """The draft kept with the product of its digits' probabilities, else a code drawn from the rest: every code's
    frequency is its (tempered) probability over the frame codes, as ``FrameDigits.sample`` draws it."""
    from videoworld.models.sampling import accept_digit_drafts

    m = _digits_model(3)
    h = torch.randn(1, 32) * 3
    want = (m.logits(h)[0, :60] / temperature).softmax(-1)
    draft = int(want.argmax())  # the likeliest code, so both branches are taken often
    g, counts, n = torch.Generator().manual_seed(0), torch.zeros(60), 5_000
    for _ in range(n):
        kept, tok = accept_digit_drafts(m.frame_digits, h, torch.tensor([draft]), temperature, g)
        counts[draft if tok is None else tok] += 1
    assert ((counts / n - want).abs() <= 4 * (want * (1 - want) / n).sqrt() + 2e-3).all()
    kept, tok = accept_digit_drafts(m.frame_digits, h.expand(2, -1), torch.tensor([draft, (draft + 1) % 60]), 0.0)
    assert (kept, tok) == (1, draft)  # greedy: the argmax kept, the next slot's other draft replaced by it
