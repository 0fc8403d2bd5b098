"""Demonstration recording speed: ``record_demos`` on every core against the same recording in one
process (the reference, same run); also the bare rollouts (the same expert episodes in this process,
physics and rendering, nothing kept or written) so the cost of storing frames, embedding the
instructions and writing files shows.

    python benchmarks/robot_demos.py [--env tabletop] [--episodes 8] [--image-size 64] [--workers 0]
"""

import argparse
import os
import platform
import tempfile
import time
from pathlib import Path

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
    env = make_env(args.env, image_size=args.image_size)
    t, steps = time.perf_counter(), 0
    for task in tasks:
        for k in range(args.episodes):
            steps += rollout(env, task, k)["steps"]
    sim = time.perf_counter() - t
    env.close()
    res = {}
    with tempfile.TemporaryDirectory() as tmp:
        for w in (1, workers):
            t = time.perf_counter()
            meta = record_demos(Path(tmp) / f"w{w}", tasks, args.episodes, image_size=args.image_size, workers=w)
            res[w] = time.perf_counter() - t
            print(f"record_demos, {w} worker(s): {res[w]:6.1f} s, {n / res[w]:5.2f} episodes/s, "
                  f"{meta['steps'] / res[w]:6.1f} steps/s ({meta['episodes']} episodes kept)")
    print(f"bare rollouts (nothing kept or written): {sim:6.1f} s, {steps / sim:6.1f} steps/s")
    print(f"ratio {workers} workers / 1 worker: {res[1] / res[workers]:.2f}x faster; "
          f"1-worker recording / bare rollouts: {res[1] / sim:.2f}x the time")


if __name__ == "__main__":
    main()
