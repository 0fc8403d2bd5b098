"""Cells that share what they hold (``cell_embed``): one row per cell value and one per point, added to each
state token's own row; a cell and the move at its point share the point's row; other tokens are unchanged;
the KV cache gives the full forward's numbers."""

import pytest
import torch
from tests_support import cached_forward, state_window

from videoworld.data.sequences import state_vocab
from videoworld.models.board_tokens import state_ids
from videoworld.models.transformer import Transformer, TransformerConfig

N = 5
VOCAB = state_vocab(N * N)
CFG = TransformerConfig(vocab_size=VOCAB.size, block_size=128, n_layer=2, n_head=4, dim=32, hidden=64,
                        board_bias=N, point_head=N, cell_embed=N)


def _model(seed: int) -> Transformer:
    torch.manual_seed(seed)
    m = Transformer(CFG).eval()
    with torch.no_grad():
        m.point_head.q.weight.normal_(0, 0.2)
    return m


def test_rows_are_shared_by_value_and_by_point():
    m = _model(0)
    with torch.no_grad():
        m.embed_tokens.weight.zero_()  # only the shared rows left
        cells = torch.arange(3 * N * N).view(N * N, 3)  # (point, value) -> token
        e = m.embed(cells[None])[0]  # (N^2, 3, dim)
        base = state_ids(N)[0]
        moves = m.embed(torch.arange(base, base + N * N)[None])[0]  # (N^2, dim)
        rest = m.embed(torch.tensor([[base + N * N, VOCAB.special("<act>"), VOCAB.special("<im>")]]))[0]
    # what a cell holds means the same at every point: the value rows' difference does not depend on the point
    diff = e[:, 1] - e[:, 0]
    torch.testing.assert_close(diff, diff[:1].expand_as(diff))
    # the move at a point shares the cell's point row
    torch.testing.assert_close(moves - m.cell_embed.value.weight[3], e[:, 0] - m.cell_embed.value.weight[0])
    assert (rest == 0).all()  # the pass and the specials name no point: their own rows only (zeroed here)


def test_a_model_without_the_shared_rows_is_the_same_model_less_them():
    m = _model(1)
    plain = Transformer(TransformerConfig(**{**CFG.__dict__, "cell_embed": 0})).eval()
    missing, unexpected = plain.load_state_dict(m.state_dict(), strict=False)
    assert not missing and all(k.startswith("cell_embed.") for k in unexpected)
    x = state_window(N, 2)[None]
    with torch.no_grad():
        assert not torch.allclose(m(x), plain(x))
        m.cell_embed.value.weight.zero_()
        m.cell_embed.point.weight.zero_()
        torch.testing.assert_close(m(x), plain(x), rtol=1e-5, atol=1e-5)


@pytest.mark.parametrize("chunks", [[87], [1] * 30 + [57], [27, 1, 1, 30, 28]])
def test_kv_cache_equals_full_forward_with_the_shared_rows(chunks):
    m = _model(3)
    x = torch.stack([state_window(N, 4), state_window(N, 5)])
    assert x.shape[1] == sum(chunks)
    with torch.no_grad():
        torch.testing.assert_close(cached_forward(m, x, chunks), m(x), rtol=1e-4, atol=1e-4)


def test_the_state_layout_is_required():
    with pytest.raises(ValueError, match="cell_embed"):
        Transformer(TransformerConfig(vocab_size=64, cell_embed=3, frame_levels=(4, 4)))
