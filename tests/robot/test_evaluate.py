"""Closed-loop evaluation, CALVIN's policy interface, chains, and the robot CLI."""

import json

import numpy as np
import pytest

pytest.importorskip("pybullet")

from videoworld.cli import main  # noqa: E402
from videoworld.robot.evaluate import evaluate, evaluate_chains, make_policy, register_policy  # noqa: E402


@pytest.mark.slow
def test_expert_and_random_bracket_the_success_rate(tmp_path):
    tasks = ("turn_on_light", "open_drawer")
    good = evaluate("tabletop", "expert", 2, tasks, videos=str(tmp_path / "v"))
    bad = evaluate("tabletop", "random", 2, tasks)
    for t in tasks:
        assert good[t]["success"] == 1.0 and good[t]["low"] > 0.1
        assert bad[t]["success"] < 1.0 and bad[t]["high"] <= 1.0
    assert sorted(p.name for p in (tmp_path / "v").iterdir()) == ["open_drawer-000-ok.gif", "turn_on_light-000-ok.gif"]


def test_any_calvin_style_policy_plugs_in():
    calls = []

    class StandStill:
        def reset(self):
            calls.append("reset")

        def step(self, obs, goal):
            assert obs["rgb_static"].shape == (64, 64, 3) and isinstance(goal, str)
            calls.append(goal)
            return np.zeros(7)

    register_policy("still", lambda arg, env, env_name, seed: StandStill())
    res = evaluate("tabletop", "still", 1, ("turn_on_light",))
    assert res["turn_on_light"]["success"] == 0.0 and calls[0] == "reset"
    assert calls[1] == "press the button to turn on the light"
    with pytest.raises(ValueError, match="unknown policy"):
        make_policy("telepathy", None, "tabletop")


def test_expert_chains():
    res = evaluate_chains("expert", 1, length=3)
    assert res["average_length"] == 3.0 and res["success_at"]["3"] == 1.0


@pytest.mark.slow
def test_cli_experts_and_eval(capsys, tmp_path):
    assert main(["robot", "experts", "--episodes", "1", "--tasks", "turn_off_light", "--json"]) == 0
    assert json.loads(capsys.readouterr().out)["tasks"] == {"turn_off_light": 1.0}
    assert main(["robot", "eval", "--policy", "random", "--episodes", "1", "--tasks", "push_block_left", "--json"]) == 0
    assert json.loads(capsys.readouterr().out)["tasks"]["push_block_left"]["episodes"] == 1
    out = tmp_path / "demos"
    assert main(["robot", "demos", "--episodes", "1", "--tasks", "turn_on_light,close_drawer", "--labelled", "1",
                 "--out", str(out), "--json"]) == 0
    meta = json.loads(capsys.readouterr().out)
    assert meta["episodes"] == 2 and meta["labelled"] == 1 and meta["failed_dropped"] == 0
    from videoworld.data.calvin import CalvinSplit

    split = CalvinSplit(out)
    assert [a["task"] for a in split.annotations()] == ["turn_on_light", "close_drawer"]
    assert split.episode(0)["rgb_static"].shape[1:] == (64, 64, 3)


def test_no_progress_leaves_stderr_to_the_log(capsys):
    args = ["robot", "eval", "--policy", "random", "--episodes", "1", "--tasks", "push_block_left",
            "--max-steps", "2", "--workers", "1", "--json"]
    assert main(args) == 0
    assert "episode" in capsys.readouterr().err
    assert main(args + ["--no-progress"]) == 0
    captured = capsys.readouterr()
    assert captured.err == "" and json.loads(captured.out)["tasks"]["push_block_left"]["episodes"] == 1


def test_evaluation_in_parallel_equals_one_process():
    """A job per task and per block of chains, each with its own environment and policy: the numbers do not
    depend on the number of simulator processes."""
    from videoworld.robot.evaluate import evaluate_all

    ticks = []
    kw = {"tasks": ("push_block_left", "turn_on_light"), "chains": 2, "max_steps": 20}
    one = evaluate_all("tabletop", "random", 2, workers=1, progress=lambda t, k: ticks.append(t), **kw)
    two = evaluate_all("tabletop", "random", 2, workers=2, **kw)
    assert one == two and set(one["tasks"]) == set(kw["tasks"]) and one["chains"]["chains"] == 2
    assert one["tasks"]["push_block_left"]["episodes"] == 2 and len(ticks) == 2 * 2 + 2
