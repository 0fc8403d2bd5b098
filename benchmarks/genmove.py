"""``genmove`` latency of the pretrained agents shipped with the package on the CPU, against GNU Go at level 1
(the reference, measured in the same run on the same positions); and the time from starting
``videoworld gtp --player KIND:pretrained`` to its first ``genmove`` answer (what a GUI user waits for).

Positions: mid-game boards of random legal games (with their move history, which the neural players read).
Goal: each pretrained agent at least as fast as ``gnugo:1`` (ratio >= 1). For a neural player whose next frame
is sampled slot by slot, also its genmove with the frame drafted as a copy of the current one (the default,
``models.sampling``) against one slot per forward (the reference), same player, same positions.

    python benchmarks/genmove.py [--positions 30] [--players videoworld:pretrained,video:pretrained,state:pretrained]
"""

import argparse
import functools
import random
import statistics
import subprocess
import sys
import time

from videoworld.agent.players import register
from videoworld.go.board import Board
from videoworld.go.players import make_player
from benchmarks_common import machine_line


def positions(n: int, seed: int = 0) -> list[Board]:
    rng = random.Random(seed)
    out = []
    while len(out) < n:
        b = Board(9)
        for _ in range(rng.randrange(10, 60)):
            legal = [p for p in b.legal_moves() if not b.is_eye(p, b.to_play)]
            if not legal:
                break
            b.play(rng.choice(legal))
        out.append(b)
    return out


def latency(spec: str, boards: list[Board]) -> dict:
    t = time.perf_counter()
    p = make_player(spec, seed=0)
    load = time.perf_counter() - t
    times = []
    try:
        p.genmove(boards[0].copy(), boards[0].to_play)  # warm-up
        for b in boards:
            t = time.perf_counter()
            p.genmove(b.copy(), b.to_play)
            times.append(time.perf_counter() - t)
    finally:
        p.close()
    return {"load_s": load, "median_s": statistics.median(times), "mean_s": statistics.fmean(times)}


def drafted_ratio(spec: str, boards: list[Board]) -> float | None:
    """Mean genmove time with one frame slot per forward over that with drafted frames (None: no frame sampled)."""
    p = make_player(spec, seed=0)
    gen = getattr(p, "gen", None)
    if gen is None or gen.layout == "state":
        return None
    sample, means = gen.sample, {}
    for drafts in (False, True, False, True):  # twice each, the second pass kept (warm caches)
        gen.sample = functools.partial(sample, draft_frames=drafts)
        t = time.perf_counter()
        for b in boards:
            p.genmove(b.copy(), b.to_play)
        means[drafts] = (time.perf_counter() - t) / len(boards)
    return means[False] / means[True]


def first_answer(spec: str) -> float:
    """Seconds from starting the GTP server to its answer to the first ``genmove``."""
    t = time.perf_counter()
    out = subprocess.run([sys.executable, "-m", "videoworld.cli", "gtp", "--player", spec],
                         input="play b E5\ngenmove w\nquit\n", capture_output=True, text=True, timeout=600)
    if out.returncode != 0 or "= " not in out.stdout:
        raise RuntimeError(f"{spec}: no genmove answer ({out.stderr[-300:]})")
    return time.perf_counter() - t


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--positions", type=int, default=30)
    ap.add_argument("--players", default="videoworld:pretrained,video:pretrained,state:pretrained")
    a = ap.parse_args()
    print(machine_line())
    register()
    boards = positions(a.positions)
    ref = latency("gnugo:1", boards)
    print(f"reference gnugo:1: genmove median {ref['median_s'] * 1e3:.0f} ms, mean {ref['mean_s'] * 1e3:.0f} ms "
          f"over {len(boards)} positions (start {ref['load_s']:.2f} s)")
    for spec in a.players.split(","):
        r = latency(spec, boards)
        first = first_answer(spec)
        print(f"{spec}: genmove median {r['median_s'] * 1e3:.0f} ms, mean {r['mean_s'] * 1e3:.0f} ms; "
              f"speed vs gnugo:1 {ref['mean_s'] / r['mean_s']:.2f}x (mean; goal >= 1); load {r['load_s']:.2f} s; "
              f"`videoworld gtp` start to first genmove answer {first:.1f} s")
        ratio = drafted_ratio(spec, boards)
        if ratio is not None:
            print(f"{spec}: drafted next frame vs one frame slot per forward {ratio:.2f}x (mean genmove)")


if __name__ == "__main__":
    main()
