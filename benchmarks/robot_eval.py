"""Closed-loop evaluation throughput: episodes per minute of ``robot.evaluate.evaluate_all`` in several
simulator processes against one process (reference), same episodes, same run. Every job (a task's
episodes, a block of chains) builds its own environment and policy, so both give the same numbers
(checked here too). Goal: CALVIN's protocol (30 episodes per task and policy, 20 chains of 5) in <= 40
minutes on 2 cores.

    python benchmarks/robot_eval.py [--env tabletop] [--policy expert] [--episodes 4] [--tasks 4] [--workers 2]
"""

import argparse
import os
import time

from videoworld.robot.evaluate import evaluate_all
from videoworld.robot.experts import env_tasks
from benchmarks_common import machine_line


def timed(env: str, policy: str, episodes: int, tasks: list, workers: int) -> tuple[float, dict]:
    t = time.perf_counter()
    res = evaluate_all(env, policy, episodes, tasks, workers=workers)
    return time.perf_counter() - t, res


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--env", default="tabletop")
    ap.add_argument("--policy", default="expert", help="expert | random | a learned policy spec")
    ap.add_argument("--episodes", type=int, default=4, help="per task")
    ap.add_argument("--tasks", type=int, default=4, help="the environment's first N tasks")
    ap.add_argument("--workers", type=int, default=os.cpu_count() or 1)
    a = ap.parse_args()
    print(machine_line())
    tasks = list(env_tasks(a.env))[: a.tasks]
    n = a.episodes * len(tasks)
    one, ref = timed(a.env, a.policy, a.episodes, tasks, 1)
    many, res = timed(a.env, a.policy, a.episodes, tasks, a.workers)
    print(f"{a.env}, policy {a.policy}, {len(tasks)} tasks x {a.episodes} episodes")
    print(f"one process (reference)  {n / one * 60:7.1f} episodes/min  ({one:.1f} s)")
    print(f"{a.workers} processes             {n / many * 60:7.1f} episodes/min  ({many:.1f} s)  "
          f"{one / many:.2f}x; same results: {res == ref}")


if __name__ == "__main__":
    main()
