"""Train as you play: a training window's prompt is, token for token, the prompt a player builds at the
same position from the frames it has seen (no code in the context may describe a frame not yet played)."""

from dataclasses import replace

import numpy as np
import pytest
import torch

from videoworld.agent.players import history_states, play_context, to_move
from videoworld.data.sequences import SequenceDataset, Vocab, encode_prompt, window_perspective
from videoworld.data.store import GameStore
from videoworld.data.tokens import TokenStore, tokenize
from videoworld.errors import BadValue
from videoworld.models.ldm import LDMConfig
from videoworld.models.tokenizer import FrameTokenizer, TokenizerConfig


class _FrameSums(torch.nn.Module):
    """An LDM stand-in whose code h is the pixel sum of the clip's frame h + 1: codes show which frames a clip holds."""

    def __init__(self, horizon=3, image_size=16, perspective="played"):
        super().__init__()
        self.cfg = LDMConfig(image_size=image_size, horizon=horizon, perspective=perspective)

    codebook_size = 997

    def encode(self, clip):  # (B, H+1, 3, S, S) -> (B, H)
        return (clip[:, 1:].float().sum((2, 3, 4)) * 1000).round().long() % self.codebook_size


@pytest.fixture(scope="module")
def tokens(tmp_path_factory):
    from tests_support import random_store

    tmp = tmp_path_factory.mktemp("play")
    store = random_store(tmp / "games")
    torch.manual_seed(0)
    tok = FrameTokenizer(TokenizerConfig(image_size=16, grid=4, width=8, channel_mult=(1, 2))).eval()
    ldm = _FrameSums()  # codes that tell frames apart, so a code that saw the future shows
    tokenize(tok, ldm, store, tmp / "tokens", batch_size=16, progress=False, colours="both")
    return TokenStore(tmp / "tokens"), GameStore(store), tok, ldm


@pytest.mark.parametrize("layout", ["videoworld", "codes-only", "video", "state", "state-relative", "videoworld-relative",
                                    "video-relative"])
@pytest.mark.parametrize("context", [1, 3, 6])
def test_training_window_starts_with_the_play_prompt(tokens, layout, context):
    """What this relies on: the tokenizer's and the LDM's outputs for one frame agree across batch sizes and
    batch positions far below FSQ's rounding margin, so the same frame gets the same code whether tokenized
    with its game or alone at play time (it held on AVX2 and AMX CPUs alike); a code differing here on some
    CPU means a value sat on a level boundary, not a train/play mismatch of inputs."""
    ts, store, tok, ldm = tokens
    vocab = Vocab.build(tok.vocab_size, ldm.codebook_size)
    if layout.startswith("state"):  # the boards as black / white, or as the side to move sees them
        from videoworld.data.sequences import state_vocab

        layout, vocab = "state", state_vocab(81, relative=layout == "state-relative")
    elif layout.endswith("-relative"):  # each window drawn from its first side to move (the swapped twin)
        layout, vocab = layout.split("-")[0], replace(vocab, relative=True)
    ds = SequenceDataset(ts, layout, vocab, context=context)
    swaps = 0
    checked = differ = 0
    for i in range(0, len(ds), 7):
        g, t = (int(x) for x in ds.index[i])
        if layout in ("video", "state") and t + context > ts.num_moves(g):
            continue  # forward windows of these layouts: the prompt is the window's first step
        item = ds[i]
        window = torch.cat([item["tokens"], item["targets"][-1:]]).numpy()
        rec = store[g]
        board = rec.board_at(t)
        states, moves, colours = history_states(board), [p for _, p in board.history], to_move(board, board.to_play)
        if layout in ("video", "state"):  # forward windows start at move t: their prompt is x_t alone
            states, moves, colours = states[-1:], [], colours[-1:]
        side = window_perspective(colours, len(colours) - min(context, len(colours))) if vocab.relative else 1
        swaps += side == 2
        frames, codes = play_context(layout, context, tok, None if layout in ("video", "state") else ldm,
                                     states, moves, 81, perspective=1 if layout == "state" else side)
        prompt = encode_prompt(vocab, layout, context, frames, codes, colours)
        assert np.array_equal(window[: len(prompt)], prompt), (layout, context, g, t)
        checked += 1
        if layout == "videoworld" and context > 1 and t > 0:  # the old windows: codes from the true future
            s = max(0, t - context + 1)
            a = ts.game(g)
            leaky = encode_prompt(vocab, layout, context, a["frame_tokens"][s : t + 1], a["codes"][s:t])
            differ += not np.array_equal(leaky, prompt)
    assert checked >= 10
    assert (swaps > 0) == vocab.relative  # relative windows drawn from white's side were among those checked
    if layout == "videoworld" and context > 1:
        assert differ >= checked // 2  # this test would catch codes that saw frames not yet played


@pytest.mark.parametrize("relative", [False, True])
def test_an_ldm_drawing_clips_from_the_movers_side_trains_as_it_plays(tmp_path, relative):
    """An LDM of perspective "mover" (each clip drawn with its first mover white): the windows' codes are the
    codes a player computes from the boards it has seen and the sides to move, in both colourings of the frames,
    and they differ from a played-perspective LDM's codes exactly where black moves first."""
    from tests_support import random_store

    store = GameStore(random_store(tmp_path / "g"))
    torch.manual_seed(0)
    tok = FrameTokenizer(TokenizerConfig(image_size=16, grid=4, width=8, channel_mult=(1, 2))).eval()
    ldm = _FrameSums(perspective="mover")
    tokenize(tok, ldm, store.folder, tmp_path / "mover", batch_size=16, progress=False, colours="both")
    tokenize(tok, _FrameSums(), store.folder, tmp_path / "played", batch_size=16, progress=False)
    ts, base = TokenStore(tmp_path / "mover"), TokenStore(tmp_path / "played")
    a, b, w = ts.game(0), base.game(0), ts.swapped().game(0)
    black = np.asarray(a["colours"]) == 1
    assert np.array_equal(a["codes"], w["codes"])  # the LDM's drawing, whatever colours the frames are in
    assert (a["codes"][black] != b["codes"][black]).any(axis=1).all()
    assert np.array_equal(a["codes"][~black], b["codes"][~black])
    vocab = replace(Vocab.build(tok.vocab_size, ldm.codebook_size), relative=relative)
    ds = SequenceDataset(ts, "videoworld", vocab, context=3)
    checked = 0
    for i in range(0, len(ds), 5):
        g, t = (int(x) for x in ds.index[i])
        item = ds[i]
        window = torch.cat([item["tokens"], item["targets"][-1:]]).numpy()
        board = store[g].board_at(t)
        states, sides = history_states(board), to_move(board, board.to_play)
        side = window_perspective(sides, len(sides) - min(3, len(sides))) if relative else 1
        frames, codes = play_context("videoworld", 3, tok, ldm, states, [p for _, p in board.history], 81,
                                     perspective=side, sides=sides)
        prompt = encode_prompt(vocab, "videoworld", 3, frames, codes, sides)
        assert np.array_equal(window[: len(prompt)], prompt), (g, t)
        checked += 1
    assert checked >= 10
    with pytest.raises(BadValue, match="side to move"):
        play_context("videoworld", 3, tok, ldm, states, [p for _, p in board.history], 81)


def test_a_mover_ldms_swapped_twin_takes_the_played_codes(tmp_path):
    """With a mover-perspective LDM the twin's codes come from the played folder (no LDM run) and equal what the LDM
    gives the swapped frames; a folder whose LDM draws clips as played, or of other games, lends none."""
    from tests_support import random_store

    store = GameStore(random_store(tmp_path / "g"))
    torch.manual_seed(0)
    tok = FrameTokenizer(TokenizerConfig(image_size=16, grid=4, width=8, channel_mult=(1, 2))).eval()
    ldm = _FrameSums(perspective="mover")
    tokenize(tok, ldm, store.folder, tmp_path / "both", batch_size=16, progress=False, colours="both",
             context_depth=2)
    tokenize(tok, ldm, store.folder, tmp_path / "run", batch_size=16, progress=False, colours="swapped",
             context_depth=2)  # the twin by the LDM itself
    twin, ran = TokenStore(tmp_path / "both").swapped(), TokenStore(tmp_path / "run")
    assert twin.meta["codes_from"] == str(tmp_path / "both") and twin.meta["ldm_perspective"] == "mover"
    for g in range(len(ran)):
        a, b = twin.game(g), ran.game(g)
        for k in ("frame_tokens", "codes", "context_codes", "boards", "moves", "colours"):
            assert np.array_equal(a[k], b[k]), (g, k)
    tokenize(tok, _FrameSums(), store.folder, tmp_path / "played", batch_size=16, progress=False, context_depth=2)
    with pytest.raises(BadValue, match="perspective 'mover'"):
        tokenize(tok, None, store.folder, tmp_path / "x", progress=False, colours="swapped", context_depth=2,
                 codes_from=tmp_path / "played")
    with pytest.raises(BadValue, match="context_depth"):
        tokenize(tok, None, store.folder, tmp_path / "y", progress=False, colours="swapped", codes_from=tmp_path / "both")
    other = GameStore(random_store(tmp_path / "g2", seed=5))
    with pytest.raises(BadValue, match="other games"):
        tokenize(tok, None, other.folder, tmp_path / "z", progress=False, colours="swapped", context_depth=2,
                 codes_from=tmp_path / "both")


def test_frames_by_another_tokenizer_take_the_codes_of_the_same_colours(tmp_path):
    """Codes come from the LDM, not the frame tokenizer: tokens by a second tokenizer borrowing a folder's codes equal,
    array for array, the tokens that tokenizer and the LDM make; a folder without codes, or with an LDM given, lends
    none."""
    from tests_support import random_store

    store = GameStore(random_store(tmp_path / "g"))
    torch.manual_seed(0)
    first = FrameTokenizer(TokenizerConfig(image_size=16, grid=4, width=8, channel_mult=(1, 2))).eval()
    second = FrameTokenizer(TokenizerConfig(image_size=16, grid=2, width=8, channel_mult=(1, 2, 2))).eval()
    kw = dict(batch_size=16, progress=False, context_depth=2)
    tokenize(first, _FrameSums(), store.folder, tmp_path / "lender", **kw)
    tokenize(second, None, store.folder, tmp_path / "borrowed", codes_from=tmp_path / "lender", **kw)
    tokenize(second, _FrameSums(), store.folder, tmp_path / "direct", **kw)
    borrowed, direct = TokenStore(tmp_path / "borrowed"), TokenStore(tmp_path / "direct")
    assert borrowed.meta["grid_tokens"] == 4 and borrowed.meta["codes_from"] == str(tmp_path / "lender")
    for g in range(len(direct)):
        a, b = borrowed.game(g), direct.game(g)
        for k in ("frame_tokens", "codes", "context_codes", "boards", "moves", "colours"):
            assert np.array_equal(a[k], b[k]), (g, k)
    tokenize(first, None, store.folder, tmp_path / "frames-only", **kw)
    with pytest.raises(BadValue, match="no codes"):
        tokenize(second, None, store.folder, tmp_path / "x", codes_from=tmp_path / "frames-only", **kw)
    with pytest.raises(BadValue, match="without an LDM"):
        tokenize(second, _FrameSums(), store.folder, tmp_path / "y", codes_from=tmp_path / "lender", **kw)


def test_context_codes_never_see_past_the_current_frame(tmp_path):
    from tests_support import random_store

    from videoworld.data.clips import frames_to_tensor
    from videoworld.data.tokens import _context_codes
    from videoworld.go.render import render_boards

    rec = GameStore(random_store(tmp_path / "g"))[0]
    boards = rec.replay()
    ldm = _FrameSums()
    cc = _context_codes(ldm, boards, np.array([c for c, _ in rec.moves]), 8, "cpu")  # (n, H-1, H)
    sums = (frames_to_tensor(render_boards(boards, 16)).float().sum((1, 2, 3)) * 1000).round().long() % 997
    for t in range(len(boards) - 1):
        for d in range(1, 3):
            if t - d < 0:
                assert (cc[t, d - 1] == -1).all()
                continue
            want = [sums[min(t - d + h + 1, t)] for h in range(3)]  # frames after x_t: x_t again
            assert cc[t, d - 1].tolist() == [int(w) for w in want], (t, d)


def test_the_leaky_ablation_is_the_forward_window(tokens):
    """``context_codes="future"`` (an ablation only) is the earlier window: the game from move t on, with
    the stored codes (clips of the true future) between the frames and the loss on every step."""
    ts, _, tok, ldm = tokens
    vocab = Vocab.build(tok.vocab_size, ldm.codebook_size)
    ds = SequenceDataset(ts, "videoworld", vocab, context=3, context_codes="future")
    g, t = (int(x) for x in ds.index[4])
    a = ts.game(g)
    from videoworld.data.sequences import encode_window

    want, _ = encode_window(vocab, "videoworld", a["frame_tokens"][t : t + 4], a["codes"][t : t + 3])
    item = ds[4]
    assert np.array_equal(torch.cat([item["tokens"], item["targets"][-1:]]).numpy(), want)
    assert (item["targets"] != -100).sum() > 2 * (16 + 2 + 3 + 2)  # several steps carry the loss
    with pytest.raises(ValueError, match="play or future"):
        SequenceDataset(ts, "videoworld", vocab, context=3, context_codes="past")


def test_a_swapped_twin_draws_the_same_games_with_the_colours_exchanged(tokens, tmp_path):
    """The twin holds the same games and boards; its frames are the tokens of the colour-swapped boards; a relative
    video window whose first side to move is white reads the twin, one whose first side is black the tokens."""
    ts, store, tok, ldm = tokens
    twin = ts.swapped()
    assert twin.colours == "swapped" and len(twin) == len(ts)
    a, b = ts.game(0), twin.game(0)
    assert np.array_equal(a["boards"], b["boards"]) and np.array_equal(a["moves"], b["moves"])
    from videoworld.data.tokens import _frame_tokens, swap_colours

    assert np.array_equal(b["frame_tokens"][:5], _frame_tokens(tok, swap_colours(store[0].replay()[:5]), 16, "cpu"))
    assert not np.array_equal(a["frame_tokens"], b["frame_tokens"])
    vocab = replace(Vocab.build(tok.vocab_size, ldm.codebook_size), relative=True)
    ds = SequenceDataset(ts, "video", vocab, context=2)
    plain = SequenceDataset(ts, "video", Vocab.build(tok.vocab_size, ldm.codebook_size), context=2)
    for i in (0, 1):  # window at move 0 (black first) and move 1 (white first)
        g, t = (int(x) for x in ds.index[i])
        want = plain[i]["tokens"] if t % 2 == 0 else None
        if want is not None:
            assert torch.equal(ds[i]["tokens"], want)
        else:
            assert not torch.equal(ds[i]["tokens"], plain[i]["tokens"])
    from videoworld.errors import NotFound

    tokenize(tok, None, store.folder, tmp_path / "alone", batch_size=16, progress=False)
    with pytest.raises(NotFound, match="colour-swapped twin"):
        SequenceDataset(TokenStore(tmp_path / "alone"), "video", vocab, context=2)


@pytest.fixture(scope="module")
def points_tokens(tmp_path_factory):
    """Tokens of a tokenizer with a token on every intersection (36 px, 9 x 9 tokens of 3 codes)."""
    from tests_support import random_store

    tmp = tmp_path_factory.mktemp("points")
    store = random_store(tmp / "games")
    torch.manual_seed(0)
    tok = FrameTokenizer(TokenizerConfig(image_size=36, grid=9, width=4, channel_mult=(1, 2), levels=(3,))).eval()
    ldm = _FrameSums()
    tokenize(tok, ldm, store, tmp / "tokens", batch_size=16, progress=False)
    return TokenStore(tmp / "tokens"), GameStore(store), tok, ldm


@pytest.mark.parametrize("layout", ["videoworld", "video"])
@pytest.mark.parametrize("context", [1, 3])
def test_a_cells_window_starts_with_the_play_prompt(points_tokens, layout, context):
    """``--vocab cells`` (a token per frame slot and code): the training window's prompt is the player's, token for
    token, and each frame token names its slot."""
    from videoworld.data.sequences import cells_vocab

    ts, store, tok, ldm = points_tokens
    vocab = cells_vocab(ts.meta, 81)
    ds = SequenceDataset(ts, layout, vocab, context=context)
    checked = 0
    for i in range(0, len(ds), 5):
        g, t = (int(x) for x in ds.index[i])
        if layout == "video" and t + context > ts.num_moves(g):
            continue
        window = torch.cat([ds[i]["tokens"], ds[i]["targets"][-1:]]).numpy()
        board = store[g].board_at(t)
        states, moves = history_states(board), [p for _, p in board.history]
        if layout == "video":
            states, moves = states[-1:], []
        frames, codes = play_context(layout, context, tok, ldm if layout == "videoworld" else None, states, moves, 81)
        prompt = encode_prompt(vocab, layout, context, frames, codes)
        assert np.array_equal(window[: len(prompt)], prompt), (layout, context, g, t)
        cells = prompt[prompt < vocab.frame_size]
        assert np.array_equal(cells.reshape(-1, 81) // 3, np.broadcast_to(np.arange(81), (len(cells) // 81, 81)))
        checked += 1
    assert checked >= 10


def test_two_shards_tokenize_what_one_job_does(points_tokens, tmp_path):
    """``tokenize --shard i/n``: n jobs into one folder write, together, the one job's parts, array for array."""
    from videoworld.data.store import write_shard

    ts, store, tok, ldm = points_tokens
    for k, name in enumerate("abc"):  # three store shards: job 0 takes a and c, job 1 takes b
        write_shard(tmp_path / "games" / name, [store[k]])
    tokenize(tok, ldm, tmp_path / "games", tmp_path / "one", batch_size=16, progress=False)
    done = [tokenize(tok, ldm, tmp_path / "games", tmp_path / "two", batch_size=16, progress=False, shard=(i, 2))
            for i in range(2)]
    assert [d["games"] for d in done] == [2, 1]
    a, b = TokenStore(tmp_path / "one"), TokenStore(tmp_path / "two")
    assert len(a) == len(b) == 3
    for g in range(3):
        for k, v in a.game(g).items():
            assert np.array_equal(v, b.game(g)[k]), (g, k)
