import json

from videoworld.cli import main
from videoworld.data.stats import dataset_stats


def test_stats_json_and_repetition(tiny_store, tmp_path, capsys):
    rc = main(["gobench", "stats", str(tiny_store), "--against", str(tiny_store), "--json",
               "--plot", str(tmp_path / "s.png")])
    assert rc == 0
    st = json.loads(capsys.readouterr().out)
    assert st["games"] == 7 and st["positions"] > 7 and 0 < st["unique_states"] <= st["positions"]
    assert st["repetition_rate"] == 1.0  # a set is fully repeated in itself
    assert st["positions_by_move"]["1"] == 7 and st["unique_by_move"]["1"] == 1  # the empty board
    assert (tmp_path / "s.png").stat().st_size > 1000


def test_repetition_against_other_games(tiny_store, tmp_path):
    from conftest import random_records

    from videoworld.data.store import write_shard

    write_shard(tmp_path / "other" / "x", random_records(3, seed=42))
    st = dataset_stats(tmp_path / "other", against=tiny_store)
    assert st["repetition_by_move"][1] == 1.0  # the empty board is everywhere
    assert st["repetition_rate"] < 0.5
