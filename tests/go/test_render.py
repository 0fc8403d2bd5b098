import numpy as np
import pytest
import torch

from videoworld.go.render import BACKGROUND, GRID, intersection_colours, layout, render_boards, render_boards_torch


def _board():
    b = np.zeros((9, 9), dtype=np.int8)
    b[0, 0], b[4, 4], b[8, 8], b[2, 6] = 1, 2, 1, 2
    return b


def test_geometry_at_256_matches_the_authors_style():
    pos, label, bg = layout(9, 256)
    assert pos[0] == 12 and pos[-1] == 244 and np.all(np.diff(pos) == 29)
    # stones about 27 px wide: count the disk's pixels along its middle row
    r, c = 4, 4
    row = label[pos[r]]
    assert (row == r * 9 + c).sum() == 27


def test_pixels_stone_colours_at_centres_grid_elsewhere():
    b = _board()
    img = render_boards(b, 256)
    assert img.shape == (256, 256, 3) and img.dtype == np.uint8
    pos, _, _ = layout(9, 256)
    for r in range(9):
        for c in range(9):
            px = tuple(img[pos[r], pos[c]])
            want = {0: GRID, 1: (0, 0, 0), 2: (255, 255, 255)}[int(b[r, c])]
            assert px == want, (r, c)
    # a grid line between two empty points; background in the middle of an empty cell
    assert tuple(img[pos[1], (pos[3] + pos[4]) // 2 + 1]) == GRID
    assert tuple(img[(pos[5] + pos[6]) // 2, (pos[5] + pos[6]) // 2 + 1]) == BACKGROUND
    assert tuple(img[2, 2]) == BACKGROUND  # the margin
    # no antialiasing: only the four palette colours appear
    colours = {tuple(x) for x in img.reshape(-1, 3)}
    assert colours <= {BACKGROUND, GRID, (255, 255, 255)}


@pytest.mark.parametrize("size", [64, 128, 256])
def test_board_read_back_exactly_at_every_size(size):
    rng = np.random.default_rng(size)
    boards = rng.integers(0, 3, size=(16, 9, 9)).astype(np.int8)
    frames = render_boards(boards, size)
    assert frames.shape == (16, size, size, 3)
    assert (intersection_colours(frames) == boards).all()


def test_deterministic_and_torch_identical():
    rng = np.random.default_rng(0)
    boards = rng.integers(0, 3, size=(5, 9, 9))
    a, b = render_boards(boards, 128), render_boards(boards, 128)
    assert np.array_equal(a, b)
    t = render_boards_torch(torch.from_numpy(boards), 128)
    assert t.dtype == torch.uint8 and np.array_equal(t.numpy(), a)


def test_other_board_sizes_render():
    b = np.zeros((19, 19), dtype=np.int8)
    b[3, 3] = 1
    img = render_boards(b, 256)
    assert (intersection_colours(img, 19) == b).all()


def test_bad_shape_is_an_error():
    with pytest.raises(ValueError):
        render_boards(np.zeros((2, 9, 8)))


@pytest.mark.gpu
def test_torch_renderer_on_cuda_gives_the_same_pixels():
    rng = np.random.default_rng(1)
    boards = rng.integers(0, 3, size=(8, 9, 9))
    t = render_boards_torch(torch.from_numpy(boards).cuda(), 256)
    assert t.is_cuda and np.array_equal(t.cpu().numpy(), render_boards(boards, 256))


@pytest.mark.parametrize("size", [32, 64, 256])
def test_pixel_reader_finds_the_new_stone(size):
    from videoworld.go.reader import move_from_pixels

    rng = np.random.default_rng(size)
    for _ in range(5):
        board = np.where(rng.random((9, 9)) < 0.3, rng.integers(1, 3, (9, 9)), 0).astype(np.int8)
        empty = np.flatnonzero(board.ravel() == 0)
        p = int(rng.choice(empty))
        after = board.copy()
        after.flat[p] = 1 + int(rng.integers(0, 2))
        f0, f1 = render_boards(board[None], size)[0], render_boards(after[None], size)[0]
        assert move_from_pixels(f0, f1) == p
        assert move_from_pixels(f0, f0) is None


def test_large_calls_and_a_given_buffer_give_the_same_pixels_as_small_calls():
    """render_boards paints in chunks: one call of many boards (not a multiple of the chunk) equals one
    call per board, and ``out=`` fills the caller's buffer with the same pixels."""
    from videoworld.go.render import RENDER_CHUNK

    rng = np.random.default_rng(0)
    boards = rng.integers(0, 3, size=(2 * RENDER_CHUNK + 5, 9, 9)).astype(np.int8)
    one = np.stack([render_boards(b, 64) for b in boards])
    assert np.array_equal(render_boards(boards, 64), one)
    buf = np.zeros((len(boards), 64, 64, 3), np.uint8)
    assert render_boards(boards, 64, out=buf) is buf and np.array_equal(buf, one)
    with pytest.raises(ValueError, match="C-contiguous uint8"):
        render_boards(boards, 64, out=np.zeros((len(boards), 64, 64, 3), np.float32))
