"""Meta-World wrapper: the 7-D action map and the experts (skips when Meta-World is not installed)."""

import numpy as np
import pytest

from videoworld.robot.metaworld_env import available, to_calvin, to_native


def test_action_map_round_trip():
    a4 = np.array([0.3, -0.5, 1.0, 0.7], np.float32)
    a7 = to_calvin(a4)
    assert a7.shape == (7,) and (a7[3:6] == 0).all() and a7[6] == -0.7  # CALVIN: -1 closes
    np.testing.assert_allclose(to_native(a7), a4)
    assert to_calvin(np.array([5, 0, 0, 0]))[0] == 1.0  # clipped to [-1, 1]


@pytest.mark.skipif(not available(), reason="Meta-World not installed (make test installs it)")
def test_expert_episode_and_frames():
    from videoworld.robot.experts import make_env, rollout

    env = make_env("metaworld", image_size=64)
    try:
        r = rollout(env, "drawer-open", 0, record=True)
        assert r["success"]
        assert r["frames"].shape[1:] == (64, 64, 3) and r["frames"].std() > 5
        assert r["actions"].shape[1] == 7 and (r["actions"][:, 3:6] == 0).all()
    finally:
        env.close()
