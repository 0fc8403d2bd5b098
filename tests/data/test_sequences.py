import numpy as np
import pytest
import torch

from videoworld.data.sequences import LAYOUTS, SequenceDataset, Vocab, collate_sequences, encode_window, state_vocab
from videoworld.data.tokens import TokenStore, tokenize
from videoworld.errors import BadValue
from videoworld.models.ldm import LatentDynamicsModel, LDMConfig
from videoworld.models.tokenizer import FrameTokenizer, TokenizerConfig


def test_compact_vocab_round_trip_and_unknowns():
    v = Vocab.build(64_000, 1000, frames=np.array([5, 9, 9, 63_999]), codes=np.array([3, 1, 3]))
    assert v.frame_size == 3 and v.code_size == 2
    lo_f, hi_f = v.frame_range
    lo_c, hi_c = v.code_range
    assert hi_f == lo_c and hi_c == v.special("<pad>") and v.size == hi_c + 5
    t = v.frames_to_tokens(np.array([9, 5, 63_999, 7]))
    assert t.tolist() == [1, 0, 2, 3]  # 7 was never seen: the unknown frame token
    assert v.tokens_to_frames(t[:3]).tolist() == [9, 5, 63_999]
    c = v.codes_to_tokens(np.array([1, 3, 2]))
    assert c.tolist() == [lo_c, lo_c + 1, lo_c + 2]
    assert v.tokens_to_codes(c[:2]).tolist() == [1, 3]
    with pytest.raises(ValueError):
        v.tokens_to_codes(c[2:])
    assert Vocab.from_dict(v.to_dict()) == v
    assert v.to_dict()["frame_codes_steps"] == [5, 4, 63_990]  # steps between the sorted codes, the first from 0
    earlier = {**{k: x for k, x in v.to_dict().items() if not k.endswith("_steps")},
               "frame_codes": [5, 9, 63_999], "code_codes": [1, 3]}  # checkpoints that list the codes
    assert Vocab.from_dict(earlier) == v
    full = Vocab.build(64_000, 64_000)
    assert full.size == 64_001 + 64_001 + 5 and full.tokens_to_codes(full.codes_to_tokens([123])).tolist() == [123]


def test_windows_of_each_layout():
    v = Vocab.build(10, 10)
    frames, codes = np.arange(3 * 4).reshape(3, 4) % 10, np.arange(2 * 5).reshape(2, 5) % 10
    toks, kind = encode_window(v, "videoworld", frames, codes)
    assert len(toks) == 3 * (4 + 2) + 2 * (5 + 2)
    im, act = v.special("<im>"), v.special("<act>")
    assert toks[0] == im and toks[6] == act and toks[13] == im
    assert (kind[:6] == 0).all() and (kind[6:13] == 1).all() and (kind[13:19] == 2).all()
    toks, kind = encode_window(v, "video", frames, codes)
    assert len(toks) == 18 and act not in toks.tolist()
    sv = state_vocab(81)
    assert sv.frame_size == 3 * 81 and sv.code_size == 82


def test_state_cell_tokens_say_where_and_what():
    v = state_vocab(4)
    boards = np.array([[0, 1, 2, 0], [2, 2, 1, 1]])
    t = v.frames_to_tokens(boards)
    assert t.tolist() == [[0, 4, 8, 9], [2, 5, 7, 10]]  # point * 3 + value
    assert (v.tokens_to_frames(t) == boards).all()
    assert v.frames_to_tokens(np.array([0, 3, 0, 0]))[1] == v.frame_size  # not a cell value: unknown
    assert [v.frame_slot_range(i) for i in range(4)] == [(0, 3), (3, 6), (6, 9), (9, 12)]
    with pytest.raises(ValueError, match="another cell"):
        v.tokens_to_frames(np.array([3, 4, 8, 9]))  # point 1's token in slot 0
    assert Vocab.from_dict(v.to_dict()) == v
    old = {k: x for k, x in Vocab((), (), 3, 82).to_dict().items() if k != "cell_values"}  # older checkpoints
    assert Vocab.from_dict(old).cell_values == 0 and Vocab.from_dict(old).tokens_to_frames([2, 1]).tolist() == [2, 1]


@pytest.fixture
def token_dir(tiny_store, tmp_path):
    torch.manual_seed(0)
    tok = FrameTokenizer(TokenizerConfig(image_size=16, grid=4, width=8, channel_mult=(1, 2)))
    ldm = LatentDynamicsModel(LDMConfig(image_size=16, horizon=3, width=8, channel_mult=(1, 2), dim=32, heads=2, depth=1))
    out = tmp_path / "tokens"
    res = tokenize(tok, ldm, tiny_store, out, batch_size=16, progress=False)
    assert res["games"] == 7 and res["tokenized_now"] == 7
    return out, tok, ldm, tiny_store


def test_tokenize_writes_what_the_models_compute_and_resumes(token_dir):
    from videoworld.data.clips import GoClipDataset

    out, tok, ldm, store = token_dir
    ts = TokenStore(out)
    clips = GoClipDataset(store, horizon=3, size=16)
    g = ts.game(2)
    n = ts.num_moves(2)
    assert g["frame_tokens"].shape == (n + 1, 16) and g["codes"].shape == (n, 3) and g["boards"].shape == (n + 1, 81)
    first = next(i for i in range(len(clips)) if clips.index[i][0] == 2)
    item = clips[first + 4]  # game 2, move 4
    with torch.no_grad():
        assert g["frame_tokens"][4].tolist() == tok.encode(item["frames"][:1])[1][0].tolist()
        assert g["codes"][4].tolist() == ldm.encode(item["frames"][None])[0].tolist()
    assert (g["boards"][4] == item["boards"][0].numpy().ravel()).all()
    again = tokenize(tok, ldm, store, out, progress=False)
    assert again["tokenized_now"] == 0  # every part was finished: nothing redone
    with pytest.raises(ValueError, match="other settings"):
        tokenize(tok, None, store, out, progress=False)


def test_tokenize_a_prefix_of_shards_with_shallow_play_codes(token_dir, tmp_path):
    out, tok, ldm, store = token_dir
    sub = tmp_path / "sub"
    res = tokenize(tok, ldm, store, sub, batch_size=16, progress=False, max_games=2, context_depth=1)
    assert res["games"] == 4  # the whole first shard (4 games), not the second
    full, part = TokenStore(out), TokenStore(sub)
    assert len(part) == 4
    for g in range(4):
        a, b = full.game(g), part.game(g)
        assert b["context_codes"].shape[1] == 1 and np.array_equal(b["context_codes"][:, 0], a["context_codes"][:, 0])
        assert np.array_equal(a["codes"], b["codes"]) and np.array_equal(a["frame_tokens"], b["frame_tokens"])
    v = Vocab.build(64_000, 64_000)
    assert len(SequenceDataset(part, "videoworld", v, context=2)) > 0
    with pytest.raises(ValueError, match="--context-depth 2"):
        SequenceDataset(part, "videoworld", v, context=3)
    SequenceDataset(part, "video", v, context=6)  # no codes in the window: any depth


@pytest.mark.parametrize("layout", LAYOUTS)
def test_sequence_dataset_targets(token_dir, layout):
    out = token_dir[0]
    ts = TokenStore(out)
    v = state_vocab(81) if layout == "state" else Vocab.build(64_000, 64_000)
    ds = SequenceDataset(ts, layout, v, context=2)
    assert len(ds) == sum(ts.num_moves(g) for g in range(len(ts)))
    item = ds[3]
    assert len(item["tokens"]) <= ds.max_len - 1 and item["tokens"].shape == item["targets"].shape
    on = item["targets"] != -100
    kinds = set(item["kind"][on].tolist())
    assert kinds == ({1} if layout == "codes-only" else {2} if layout == "video" else {1, 2})
    full = torch.cat([item["tokens"], item["targets"][-1:]])
    assert torch.equal(item["targets"][on], full[1:][on])
    batch = collate_sequences([ds[0], ds[len(ds) - 1]], v.special("<pad>"))
    assert batch["tokens"].shape == batch["targets"].shape


def test_a_board_symmetry_of_state_windows_is_the_window_of_the_transformed_game():
    import torch

    from videoworld.data.sequences import collate_sequences, encode_window, state_symmetry, state_vocab
    from videoworld.models.policy import apply_symmetry

    n = 5
    vocab = state_vocab(n * n)
    rng = np.random.default_rng(0)
    games = [(rng.integers(0, 3, (s + 1, n * n)), rng.integers(0, n * n + 1, (s, 1))) for s in (2, 1)]

    def item(frames, codes):
        toks, kind = encode_window(vocab, "state", frames, codes)
        tgt = np.where(kind[1:] > 0, toks[1:], -100)
        return {"tokens": torch.as_tensor(toks[:-1]), "targets": torch.as_tensor(tgt),
                "kind": torch.as_tensor(kind[1:].astype(np.int64))}

    pad = vocab.special("<pad>")
    batch = collate_sequences([item(*g) for g in games], pad)  # the second row right-padded
    for k in range(8):
        want = []
        for frames, codes in games:
            boards, moves = apply_symmetry(torch.as_tensor(frames).view(-1, n, n), torch.as_tensor(codes[:, 0]), k)
            want.append(item(boards.reshape(len(frames), -1).numpy(), moves[:, None].numpy()))
        want = collate_sequences(want, pad)
        got = state_symmetry(vocab, batch, k)
        assert torch.equal(got["tokens"], want["tokens"]) and torch.equal(got["targets"], want["targets"])
        assert torch.equal(got["kind"], batch["kind"])
    assert not torch.equal(state_symmetry(vocab, batch, 1)["tokens"], batch["tokens"])
    assert torch.equal(state_symmetry(vocab, batch, 0)["tokens"], batch["tokens"])


def test_relative_boards_are_what_the_side_to_move_sees():
    from videoworld.data.sequences import absolute_boards, board_colours, encode_prompt, relative_boards

    boards = np.array([[0, 1, 2, 1], [2, 0, 1, 2]])
    rel = relative_boards(boards, [1, 2])
    assert rel.tolist() == [[0, 1, 2, 1], [1, 0, 2, 1]]  # own = 1, other = 2, whoever is black
    assert (absolute_boards(rel, [1, 2]) == boards).all()
    swapped = np.where(boards == 0, 0, 3 - boards)  # the colours swapped and the other side to move: the same view
    assert (relative_boards(swapped, [2, 1]) == rel).all()
    assert board_colours({"colours": np.array([1, 2, 2])}).tolist() == [1, 2, 2, 1]  # a pass-free record, any order
    v = state_vocab(4, relative=True)
    assert Vocab.from_dict(v.to_dict()) == v and not Vocab.from_dict({**v.to_dict(), "relative": False}).relative
    old = {k: x for k, x in v.to_dict().items() if k != "relative"}  # older checkpoints: black / white cells
    assert not Vocab.from_dict(old).relative
    codes = np.array([[3]])
    got = encode_prompt(v, "state", 2, boards, codes, to_move=[1, 2])
    assert (got == encode_prompt(v, "state", 2, swapped, codes, to_move=[2, 1])).all()
    assert not (got == encode_prompt(v, "state", 2, boards, codes, to_move=[2, 1])).all()
    assert (got == encode_prompt(state_vocab(4), "state", 2, rel, codes)).all()
    with pytest.raises(BadValue, match="colour to move"):
        encode_prompt(v, "state", 2, boards, codes)
