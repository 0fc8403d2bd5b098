"""The PyBullet tabletop: scene, CALVIN-style actions, success rules, scripted experts."""

import numpy as np
import pytest

pytest.importorskip("pybullet")

from videoworld.robot.experts import ScriptedExpert, rollout  # noqa: E402
from videoworld.robot.tabletop import TASKS, Tabletop, TabletopConfig  # noqa: E402


@pytest.fixture(scope="module")
def env():
    e = Tabletop(TabletopConfig(image_size=64))
    yield e
    e.close()


@pytest.mark.parametrize("task", TASKS)
def test_expert_solves_every_task(env, task):
    for seed in (0, 1):
        r = rollout(env, task, seed)
        assert r["success"], (task, seed, r["steps"])


def test_observations(env):
    obs = env.reset("open_drawer", 3)
    assert obs["rgb_static"].shape == (64, 64, 3) and obs["rgb_static"].dtype == np.uint8
    assert obs["robot_obs"].shape == (15,) and obs["scene_obs"].shape == (24,)
    assert env.render(200).shape == (200, 200, 3)
    assert obs["rgb_static"].std() > 10  # a scene, not a blank frame


def test_relative_actions_move_the_tcp_at_most_two_cm_a_step(env):
    env.reset("turn_on_light", 0)
    before = env.tcp()[0]
    for _ in range(5):
        env.step([1, 0, 0, 0, 0, 0, -1])
    moved = env.tcp()[0] - before
    # each step aims 2 cm ahead of where the tcp is; the joint motors track with some lag
    assert 0.04 < moved[0] <= 0.101 and abs(moved[1]) < 0.01 and abs(moved[2]) < 0.02
    for _ in range(5):
        env.step([0, -1, 0, 0, 0, 0, -1])
    assert env.tcp()[0][1] < before[1] - 0.04


def test_seeds_randomise_and_reproduce(env):
    env.reset("push_block_left", 5)
    a = env.block_pos().copy()
    env.reset("push_block_left", 6)
    b = env.block_pos().copy()
    env.reset("push_block_left", 5)
    assert np.allclose(env.block_pos(), a) and not np.allclose(a, b)
    r1, r2 = rollout(env, "push_block_left", 5, record=True), rollout(env, "push_block_left", 5, record=True)
    np.testing.assert_array_equal(r1["frames"], r2["frames"])


def test_success_rules(env):
    env.reset("push_block_right", 2)
    assert not env.success()
    env.reset("push_block_left", 2)  # pushing the wrong way is no success
    expert = ScriptedExpert(env, "push_block_right")
    for _ in range(80):
        env.step(expert.act())
    assert env.block_pos()[1] < env.start["block"][1] - 0.1 and not env.success()
    env.reset("turn_off_light", 0)
    assert env.light and not env.success()
    env.reset("close_drawer", 0)
    assert env.drawer_state() > 0.1 and not env.success()


def test_idle_robot_does_not_succeed(env):
    for task in TASKS:
        env.reset(task, 0)
        for _ in range(20):
            _, ok, _ = env.step([0, 0, 0, 0, 0, 0, 1])
        assert not ok, task


def test_unknown_task(env):
    with pytest.raises(ValueError, match="unknown task"):
        env.reset("fly_away", 0)


def test_layouts_randomise_per_seed_within_reach_and_reproduce(env):
    """The arm's start and the drawer's and button's places change with the seed (no task is one memorised
    trajectory); the same seed gives the same scene; ``randomize=False`` keeps the fixed places and HOME."""
    starts, buttons = [], []
    for seed in range(4):
        env.reset("turn_on_light", seed)
        starts.append(env.tcp()[0].copy())
        buttons.append(env.layout.button)
        knob = np.array(env.pb.getLinkState(env.drawer, 1, physicsClientId=env.cid)[0])
        assert np.linalg.norm(knob[:2]) < 0.75 and np.hypot(*env.layout.button) < 0.65  # within the arm's reach
        assert np.linalg.norm(starts[-1] - np.array(env.layout.tcp_start)) < 0.03  # the arm went to its start
    assert len({tuple(np.round(s, 3)) for s in starts}) == 4 and len(set(buttons)) == 4
    env.reset("turn_on_light", 2)
    assert env.layout.button == buttons[2] and np.allclose(env.tcp()[0], starts[2], atol=1e-6)
    fixed = Tabletop(TabletopConfig(image_size=64, randomize=False))
    try:
        fixed.reset("turn_on_light", 0)
        a = fixed.tcp()[0].copy()
        fixed.reset("turn_on_light", 1)
        assert fixed.layout.button == TabletopConfig().button_xy and np.allclose(fixed.tcp()[0], a, atol=1e-3)
    finally:
        fixed.close()
