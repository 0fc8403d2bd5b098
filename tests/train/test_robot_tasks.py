"""Robot LDM (H = 10) and robot IDM through the one trainer, on a tiny synthetic CALVIN split."""

import json

import numpy as np

from videoworld.cli import main
from videoworld.data.calvin import write_split


def _episodes(n=4, T=14, seed=0):
    rng = np.random.default_rng(seed)
    out = []
    for _ in range(n):
        frames = np.zeros((T + 1, 32, 32, 3), np.uint8)
        actions = np.zeros((T, 7), np.float32)
        x = 4
        for t in range(T + 1):  # a square moving right: the action is its velocity
            frames[t, 12:20, x:x + 6] = 255
            if t < T:
                step = int(rng.integers(0, 2))
                actions[t, 0] = 1.0 if step else -1.0
                x = min(max(x + (1 if step else -1), 0), 26)
        out.append({"task": "move", "instruction": "move the square", "frames": frames, "actions": actions,
                    "robot_obs": np.zeros((T + 1, 15), np.float32), "scene_obs": np.zeros((T + 1, 24), np.float32)})
    return out


def test_train_robot_ldm_then_idm(tmp_path, capsys):
    data = tmp_path / "demos"
    write_split(data, _episodes(), labelled=2)
    ldm = tmp_path / "ldm"
    assert main(["train", "robot_ldm", "--preset", "tiny", "--data", str(data), "--out", str(ldm), "--steps", "6",
                 "--no-progress"]) == 0
    ev = json.loads((ldm / "eval_robot_ldm.json").read_text())
    assert ev["val_loss"] > 0 and ev["codes_used"] >= 1
    idm = tmp_path / "idm"
    assert main(["train", "robot_idm", "--preset", "tiny", "--data", str(data), "--out", str(idm), "--ldm", str(ldm),
                 "--steps", "6", "--no-progress"]) == 0
    ev = json.loads((idm / "eval_robot_idm.json").read_text())
    assert ev["val_loss"] > 0 and 0.0 <= ev["xyz_direction_accuracy"] <= 1.0


def test_train_the_bc_reference_with_shifted_frames(tmp_path):
    from videoworld.models.checkpoint import load_model

    data = tmp_path / "demos"
    write_split(data, _episodes(), labelled=2, embed=lambda texts: np.ones((len(texts), 384)))  # a fixed "embedding"
    run = tmp_path / "bc"
    assert main(["train", "robot_bc", "--preset", "tiny-all", "--data", str(data), "--out", str(run), "--steps", "4",
                 "--shift", "2", "--no-progress"]) == 0
    ev = json.loads((run / "eval_robot_bc.json").read_text())
    assert ev["val_loss"] > 0
    _, meta = load_model(str(run), kind="robot_bc")
    assert json.loads(meta["shift"]) == 2 and json.loads(meta["all_actions"]) is True
