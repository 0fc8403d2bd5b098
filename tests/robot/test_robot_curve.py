"""Robot learning curves: every checkpoint of a run played closed-loop on the same seeds, beside its validation."""

import json

import numpy as np
import pytest

from videoworld.cli import main
from videoworld.data.calvin import write_split
from videoworld.errors import BadValue
from videoworld.robot.curve import pooled_success, read_robot_curve, robot_curve, validation_curve


def test_success_is_pooled_over_every_episode():
    r = pooled_success({"a": {"success": 0.5, "episodes": 4}, "b": {"success": 0.0, "episodes": 6}})
    assert r["episodes"] == 10 and r["success"] == pytest.approx(0.2)
    assert r["success_ci"][0] < 0.2 < r["success_ci"][1]


def test_a_plan_regressing_run_is_drawn_by_its_plan_mse(tmp_path):
    # an action-oracle's val_loss adds its frame tokens' loss; the figure shows the loss of the actions it executes
    (tmp_path / "config.json").write_text(json.dumps({"train": {"batch_size": 2}}))
    (tmp_path / "train.csv").write_text("step,loss,samples_per_s\n10,1.0,1.0\n20,0.5,1.0\n")
    (tmp_path / "eval.csv").write_text("step,val_loss,val_frame_loss,val_plan_mse\n10,6.1,6.0,0.1\n20,6.5,6.45,0.05\n")
    assert validation_curve(tmp_path) == [(pytest.approx(1 / 3, abs=1e-3), 0.1), (pytest.approx(2 / 3, abs=1e-3), 0.05)]
    (tmp_path / "eval.csv").write_text("step,val_loss\n10,0.2\n20,0.1\n")
    assert [v for _, v in validation_curve(tmp_path)] == [0.2, 0.1]


def _split(folder):
    rng = np.random.default_rng(0)
    eps = [{"task": "push_block_left", "instruction": "push the block to the left",
            "frames": rng.integers(0, 255, (9, 32, 32, 3), dtype=np.uint8),
            "actions": rng.uniform(-1, 1, (8, 7)).astype(np.float32),
            "robot_obs": np.zeros((9, 15), np.float32), "scene_obs": np.zeros((9, 24), np.float32)} for _ in range(3)]
    write_split(folder, eps, labelled=3, embed=lambda texts: np.ones((len(texts), 384)))


def test_a_curve_row_per_checkpoint_resumes_and_draws(tmp_path, monkeypatch):
    data, run = tmp_path / "demos", tmp_path / "bc"
    _split(data)
    assert main(["train", "robot_bc", "--preset", "tiny-all", "--data", str(data), "--out", str(run), "--steps", "4",
                 "--ckpt-every", "2", "--eval-every", "2", "--log-every", "1", "--no-progress"]) == 0
    with pytest.raises(BadValue, match="ckpt"):
        robot_curve(run, "bc:RUN", "tabletop", ["push_block_left"], 1)
    rows = robot_curve(run, "bc:{ckpt}", "tabletop", ["push_block_left"], 1, max_steps=3)
    assert [r["step"] for r in rows] == [2, 4]
    for r in rows:
        assert r["episodes"] == 1 and r["success"] in (0.0, 1.0) and r["val_loss"] > 0
        assert set(r["tasks"]) == {"push_block_left"} and r["minutes"] is not None
    assert read_robot_curve(run) == rows
    # a second call finds every row and plays nothing
    monkeypatch.setattr("videoworld.robot.curve.evaluate_all", lambda *a, **k: pytest.fail("replayed a checkpoint"))
    assert robot_curve(run, "bc:{ckpt}", "tabletop", ["push_block_left"], 1, max_steps=3) == rows
    fig = tmp_path / "curve.png"
    assert main(["robot", "curve", "--run", str(run), "--policy", "bc:{ckpt}", "--env", "tabletop", "--tasks",
                 "push_block_left", "--episodes", "1", "--max-steps", "3", "--workers", "1", "--figure", str(fig),
                 "--beside", f"again={run}", "--json"]) == 0
    assert fig.stat().st_size > 0
    assert json.loads((run / "robot_curve.json").read_text())["rows"] == rows
