"""Robot clips from a CALVIN split: padding, the labelled mask, instructions."""

import numpy as np
import torch

from videoworld.data.calvin import write_split
from videoworld.data.robot_clips import RobotClipDataset


def _episode(rng, T, task):
    frames = np.zeros((T + 1, 16, 16, 3), np.uint8)
    frames[:, 0, 0, 0] = np.arange(T + 1) * 10  # frame index readable from one pixel
    return {"task": task, "instruction": f"do {task}", "frames": frames,
            "actions": rng.uniform(-1, 1, (T, 7)).astype(np.float32),
            "robot_obs": np.zeros((T + 1, 15), np.float32), "scene_obs": np.zeros((T + 1, 24), np.float32)}


def test_clips(tmp_path):
    rng = np.random.default_rng(0)
    eps = [_episode(rng, 6, "open_drawer"), _episode(rng, 4, "turn_on_light")]
    write_split(tmp_path, eps, labelled=1, embed=lambda texts: np.eye(len(texts), 8))
    ds = RobotClipDataset(tmp_path, horizon=3, size=16)
    assert len(ds) == 6 + 4 and ds.tasks == ["open_drawer", "turn_on_light"]
    it = ds[4]  # episode 0, step 4 of steps 0..5: frames 4, 5, 5, 5
    idx = ((it["frames"][:, 0, 0, 0] + 1) * 127.5 / 10).round().long().tolist()
    assert idx == [4, 5, 5, 5]
    assert it["action_mask"].tolist() == [1.0, 0.0, 0.0]  # only 4 -> 5 is a real transition
    assert torch.allclose(it["actions"][0], torch.from_numpy(eps[0]["actions"][4]))
    assert it["instruction"].tolist() == np.eye(2, 8)[0].tolist() and int(it["task"]) == 0
    other = ds[7]  # episode 1 (not labelled): actions hidden from training by the mask
    assert other["action_mask"].sum() == 0 and int(other["task"]) == 1
    assert len(RobotClipDataset(tmp_path, horizon=3, size=16, labelled_only=True)) == 6
    big = RobotClipDataset(tmp_path, horizon=2, size=32)
    assert big[0]["frames"].shape == (3, 3, 32, 32)


def test_the_episode_cache_holds_a_small_split_whole(tmp_path):
    from videoworld.data.calvin import CalvinSplit
    from videoworld.data.robot_clips import episodes_in_budget

    rng = np.random.default_rng(0)
    write_split(tmp_path, [_episode(rng, 6, "open_drawer") for _ in range(3)])
    split = CalvinSplit(tmp_path)
    step = sum(v.nbytes for v in split.step(0).values())  # one step's decoded arrays
    steps = int(split.ep_ids[0, 1] - split.ep_ids[0, 0] + 1)  # every episode as long
    assert episodes_in_budget(split, steps * step * 100, least=1) == 100
    assert episodes_in_budget(split, step, least=64) == 64  # a long release keeps the floor
