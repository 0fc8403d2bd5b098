import json

import numpy as np
import pytest
from tests_support import SerialExecutor

from videoworld.cli import main
from videoworld.data.stats import state_key
from videoworld.data.store import GameStore
from videoworld.data.testset import Testset, TestsetConfig, build_testset, game_states, select_positions


def test_selection_is_unique_past_the_opening_and_reproducible(tiny_store):
    store = GameStore(tiny_store)
    cfg = TestsetConfig(skip_opening=5, positions=20, seed=1)
    (a, removed), (b, _) = select_positions(store, cfg), select_positions(store, cfg)
    assert a == b and len(a) == 20 and removed == 0
    assert all(t >= 5 for _, t in a)
    keys = {(state_key(store[g].replay()[t]), store[g].moves[t][0]) for g, t in a}
    assert len(keys) == 20


def test_selection_leaves_out_every_state_of_the_excluded_games(tiny_store):
    """Test positions whose (stones, side to move) occur in the training games are removed and counted."""
    store = GameStore(tiny_store)
    cfg = TestsetConfig(skip_opening=5, positions=10_000, seed=1)
    every, _ = select_positions(store, cfg)
    train = game_states(GameStore(tiny_store))  # the same games as "training": every candidate is excluded
    none, removed = select_positions(store, cfg, train)
    assert none == [] and removed == len(every) > 0
    half = {(state_key(store[g].replay()[t]), store[g].moves[t][0]) for g, t in every[::2]}
    kept, removed = select_positions(store, cfg, half)
    assert removed == len(half) and len(kept) == len(every) - len(half)
    assert not {(state_key(store[g].replay()[t]), store[g].moves[t][0]) for g, t in kept} & half


@pytest.mark.engines
def test_build_annotates_resumes_and_loads(gnugo, tiny_store, tmp_path, capsys):
    out = tmp_path / "ts"
    args = ["gobench", "testset", "--games", str(tiny_store), "--out", str(out), "--oracle", "gnugo:1",
            "--skip-opening", "4", "--positions", "6", "--chunk", "2", "--workers", "2", "--json"]
    assert main(args) == 0
    meta = json.loads(capsys.readouterr().out)
    assert meta["positions"] == 6 and meta["oracle"] == "gnugo:1" and meta["oracle_settings"]["level"] == 1
    ts = Testset(out)
    a = ts.arrays
    assert a["boards"].shape == (6, 9, 9) and a["values"].shape == (6, 82)
    assert (a["move_number"] >= 5).all()
    for i in range(6):
        best = int(a["best"][i])
        assert a["legal"][i, best]  # the oracle's move is legal
        rec = ts.games()[int(a["game"][i])]
        assert np.array_equal(rec.replay()[int(a["t"][i])], a["boards"][i])
    # rebuilding with the same settings is a no-op
    assert build_testset(tiny_store, out, TestsetConfig(oracle="gnugo:1", skip_opening=4, positions=6, chunk=2),
                         progress=False)["positions"] == 6
    # --exclude-games: the same games as "training" leave nothing to test on, and the count says why
    args2 = ["gobench", "testset", "--games", str(tiny_store), "--out", str(tmp_path / "ts2"), "--oracle", "gnugo:1",
             "--skip-opening", "4", "--positions", "6", "--exclude-games", str(tiny_store), "--json"]
    assert main(args2) == 0
    meta = json.loads(capsys.readouterr().out)
    assert meta["positions"] == 0 and meta["removed_in_exclude_games"] > 0
    assert meta["exclude_games"] == str(tiny_store)


@pytest.mark.engines
def test_finished_parts_are_reused_after_an_interrupted_run(gnugo, tiny_store, tmp_path, monkeypatch):
    import videoworld.data.testset as T

    cfg = TestsetConfig(oracle="gnugo:1", skip_opening=4, positions=6, chunk=2)
    real = T.annotate_chunk
    calls = []

    def flaky(path, positions, spec, part):
        calls.append(positions)
        if len(calls) == 2:
            raise KeyboardInterrupt  # the run dies after its first chunk
        return real(path, positions, spec, part)

    import videoworld.parallel as P

    monkeypatch.setattr(P, "ProcessPoolExecutor", SerialExecutor)
    monkeypatch.setattr(T, "annotate_chunk", flaky)
    with pytest.raises(KeyboardInterrupt):
        build_testset(tiny_store, tmp_path, cfg, workers=1, progress=False)
    assert not (tmp_path / "testset.npz").exists()  # nothing final is visible
    assert len(list((tmp_path / "parts").glob("part-*.npz"))) == 1
    calls.clear()
    monkeypatch.setattr(T, "annotate_chunk", real)
    meta = build_testset(tiny_store, tmp_path, cfg, workers=1, progress=False)
    assert meta["positions"] == 6
