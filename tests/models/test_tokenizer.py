import pytest
import torch

from videoworld.models.tokenizer import FrameTokenizer, TokenizerConfig


@pytest.mark.parametrize("size,grid", [(64, 4), (128, 4), (64, 8)])
def test_shapes_and_token_round_trip(size, grid):
    torch.manual_seed(size + grid)
    cfg = TokenizerConfig(image_size=size, grid=grid, width=8, channel_mult=(1, 2))
    tok = FrameTokenizer(cfg)
    x = torch.rand(2, 3, size, size) * 2 - 1
    recon, tokens, loss = tok(x)
    assert recon.shape == x.shape and tokens.shape == (2, grid * grid) and loss.ndim == 0
    assert tokens.max() < tok.vocab_size
    # the tokens name exactly the quantized codes, and decoding them gives the forward pass's frames
    codes, _ = tok.encode(x)
    assert torch.allclose(tok.fsq.indices_to_codes(tokens).view(codes.shape), codes, atol=1e-6)
    assert torch.allclose(tok.decode(tokens), recon, atol=1e-4)


def test_bad_grid_is_an_error():
    with pytest.raises(ValueError):
        FrameTokenizer(TokenizerConfig(image_size=60, grid=4))


def test_overfits_a_few_board_frames():
    from videoworld.data.clips import frames_to_tensor
    from videoworld.go.render import render_boards

    torch.manual_seed(0)
    boards = torch.randint(0, 3, (4, 9, 9)).numpy()
    x = frames_to_tensor(render_boards(boards, 64))
    tok = FrameTokenizer(TokenizerConfig(image_size=64, grid=4, width=16, channel_mult=(1, 2, 2)))
    opt = torch.optim.AdamW(tok.parameters(), lr=2e-3)
    first = None
    for _ in range(60):
        _, _, loss = tok(x)
        opt.zero_grad()
        loss.backward()
        opt.step()
        first = first if first is not None else loss.item()
    assert loss.item() < 0.5 * first
