"""Demonstration recording speed: ``record_demos`` on every core against the same recording in one
process (the reference, same run); also the bare rollouts (the same expert episodes in this process,
physics and rendering, nothing kept or written) so the cost of storing frames, embedding the
instructions and writing files shows. ``--env calvin`` (CALVIN's own simulator, ``make calvin``) adds
its bare rollouts with each renderer (EGL as CALVIN renders, and TinyRenderer) against our tabletop's
at the same image size, same run.

    python benchmarks/robot_demos.py [--env tabletop|metaworld|calvin] [--episodes 8] [--image-size 64]
"""

import argparse
import os
import platform
import tempfile
import time
from pathlib import Path

from videoworld.robot.calvin_sim import Calvin, CalvinConfig
from videoworld.robot.demos import record_demos
from videoworld.robot.experts import env_tasks, make_env, rollout
from videoworld.robot.language import embed


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--env", default="tabletop")
    ap.add_argument("--episodes", type=int, default=8, help="per task")
    ap.add_argument("--tasks", default="", help="default: every task of the environment")
    ap.add_argument("--image-size", type=int, default=64)
    ap.add_argument("--workers", type=int, default=0, help="0: every core")
    args = ap.parse_args()
    tasks = args.tasks.split(",") if args.tasks else list(env_tasks(args.env))
    workers = args.workers or os.cpu_count()
    n = len(tasks) * args.episodes
    print(f"machine: {platform.machine()}, {os.cpu_count()} cores, python {platform.python_version()}; "
          f"{args.env}, {len(tasks)} tasks x {args.episodes} episodes, {args.image_size} px")
    embed(["warm up"])  # the sentence model loads once, outside the timings
    if args.env == "calvin":
        return calvin_rows(tasks, args.episodes, args.image_size)
    steps, sim = bare_rollouts(make_env(args.env, image_size=args.image_size), tasks, args.episodes)
    res = {}
    with tempfile.TemporaryDirectory() as tmp:
        for w in (1, workers):
            t = time.perf_counter()
            meta = record_demos(Path(tmp) / f"w{w}", tasks, args.episodes, image_size=args.image_size, workers=w,
                                env=args.env)
            res[w] = time.perf_counter() - t
            print(f"record_demos, {w} worker(s): {res[w]:6.1f} s, {n / res[w]:5.2f} episodes/s, "
                  f"{meta['steps'] / res[w]:6.1f} steps/s ({meta['episodes']} episodes kept)")
    print(f"bare rollouts (nothing kept or written): {sim:6.1f} s, {steps / sim:6.1f} steps/s")
    print(f"ratio {workers} workers / 1 worker: {res[1] / res[workers]:.2f}x faster; "
          f"1-worker recording / bare rollouts: {res[1] / sim:.2f}x the time")


def bare_rollouts(env, tasks, episodes: int) -> tuple[int, float]:
    """Expert episodes in this process: (control steps, seconds); the environment is closed after."""
    t, steps = time.perf_counter(), 0
    try:
        for task in tasks:
            for k in range(episodes):
                steps += rollout(env, task, k)["steps"]
    finally:
        env.close()
    return steps, time.perf_counter() - t


def calvin_rows(tasks, episodes: int, image_size: int) -> None:
    """CALVIN's expert rollouts (static camera at ``image_size``) with each renderer vs our tabletop's."""
    ref_steps, ref = bare_rollouts(make_env("tabletop", image_size=image_size), env_tasks("tabletop"), 2)
    print(f"reference: tabletop (TinyRenderer), 6 tasks x 2: {ref_steps / ref:6.1f} steps/s")
    for renderer in ("egl", "tiny"):
        cfg = CalvinConfig(image_size=image_size, renderer=renderer)
        steps, sec = bare_rollouts(Calvin(cfg), tasks, episodes)
        print(f"calvin scene D ({renderer}), {len(tasks)} tasks x {episodes}: {steps / sec:6.1f} steps/s, "
              f"{(steps / sec) / (ref_steps / ref):.2f}x the tabletop's")


if __name__ == "__main__":
    main()
