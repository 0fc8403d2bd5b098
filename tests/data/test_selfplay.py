import json

import pytest

from videoworld.cli import main
from videoworld.data.selfplay import GenerateConfig, chunk_path, generate
from videoworld.data.store import GameStore

pytestmark = pytest.mark.engines


def test_generate_shards_resume_and_determinism(gnugo, tmp_path):
    cfg = GenerateConfig(engine=("gnugo:1",), vs=("random",), games=6, max_moves=40, scorer="gnugo:1", chunk=2,
                         seed=3, opening_moves=2)
    out = tmp_path / "g"
    r0 = generate(cfg, out, shard=(0, 2), workers=2, progress=False)
    assert r0.chunks_done == 2 and r0.games_played == 4  # chunks 0 and 2
    assert chunk_path(out, cfg, 1).exists() is False
    r1 = generate(cfg, out, shard=(1, 2), workers=1, progress=False)
    assert r1.chunks_done == 1
    again = generate(cfg, out, workers=2, progress=False)  # everything is done: nothing replayed
    assert again.chunks_done == 0 and again.chunks_skipped == 3
    store = GameStore(out)
    assert len(store) == 6
    for rec in store:
        rec.replay()
        assert rec.result and rec.source and {rec.black, rec.white} <= {"gnugo:1", "random"}
    # the same command elsewhere reproduces the same games
    generate(cfg, tmp_path / "h", workers=2, progress=False)
    assert [r.moves for r in GameStore(tmp_path / "h")] == [r.moves for r in store]


def test_generate_cli_json(gnugo, tmp_path, capsys):
    rc = main(["gobench", "generate", "--engine", "gnugo:1", "--games", "2", "--out", str(tmp_path / "o"),
               "--max-moves", "20", "--scorer", "none", "--chunk", "1", "--json", "--workers", "2"])
    assert rc == 0
    rep = json.loads(capsys.readouterr().out)
    assert rep["games_played"] == 2 and rep["store_games"] == 2 and rep["games_per_s"] > 0


def test_bad_shard_is_rejected(tmp_path):
    with pytest.raises(ValueError):
        generate(GenerateConfig(games=2), tmp_path, shard=(2, 2))


def test_pachi_games_are_reproducible_with_a_seed(pachi, gnugo):
    from videoworld.data.selfplay import play_planned

    cfg = GenerateConfig(engine=("pachi:500",), games=1, max_moves=16, scorer=None, seed=5)
    assert play_planned(cfg, 0).moves == play_planned(cfg, 0).moves
