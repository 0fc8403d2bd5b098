import argparse
import json
import subprocess
import sys
from pathlib import Path

from videoworld.cli import build_parser, main


def test_help_lists_subcommands():
    out = subprocess.run([sys.executable, "-m", "videoworld.cli", "--help"], capture_output=True, text=True).stdout
    for cmd in ("engines", "gobench", "gtp", "match"):
        assert cmd in out
    sub = build_parser()._subparsers._group_actions[0].choices["gobench"]
    assert {"import", "render", "stats", "generate", "testset", "build"} <= set(sub._subparsers._group_actions[0].choices)


def _parsers(parser, path=()):
    """Every parser of the CLI, with the words that reach it."""
    yield path, parser
    for action in parser._actions:
        if isinstance(action, argparse._SubParsersAction):
            for name, child in action.choices.items():
                yield from _parsers(child, path + (name,))


def test_every_command_renders_its_help():
    # a stray "%" in a help string breaks `--help` of the group above it (argparse formats help with %)
    seen = 0
    for path, parser in _parsers(build_parser()):
        assert parser.format_help(), path
        seen += 1
    assert seen > 30


def test_engines_json(capsys):
    assert main(["engines", "--json"]) == 0
    d = json.loads(capsys.readouterr().out)
    assert {e["name"] for e in d["engines"]} == {"gnugo", "pachi", "katanet", "katago"}


def test_render_gif(tiny_store, tmp_path, capsys):
    out = tmp_path / "g.gif"
    assert main(["gobench", "render", str(tiny_store), "--index", "1", "--size", "64", "--out", str(out)]) == 0
    import imageio.v3 as iio

    frames = iio.imread(out)
    assert frames.shape[1:3] == (64, 64) and len(frames) > 2


def test_bad_input_exits_nonzero_with_a_reason(tmp_path, capsys):
    bad = tmp_path / "bad.sgf"
    bad.write_bytes(b"(;SZ[9];B[ee];W[ee])")
    assert main(["gobench", "render", str(bad), "--out", str(tmp_path / "x.gif")]) == 2
    err = capsys.readouterr().err
    assert "bad.sgf" in err and "occupied" in err
    assert main(["gobench", "stats", str(tmp_path / "missing")]) == 2


def test_elo_command_fits_a_results_file(tmp_path, capsys):
    rows = [{"black": "weak", "white": "strong", "winner": "W"}] * 6 + [{"black": "strong", "white": "weak", "winner": "B"}] * 5
    rows += [{"black": "weak", "white": "strong", "winner": "B"}]
    p = tmp_path / "results.jsonl"
    p.write_text("".join(json.dumps(r) + "\n" for r in rows))
    assert main(["elo", str(p), "--anchor", "strong=2700", "--json"]) == 0
    d = json.loads(capsys.readouterr().out)
    assert d["ratings"]["strong"]["elo"] == 2700 and d["ratings"]["weak"]["elo"] < 2500
    assert d["ratings"]["weak"]["low"] < d["ratings"]["weak"]["elo"] < d["ratings"]["weak"]["high"]
    assert main(["elo", str(p), "--anchor", "nobody=1"]) == 2


def test_elo_default_anchor_is_the_oracle_at_2700_else_required(tmp_path, capsys):
    rows = [{"black": "random", "white": "katanet", "winner": "W"}] * 3 + [{"black": "katanet", "white": "random",
                                                                           "winner": "B"}] * 3
    p = tmp_path / "results.jsonl"
    p.write_text("".join(json.dumps(r) + "\n" for r in rows))
    assert main(["elo", str(p), "--json"]) == 0
    d = json.loads(capsys.readouterr().out)
    assert d["ratings"]["katanet"]["elo"] == 2700 and d["anchor"] == ["katanet", 2700.0]
    p.write_text(p.read_text().replace("katanet", "gnugo:1"))
    assert main(["elo", str(p)]) == 2
    assert "--anchor" in capsys.readouterr().err


def test_eval_gobench_random_player_on_a_tiny_testset(tmp_path, capsys):
    """The committed test set's first 3 positions (its oracle, katanet, valued every legal move)."""
    ts = Path(__file__).resolve().parents[1] / "data" / "gobench-cpu" / "testset"
    assert main(["eval", "gobench", "--player", "random", "--testset", str(ts), "--limit", "3", "--json",
                 "--no-progress", "--out", str(tmp_path / "eval")]) == 0
    d = json.loads(capsys.readouterr().out)
    assert d["positions"] == 3 and d["legal_rate"] == 1.0 and 0 <= d["action_accuracy"] <= 1
    assert d["value_coverage"] == 1.0 and 0 < d["action_value"] <= 1  # random's legal moves are all valued
    assert json.loads((tmp_path / "eval" / "metrics.json").read_text())["positions"] == 3
