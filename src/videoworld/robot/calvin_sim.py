"""CALVIN's own simulator (``calvin_env``, PyBullet) behind the project's environment interface.

``Calvin(CalvinConfig(scene="calvin_scene_D"))`` wraps ``calvin_env``'s ``PlayTableSimEnv`` with the same
``reset(task, seed)`` / ``step(action7)`` / ``expert_action()`` as the tabletop and Meta-World:

- **Actions**: CALVIN's own 7-D relative actions (``dx, dy, dz`` x 2 cm, ``droll, dpitch, dyaw`` x 0.05 rad,
  gripper 1 open / -1 closed; a continuous gripper value is read by its sign, as CALVIN's models do).
- **Start states** follow CALVIN's evaluation: a scene condition (slider left/right, drawer open/closed,
  lightbulb and LED on/off, each block on the table or in one of the slider's two cabinets, one or two
  blocks on the table, nothing grasped) drawn per seed among those where the task can be done, turned into
  a scene state as CALVIN's evaluation does (its two table spots for blocks, a block yaw of pi/2 +- pi/8,
  the robot's neutral pose).
- **Success** is CALVIN's own task oracle (``calvin_env.envs.tasks.Tasks``, ``new_playtable_tasks``),
  comparing the scene's information at the start of the episode with the current one.
- **Cameras**: the static camera only by default (the paper's input), rendered at ``image_size``
  (CALVIN's own is 200 px); ``gripper_camera=True`` adds CALVIN's 84 px gripper camera as ``rgb_gripper``.
- **Instructions** are CALVIN's validation annotations (``new_playtable_validation.yaml``), one per task.

Install (README, ``make calvin CALVIN=PATH_OR_URL``): ``calvin_env`` from its repository as an editable
install (its ``conf/`` and ``data/`` folders live beside the package), with ``gym``, ``hydra-core``,
``hydra-colorlog``, ``omegaconf``, ``numpy-quaternion``, ``opencv-python-headless`` and ``gitpython``.
``PlayTableSimEnv`` asks git for the commit of its own source folder and fails outside a git work tree (an
unpacked archive); the wrapper answers ``"unknown"`` there instead.
"""

from __future__ import annotations

import contextlib
import ctypes
import functools
import importlib.util
import os
import sys
import warnings
from dataclasses import dataclass
from itertools import product
from pathlib import Path

import numpy as np

from ..errors import BadValue, NotFound

# task -> (CALVIN's instruction, the scene condition it needs); the families of CALVIN's 34 tasks
TASKS = {
    "open_drawer": ("pull the handle to open the drawer", {"drawer": "closed"}),
    "close_drawer": ("push the handle to close the drawer", {"drawer": "open"}),
    "move_slider_left": ("push the sliding door to the left side", {"slider": "right"}),
    "move_slider_right": ("push the sliding door to the right side", {"slider": "left"}),
    "turn_on_lightbulb": ("use the switch to turn on the light bulb", {"lightbulb": 0}),
    "turn_off_lightbulb": ("use the switch to turn off the light bulb", {"lightbulb": 1}),
    "turn_on_led": ("press the button to turn on the led light", {"led": 0}),
    "turn_off_led": ("press the button to turn off the led light", {"led": 1}),
    "push_red_block_left": ("go push the red block left", {"red_block": "table"}),
    "push_red_block_right": ("go push the red block right", {"red_block": "table"}),
    "lift_red_block_table": ("grasp and lift the red block", {"red_block": "table"}),
}
# what each task does to the scene's condition, and CALVIN's task categories (a chain never repeats one)
EFFECTS = {"open_drawer": {"drawer": "open"}, "close_drawer": {"drawer": "closed"},
           "move_slider_left": {"slider": "left"}, "move_slider_right": {"slider": "right"},
           "turn_on_lightbulb": {"lightbulb": 1}, "turn_off_lightbulb": {"lightbulb": 0},
           "turn_on_led": {"led": 1}, "turn_off_led": {"led": 0},
           "push_red_block_left": {}, "push_red_block_right": {},
           "lift_red_block_table": {"red_block": "grasped", "grasped": 1}}
CATEGORIES = {"push_red_block_left": 1, "push_red_block_right": 1, "move_slider_left": 2, "move_slider_right": 2,
              "open_drawer": 3, "close_drawer": 3, "lift_red_block_table": 4, "turn_on_lightbulb": 8,
              "turn_off_lightbulb": 8, "turn_on_led": 8, "turn_off_led": 8}
CONDITIONS = {"led": (0, 1), "lightbulb": (0, 1), "slider": ("right", "left"), "drawer": ("closed", "open"),
              "red_block": ("table", "slider_right", "slider_left"),
              "blue_block": ("table", "slider_right", "slider_left"),
              "pink_block": ("table", "slider_right", "slider_left")}
# CALVIN's evaluation start state: the robot's neutral pose (tcp position, euler, gripper width, 7 joints,
# gripper action) and the scene's places for blocks
NEUTRAL_ROBOT = (0.02586889, -0.2313129, 0.5712808, 3.09045411, -0.02908596, 1.50013585, 0.07999963,
                 -1.21779124, 1.03987629, 2.11978254, -2.34205014, -0.87015899, 1.64119093, 0.55344928, 1.0)
BLOCK_SLIDER = {"slider_left": (-0.240851662, 0.0924044687, 0.460990009),
                "slider_right": (0.070341633, 0.0924044687, 0.460990009)}
BLOCK_TABLE = ((0.0500000896, -0.120000177, 0.459990009), (0.229995412, -0.11999514, 0.45999001))
BLOCK_YAW = (np.pi / 2 - np.pi / 8, np.pi / 2 + np.pi / 8)
POS_SCALE, ORN_SCALE = 0.02, 0.05  # metres / radians per unit of relative action and step (CALVIN's max_rel_*)


def available() -> bool:
    """Whether ``calvin_env`` and the packages its configs need are importable."""
    return all(importlib.util.find_spec(m) is not None for m in ("calvin_env", "hydra", "omegaconf", "gym"))


def start_conditions(task: str | None) -> list[dict]:
    """CALVIN's possible start conditions (one or two blocks on the table, at most one per cabinet, nothing
    grasped) in which ``task`` can be done (None: all of them)."""
    need = TASKS[task][1] if task else {}
    out = []
    for vals in product(*CONDITIONS.values()):
        c = dict(zip(CONDITIONS, vals))
        blocks = [c["red_block"], c["blue_block"], c["pink_block"]]
        if blocks.count("table") not in (1, 2) or blocks.count("slider_right") > 1 or blocks.count("slider_left") > 1:
            continue
        if all(c[k] == v for k, v in need.items()):
            out.append(c)
    return out


def chain_after(state: dict, chain) -> dict | None:
    """The condition after doing ``chain`` from ``state``, or None where a task cannot be done in turn (its
    condition unmet, something grasped) or two tasks share a category (CALVIN's ``check_sequence``)."""
    if len({CATEGORIES[t] for t in chain}) != len(chain):
        return None
    for t in chain:
        if state.get("grasped", 0) or any(state[k] != v for k, v in TASKS[t][1].items()):
            return None
        state = {**state, **EFFECTS[t]}
    return state


def _admits_chain(state: dict, length: int, done: tuple = ()) -> bool:
    """Whether some chain of ``length`` more tasks can be done from ``state`` (depth-first)."""
    if length == 0:
        return True
    for t in TASKS:
        after = chain_after(state, [*done, t]) if t not in done else None
        if after is not None and _admits_chain(state, length - 1, (*done, t)):
            return True
    return False


@functools.lru_cache(maxsize=None)
def _chain_starts(length: int) -> list[dict]:
    """The start conditions from which some chain of ``length`` tasks can be done (computed once)."""
    return [c for c in start_conditions(None) if _admits_chain(c, length)]


def sample_chain(rng: np.random.Generator, length: int = 5) -> tuple[dict, list[str]]:
    """A start condition and a chain of ``length`` tasks, drawn as CALVIN draws its evaluation sequences:
    a start condition uniformly (among those from which our tasks make a chain: with CALVIN's 34 tasks every
    one does; with these 11 the red block must start on the table), then distinct tasks uniformly until a
    chain can be done in turn."""
    starts = _chain_starts(length)
    if not starts:
        raise BadValue(f"no chain of {length} tasks of distinct categories exists among {', '.join(TASKS)}")
    start = starts[int(rng.integers(len(starts)))]
    names = list(TASKS)
    while True:
        chain = [names[i] for i in rng.choice(len(names), size=length, replace=False)]
        if chain_after(start, chain) is not None:
            return start, chain


def scene_state(cond: dict, rng: np.random.Generator) -> np.ndarray:
    """CALVIN's 24-D ``scene_obs`` for a start condition: joints (slider, drawer, button, switch), lights,
    then each block's position and euler angles (red, blue, pink)."""
    s = np.zeros(24)
    s[0] = 0.28 if cond["slider"] == "left" else 0.0
    s[1] = 0.22 if cond["drawer"] == "open" else 0.0
    s[3] = 0.088 if cond["lightbulb"] == 1 else 0.0
    s[4], s[5] = cond["lightbulb"], cond["led"]
    table = [BLOCK_TABLE[i] for i in rng.permutation(2)]
    on_table = 0
    for k, name in enumerate(("red_block", "blue_block", "pink_block")):
        where = cond[name]
        if where == "table":
            s[6 + 6 * k : 9 + 6 * k] = table[on_table]
            on_table += 1
        else:
            s[6 + 6 * k : 9 + 6 * k] = BLOCK_SLIDER[where]
        s[11 + 6 * k] = rng.uniform(*BLOCK_YAW)
    return s


@contextlib.contextmanager
def _quiet_fds():
    """Silence what PyBullet's C code and its EGL plugin print while a scene is built or closed."""
    sys.stdout.flush()
    sys.stderr.flush()
    saved = [os.dup(1), os.dup(2)]
    with open(os.devnull, "w") as null:
        try:
            os.dup2(null.fileno(), 1)
            os.dup2(null.fileno(), 2)
            yield
        finally:
            sys.stdout.flush()  # what Python and C printed meanwhile goes to the null device too (C's stdout
            sys.stderr.flush()  # is buffered when it is a file or a pipe)
            ctypes.CDLL(None).fflush(None)
            os.dup2(saved[0], 1)
            os.dup2(saved[1], 2)
            for fd in saved:
                os.close(fd)


def _commit_or_unknown(original):
    def commit(path):
        try:
            return original(path)
        except Exception:  # gitpython: not a git work tree (an unpacked archive, a plain install)
            return "unknown"
    commit.tolerant = True
    return commit


@dataclass(frozen=True)
class CalvinConfig:
    scene: str = "calvin_scene_D"
    image_size: int = 64  # the static camera's rendered size (CALVIN renders 200 px)
    gripper_camera: bool = False
    max_steps: int = 360  # CALVIN's evaluation gives each instruction 360 steps
    renderer: str = "egl"  # egl (CALVIN's: OpenGL through EGL, Mesa's llvmpipe without a GPU) or tiny (TinyRenderer)


def _compose(cfg: CalvinConfig):
    """CALVIN's data-collection config with our scene and cameras (Hydra, from the package's ``conf/``)."""
    import calvin_env
    from hydra import compose, initialize_config_dir
    from omegaconf import open_dict

    conf = Path(calvin_env.__file__).resolve().parents[1] / "conf"
    if not (conf / "config_data_collection.yaml").is_file():
        raise NotFound(f"{conf}: calvin_env's configs are not there; install calvin_env editable from its "
                       "repository (pip install -e, or `make calvin CALVIN=PATH_OR_URL`)")
    if not (conf / "scene" / f"{cfg.scene}.yaml").is_file():
        raise BadValue(f"unknown CALVIN scene {cfg.scene!r} (known: "
                       f"{', '.join(sorted(p.stem for p in (conf / 'scene').glob('calvin_scene_*.yaml')))})")
    if cfg.renderer not in ("egl", "tiny"):
        raise BadValue(f"renderer must be egl or tiny, got {cfg.renderer!r}")
    over = ["cameras=static_and_gripper", f"scene={cfg.scene}", "use_vr=false", f"env.use_egl={cfg.renderer == 'egl'}",
            f"cameras.static.width={cfg.image_size}", f"cameras.static.height={cfg.image_size}"]
    with initialize_config_dir(config_dir=str(conf), version_base=None), warnings.catch_warnings():
        warnings.simplefilter("ignore")  # Hydra: the shipped configs' defaults list lacks `_self_`
        c = compose("config_data_collection", overrides=over)
    if not cfg.gripper_camera:
        with open_dict(c):
            del c.cameras["gripper"]
    return c


def _observation(obs: dict) -> dict:
    """calvin_env's observation in our environments' keys (``rgb_gripper`` with the gripper camera)."""
    out = {"rgb_static": obs["rgb_obs"]["rgb_static"], "robot_obs": obs["robot_obs"], "scene_obs": obs["scene_obs"]}
    if "rgb_gripper" in obs["rgb_obs"]:
        out["rgb_gripper"] = obs["rgb_obs"]["rgb_gripper"]
    return out


class Calvin:
    """``reset(task, seed)`` -> observation dict; ``step(action7)`` -> (observation, success, done)."""

    def __init__(self, cfg: CalvinConfig = CalvinConfig()):
        if not available():
            raise NotFound("calvin_env is not installed: `make calvin CALVIN=PATH_OR_URL` (README, Robots)")
        with _quiet_fds(), warnings.catch_warnings():  # gym's and Hydra's notices at import: nothing to act on
            warnings.simplefilter("ignore")
            import calvin_env.envs.play_table_env as pte
            import hydra

        self.cfg, self.max_steps, self.image_size = cfg, cfg.max_steps, cfg.image_size
        if not getattr(pte.get_git_commit_hash, "tolerant", False):
            pte.get_git_commit_hash = _commit_or_unknown(pte.get_git_commit_hash)
        c = _compose(cfg)
        with _quiet_fds():
            self.env = hydra.utils.instantiate(c.env, scene_cfg=c.scene, robot_cfg=c.robot, cameras=c.cameras,
                                               show_gui=False, use_vr=False, use_scene_info=True)
        self.oracle = hydra.utils.instantiate(c.tasks)
        self.task = self.start_info = None

    def reset(self, task: str, seed: int = 0) -> dict:
        if task not in TASKS:
            raise BadValue(f"unknown CALVIN task {task!r} (known: {', '.join(TASKS)})")
        rng = np.random.default_rng(seed)
        options = start_conditions(task)
        self.reset_condition(options[int(rng.integers(len(options)))], rng)
        self.begin_task(task)
        return self.observation()

    def reset_condition(self, condition: dict, rng: np.random.Generator) -> None:
        """The scene in a start condition (``start_conditions``), the robot in its neutral pose."""
        self.condition = condition
        with _quiet_fds():  # the EGL plugin reports its GL vendor at a frame after the first reset
            self.env.reset(robot_obs=np.array(NEUTRAL_ROBOT), scene_obs=scene_state(condition, rng))
            self.env.get_camera_obs()

    def begin_task(self, task: str) -> None:
        """Start ``task`` from the scene as it is (CALVIN's chains: the next instruction, no reset)."""
        self.task, self.steps, self.succeeded = task, 0, False
        self.start_info = self.env.get_info()
        self.expert = CalvinExpert(self, task)

    def observation(self) -> dict:
        return _observation(self.env.get_obs())

    def step(self, action7) -> tuple[dict, bool, bool]:
        a = np.clip(np.asarray(action7, dtype=np.float64), -1.0, 1.0)
        a[6] = 1.0 if a[6] >= 0 else -1.0
        obs, _, _, info = self.env.step(a)  # renders the cameras once
        self.steps += 1
        done = self.oracle.get_task_info_for_set(self.start_info, info, {self.task})
        self.succeeded = self.succeeded or bool(done)
        return _observation(obs), self.succeeded, self.succeeded or self.steps >= self.max_steps

    def expert_action(self) -> np.ndarray:
        return self.expert.act()

    # the true scene, for the scripted expert
    def tcp(self) -> np.ndarray:
        return np.asarray(self.env.robot.get_observation()[0][:3])

    def link_position(self, link: str) -> np.ndarray:
        """World position of a link of the table (``drawer_link``, ``slide_link``, ``switch_link``, ...)."""
        table = self.start_info["scene_info"]["fixed_objects"]["table"]
        state = self.env.p.getLinkState(table["uid"], table["links"][link], physicsClientId=self.env.cid)
        return np.asarray(state[0])

    def block_position(self, name: str = "block_red") -> np.ndarray:
        return np.asarray(self.env.get_info()["scene_info"]["movable_objects"][name]["current_pos"])

    def block_yaw(self, name: str = "block_red") -> float:
        orn = self.env.get_info()["scene_info"]["movable_objects"][name]["current_orn"]
        return float(self.env.p.getEulerFromQuaternion(orn)[2])

    def close(self):
        if getattr(self, "env", None) is not None:
            with _quiet_fds():
                self.env.close()
            self.env.close = lambda: None  # closed: its __del__ must not disconnect (and print) again
            self.env = None


class CalvinExpert:
    """Waypoints ``(x, y, z, gripper, dwell)`` (or functions giving one at every step) from the true scene at
    the task's start, followed in straight
    lines with relative actions (the arm's target moves at most 2 cm per step and axis; the orientation stays
    the neutral pose's).
    A waypoint is reached when the tool is within ``tol`` of it, or when the arm has stopped short of it
    (pressing, pushing against a stop), and then held for ``dwell`` steps (the gripper closing)."""

    def __init__(self, env: Calvin, task: str, tol: float = 0.01):
        self.env, self.task, self.tol = env, task, tol
        self.roll = self.yaw = 0.0  # the tool's roll and yaw from the neutral pose's, reached on the way
        self.plan = self._leave() + self._plan()
        self.k, self.still, self.held, self.last = 0, 0, 0, None

    def _plan(self) -> list:
        e, t = self.env, self.task
        up = 0.60  # travel height, above the table's shelves' fronts
        if t in ("open_drawer", "close_drawer"):
            x, y, z = e.link_position("drawer_link") + DRAWER_HANDLE
            if t == "open_drawer":
                return [(x, y, up, 1, 0), (x, y, z + 0.05, 1, 0), (x, y, z, 1, 0), (x, y, z, -1, 6),
                        (x, y - 0.20, z, -1, 0), (x, y - 0.20, z, 1, 4), (x, y - 0.25, up, 1, 0)]
            return [(x, y - 0.05, up, -1, 0), (x, y - 0.05, z, -1, 0), (x, y + 0.26, z, -1, 0), (x, y - 0.05, up, -1, 0)]
        if t in ("move_slider_left", "move_slider_right"):
            x, y, z = e.link_position("slide_link") + SLIDER_HANDLE
            d = SLIDER_LEFT if t == "move_slider_left" else -SLIDER_LEFT
            y += 0.02  # the fingers inside the handle's depth, beside its bar
            return [(x - d * 0.05, y - 0.08, z, -1, 0), (x - d * 0.05, y, z, -1, 0),
                    (x + d * 0.28, y, z, -1, 0), (x + d * 0.28, y - 0.08, z, -1, 0)]
        if t == "turn_on_lightbulb":  # lift the bar from below, up and back along its slide
            a = e.link_position("switch_link") + SWITCH_HANDLE - np.array([0.0, 0.0, 0.035])
            b, out = a + 0.12 * SWITCH_AXIS, np.array([0.0, -0.07, 0.0])
            return [(*(a + out), -1, 0), (*a, -1, 0), (*b, -1, 0), (*(b + out), -1, 0)]
        if t == "turn_off_lightbulb":  # press the raised bar down and forward from above its front edge; the
            x, y, z = e.link_position("switch_link") + SWITCH_HANDLE  # tool tilted forward (it is out of
            x -= 0.02  # reach pointing straight down), a little left of the bar's middle
            self.roll = -0.5
            # creep onto the bar's top front edge, then follow the edge down its slide past the halfway point
            return [(x, y - 0.095, z + 0.047, -1, 0), (x, y - 0.015, z + 0.047, -1, 20),
                    (x, y - 0.046, z - 0.06, -1, 10), (x, y - 0.12, z - 0.06, -1, 0)]
        if t in ("turn_on_led", "turn_off_led"):
            x, y, z = e.link_position("button_link") + BUTTON_TOP
            return [(x, y, z + 0.08, -1, 0), (x, y, z - 0.03, -1, 0), (x, y, z + 0.10, -1, 0)]
        if t in ("push_red_block_left", "push_red_block_right"):
            x, y, z = e.block_position("block_red")
            d = -1.0 if t == "push_red_block_left" else 1.0  # CALVIN: right is +x
            # CALVIN counts 0.1 m; to the right, a longer push sends a block at the table's end out of reach
            end = x + (0.10 if d > 0 else -0.15)
            return [(x - d * 0.07, y, up, -1, 0), (x - d * 0.07, y, z + 0.02, -1, 0),
                    (end, y, z + 0.02, -1, 0), (end, y, up, -1, 0)]
        if t == "lift_red_block_table":  # the block's place read at every step until the fingers close on it
            self.yaw = self._grasp_yaw()                     # (a block pushed just before may still slide)
            b = lambda dz, g, n=0: lambda: (*(e.block_position("block_red") + (0, 0, dz)), g, n)  # noqa: E731
            x, y, z = e.block_position("block_red")
            return [b(up - z, 1), b(0.02, 1), b(0.02, -1, 8), (x, y, z + 0.15, -1, 0)]
        raise BadValue(f"no scripted expert for {t!r}")

    def _leave(self) -> list:
        """Where the last task of a chain ended (its success can come before the tool withdraws): out from
        under the shelves, then up to travel height, before anything else."""
        x, y, z = self.env.tcp()
        if z >= 0.55:
            return []
        return ([(x, y - 0.08, z, -1, 0)] if y > -0.08 else []) + [(x, min(y, -0.08), 0.60, -1, 0)]

    def _grasp_yaw(self) -> float:
        """The tool's yaw from neutral for grasping the red block: the fingers square to its faces (a push
        turns it), and of the two square ways the one whose fingers open away from the nearest other block."""
        e = self.env
        square = (e.block_yaw("block_red") - np.pi / 2 + np.pi / 4) % (np.pi / 2) - np.pi / 4
        options = (square, square - np.pi / 2 if square > 0 else square + np.pi / 2)
        here = e.block_position("block_red")[:2]
        others = [e.block_position(b)[:2] - here for b in ("block_blue", "block_pink")]
        near = min(others, key=np.linalg.norm)
        if np.linalg.norm(near) > 0.10:
            return options[0]
        # the fingers open along x at the neutral yaw: turned by a, along (cos a, sin a)
        return min(options, key=lambda a: abs(np.dot((np.cos(a), np.sin(a)), near / np.linalg.norm(near))))

    def act(self) -> np.ndarray:
        tcp = self.env.tcp()
        moved = self.last is None or np.linalg.norm(tcp - self.last) > 1e-3
        self.still = 0 if moved else self.still + 1
        self.last = tcp
        while self.k < len(self.plan):
            step = self.plan[self.k]
            wp = np.asarray(step() if callable(step) else step, dtype=np.float64)
            if np.linalg.norm(wp[:3] - tcp) > self.tol and self.still < 6:
                break
            if self.held < wp[4]:
                self.held += 1
                break
            self.k, self.still, self.held = self.k + 1, 0, 0
        if self.k >= len(self.plan):  # done: hold still, the gripper as the plan left it
            last = self.plan[-1]
            return np.array([0, 0, 0, 0, 0, 0, (last() if callable(last) else last)[3]], dtype=np.float64)
        robot = self.env.env.robot
        delta = (wp[:3] - np.asarray(robot.target_pos)) / POS_SCALE
        delta /= max(1.0, float(np.abs(delta).max()))  # along the straight line to the waypoint
        roll = np.clip((NEUTRAL_ROBOT[3] + self.roll - float(robot.target_orn[0])) / ORN_SCALE, -1.0, 1.0)
        yaw = np.clip((NEUTRAL_ROBOT[5] + self.yaw - float(robot.target_orn[2])) / ORN_SCALE, -1.0, 1.0)
        return np.concatenate([delta, [roll, 0.0, yaw, wp[3]]])

    @property
    def finished(self) -> bool:
        return self.k >= len(self.plan)


# the scene's handles, from their links' origins (found by casting rays at scene D's table), and the
# directions that move them
DRAWER_HANDLE = np.array([0.0, -0.175, 0.013])  # the drawer's bar, front centre
SLIDER_HANDLE = np.array([0.28, -0.095, -0.033])  # the sliding door's vertical handle
SLIDER_LEFT = -1.0  # the door's "left" (joint 0.28) lies toward -x
SWITCH_HANDLE = np.array([0.0, -0.009, 0.005])  # the switch's bar, centre
SWITCH_AXIS = np.array([0.0, 0.5, 0.866])  # the switch slides up and back to turn the bulb on
BUTTON_TOP = np.array([0.0, 0.0, 0.037])  # the button's top face
