import numpy as np
import torch

from videoworld.data.clips import GoClipDataset, tensor_to_frames
from videoworld.data.store import GameStore
from videoworld.go.render import intersection_colours


def test_clip_shapes_and_padding(tiny_store):
    store = GameStore(tiny_store)
    ds = GoClipDataset(store, horizon=5, size=64)
    assert len(ds) == sum(store.num_moves(i) for i in range(len(store)))
    item = ds[0]
    assert item["frames"].shape == (6, 3, 64, 64) and item["frames"].dtype == torch.float32
    assert item["frames"].min() >= -1 and item["frames"].max() <= 1
    assert item["boards"].shape == (6, 9, 9)
    # the last position of a game: the clip repeats the final board, moves past the end are -1
    last = max(i for i in range(len(ds)) if ds.index[i][0] == 0)
    it = ds[last]
    assert (it["boards"][1] == it["boards"][5]).all() and (it["moves"][1:] == -1).all()
    # the frames show the boards
    back = intersection_colours(tensor_to_frames(it["frames"]))
    assert np.array_equal(back, it["boards"].numpy())


def test_move_labels_connect_consecutive_boards(tiny_store):
    ds = GoClipDataset(tiny_store, horizon=2, size=64, render=False)
    for i in range(0, len(ds), 7):
        it = ds[i]
        m = int(it["moves"][0])
        if 0 <= m < 81:
            r, c = divmod(m, 9)
            assert it["boards"][0][r, c] == 0 and it["boards"][1][r, c] == it["colour"]


def test_colour_filter(tiny_store):
    ds = GoClipDataset(tiny_store, colour="white", render=False)
    assert len(ds) > 0 and all(ds[i]["colour"] == 2 for i in range(len(ds)))


def test_mover_perspective_draws_each_clip_with_its_first_mover_white(tiny_store):
    import pytest

    from videoworld.data.clips import ldm_clip_frames, swap_colours
    from videoworld.errors import BadValue

    played = GoClipDataset(tiny_store, horizon=3, size=36)
    mover = GoClipDataset(tiny_store, horizon=3, size=36, perspective="mover")
    seen = set()
    for i in range(0, len(played), 5):
        a, b = played[i], mover[i]
        assert torch.equal(a["moves"], b["moves"]) and a["colour"] == b["colour"]  # the moves stay as played
        swap = a["colour"] == 1
        assert b["swapped"] is swap and a["swapped"] is False
        want = swap_colours(a["boards"].numpy()) if swap else a["boards"].numpy()
        assert np.array_equal(b["boards"].numpy(), want)  # the boards are what the frames show
        assert np.array_equal(intersection_colours(tensor_to_frames(b["frames"])), want)
        m = int(b["moves"][0])
        if 0 <= m < 81:  # the first move is a white stone
            assert b["boards"][1].reshape(-1)[m] == 2
        seen.add(swap)
        # the same frames from the clip's boards as played and its first mover
        frames, steps = ldm_clip_frames(a["boards"].numpy(), np.arange(4)[None], [a["colour"]], "mover", 36)
        assert torch.equal(frames[steps[0]], b["frames"])
    assert seen == {True, False}
    with pytest.raises(BadValue, match="perspective"):
        GoClipDataset(tiny_store, perspective="sideways")
