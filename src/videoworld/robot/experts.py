"""Scripted experts: waypoints from the true scene state on the tabletop (followed with CALVIN-style
relative actions, at most 2 cm per step per axis, gripper closed as a pusher), Meta-World's own policies,
and waypoints in CALVIN's own scene (``calvin_sim.CalvinExpert``). Their rollouts are the demonstrations: the frames are the unlabeled video, the actions are kept
for the small labelled subset that trains the IDM.
"""

from __future__ import annotations

from dataclasses import replace

import numpy as np

from ..errors import BadValue
from .calvin_sim import TASKS as CALVIN
from .calvin_sim import Calvin, CalvinConfig
from .metaworld_env import TASKS as MW
from .metaworld_env import MetaWorld, available
from .tabletop import INSTRUCTIONS, POS_SCALE, TASKS, Tabletop, TabletopConfig

ENVS = ("tabletop", "metaworld", "calvin", "calvin-tiny")  # task names resolve in this order (CALVIN's drawer tasks: name the env)
# CALVIN's own simulator by renderer: EGL as CALVIN renders, or PyBullet's TinyRenderer (same physics and
# scene, a plainer image; ~2.6x faster on a CPU at 64 px, benchmarks/robot_demos.py --env calvin)
CALVIN_ENVS = {"calvin": "egl", "calvin-tiny": "tiny"}


def make_env(name: str, image_size: int = 96, max_steps: int | None = None):
    """The environment ``name``; ``max_steps`` overrides its episode limit (tabletop 150, Meta-World 200,
    CALVIN 360)."""
    if name == "tabletop":
        cfg = TabletopConfig(image_size=image_size)
        return Tabletop(cfg if max_steps is None else replace(cfg, max_steps=max_steps))
    if name == "metaworld":
        if not available():
            raise RuntimeError("Meta-World is not installed: pip install metaworld packaging mujoco==3.3.0")
        return MetaWorld(image_size=image_size, **({} if max_steps is None else {"max_steps": max_steps}))
    if name in CALVIN_ENVS:
        cfg = CalvinConfig(image_size=image_size, renderer=CALVIN_ENVS[name])
        return Calvin(cfg if max_steps is None else replace(cfg, max_steps=max_steps))
    raise BadValue(f"unknown environment {name!r} (known: {', '.join(ENVS)})")


def env_tasks(name: str) -> tuple:
    if name == "metaworld":
        return tuple(MW)
    if name in CALVIN_ENVS:
        return tuple(CALVIN)
    return TASKS


def instruction(env_name: str, task: str) -> str:
    if env_name == "metaworld":
        return MW[task][2]
    if env_name in CALVIN_ENVS:
        return CALVIN[task][0]
    return INSTRUCTIONS[task]


class MetaWorldExpert:
    finished = False

    def __init__(self, env):
        self.env = env

    def act(self) -> np.ndarray:
        return self.env.expert_action()


def expert_for(env, task: str):
    """The expert of ``task`` in ``env`` just reset for it."""
    if isinstance(env, Calvin):
        return env.expert  # made by reset, from the scene's true state
    return ScriptedExpert(env, task) if isinstance(env, Tabletop) else MetaWorldExpert(env)


class ScriptedExpert:
    def __init__(self, env: Tabletop, task: str, tolerance: float = 0.012):
        self.env, self.task, self.tol = env, task, tolerance
        self.plan = self._plan()
        self.k = 0

    def _knob(self) -> np.ndarray:
        pb, e = self.env.pb, self.env
        return np.array(pb.getLinkState(e.drawer, 1, physicsClientId=e.cid)[0])

    def _plan(self) -> list:
        """Waypoints: functions of the scene (evaluated when reached, so a moving drawer is followed). The
        tcp first rises to travel height, so a task started where another ended does not sweep the scene."""
        pos = self.env.tcp()[0]
        lift = [lambda: (pos[0], pos[1], 0.17)] if pos[2] < 0.15 else []
        return lift + self._task_plan()

    def _task_plan(self) -> list:
        e, t = self.env, self.task
        if t in ("push_block_left", "push_block_right"):
            side = -1.0 if t == "push_block_left" else 1.0  # start on the far side of the push
            b = e.block_pos()
            return [lambda: (b[0], b[1] + side * 0.075, 0.10), lambda: (b[0], b[1] + side * 0.075, 0.02),
                    lambda: (b[0], b[1] - side * 0.13, 0.02), lambda: (b[0], b[1] - side * 0.13, 0.10)]
        if t in ("open_drawer", "close_drawer"):
            k = self._knob()
            side = 1.0 if t == "open_drawer" else -1.0  # open: behind the knob, pull; close: in front, push
            return [lambda: (k[0] + side * 0.035, k[1], 0.17), lambda: (k[0] + side * 0.035, k[1], 0.085),
                    lambda: (k[0] - side * 0.16, k[1], 0.085), lambda: (k[0] - side * 0.16, k[1], 0.17)]
        bx, by = e.layout.button
        return [lambda: (bx, by, 0.12), lambda: (bx, by, 0.015), lambda: (bx, by, 0.12)]

    def act(self) -> np.ndarray:
        pos, _ = self.env.tcp()
        while self.k < len(self.plan):
            wp = np.array(self.plan[self.k]())
            if np.linalg.norm(wp - pos) > self.tol:
                break
            self.k += 1
        if self.k >= len(self.plan):
            return np.array([0, 0, 0, 0, 0, 0, -1.0])
        delta = np.clip((wp - pos) / POS_SCALE, -1.0, 1.0)
        return np.concatenate([delta, [0.0, 0.0, 0.0, -1.0]])

    @property
    def finished(self) -> bool:
        return self.k >= len(self.plan)


def rollout(env: Tabletop, task: str, seed: int, record: bool = False) -> dict:
    """One expert episode: success, steps, and (``record``) frames, actions, robot/scene states."""
    obs = env.reset(task, seed)
    expert = expert_for(env, task)
    frames, actions, robot, scene = [obs["rgb_static"]] if record else [], [], [obs["robot_obs"]], [obs["scene_obs"]]
    ok = False
    idle = 0
    while True:
        a = expert.act()
        obs, ok, done = env.step(a)
        if record:
            frames.append(obs["rgb_static"])
        actions.append(a)
        robot.append(obs["robot_obs"])
        scene.append(obs["scene_obs"])
        idle = idle + 1 if expert.finished else 0
        if done or idle > 10:
            break
    out = {"task": task, "seed": seed, "success": bool(ok), "steps": len(actions)}
    if record:
        out.update(frames=np.stack(frames), actions=np.stack(actions).astype(np.float32),
                   robot_obs=np.stack(robot), scene_obs=np.stack(scene))
    return out


def expert_success(episodes: int, env_name: str = "tabletop", tasks=None, seed: int = 0, progress=None) -> dict:
    """Success rate of the scripted expert on every task over ``episodes`` seeded episodes."""
    env = make_env(env_name, image_size=64)
    tasks = tasks or env_tasks(env_name)
    try:
        rates = {}
        for t in tasks:
            wins = 0
            for k in range(episodes):
                wins += rollout(env, t, seed + k)["success"]
                if progress:
                    progress(t, k)
            rates[t] = wins / episodes
        return rates
    finally:
        env.close()


def env_of(task: str) -> str:
    """The environment a task belongs to (task names are distinct across environments)."""
    for name in ENVS:
        if task in env_tasks(name):
            return name
    raise BadValue(f"unknown robot task {task!r} (tabletop: {', '.join(TASKS)}; metaworld: "
                   f"{', '.join(env_tasks('metaworld'))}; calvin: {', '.join(CALVIN)})")
