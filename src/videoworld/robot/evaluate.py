"""Closed-loop evaluation: success rate per task with a 95% interval, CALVIN-style chains, episode videos.

Every policy implements CALVIN's interface, ``reset()`` and ``step(obs, goal) -> 7-D relative action``
(``obs``: ``rgb_static``, ``robot_obs``, ``scene_obs``; ``goal``: the language instruction), so a policy
written for this module runs in CALVIN's official evaluation too, and the other way round. Specs:
``expert`` (the scripted expert, privileged scene state: the upper bound) and ``random`` (uniform
actions: the floor); the learned ``videoworld:RUN@idm=IDM``, ``video:RUN@idm=IDM`` and ``actions:RUN``
(``robot.policy``). Other policies register with ``register_policy``.

Chains (tabletop): five instructions in a row without resetting the scene, each drawn among the tasks
feasible in the current state (a closed drawer can only be opened, a lit lamp only turned off, ...);
a chain stops at the first failure; the score is the average number of tasks completed (CALVIN's
"average length", 0-5).
"""

from __future__ import annotations

from concurrent.futures import as_completed
from pathlib import Path
from typing import Callable, Protocol

import numpy as np

from ..io import atomic_path
from ..registry import Registry
from ..specs import parse_spec
from ..stats import mean_interval, wilson
from .calvin_sim import sample_chain
from .experts import CALVIN_ENVS, env_tasks, expert_for, instruction, make_env
from .language import embedding_pool


class Policy(Protocol):
    def reset(self) -> None: ...

    def step(self, obs: dict, goal: str) -> np.ndarray: ...


class ExpertPolicy:
    """The scripted expert behind CALVIN's interface (it reads the true scene; the goal names the task)."""

    def __init__(self, env, env_name: str):
        self.env, self.env_name = env, env_name
        self.by_goal = {instruction(env_name, t): t for t in env_tasks(env_name)}
        self.expert, self.goal = None, None

    def reset(self) -> None:
        self.expert, self.goal = None, None

    def step(self, obs: dict, goal: str) -> np.ndarray:
        if goal != self.goal or self.expert is None:
            self.expert, self.goal = expert_for(self.env, self.by_goal[goal]), goal
        return self.expert.act()


class RandomPolicy:
    def __init__(self, seed: int = 0):
        self.seed = seed
        self.rng = np.random.default_rng(seed)

    def reset(self) -> None:
        pass

    def step(self, obs: dict, goal: str) -> np.ndarray:
        a = self.rng.uniform(-1, 1, 7)
        a[3:6] = 0.0
        return a


# ``factory(arg, env, env_name, seed) -> Policy`` per learned kind (spec ``kind[:RUN@...]``); the learned
# policies register themselves when first asked for
POLICIES: Registry[Callable] = Registry("policy", builtin=("expert", "random"),
                                        lazy={**dict.fromkeys(("videoworld", "video", "actions"), "videoworld.robot.policy"),
                                              "bc": "videoworld.robot.bc"})
register_policy = POLICIES.register


def make_policy(spec: str, env, env_name: str, seed: int = 0) -> Policy:
    kind, arg = parse_spec(spec)
    if kind == "expert":
        return ExpertPolicy(env, env_name)
    if kind == "random":
        return RandomPolicy(seed)
    return POLICIES.require(kind, spec)(arg, env, env_name, seed)


def evaluation_pool(workers: int, env_names, policy_specs):
    """A process pool for evaluation jobs: where a learned policy (one that reads the instruction) is among
    ``policy_specs``, its workers start knowing the embedding of every task's instruction in ``env_names``."""
    learned = any(parse_spec(spec)[0] not in ("expert", "random") for spec in policy_specs)
    texts = [instruction(e, t) for e in dict.fromkeys(env_names) for t in env_tasks(e)] if learned else []
    return embedding_pool(workers, texts)


def _save_video(frames: list, path: Path) -> None:
    import imageio.v3 as iio

    with atomic_path(path) as tmp:
        iio.imwrite(tmp, np.stack(frames), extension=path.suffix, duration=1000 / 15, loop=0)


def run_episode(env, policy: Policy, task: str, goal: str, seed: int, frames: list | None = None) -> tuple[bool, int]:
    obs = env.reset(task, seed)
    policy.reset()
    if frames is not None:
        frames.append(obs["rgb_static"])
    steps, ok = 0, False
    while True:
        obs, ok, done = env.step(policy.step(obs, goal))
        steps += 1
        if frames is not None:
            frames.append(obs["rgb_static"])
        if done:
            return ok, steps


def evaluate(env_name: str, policy_spec: str, episodes: int, tasks=None, seed: int = 1000, videos: str | None = None,
             n_videos: int = 1, image_size: int = 64, progress=None, max_steps: int | None = None) -> dict:
    """Success rate per task (seeds ``seed .. seed+episodes-1``, disjoint from demo seeds 0..) with intervals;
    ``max_steps`` overrides the environment's episode limit."""
    env = make_env(env_name, image_size=image_size, max_steps=max_steps)
    tasks = tasks or env_tasks(env_name)
    policy = make_policy(policy_spec, env, env_name, seed)
    out = {}
    try:
        for t in tasks:
            wins, lengths = 0, []
            for k in range(episodes):
                frames = [] if videos and k < n_videos else None
                ok, steps = run_episode(env, policy, t, instruction(env_name, t), seed + k, frames)
                wins += ok
                lengths.append(steps)
                if frames:
                    _save_video(frames, Path(videos) / f"{t}-{k:03d}-{'ok' if ok else 'fail'}.gif")
                if progress:
                    progress(t, k)
            lo, hi = wilson(wins, episodes)
            out[t] = {"success": float(wins / episodes), "low": float(lo), "high": float(hi), "episodes": episodes,
                      "mean_steps": float(np.mean(lengths))}
    finally:
        env.close()
    return out


# ------------------------------------------------------------------------------------------------ chains
def feasible_tasks(env) -> list[str]:
    """Tabletop tasks that make sense in the current scene state."""
    out = ["push_block_left", "push_block_right"]
    out.append("close_drawer" if env.drawer_state() > 0.1 else "open_drawer")
    out.append("turn_off_light" if env.light else "turn_on_light")
    return out


def _chain(env_name: str, env, seed: int, length: int):
    """Set the scene for a chain and yield its tasks in turn: on the tabletop each drawn among those that
    make sense in the scene as it is; in CALVIN the whole chain drawn first, as CALVIN's evaluation does."""
    rng = np.random.default_rng(seed)
    if env_name in CALVIN_ENVS:
        start, tasks = sample_chain(rng, length)
        env.reset_condition(start, rng)
        yield from tasks
        return
    env.reset("open_drawer", seed)
    for _ in range(length):
        yield str(rng.choice(feasible_tasks(env)))


def chain_lengths(policy_spec: str, chains: int, length: int = 5, seed: int = 2000, image_size: int = 64,
                  videos: str | None = None, progress=None, env_name: str = "tabletop",
                  max_steps: int | None = None) -> list[int]:
    """How many tasks in a row each chain (seeds ``seed .. seed+chains-1``) completed, the first one filmed;
    ``max_steps`` overrides the environment's limit per task."""
    env = make_env(env_name, image_size=image_size, max_steps=max_steps)
    policy = make_policy(policy_spec, env, env_name, seed)
    completed = []
    try:
        for c in range(chains):
            frames = [] if videos and c == 0 else None
            done_tasks = 0
            for task in _chain(env_name, env, seed + c, length):
                env.begin_task(task)
                policy.reset()
                obs, ok = env.observation(), False
                while True:
                    obs, ok, done = env.step(policy.step(obs, instruction(env_name, task)))
                    if frames is not None:
                        frames.append(obs["rgb_static"])
                    if done:
                        break
                if not ok:
                    break
                done_tasks += 1
            completed.append(done_tasks)
            if frames:
                _save_video(frames, Path(videos) / f"chain-{c:03d}-{done_tasks}of{length}.gif")
            if progress:
                progress("chain", c)
    finally:
        env.close()
    return completed


def summarise_chains(completed: list[int], length: int) -> dict:
    """CALVIN's scores of chains: the average length (95% interval) and the share completing 1..length."""
    lo, hi = mean_interval([float(c) for c in completed])
    lo, hi = max(0.0, lo), min(float(length), hi)  # the normal interval clamped to the possible lengths
    completed = np.array(completed)
    return {"average_length": float(completed.mean()), "average_length_low": lo, "average_length_high": hi,
            "chains": len(completed), "length": length,
            "success_at": {str(k): float((completed >= k).mean()) for k in range(1, length + 1)}}


def evaluate_chains(policy_spec: str, chains: int, length: int = 5, seed: int = 2000, image_size: int = 64,
                    videos: str | None = None, progress=None, env_name: str = "tabletop",
                    max_steps: int | None = None) -> dict:
    """CALVIN's long-horizon evaluation: chains of ``length`` instructions in one scene, each given the
    environment's episode limit (or ``max_steps``), the policy reset between them; the average number
    completed in a row."""
    return summarise_chains(chain_lengths(policy_spec, chains, length, seed, image_size, videos, progress, env_name,
                                          max_steps), length)


# ------------------------------------------------------------------------------------------- in parallel
CHAINS_PER_JOB = 5  # chains share a policy within a job; jobs do not depend on the number of workers


def _job(job: tuple, progress=None):
    """One task's episodes, or a block of chains, with its own environment and policy (a worker process)."""
    kind, env_name, spec, n, task, seed, videos, image_size, max_steps = job
    if kind == "chains":
        return chain_lengths(spec, n, seed=seed, image_size=image_size, videos=videos, progress=progress,
                             env_name=env_name, max_steps=max_steps)
    return evaluate(env_name, spec, n, [task], seed=seed, videos=videos, image_size=image_size,
                    progress=progress, max_steps=max_steps)[task]


def evaluate_all(env_name: str, policy_spec: str, episodes: int, tasks=None, chains: int = 0, seed: int = 1000,
                 chain_seed: int = 2000, workers: int = 1, videos: str | None = None, image_size: int = 64,
                 max_steps: int | None = None, progress=None) -> dict:
    """Success per task (``evaluate``) and chains (``evaluate_chains``) over ``workers`` processes, one
    environment and policy per job: a job per task, one per ``CHAINS_PER_JOB`` chains, so the results are
    the same for any number of workers. Returns ``{"tasks": {...}, "chains": {...}}`` (chains if asked)."""
    tasks = list(tasks or env_tasks(env_name)) if episodes else []
    jobs = [("task", env_name, policy_spec, episodes, t, seed, videos, image_size, max_steps) for t in tasks]
    jobs += [("chains", env_name, policy_spec, min(CHAINS_PER_JOB, chains - c), None, chain_seed + c,
              videos if c == 0 else None, image_size, max_steps) for c in range(0, chains, CHAINS_PER_JOB)]
    results = [None] * len(jobs)
    if workers > 1 and len(jobs) > 1:
        with evaluation_pool(min(workers, len(jobs)), [env_name], [policy_spec]) as pool:
            futures = {pool.submit(_job, j): i for i, j in enumerate(jobs)}
            for f in as_completed(futures):  # progress a job at a time
                i = futures[f]
                results[i] = f.result()
                for k in range(jobs[i][3] if progress else 0):
                    progress(jobs[i][4] or "chain", k)
    else:
        results = [_job(j, progress) for j in jobs]
    out = {"tasks": dict(zip(tasks, results[: len(tasks)]))}
    if chains:
        out["chains"] = summarise_chains([c for r in results[len(tasks):] for c in r], 5)
    return out
