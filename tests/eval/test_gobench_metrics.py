"""Video-GoBench yardstick: failures score zero action-value (never dropped), with intervals."""

import json

import numpy as np

from videoworld.data.store import write_shard
from videoworld.data.testset import FORMAT_VERSION, _npz_bytes
from videoworld.eval.gobench import evaluate_player
from videoworld.go.board import PASS
from videoworld.go.players import Player


def _testset(folder, rec, ts):
    rows = {k: [] for k in ("boards", "to_play", "ko", "move_number", "played", "best", "values", "legal", "game", "t")}
    for t in ts:
        b = rec.board_at(t)
        legal = np.append(b.legal_mask(b.to_play), True)
        vals = np.where(legal, 0.5, np.nan).astype(np.float32)
        best = int(np.flatnonzero(legal)[0])
        vals[best] = 0.8
        for k, v in (("boards", b.array()), ("to_play", b.to_play), ("ko", b.ko), ("move_number", t + 1),
                     ("played", 0), ("best", best), ("values", vals), ("legal", legal), ("game", 0), ("t", t)):
            rows[k].append(v)
    folder.mkdir()
    (folder / "testset.npz").write_bytes(_npz_bytes({k: np.array(v) for k, v in rows.items()}))
    (folder / "testset.json").write_text(json.dumps({"version": FORMAT_VERSION, "oracle": "hand-made"}))
    write_shard(folder / "games.games.npz", [rec])


class _Fixed(Player):
    def __init__(self, pick):
        self.name, self.pick = "fixed", pick

    def genmove(self, board, colour):
        return self.pick(board, colour)


def test_illegal_moves_score_zero_and_the_best_move_one(tmp_path):
    from conftest import random_records

    rec = random_records(1, seed=3, max_moves=30)[0]
    _testset(tmp_path / "ts", rec, [10, 12, 14, 16])
    occupied = _Fixed(lambda b, c: next(p for p in range(81) if b[p]))
    res = evaluate_player(occupied, tmp_path / "ts", progress=False)
    assert res["legal_rate"] == 0 and res["action_value"] == 0 and res["value_coverage"] == 1.0
    best = _Fixed(lambda b, c: int(np.flatnonzero(np.append(b.legal_mask(c), True))[0]))
    res = evaluate_player(best, tmp_path / "ts", progress=False)
    assert res["action_accuracy"] == 1 and res["action_value"] == 1 and res["legal_rate_ci"][0] > 0.4
    passer = _Fixed(lambda b, c: PASS)  # legal, valued 0.5 of 0.8
    assert abs(evaluate_player(passer, tmp_path / "ts", progress=False)["action_value"] - 0.625) < 1e-6


def test_positions_whose_state_a_training_store_holds_are_left_out(tmp_path):
    """``--exclude-games``: a model trained on other games than the test set's excluded ones is scored only on
    the positions those games never reach (here a store holding the first 13 moves of the test game)."""
    from dataclasses import replace

    from conftest import random_records

    from videoworld.data.testset import Testset
    from videoworld.eval.gobench import disjoint_positions

    rec = random_records(1, seed=3, max_moves=30)[0]
    _testset(tmp_path / "ts", rec, [10, 12, 14, 16])
    write_shard(tmp_path / "train" / "a.games.npz", [replace(rec, moves=rec.moves[:13])])
    assert disjoint_positions(Testset(tmp_path / "ts"), str(tmp_path / "train")) == [2, 3]
    assert disjoint_positions(Testset(tmp_path / "ts"), None) == [0, 1, 2, 3]
    passer = _Fixed(lambda b, c: PASS)
    res = evaluate_player(passer, tmp_path / "ts", progress=False, exclude_games=str(tmp_path / "train"))
    assert res["positions"] == 2 and res["left_out_in_exclude_games"] == 2
    assert evaluate_player(passer, tmp_path / "ts", progress=False)["positions"] == 4
