"""Robot clip loading: training items per second with the decoded-episode cache sized to the split
(``data.robot_clips.episodes_in_budget``) against a fixed 64-episode cache (reference: the loader before, same
split, same random item order, same run).

A training batch draws clips from random episodes, so a cache smaller than the split reloads and decodes an
episode's step files for most items. Reads a CALVIN-format split (``videoworld robot demos``); without
``--data`` it records a small tabletop one first (``--episodes`` per task, 2 tasks).

    python benchmarks/robot_clips.py [--data DEMOS] [--items 400] [--episodes 40]
"""

import argparse
import tempfile
import time
from pathlib import Path

import numpy as np

from benchmarks_common import machine_line
from videoworld.data.calvin import CalvinSplit
from videoworld.data.robot_clips import CACHE_BYTES, RobotClipDataset, episodes_in_budget


def _demos(tmp: Path, episodes: int) -> Path:
    from videoworld.robot.demos import record_demos

    record_demos(tmp / "demos", ("turn_on_light", "push_block_left"), episodes)
    return tmp / "demos"


def items_per_second(ds: RobotClipDataset, order: np.ndarray) -> float:
    t = time.perf_counter()
    for i in order:
        ds[int(i)]
    return len(order) / (time.perf_counter() - t)


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--data", default=None, help="a CALVIN-format split (default: record a small tabletop one)")
    ap.add_argument("--items", type=int, default=400)
    ap.add_argument("--episodes", type=int, default=40, help="episodes per task when recording")
    args = ap.parse_args()
    print(machine_line())
    with tempfile.TemporaryDirectory() as tmp:
        split = CalvinSplit(args.data or _demos(Path(tmp), args.episodes))
        order = np.random.default_rng(0).integers(0, len(RobotClipDataset(split, horizon=10)), args.items)
        rows = {}
        for name, cache in (("reference: 64 decoded episodes", 64),
                            (f"cache sized to the split ({episodes_in_budget(split, CACHE_BYTES)} episodes)", None)):
            ds = RobotClipDataset(split, horizon=10, size=64, cache_episodes=cache)
            rows[name] = items_per_second(ds, order)  # a fresh cache: the first pass, as an epoch starts
        ref = next(iter(rows.values()))
        print(f"{len(split)} episodes, {args.items} random clips (H = 10, 64 px), one process")
        for name, rate in rows.items():
            print(f"{name:44s} {rate:8.1f} items/s  ({rate / ref:4.2f}x)")


if __name__ == "__main__":
    main()
