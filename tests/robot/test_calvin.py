"""CALVIN's on-disk format: our writer and the reader (synthetic episodes; no simulator needed)."""

import numpy as np
import pytest

from videoworld.data.calvin import CalvinSplit, open_dataset, write_split


def _episode(rng, T, task):
    return {"task": task, "instruction": f"do {task}", "success": True,
            "frames": rng.integers(0, 255, (T + 1, 16, 16, 3), dtype=np.uint8),
            "actions": rng.uniform(-1, 1, (T, 7)).astype(np.float32),
            "robot_obs": rng.normal(size=(T + 1, 15)).astype(np.float32),
            "scene_obs": rng.normal(size=(T + 1, 24)).astype(np.float32)}


def test_round_trip(tmp_path):
    rng = np.random.default_rng(0)
    eps = [_episode(rng, 5, "open_drawer"), _episode(rng, 3, "turn_on_light")]
    meta = write_split(tmp_path / "training", eps, labelled=1, embed=lambda texts: np.ones((len(texts), 4)))
    assert meta == {"episodes": 2, "steps": 8, "labelled": 1}
    split = CalvinSplit(tmp_path / "training")
    assert split.ep_ids.tolist() == [[0, 4], [5, 7]] and len(split) == 2
    ep = split.episode(1)
    np.testing.assert_array_equal(ep["rgb_static"], eps[1]["frames"][:3])
    np.testing.assert_array_equal(ep["rel_actions"], eps[1]["actions"])
    np.testing.assert_array_equal(ep["robot_obs"], eps[1]["robot_obs"][:3])
    # absolute action = the tcp pose reached + the gripper command
    np.testing.assert_array_equal(ep["actions"][0][:6], eps[1]["robot_obs"][1][:6])
    assert ep["actions"][0][6] == eps[1]["actions"][0][6]
    ann = split.annotations()
    assert [(a["start"], a["end"], a["task"], a["instruction"]) for a in ann] == [
        (0, 4, "open_drawer", "do open_drawer"), (5, 7, "turn_on_light", "do turn_on_light")]
    assert ann[0]["emb"].shape == (4,)
    assert split.labelled == {0}
    assert not list(tmp_path.rglob("*.tmp*"))  # written under temporary names, then renamed


def test_dataset_layouts_and_errors(tmp_path):
    rng = np.random.default_rng(1)
    write_split(tmp_path / "calvin" / "training", [_episode(rng, 2, "a")])
    write_split(tmp_path / "calvin" / "validation", [_episode(rng, 2, "b")])
    splits = open_dataset(tmp_path / "calvin")
    assert set(splits) == {"training", "validation"}
    assert set(open_dataset(tmp_path / "calvin" / "training")) == {"data"}
    (tmp_path / "calvin" / "training" / "ep_start_end_ids.npy").unlink()
    with pytest.raises(FileNotFoundError, match="ep_start_end_ids"):
        CalvinSplit(tmp_path / "calvin" / "training")
    with pytest.raises(FileNotFoundError, match="neither a CALVIN split"):
        open_dataset(tmp_path)
    bad = tmp_path / "calvin" / "validation" / "episode_0000001.npz"
    bad.write_bytes(b"not an npz")
    with pytest.raises(ValueError, match="episode_0000001.npz"):
        CalvinSplit(tmp_path / "calvin" / "validation").episode(0)
