"""A CALVIN-like tabletop in PyBullet: a Franka Panda, three coloured blocks, a drawer and a lamp button.

The scene (metres; the robot's base at the origin, x forward, y left, the table top at z = 0):

- three 4 cm blocks (red, green, blue) at random non-overlapping positions per seed;
- a drawer: a box on a prismatic joint along x (0 = closed, 0.14 = fully open), pulled toward the
  robot by a knob on its top;
- a push button on a vertical prismatic joint held up by a position motor (a spring); each press
  toggles the lamp (a sphere drawn yellow when on, grey when off);
- per seed (``TabletopConfig.randomize``, the default) the drawer and the button stand at places drawn
  within reach and the arm starts from a drawn tool position, so that a policy must look where things are.

Tasks (CALVIN's families): ``push_block_left`` / ``push_block_right`` (the red block, along +y / -y),
``open_drawer`` / ``close_drawer``, ``turn_on_light`` / ``turn_off_light``. Success follows CALVIN: a
block moved at least 0.1 m the right way, the drawer joint moved at least 0.1 m (open: from closed;
close: to within 0.03 m of closed), the lamp in the asked state.

Actions are 7-D relative, CALVIN's ``rel_actions``: ``(dx, dy, dz, droll, dpitch, dyaw, gripper)`` in
``[-1, 1]``; the tool centre point moves ``0.02 m`` and ``0.05 rad`` per unit and step, gripper ``1`` opens,
``-1`` closes. Control runs at 30 Hz (8 physics steps of 1/240 s). Frames come from a static camera
rendered by PyBullet's TinyRenderer (no GL), any size from 64 to 200 px.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ..errors import BadValue

TASKS = ("push_block_left", "push_block_right", "open_drawer", "close_drawer", "turn_on_light", "turn_off_light")
INSTRUCTIONS = {
    "push_block_left": "push the red block to the left",
    "push_block_right": "push the red block to the right",
    "open_drawer": "pull the handle to open the drawer",
    "close_drawer": "push the handle to close the drawer",
    "turn_on_light": "press the button to turn on the light",
    "turn_off_light": "press the button to turn off the light",
}
POS_SCALE, ROT_SCALE = 0.02, 0.05  # metres / radians per unit of relative action and step
SUBSTEPS = 8  # 240 Hz physics, 30 Hz control
DRAWER_OPEN = 0.14
EE_LINK, FINGERS, ARM = 11, (9, 10), tuple(range(7))
HOME = (0.0, -0.4, 0.0, -2.4, 0.0, 2.0, 0.785)
COLOURS = {"red": (0.85, 0.1, 0.1, 1), "green": (0.1, 0.7, 0.2, 1), "blue": (0.15, 0.3, 0.9, 1)}


def _check_task(task: str) -> None:
    if task not in TASKS:
        raise BadValue(f"unknown task {task!r} (known: {', '.join(TASKS)})")


@dataclass
class TabletopConfig:
    image_size: int = 96
    max_steps: int = 150
    drawer_x: float = 0.62  # front face of the closed drawer's box centre
    drawer_y: float = 0.28
    button_xy: tuple = (0.45, -0.32)
    randomize: bool = True  # per seed: the arm's start pose, the drawer's and the button's places (within
    # reach), so that no task is one memorised trajectory; False: the fixed places above, the arm at HOME


@dataclass(frozen=True)
class Layout:
    """Where the movable furniture stands and where the tool starts, for one episode."""

    drawer: tuple[float, float]
    button: tuple[float, float]
    tcp_start: tuple[float, float, float] | None  # None: the arm stays at HOME


def sample_layout(cfg: TabletopConfig, rng: np.random.Generator) -> Layout:
    """The episode's layout: the configured places, or with ``cfg.randomize`` places drawn per seed."""
    if not cfg.randomize:
        return Layout((cfg.drawer_x, cfg.drawer_y), tuple(cfg.button_xy), None)
    drawer = (cfg.drawer_x + rng.uniform(-0.03, 0.03), rng.uniform(0.25, 0.31))
    button = (rng.uniform(0.40, 0.52), rng.uniform(-0.36, -0.27))
    tcp = (rng.uniform(0.30, 0.45), rng.uniform(-0.12, 0.12), rng.uniform(0.15, 0.25))
    return Layout(drawer, button, tcp)


class Tabletop:
    """``reset(task, seed)`` -> observation dict; ``step(action)`` -> (observation, success, done)."""

    def __init__(self, cfg: TabletopConfig | None = None):
        import pybullet as pb
        import pybullet_data

        self.cfg = cfg or TabletopConfig()
        self.pb = pb
        self.cid = pb.connect(pb.DIRECT)
        pb.setAdditionalSearchPath(pybullet_data.getDataPath(), physicsClientId=self.cid)
        self.task, self.steps = None, 0
        self.layout = sample_layout(TabletopConfig(randomize=False), np.random.default_rng(0))

    # ------------------------------------------------------------------ scene
    def _box(self, half, pos, rgba, mass=0.0, friction=0.8):
        pb, c = self.pb, self.cid
        col = pb.createCollisionShape(pb.GEOM_BOX, halfExtents=half, physicsClientId=c)
        vis = pb.createVisualShape(pb.GEOM_BOX, halfExtents=half, rgbaColor=rgba, physicsClientId=c)
        body = pb.createMultiBody(mass, col, vis, basePosition=pos, physicsClientId=c)
        pb.changeDynamics(body, -1, lateralFriction=friction, physicsClientId=c)
        return body

    def _slider(self, base_half, base_pos, link_half, link_offset, axis, lo, hi, rgba, extra=None):
        """A fixed base with one prismatic link (optionally a second box fixed on the link)."""
        pb, c = self.pb, self.cid
        shapes = [(link_half, link_offset, rgba)] + ([extra] if extra else [])
        cols = [pb.createCollisionShape(pb.GEOM_BOX, halfExtents=h, physicsClientId=c) for h, _, _ in shapes]
        viss = [pb.createVisualShape(pb.GEOM_BOX, halfExtents=h, rgbaColor=col, physicsClientId=c) for h, _, col in shapes]
        base_col = pb.createCollisionShape(pb.GEOM_BOX, halfExtents=base_half, physicsClientId=c)
        base_vis = pb.createVisualShape(pb.GEOM_BOX, halfExtents=base_half, rgbaColor=(0.5, 0.4, 0.3, 1),
                                        physicsClientId=c)
        n = len(shapes)
        body = pb.createMultiBody(
            0, base_col, base_vis, basePosition=base_pos,
            linkMasses=[0.2] + [0.02] * (n - 1), linkCollisionShapeIndices=cols, linkVisualShapeIndices=viss,
            linkPositions=[o for _, o, _ in shapes[:1]] + [np.subtract(o, shapes[0][1]).tolist() for _, o, _ in shapes[1:]],
            linkOrientations=[(0, 0, 0, 1)] * n, linkInertialFramePositions=[(0, 0, 0)] * n,
            linkInertialFrameOrientations=[(0, 0, 0, 1)] * n, linkParentIndices=[0] + [1] * (n - 1),
            linkJointTypes=[pb.JOINT_PRISMATIC] + [pb.JOINT_FIXED] * (n - 1),
            linkJointAxis=[axis] + [(0, 0, 1)] * (n - 1), physicsClientId=c)
        pb.changeDynamics(body, 0, jointLowerLimit=lo, jointUpperLimit=hi, linearDamping=4.0, physicsClientId=c)
        return body

    def _build(self):
        pb, c = self.pb, self.cid
        pb.resetSimulation(physicsClientId=c)
        pb.setGravity(0, 0, -9.81, physicsClientId=c)
        pb.setTimeStep(1 / 240, physicsClientId=c)
        self._box((0.5, 0.6, 0.025), (0.4, 0, -0.025), (0.75, 0.7, 0.6, 1))  # table top at z = 0
        self.robot = pb.loadURDF("franka_panda/panda.urdf", (0, 0, 0), useFixedBase=True, physicsClientId=c)
        for j, q in zip(ARM, HOME):
            pb.resetJointState(self.robot, j, q, physicsClientId=c)
        for j in FINGERS:
            pb.resetJointState(self.robot, j, 0.04, physicsClientId=c)
        # drawer: cabinet (base) behind, the drawer box slides toward the robot (-x) on its joint
        dx, dy = self.layout.drawer
        self.drawer = self._slider((0.1, 0.1, 0.005), (dx + 0.02, dy, 0.005), (0.08, 0.09, 0.03), (0.0, 0.0, 0.035),
                                   (-1, 0, 0), 0.0, DRAWER_OPEN, (0.6, 0.45, 0.3, 1),
                                   extra=((0.012, 0.012, 0.02), (0.0, 0.0, 0.085), (0.2, 0.2, 0.2, 1)))
        pb.setJointMotorControl2(self.drawer, 0, pb.VELOCITY_CONTROL, force=1.0, physicsClientId=c)
        bx, by = self.layout.button
        self.button = self._slider((0.04, 0.04, 0.01), (bx, by, 0.01), (0.025, 0.025, 0.01), (0, 0, 0.025),
                                   (0, 0, 1), -0.015, 0.0, (0.9, 0.9, 0.9, 1))
        pb.setJointMotorControl2(self.button, 0, pb.POSITION_CONTROL, targetPosition=0.0, force=4.0,
                                 physicsClientId=c)
        col = -1
        vis = pb.createVisualShape(pb.GEOM_SPHERE, radius=0.03, rgbaColor=(0.4, 0.4, 0.4, 1), physicsClientId=c)
        self.lamp = pb.createMultiBody(0, col, vis, basePosition=(bx + 0.12, by + 0.07, 0.03), physicsClientId=c)
        self.blocks = {}
        for name, rgba in COLOURS.items():
            self.blocks[name] = self._box((0.02, 0.02, 0.02), (0, 0, -1), rgba, mass=0.1, friction=0.6)

    # ------------------------------------------------------------------ state
    def tcp(self) -> tuple[np.ndarray, np.ndarray]:
        s = self.pb.getLinkState(self.robot, EE_LINK, computeForwardKinematics=True, physicsClientId=self.cid)
        return np.array(s[4]), np.array(self.pb.getEulerFromQuaternion(s[5]))

    def drawer_state(self) -> float:
        return float(self.pb.getJointState(self.drawer, 0, physicsClientId=self.cid)[0])

    def block_pos(self, name: str = "red") -> np.ndarray:
        return np.array(self.pb.getBasePositionAndOrientation(self.blocks[name], physicsClientId=self.cid)[0])

    def _set_lamp(self, on: bool):
        self.light = bool(on)
        self.pb.changeVisualShape(self.lamp, -1, rgbaColor=(1.0, 0.9, 0.1, 1) if on else (0.4, 0.4, 0.4, 1),
                                  physicsClientId=self.cid)

    def reset(self, task: str, seed: int = 0) -> dict:
        _check_task(task)
        rng = np.random.default_rng(seed)
        self.layout = sample_layout(self.cfg, rng)
        self._build()
        pb, c = self.pb, self.cid
        placed = []
        for name in self.blocks:
            while True:
                p = np.array([rng.uniform(0.38, 0.52), rng.uniform(-0.12, 0.12)])
                if all(np.linalg.norm(p - q) > 0.09 for q in placed):
                    break
            placed.append(p)
            pb.resetBasePositionAndOrientation(self.blocks[name], (p[0], p[1], 0.02),
                                               pb.getQuaternionFromEuler((0, 0, rng.uniform(-0.3, 0.3))),
                                               physicsClientId=c)
        drawer0 = DRAWER_OPEN * rng.uniform(0.8, 1.0) if task == "close_drawer" else 0.0
        pb.resetJointState(self.drawer, 0, drawer0, physicsClientId=c)
        self._set_lamp(task == "turn_off_light")
        self.pressed = False
        self.target_orn = np.array([math.pi, 0.0, 0.0])
        self.gripper = 1.0
        start = self.tcp()[0] if self.layout.tcp_start is None else np.array(self.layout.tcp_start)
        for _ in range(30 if self.layout.tcp_start is None else 45):
            self._actuate(start)
        self.begin_task(task)
        return self.observation()

    def begin_task(self, task: str) -> None:
        """Start ``task`` from the scene as it is (CALVIN's chains: no reset between instructions)."""
        _check_task(task)
        self.task, self.steps = task, 0
        self.start = {"block": self.block_pos(), "drawer": self.drawer_state(), "light": self.light}

    def _actuate(self, target_pos):
        pb, c = self.pb, self.cid
        q = pb.calculateInverseKinematics(self.robot, EE_LINK, target_pos, pb.getQuaternionFromEuler(self.target_orn),
                                          maxNumIterations=50, physicsClientId=c)
        for j in ARM:
            pb.setJointMotorControl2(self.robot, j, pb.POSITION_CONTROL, targetPosition=q[j], force=200,
                                     maxVelocity=1.5, physicsClientId=c)
        for j in FINGERS:
            pb.setJointMotorControl2(self.robot, j, pb.POSITION_CONTROL, targetPosition=0.04 if self.gripper > 0 else 0.0,
                                     force=40, physicsClientId=c)
        for _ in range(SUBSTEPS):
            pb.stepSimulation(physicsClientId=c)
        down = pb.getJointState(self.button, 0, physicsClientId=c)[0] < -0.008
        if down and not self.pressed:
            self._set_lamp(not self.light)
        self.pressed = down

    def step(self, action) -> tuple[dict, bool, bool]:
        a = np.clip(np.asarray(action, dtype=np.float64), -1, 1)
        pos, _ = self.tcp()
        target = pos + a[:3] * POS_SCALE
        target[2] = max(target[2], 0.005)
        self.target_orn = self.target_orn + a[3:6] * ROT_SCALE
        self.gripper = 1.0 if a[6] >= 0 else -1.0
        self._actuate(target)
        self.steps += 1
        ok = self.success()
        return self.observation(), ok, ok or self.steps >= self.cfg.max_steps

    def success(self) -> bool:
        t = self.task
        if t in ("push_block_left", "push_block_right"):
            dy = self.block_pos()[1] - self.start["block"][1]
            return dy >= 0.1 if t == "push_block_left" else dy <= -0.1
        if t == "open_drawer":
            return self.drawer_state() - self.start["drawer"] >= 0.1
        if t == "close_drawer":
            return self.start["drawer"] - self.drawer_state() >= 0.1 and self.drawer_state() < 0.03
        return self.light == (t == "turn_on_light")

    # ------------------------------------------------------------------ observations
    def render(self, size: int | None = None) -> np.ndarray:
        size = size or self.cfg.image_size
        pb = self.pb
        view = pb.computeViewMatrix((1.05, 0.0, 0.55), (0.45, 0.0, 0.0), (0, 0, 1))
        proj = pb.computeProjectionMatrixFOV(60, 1.0, 0.05, 3.0)
        img = pb.getCameraImage(size, size, view, proj, renderer=pb.ER_TINY_RENDERER, shadow=0,
                                physicsClientId=self.cid)[2]
        return np.asarray(img, dtype=np.uint8).reshape(size, size, 4)[..., :3]

    def robot_obs(self) -> np.ndarray:
        """CALVIN's 15-D robot state: tcp xyz, tcp euler, gripper width, 7 arm joints, gripper action."""
        pos, orn = self.tcp()
        js = self.pb.getJointStates(self.robot, list(ARM) + list(FINGERS), physicsClientId=self.cid)
        width = js[7][0] + js[8][0]
        return np.concatenate([pos, orn, [width], [j[0] for j in js[:7]], [self.gripper]]).astype(np.float32)

    def scene_obs(self) -> np.ndarray:
        """CALVIN's 24-D scene state: door, drawer, button, switch, lightbulb, green light, 3 blocks x 6."""
        pb, c = self.pb, self.cid
        button = pb.getJointState(self.button, 0, physicsClientId=c)[0]
        out = [0.0, self.drawer_state(), button, 0.0, float(self.light), float(self.light)]
        for name in ("red", "blue", "green"):
            p, q = pb.getBasePositionAndOrientation(self.blocks[name], physicsClientId=c)
            out += list(p) + list(pb.getEulerFromQuaternion(q))
        return np.array(out, dtype=np.float32)

    def observation(self) -> dict:
        return {"rgb_static": self.render(), "robot_obs": self.robot_obs(), "scene_obs": self.scene_obs()}

    def close(self):
        if self.cid is not None:
            self.pb.disconnect(physicsClientId=self.cid)
            self.cid = None
