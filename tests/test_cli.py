import json
import subprocess
import sys

from videoworld.cli import build_parser, main


def test_help_lists_subcommands():
    out = subprocess.run([sys.executable, "-m", "videoworld.cli", "--help"], capture_output=True, text=True).stdout
    for cmd in ("engines", "gobench", "gtp", "match"):
        assert cmd in out
    sub = build_parser()._subparsers._group_actions[0].choices["gobench"]
    assert {"import", "render", "stats", "generate", "testset", "build"} <= set(sub._subparsers._group_actions[0].choices)


def test_engines_json(capsys):
    assert main(["engines", "--json"]) == 0
    d = json.loads(capsys.readouterr().out)
    assert {e["name"] for e in d["engines"]} == {"gnugo", "pachi", "katago"}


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
