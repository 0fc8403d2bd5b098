"""Oracle re-annotation (gobench annotate) and the ``oracle`` target of the video and token datasets."""

import json

import numpy as np
import pytest
import torch
from tests_support import SerialExecutor, random_store

from videoworld.data.annotate import annotate_store, position_key, store_positions
from videoworld.data.clips import GoClipDataset
from videoworld.data.sequences import SequenceDataset, Vocab, state_vocab
from videoworld.data.stats import dataset_stats
from videoworld.data.store import GameStore, write_shard
from videoworld.data.testset import _npz_bytes
from videoworld.data.tokens import TokenStore, tokenize
from videoworld.go.board import PASS
from videoworld.go.coords import board_from_ascii, from_gtp
from videoworld.go.records import GameRecord, RecordError
from videoworld.models.ldm import LatentDynamicsModel, LDMConfig
from videoworld.models.tokenizer import FrameTokenizer, TokenizerConfig


def _label_first_legal(folder):
    """Labels without an engine: the first legal non-eye point (a deterministic stand-in oracle's choice)."""
    store = GameStore(folder)
    for path, shard in zip(store.paths, store.shards):
        best = []
        for i in range(len(shard)):
            rec = shard[i]
            board = rec.initial_board()
            for colour, point in rec.moves:
                legal = [p for p in board.legal_moves(colour) if not board.is_eye(p, colour)]
                best.append(legal[0] if legal else board.n_points)
                board.play(point, colour)
        name = path.name[: -len(".games.npz")]
        (path.parent / f"{name}.oracle.npz").write_bytes(_npz_bytes({"version": np.array(1), "best": np.array(best, np.int16)}))
    return GameStore(folder)


def test_branch_states_apply_captures():
    b = board_from_ascii("""
        X O X .
        . . . .
        . . . .
        . . . .""")
    rec = GameRecord(size=4, setup_black=[p for p in range(16) if b[p] == 1], setup_white=[p for p in range(16) if b[p] == 2],
                     moves=[(1, from_gtp("D1", 4)), (2, from_gtp("A1", 4))])
    alt = [from_gtp("B3", 4), 16]  # black captures B4 instead of playing D1; then white passes
    out = rec.branch_states(alt)
    assert out.shape == (2, 4, 4)
    assert out[0][0, 1] == 0 and out[0][1, 1] == 1 and (out[0] == 2).sum() == 0
    assert (out[1] == rec.replay()[1]).all()  # a pass leaves the board as it was after D1
    with pytest.raises(RecordError, match="move 1"):
        rec.branch_states([from_gtp("A4", 4), 16])  # occupied


def test_clip_dataset_oracle_target(tmp_path):
    random_store(tmp_path, games=2, max_moves=12)
    with pytest.raises(ValueError, match="gobench annotate"):
        GoClipDataset(tmp_path, horizon=3, size=16, target="oracle")
    store = _label_first_legal(tmp_path)
    ds = GoClipDataset(store, horizon=3, size=16, target="oracle", render=False)
    played = GoClipDataset(store, horizon=3, size=16, render=False)
    assert len(ds) == len(played)
    for i in (0, 5, len(ds) - 1):
        it, ref = ds[i], played[i]
        g, t = it["game"], it["t"]
        rec, best = store[g], store.oracle_moves(g)
        assert (it["boards"][0] == ref["boards"][0]).all()
        expect = rec.board_at(t)
        expect.play(best[t] if best[t] < rec.size ** 2 else PASS, rec.moves[t][0])
        for h in range(1, 4):
            assert (it["boards"][h].numpy() == expect.array()).all()
        assert it["moves"].tolist() == [int(best[t]), -1, -1]


@pytest.fixture
def oracle_tokens(tmp_path):
    random_store(tmp_path / "games", games=2, max_moves=12)
    rec = GameStore(tmp_path / "games")[0]
    write_shard(tmp_path / "games" / "zz-repeat", [rec])  # the first game again: every pair repeats
    store = _label_first_legal(tmp_path / "games")
    torch.manual_seed(0)
    tok = FrameTokenizer(TokenizerConfig(image_size=16, grid=4, width=8, channel_mult=(1, 2)))
    ldm = LatentDynamicsModel(LDMConfig(image_size=16, horizon=3, width=8, channel_mult=(1, 2), dim=32, heads=2, depth=1))
    out = tmp_path / "tokens"
    tokenize(tok, ldm, store.folder, out, batch_size=16, progress=False, target="oracle")
    return TokenStore(out), store, tok, ldm


def test_oracle_tokens_and_windows(oracle_tokens):
    from videoworld.data.clips import frames_to_tensor
    from videoworld.go.render import render_boards

    ts, store, tok, ldm = oracle_tokens
    assert ts.target == "oracle"
    g = ts.game(1)
    rec, best = store[1], store.oracle_moves(1)
    branch = rec.branch_states(best)
    assert (g["oracle_boards"] == branch.reshape(len(branch), -1)).all()
    assert (g["oracle_moves"] == best).all()
    with torch.no_grad():
        ft = tok.encode(frames_to_tensor(render_boards(branch, 16)))[1].numpy()
        clip = frames_to_tensor(render_boards(np.stack([rec.replay()[4]] + [branch[4]] * 3), 16))[None]
        codes = ldm.encode(clip).numpy()[0]
    assert (g["oracle_frame_tokens"] == ft).all()
    assert (g["oracle_codes"][4] == codes).all()

    for layout in ("videoworld", "video", "state", "codes-only"):
        vocab = state_vocab(81) if layout == "state" else Vocab.build(tok.vocab_size, ldm.codebook_size)
        ds = SequenceDataset(ts, layout, vocab, context=3, target="oracle")
        item = ds[[i for i in range(len(ds)) if tuple(ds.index[i]) == (1, 4)][0]]
        n_loss = int((item["targets"] != -100).sum())
        step = ds.frame_len + ds.code_len
        assert n_loss == (ds.code_len if layout == "codes-only" else step)  # the oracle's step only
        toks = torch.cat([item["tokens"], item["targets"][-1:]])
        if layout in ("videoworld", "video"):
            assert toks[-1 - 16 : -1].tolist() == vocab.frames_to_tokens(ft[4]).tolist()  # oracle frame last
        if layout == "state":
            assert int(toks[-step + 1]) == vocab.codes_to_tokens([best[4]])[0]  # the oracle's move token
        # the context is the played game: 3 played frames (moves 2..4) before the oracle's step
        assert len(toks) == 4 * ds.frame_len + 3 * ds.code_len
    ts.meta["target"] = "played"  # as tokens made without --target oracle
    with pytest.raises(ValueError, match="--target oracle"):
        SequenceDataset(ts, "video", Vocab.build(tok.vocab_size, ldm.codebook_size), target="oracle")


def test_dedup_drops_repeated_pairs(oracle_tokens):
    ts, store, tok, ldm = oracle_tokens
    v = Vocab.build(tok.vocab_size, ldm.codebook_size)
    n0 = store.num_moves(0)
    for target in ("played", "oracle"):
        full = SequenceDataset(ts, "video", v, context=3, target=target)
        dd = SequenceDataset(ts, "video", v, context=3, target=target, dedup=True)
        assert len(full) == sum(store.num_moves(g) for g in range(len(store)))
        assert dd.duplicates >= n0 and len(dd) == len(full) - dd.duplicates  # the repeated game is dropped
        assert not any(g == 2 for g, _ in dd.index.tolist())
    st = dataset_stats(store.folder)
    assert st["duplicate_pairs"]["played"] >= n0 and st["duplicate_pairs"]["oracle"] >= n0
    assert 0 <= st["played_equals_oracle"] <= 1


def test_annotate_with_gnugo_caches_repeats_and_resumes(tmp_path, gnugo):
    random_store(tmp_path / "games", games=2, max_moves=8)
    write_shard(tmp_path / "games" / "zz-repeat", [GameStore(tmp_path / "games")[1]])
    store = GameStore(tmp_path / "games")
    keys, first = store_positions(store)
    assert len(keys) == 8 + 8 + 8 and len(first) <= 16  # the repeated game's positions are met twice
    meta = annotate_store(tmp_path / "games", tmp_path / "lab", "gnugo:1", workers=2, chunk=3, progress=False)
    assert meta["positions"] == 24 and meta["unique_positions"] == len(first) and meta["cache_hits"] == 24 - len(first)
    lab = GameStore(tmp_path / "lab")
    assert lab.labelled and len(lab) == 3
    for g in range(3):
        rec, best = lab[g], lab.oracle_moves(g)
        board = rec.initial_board()
        for t, (colour, point) in enumerate(rec.moves):
            assert best[t] == 81 or board.is_legal(int(best[t]), colour)
            board.play(point, colour)
    assert (lab.oracle_moves(2) == lab.oracle_moves(1)).all()
    # a rerun labels nothing; losing the label files (a kill before the end) relabels from the cache only
    again = annotate_store(tmp_path / "games", tmp_path / "lab", "gnugo:1", progress=False)
    assert again["labelled_now"] == 0
    for p in (tmp_path / "lab").glob("*.oracle.npz"):
        p.unlink()
    again = annotate_store(tmp_path / "games", tmp_path / "lab", "gnugo:1", progress=False)
    assert again["labelled_now"] == 0 and (GameStore(tmp_path / "lab").oracle_moves(0) == lab.oracle_moves(0)).all()
    assert json.loads((tmp_path / "lab" / "annotate.json").read_text())["oracle"] == "gnugo:1"
    with pytest.raises(ValueError, match="labelled by gnugo:1"):
        annotate_store(tmp_path / "games", tmp_path / "lab", "gnugo:2", progress=False)


def test_position_key_sees_colour_and_ko():
    b = board_from_ascii(".X\n..")
    assert position_key(b, 1) != position_key(b, 2)
    c = board_from_ascii(".X\n..")
    c.ko = 0
    assert position_key(b, 1) != position_key(c, 1)


def test_train_transformer_on_oracle_targets(oracle_tokens, tmp_path, capsys):
    from videoworld.cli import main

    ts, store, tok, ldm = oracle_tokens
    assert main(["train", "transformer", "--tokens", str(ts.folder), "--layout", "videoworld", "--context", "3",
                 "--target", "oracle", "--dedup", "--steps", "2", "--batch-size", "4", "--out", str(tmp_path / "run"),
                 "--no-progress", "--eval-every", "0"]) == 0
    cfg = json.loads((tmp_path / "run" / "config.json").read_text())
    summary = json.loads((tmp_path / "run" / "summary.json").read_text())
    assert summary["steps"] == 2 and np.isfinite(summary["val_loss"])
    assert cfg["data_config"]["target"] == "oracle" and cfg["data_config"]["dedup"] is True
    assert main(["gobench", "stats", str(store.folder)]) == 0
    assert "with the oracle's moves" in capsys.readouterr().out


def test_an_interrupted_annotation_keeps_finished_chunks(tmp_path, monkeypatch, gnugo):
    import videoworld.data.annotate as A
    import videoworld.parallel as P

    random_store(tmp_path / "games", games=1, max_moves=6)
    real, calls = A.annotate_chunk, []

    def flaky(*args):
        calls.append(args)
        if len(calls) == 2:
            raise KeyboardInterrupt  # killed while labelling the second chunk
        return real(*args)

    monkeypatch.setattr(P, "ProcessPoolExecutor", SerialExecutor)
    monkeypatch.setattr(A, "annotate_chunk", flaky)
    with pytest.raises(KeyboardInterrupt):
        annotate_store(tmp_path / "games", tmp_path / "lab", "gnugo:1", chunk=2, progress=False)
    assert not list((tmp_path / "lab").glob("*.oracle.npz")) and not (tmp_path / "lab" / "annotate.json").exists()
    assert len(list((tmp_path / "lab" / "parts").glob("part-*.npz"))) == 1
    monkeypatch.setattr(A, "annotate_chunk", real)
    meta = annotate_store(tmp_path / "games", tmp_path / "lab", "gnugo:1", chunk=2, progress=False)
    assert meta["labelled_now"] == meta["unique_positions"] - 2 and GameStore(tmp_path / "lab").labelled
