import json

import pytest

from videoworld.go.tournament import TournamentConfig, read_results, run_tournament, schedule


def test_schedule_alternates_colours_and_is_complete():
    games = schedule(TournamentConfig(players=("a", "b", "c"), games_per_pair=4))
    assert len(games) == 3 * 4 and len({g["id"] for g in games}) == 12
    ab = [g for g in games if {g["black"], g["white"]} == {"a", "b"}]
    assert sum(g["black"] == "a" for g in ab) == 2
    with pytest.raises(ValueError):
        schedule(TournamentConfig(players=("a", "a")))


def test_versus_plays_only_the_pairs_with_a_reference_player():
    full = schedule(TournamentConfig(players=("r", "g", "a", "b"), games_per_pair=2))
    games = schedule(TournamentConfig(players=("r", "g", "a", "b"), games_per_pair=2, versus=("r", "g")))
    pairs = {frozenset((g["black"], g["white"])) for g in games}
    assert pairs == {frozenset(p) for p in [("r", "g"), ("r", "a"), ("r", "b"), ("g", "a"), ("g", "b")]}
    assert {g["id"] for g in games} <= {g["id"] for g in full}  # the same ids as in the round robin
    with pytest.raises(ValueError, match="not among the players"):
        schedule(TournamentConfig(players=("r", "a"), versus=("katanet",)))


def test_one_player_has_no_games():
    assert schedule(TournamentConfig(players=("random",), games_per_pair=1)) == []


def test_results_file_errors_name_the_line(tmp_path):
    p = tmp_path / "r.jsonl"
    p.write_text('{"black": "a", "white": "b", "winner": "B"}\nnot json\n{"black": "a", "white": "b", "winner": null}\n')
    with pytest.raises(ValueError, match="r.jsonl:2"):
        read_results(p)
    p.write_text('{"black": "a", "white": "b", "winner": "B"}\n{"black": "a", "whi')  # torn last line
    assert len(read_results(p)) == 1
    p.write_text('{"black": "a", "winner": "B"}\n')
    with pytest.raises(ValueError, match="missing 'white'"):
        read_results(p)


@pytest.mark.engines
def test_engine_tournament_resumes_without_replaying(gnugo, tmp_path, capsys):
    cfg = TournamentConfig(players=("random", "gnugo:1"), games_per_pair=2, max_moves=60, scorer="gnugo:1", workers=2)
    rows = run_tournament(cfg, tmp_path, progress=False)
    assert len(rows) == 2 and all(r["winner"] in ("B", "W") for r in rows)
    assert all((tmp_path / r["sgf"]).exists() for r in rows)
    lines = (tmp_path / "results.jsonl").read_text().splitlines()
    (tmp_path / "results.jsonl").write_text(lines[0] + "\n")  # as if killed after one game
    logs = []
    rows2 = run_tournament(cfg, tmp_path, progress=False, log=logs.append)
    assert any("resuming: 1 games" in m for m in logs)
    assert len(rows2) == 2 and len((tmp_path / "results.jsonl").read_text().splitlines()) == 2
    kept = json.loads(lines[0])
    assert {r["game"]: r for r in rows2}[kept["game"]] == kept
