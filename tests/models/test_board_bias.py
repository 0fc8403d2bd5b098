"""Positions that know the board (``board_bias``): tokens name their point, the bias follows the board offset,
the KV cache and left padding give the full forward's logits, and a zero bias is the plain Llama."""

import pytest
import torch
from tests_support import cached_forward

from videoworld.data.sequences import state_vocab
from videoworld.models.sampling import left_pad
from videoworld.models.transformer import Transformer, TransformerConfig

N = 5
VOCAB = state_vocab(N * N)
CFG = TransformerConfig(vocab_size=VOCAB.size, block_size=96, n_layer=2, n_head=4, dim=32, hidden=64, board_bias=N)


def _model(seed: int, randomise: bool = True) -> Transformer:
    torch.manual_seed(seed)
    m = Transformer(CFG).eval()
    if randomise:
        with torch.no_grad():
            for layer in m.layers:
                layer.offset_bias.normal_(0, 1.0)
    return m


def test_tokens_name_their_points():
    m = _model(0, randomise=False)
    white = torch.full((1, N * N), 2).numpy()  # a white stone on every point
    cell_ids = torch.as_tensor(VOCAB.frames_to_tokens(white), dtype=torch.long)[0]
    moves = torch.as_tensor(VOCAB.codes_to_tokens(torch.arange(N * N + 1).numpy()), dtype=torch.long)
    specials = torch.tensor([VOCAB.special(s) for s in ("<pad>", "<im>", "</im>", "<act>", "</act>")])
    pts = m.token_points(torch.cat([cell_ids, moves, specials])[None])[0]
    assert pts[: N * N].tolist() == list(range(N * N))  # cell k names point k
    assert pts[N * N : 2 * N * N].tolist() == list(range(N * N))  # move k names point k
    assert pts[2 * N * N :].tolist() == [-1] * 6  # the pass and the specials name none


def test_a_zero_bias_is_the_plain_llama():
    biased = _model(1, randomise=False)
    plain = Transformer(TransformerConfig(**{**CFG.__dict__, "board_bias": 0})).eval()
    missing, unexpected = plain.load_state_dict(biased.state_dict(), strict=False)
    assert not missing and all("offset_bias" in k for k in unexpected)
    x = torch.randint(0, VOCAB.size, (2, 40))
    torch.testing.assert_close(biased(x), plain(x), rtol=1e-5, atol=1e-5)
    with torch.no_grad():
        biased.layers[0].offset_bias.normal_()
    assert not torch.allclose(biased(x), plain(x), atol=1e-3)  # the bias changes attention


@pytest.mark.parametrize("chunks", [[40], [1] * 12 + [28], [17, 1, 9, 13]])
def test_kv_cache_equals_full_forward_with_the_bias(chunks):
    m = _model(2)
    x = torch.randint(0, VOCAB.size, (3, sum(chunks)))
    torch.testing.assert_close(cached_forward(m, x, chunks), m(x), rtol=1e-4, atol=1e-4)


def test_left_padded_prompts_give_the_unpadded_logits_with_the_bias():
    m = _model(3)
    a, b = torch.randint(0, VOCAB.size, (20,)), torch.randint(0, VOCAB.size, (9,))
    toks, valid = left_pad([a, b], pad=VOCAB.special("<pad>"))
    with torch.no_grad():
        out = m(toks, key_valid=valid)
        torch.testing.assert_close(out[1, -9:], m(b[None])[0], rtol=1e-4, atol=1e-4)
        torch.testing.assert_close(out[0], m(a[None])[0], rtol=1e-4, atol=1e-4)


def test_the_bias_depends_on_the_offset_only():
    """Two cells at the same offset get the same bias wherever they sit on the board."""
    m = _model(4)
    pts = torch.tensor([[0, 6, 18, 24]])  # (0,0), (1,1), (3,3), (4,4): offsets (1,1) twice
    index = m.board_offsets(pts * 3, None, 0)
    assert index[0, 1, 0] == index[0, 3, 2] and index[0, 1, 0] != index[0, 2, 0]
    assert (index < (2 * N - 1) ** 2).all()  # every pair names a point: no "no bias" entry
    specials = torch.tensor([[0, VOCAB.special("<im>")]])
    assert m.board_offsets(specials, None, 0)[0, :, 1].tolist() == [(2 * N - 1) ** 2] * 2


def test_the_local_prior_weighs_near_points_by_their_distance():
    cfg = TransformerConfig(**{**CFG.__dict__, "local_bias": 2.0})
    m = Transformer(cfg).eval()
    cells = torch.as_tensor(VOCAB.frames_to_tokens(torch.zeros((1, N * N), dtype=torch.long).numpy()), dtype=torch.long)
    index = m.board_offsets(cells, None, 0)[0]  # (T, T): cell p's query against cell q's key
    rows, cols = torch.arange(N * N) // N, torch.arange(N * N) % N
    dist = ((rows[:, None] - rows[None]) ** 2 + (cols[:, None] - cols[None]) ** 2).float().sqrt()
    for h, slope in enumerate([2.0, 1.0, 0.5, 0.25]):  # halving per head: the first looks near, the last far
        torch.testing.assert_close(m.layers[1].offset_bias[h][index], -slope * dist)
    plain = Transformer(CFG)
    assert all(float(layer.offset_bias.detach().abs().max()) == 0.0 for layer in plain.layers)  # no prior: zeros


@pytest.mark.parametrize("values", [3, 9])
def test_frame_cells_name_their_points_and_latent_codes_none(values):
    """``board_moves=False`` (a ``cells`` frame vocabulary): frame tokens name their slot's point; the ids after the
    cells are latent codes, which name no point (the state layout's move ids there would); the cache still agrees."""
    from videoworld.data.sequences import cells_vocab

    vocab = cells_vocab({"grid_tokens": N * N, "frame_codebook": values, "code_codebook": 40}, N * N)
    cfg = TransformerConfig(**{**CFG.__dict__, "vocab_size": vocab.size, "board_moves": False, "cell_embed": N,
                               "local_bias": 1.0, "cell_values": values})
    torch.manual_seed(5)
    m = Transformer(cfg).eval()
    frame = torch.as_tensor(vocab.frames_to_tokens(torch.randint(0, values, (1, N * N)).numpy()), dtype=torch.long)[0]
    codes = torch.as_tensor(vocab.codes_to_tokens(torch.arange(40).numpy()), dtype=torch.long)
    pts = m.token_points(torch.cat([frame, codes])[None])[0]
    assert pts[: N * N].tolist() == list(range(N * N)) and pts[N * N :].tolist() == [-1] * 40
    assert float(m.cell_embed(codes[None]).detach().abs().max()) == 0.0  # no shared row for a latent code
    x = torch.cat([frame, codes[:5], frame])[None].repeat(2, 1)
    torch.testing.assert_close(cached_forward(m, x, [30, 1, 24]), m(x), rtol=1e-4, atol=1e-4)
    with pytest.raises(ValueError, match="point_head"):
        Transformer(TransformerConfig(**{**cfg.__dict__, "point_head": N}))
