"""One user-error type: the CLI prints it as one line and exits 2; ``--debug`` and real bugs keep the trace."""

import subprocess
import sys

import pytest

import videoworld.cli as cli
from videoworld.errors import AlreadyExists, BadValue, NotFound, UserError
from videoworld.go.gtp import EngineError
from videoworld.go.katanet import ModelFormatError
from videoworld.go.players import make_player
from videoworld.go.records import RecordError
from videoworld.models.checkpoint import CheckpointError
from videoworld.specs import parse_options


def test_user_errors_are_one_line_and_exit_2(tmp_path):
    r = subprocess.run([sys.executable, "-m", "videoworld.cli", "gobench", "stats", str(tmp_path / "missing")],
                       capture_output=True, text=True)
    assert r.returncode == 2 and "Traceback" not in r.stderr
    assert r.stderr.strip().count("\n") == 0 and "missing" in r.stderr


def test_debug_shows_the_trace(tmp_path):
    with pytest.raises(NotFound, match="missing"):
        cli.main(["--debug", "gobench", "stats", str(tmp_path / "missing")])


def test_a_bug_is_not_reported_as_a_user_mistake(monkeypatch):
    def broken(args):
        return {}["no such key"]  # a KeyError inside a command is a bug

    monkeypatch.setattr(cli, "cmd_engines", broken)
    with pytest.raises(KeyError):
        cli.main(["engines"])
    monkeypatch.setattr(cli, "cmd_engines", lambda args: int("not a number"))
    with pytest.raises(ValueError) as e:
        cli.main(["engines"])
    assert not isinstance(e.value, UserError)


def test_the_project_errors_are_user_errors_and_keep_their_builtin_base():
    for cls, base in ((RecordError, ValueError), (CheckpointError, ValueError), (ModelFormatError, ValueError),
                      (EngineError, RuntimeError), (BadValue, ValueError), (NotFound, FileNotFoundError),
                      (AlreadyExists, FileExistsError)):
        assert issubclass(cls, UserError) and issubclass(cls, base), cls
    with pytest.raises(UserError, match="known: a, b"):
        parse_options("x@c=1", {"a": str, "b": str}, "test")
    with pytest.raises(UserError, match="unknown player"):
        make_player("nosuchplayer")
