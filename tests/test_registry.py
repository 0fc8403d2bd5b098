"""The one plugin registry: players, oracles, robot policies, batched self-play and training tasks."""

import sys

import pytest

from videoworld.data.selfplay import BATCHED
from videoworld.errors import BadValue
from videoworld.go.oracle import ORACLES
from videoworld.go.players import PLAYERS, make_player
from videoworld.registry import Registry
from videoworld.robot.evaluate import POLICIES
from videoworld.train.recipes import ALL_TASKS


def test_a_lazy_kind_is_registered_by_importing_its_module(monkeypatch, tmp_path):
    (tmp_path / "plugin_for_registry_test.py").write_text(
        "from videoworld.go.players import register_player\n"
        "def register():\n    register_player('echo', lambda arg, seed: ('echo', arg, seed))\n")
    monkeypatch.syspath_prepend(str(tmp_path))
    monkeypatch.setitem(PLAYERS.lazy, "echo", "plugin_for_registry_test")
    assert "plugin_for_registry_test" not in sys.modules
    assert make_player("echo:x", seed=3) == ("echo", "x", 3)
    assert "plugin_for_registry_test" in sys.modules


def test_an_unknown_kind_names_the_known_ones():
    r = Registry("widget", entries={"a": 1}, lazy={"b": "nowhere"}, builtin=("z:ARG",))
    assert r.get("a") == 1 and r.get("c") is None and "b" in r and "c" not in r
    assert r.kinds() == ["z:ARG", "a", "b"]
    with pytest.raises(BadValue, match=r"unknown widget 'c:1' \(known: z:ARG, a, b\)"):
        r.require("c", "c:1")


def test_every_plugin_kind_goes_through_a_registry():
    assert {"videoworld", "video", "state", "katanet"} <= set(PLAYERS.kinds())
    assert "katanet" in ORACLES and "katanet" in BATCHED
    assert {"videoworld", "video", "actions"} <= set(POLICIES.kinds())
    assert {"tokenizer", "ldm", "transformer", "idm", "robot_idm", "robot_transformer"} <= set(ALL_TASKS.kinds())
    with pytest.raises(BadValue, match="unknown task"):
        ALL_TASKS.require("nosuchtask")
