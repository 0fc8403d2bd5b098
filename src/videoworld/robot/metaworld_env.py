"""Meta-World as the second, visually different environment (the paper's RLBench role).

A fixed task subset with Meta-World's own scripted expert policies (``metaworld.policies``); frames from
one ``mujoco.Renderer`` per environment (shadows and reflections off: 5-11 fps with them, ~150 fps
without) from the ``corner`` camera, flipped upright. Meta-World's 4-D action ``(dx, dy, dz, grip)``
maps into the tabletop's 7-D relative format as ``(dx, dy, dz, 0, 0, 0, -grip)``: zero rotation (the
Sawyer's wrist does not rotate in these tasks) and the gripper sign flipped to CALVIN's (1 open, -1
closed; Meta-World's positive grip closes). ``to_native`` inverts the map.

Needs ``pip install metaworld packaging mujoco==3.3.0`` and ``MUJOCO_GL=egl`` (set here if unset).
"""

from __future__ import annotations

import os
import warnings

import numpy as np

from ..errors import BadValue

TASKS = {
    "drawer-open": ("drawer-open-v3", "SawyerDrawerOpenV3Policy", "open the drawer"),
    "drawer-close": ("drawer-close-v3", "SawyerDrawerCloseV3Policy", "close the drawer"),
    "window-open": ("window-open-v3", "SawyerWindowOpenV3Policy", "slide the window open"),
    "window-close": ("window-close-v3", "SawyerWindowCloseV3Policy", "slide the window closed"),
    "button-press": ("button-press-topdown-v3", "SawyerButtonPressTopdownV3Policy", "press the button down"),
    "push": ("push-v3", "SawyerPushV3Policy", "push the puck to the goal"),
}


def _headless_gl() -> None:
    """MuJoCo picks its GL backend when first imported: EGL (no display) unless the user chose one."""
    os.environ.setdefault("MUJOCO_GL", "egl")


def available() -> bool:
    _headless_gl()
    try:
        import metaworld  # noqa: F401
        import mujoco  # noqa: F401
    except ImportError:
        return False
    return True


def to_calvin(a4: np.ndarray) -> np.ndarray:
    a4 = np.clip(np.asarray(a4, dtype=np.float32), -1, 1)
    return np.array([a4[0], a4[1], a4[2], 0.0, 0.0, 0.0, -a4[3]], dtype=np.float32)


def to_native(a7: np.ndarray) -> np.ndarray:
    a7 = np.asarray(a7, dtype=np.float32)
    return np.array([a7[0], a7[1], a7[2], -a7[6]], dtype=np.float32)


class MetaWorld:
    """``reset(task, seed)`` -> observation dict; ``step(action7)`` -> (observation, success, done)."""

    def __init__(self, image_size: int = 96, max_steps: int = 200, camera: str = "corner"):
        _headless_gl()
        self.image_size, self.max_steps, self.camera = image_size, max_steps, camera
        self.env = self.renderer = self.task = None

    def reset(self, task: str, seed: int = 0) -> dict:
        import gymnasium as gym
        import metaworld  # noqa: F401  (registers the environments)
        import metaworld.policies as policies
        import mujoco

        if task not in TASKS:
            raise BadValue(f"unknown Meta-World task {task!r} (known: {', '.join(TASKS)})")
        env_name, policy_name, _ = TASKS[task]
        self.close()
        # the passive checker and the scripted policies warn about Meta-World's own spaces and gains, every
        # process: nothing a user can act on
        warnings.filterwarnings("ignore", message=r"Constant\(s\) may be too high", category=UserWarning)
        self.env = gym.make("Meta-World/MT1", env_name=env_name, seed=seed, max_episode_steps=self.max_steps,
                            disable_env_checker=True)
        self.state, _ = self.env.reset(seed=seed)
        self.policy = getattr(policies, policy_name)()
        u = self.env.unwrapped
        self.renderer = mujoco.Renderer(u.model, self.image_size, self.image_size)
        for flag in (mujoco.mjtRndFlag.mjRND_SHADOW, mujoco.mjtRndFlag.mjRND_REFLECTION):
            self.renderer._scene.flags[flag] = 0
        self.task, self.steps, self.succeeded = task, 0, False
        return self.observation()

    def render(self) -> np.ndarray:
        u = self.env.unwrapped
        self.renderer.update_scene(u.data, camera=self.camera)
        return np.ascontiguousarray(self.renderer.render()[::-1])  # the corner camera renders upside down

    def observation(self) -> dict:
        s = np.asarray(self.state, dtype=np.float32)
        return {"rgb_static": self.render(), "robot_obs": s[:4], "scene_obs": s[4:]}

    def expert_action(self) -> np.ndarray:
        return to_calvin(self.policy.get_action(self.state))

    def step(self, action7) -> tuple[dict, bool, bool]:
        self.state, _, term, trunc, info = self.env.step(to_native(action7))
        self.steps += 1
        self.succeeded = self.succeeded or bool(info.get("success", 0))
        return self.observation(), self.succeeded, self.succeeded or term or trunc or self.steps >= self.max_steps

    def close(self):
        if self.renderer is not None:
            self.renderer.close()
            self.renderer = None
        if self.env is not None:
            self.env.close()
            self.env = None
