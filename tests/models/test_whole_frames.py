"""Frames read whole (``whole_frames``): a frame's tokens see each other, everything else stays causal; frame-aligned
KV-cache chunks and left padding give the full forward's logits."""

import pytest
import torch
from tests_support import cached_forward, point_head_model, state_window

from videoworld.data.sequences import state_vocab
from videoworld.models.sampling import left_pad
from videoworld.models.transformer import Transformer, TransformerConfig

N = 4
VOCAB = state_vocab(N * N)
CFG = TransformerConfig(vocab_size=VOCAB.size, block_size=96, n_layer=2, n_head=4, dim=32, hidden=64,
                        board_bias=N, point_head=N, whole_frames=True, frame_ids=VOCAB.frame_range[1])
FRAME = N * N + 2  # <im> cells </im>


def _model(seed: int) -> Transformer:
    return point_head_model(CFG, seed)


def _window(seed: int, steps: int = 2) -> torch.Tensor:
    return state_window(N, seed, steps)


def test_a_frame_is_read_whole_and_nothing_sees_the_future_outside_it():
    m = _model(0)
    x = _window(1)[None]
    y = x.clone()
    y[0, FRAME - 2] = (N * N - 1) * 3 + (int(x[0, FRAME - 2]) % 3 + 1) % 3  # the first frame's last cell
    with torch.no_grad():
        hx, hy = m.hidden(x), m.hidden(y)
    assert not torch.allclose(hx[0, 1], hy[0, 1], atol=1e-4)  # the frame's first cell sees its last one
    assert torch.allclose(hx[0, 0], hy[0, 0], atol=1e-6)  # <im> before the frame does not
    z = x.clone()
    second = FRAME + 3  # the second frame starts after <act> move </act>
    z[0, second + 1] = int(x[0, second + 1]) // 3 * 3 + (int(x[0, second + 1]) % 3 + 1) % 3
    with torch.no_grad():
        hz = m.hidden(z)
    torch.testing.assert_close(hz[0, : second + 1], hx[0, : second + 1])  # the move's query never sees the next board


@pytest.mark.parametrize("chunks", [[60], [1, 16, 1, 1, 1, 1, 1, 16, 1, 3, 17, 1], [FRAME + 3, 39]])
def test_frame_aligned_kv_cache_chunks_equal_the_full_forward(chunks):
    m = _model(2)
    x = torch.stack([_window(3), _window(4)])
    assert x.shape[1] == sum(chunks) == 3 * FRAME + 6
    torch.testing.assert_close(cached_forward(m, x, chunks), m(x), rtol=1e-4, atol=1e-4)


def test_left_padded_prompts_give_the_unpadded_logits():
    m = _model(5)
    a, b = _window(6), _window(7, steps=1)
    toks, valid = left_pad([a, b], pad=VOCAB.special("<pad>"))
    with torch.no_grad():
        out = m(toks, key_valid=valid)
        torch.testing.assert_close(out[1, -len(b) :], m(b[None])[0], rtol=1e-4, atol=1e-4)
        torch.testing.assert_close(out[0], m(a[None])[0], rtol=1e-4, atol=1e-4)


def test_sampling_from_left_padded_prompts_with_and_without_the_cache():
    from videoworld.models.sampling import Slot, generate

    m = _model(8)
    act, lo, hi = VOCAB.special("<act>"), *VOCAB.code_range
    prompts = [torch.cat([_window(9, steps=1)[:FRAME], torch.tensor([act])]),
               torch.cat([_window(10, steps=2)[: 2 * FRAME + 3], torch.tensor([act])])]
    template = [Slot(lo=lo, hi=hi - 1), Slot(forced=VOCAB.special("</act>")), Slot(forced=VOCAB.special("<im>")),
                Slot(lo=0, hi=3)]
    kw = dict(pad=VOCAB.special("<pad>"), temperature=0)
    assert torch.equal(generate(m, prompts, template, use_cache=True, **kw),
                       generate(m, prompts, template, use_cache=False, **kw))
