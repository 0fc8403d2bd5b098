"""Rules engine speed: moves/s replaying the same random legal games, ours vs sgfmill's Board.

sgfmill's ``Board.play`` does captures only (no ko, no suicide check); ours checks both and keeps a
Zobrist hash. Both replay identical move sequences in this run; the ratio is printed.
    python benchmarks/rules.py [--games 200]
"""

import argparse
import platform
import random
import time

from sgfmill import boards as sgfmill_boards

from videoworld.go.board import BLACK, PASS, Board
from videoworld.go.coords import to_sgfmill


def random_games(n, seed=0, size=9, max_moves=200):
    rng = random.Random(seed)
    games = []
    for _ in range(n):
        b = Board(size)
        seq = []
        while len(seq) < max_moves:
            legal = [p for p in b.legal_moves() if not b.is_eye(p, b.to_play)]
            if not legal:
                break
            p = rng.choice(legal)
            seq.append((b.to_play, p))
            b.play(p)
        games.append(seq)
    return games


def bench(fn, games, repeat=3):
    best = float("inf")
    for _ in range(repeat):
        t = time.perf_counter()
        fn(games)
        best = min(best, time.perf_counter() - t)
    return sum(len(g) for g in games) / best


def ours(games):
    for g in games:
        b = Board(9)
        for c, p in g:
            b.play(p, c)


def sgfmill(games):
    pre = [[(to_sgfmill(p, 9), "b" if c == BLACK else "w") for c, p in g if p != PASS] for g in games]
    t = time.perf_counter()
    for g in pre:
        b = sgfmill_boards.Board(9)
        for (r, c), col in g:
            b.play(r, c, col)
    return time.perf_counter() - t


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--games", type=int, default=200)
    args = ap.parse_args()
    games = random_games(args.games)
    n_moves = sum(len(g) for g in games)
    ours_mps = bench(ours, games)
    ref = min(sgfmill(games) for _ in range(3))
    ref_mps = n_moves / ref
    t = time.perf_counter()
    b = Board(9)
    masks = 0
    for g in games[:50]:
        b = Board(9)
        for c, p in g:
            b.legal_mask()
            masks += 1
            b.play(p, c)
    mask_s = (time.perf_counter() - t) / masks
    print(f"machine: {platform.processor() or platform.machine()}, python {platform.python_version()}, 1 core")
    print(f"{args.games} random games, {n_moves} moves")
    print(f"ours (captures+ko+suicide+hash): {ours_mps:,.0f} moves/s")
    print(f"sgfmill Board.play (captures only): {ref_mps:,.0f} moves/s")
    print(f"ratio ours/sgfmill: {ours_mps / ref_mps:.2f}x")
    print(f"legal_mask + play: {1e6 * mask_s:.0f} us per position")


if __name__ == "__main__":
    main()
