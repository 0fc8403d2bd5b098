"""Closed-loop robot control cost: the learned policies' compute per control step against the simulator's
own step (reference: the tabletop's physics and rendering for the same episode length, same run).

A policy plans every H = 10 steps (tokenize the frame, re-encode the executed step with the LDM, generate
the next step with the KV cache, decode the frame, run the IDM), so its cost per control step is a tenth
of a plan plus the frame preprocessing. Reads the models of a pipeline folder (``videoworld robot
pipeline``); without ``--run`` it trains a toy one first (a few steps each: speed, not skill).

    python benchmarks/robot_policy.py [--run RUN_DIR] [--steps 100]
"""

import argparse
import tempfile
import time
from pathlib import Path

import numpy as np
import torch

from videoworld.robot.evaluate import make_policy
from videoworld.robot.experts import make_env

GOAL = "press the button to turn on the light"


def _pipeline(tmp: Path) -> Path:
    from videoworld.robot.pipeline import RobotPipelineConfig, run_pipeline

    cfg = RobotPipelineConfig(tasks=("turn_on_light",), episodes=2, labelled=1, steps=2, eval_episodes=1,
                              eval_max_steps=10)
    run_pipeline(cfg, tmp, progress=False, log=lambda *a: None)
    return tmp


def time_policy(policy, env, steps: int) -> float:
    """Seconds of policy compute per control step over ``steps`` steps of one episode (physics excluded)."""
    obs = env.reset("turn_on_light", 1000)
    policy.reset()
    spent = 0.0
    for _ in range(steps):
        t = time.perf_counter()
        a = policy.step(obs, GOAL)
        spent += time.perf_counter() - t
        obs, _, done = env.step(a)
        if done:
            obs = env.reset("turn_on_light", 1001)
    return spent / steps


def time_env(env, steps: int) -> float:
    env.reset("turn_on_light", 1000)
    t = time.perf_counter()
    for _ in range(steps):
        _, _, done = env.step(np.zeros(7, np.float32))
        if done:
            env.reset("turn_on_light", 1001)
    return (time.perf_counter() - t) / steps


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--run", default=None, help="a `videoworld robot pipeline` folder (default: train a toy one)")
    ap.add_argument("--steps", type=int, default=100)
    args = ap.parse_args()
    torch.set_num_threads(max(1, torch.get_num_threads()))
    with tempfile.TemporaryDirectory() as tmp:
        run = Path(args.run) if args.run else _pipeline(Path(tmp))
        env = make_env("tabletop", image_size=64, max_steps=10**6)
        try:
            sim = time_env(env, args.steps)
            print(f"reference: tabletop physics + 64 px rendering  {1e3 * sim:7.2f} ms per control step")
            specs = {"videoworld": f"videoworld:{run / 'transformer-videoworld'}@idm={run / 'idm'}",
                     "video": f"video:{run / 'transformer-video'}@idm={run / 'idm-video'}",
                     "actions": f"actions:{run / 'transformer-actions'}"}
            specs["videoworld@execute=1"] = specs["videoworld"] + "@execute=1"  # a plan every control step
            for name, spec in specs.items():
                pol = make_policy(spec, env, "tabletop")
                time_policy(pol, env, 10)  # warm-up (the instruction's embedding, first allocations)
                per = time_policy(pol, env, args.steps)
                print(f"{name:21s} policy compute {1e3 * per:7.2f} ms per control step  "
                      f"({per / sim:5.2f}x the simulator's step; {1e3 * per * 10:6.1f} ms per 10 steps, one plan)")
        finally:
            env.close()


if __name__ == "__main__":
    main()
