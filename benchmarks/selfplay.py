"""Engine game generation and oracle speed, one core per game.

For each engine setting: seconds per game and moves/s of self-play through our match harness (two
engine processes kept in sync by our rules engine), against the named reference measured in the same
run: the *same engine alone*, one process answering ``genmove b`` / ``genmove w`` in turn for the same
number of moves (no synchronisation, no rules checks). The ratio is our harness's overhead.
Then oracle seconds per position for ``pachi:N`` (pachi-evaluate) and ``gnugo:L`` (top_moves).
    python benchmarks/selfplay.py [--games 3] [--max-moves 80]
"""

import argparse
import platform
import time

from videoworld.go.board import Board
from videoworld.go.gtp import GTPClient
from videoworld.go.match import play_game
from videoworld.go.oracle import make_oracle
from videoworld.go.players import gnugo_argv, make_player, pachi_argv, parse_spec


def harness(spec, games, max_moves):
    moves, t = 0, time.perf_counter()
    for k in range(games):
        a, b = make_player(spec, seed=10 + k), make_player(spec, seed=100 + k)
        rec = play_game(a, b, max_moves=max_moves)
        moves += len(rec.moves)
        a.close()
        b.close()
    return time.perf_counter() - t, moves


def reference(spec, games, max_moves):
    kind, arg = parse_spec(spec)
    argv = gnugo_argv(int(arg), 10) if kind == "gnugo" else pachi_argv(int(arg), 10)
    moves, t = 0, time.perf_counter()
    for _ in range(games):
        with GTPClient(argv, timeout=600) as c:
            c.send("boardsize 9")
            c.send("clear_board")
            c.send("komi 7.5")
            passes, colour = 0, "b"
            for _ in range(max_moves):
                mv = c.send(f"genmove {colour}").lower()
                moves += 1
                passes = passes + 1 if mv == "pass" else 0
                if passes >= 2 or mv == "resign":
                    break
                colour = "w" if colour == "b" else "b"
    return time.perf_counter() - t, moves


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--games", type=int, default=3)
    ap.add_argument("--max-moves", type=int, default=80)
    ap.add_argument("--settings", default="gnugo:1,gnugo:10,pachi:1000")
    ap.add_argument("--oracles", default="gnugo:10,pachi:1000")
    ap.add_argument("--positions", type=int, default=3)
    args = ap.parse_args()
    print(f"machine: {platform.machine()}, python {platform.python_version()}, one core per game")
    for spec in args.settings.split(","):
        s, m = harness(spec, args.games, args.max_moves)
        rs, rm = reference(spec, args.games, args.max_moves)
        print(f"{spec:12s} harness {s / args.games:6.2f} s/game {m / s:7.1f} moves/s | "
              f"engine alone {rm / rs:7.1f} moves/s | ratio harness/engine-alone {(m / s) / (rm / rs):.2f}x")
    # oracle speed on mid-game positions from a quick gnugo:1 game
    g = make_player("gnugo:1", seed=5)
    rec = play_game(g, g, max_moves=40)
    g.close()
    for spec in args.oracles.split(","):
        o = make_oracle(spec)
        t = time.perf_counter()
        for k in range(args.positions):
            t_idx = 20 + 5 * k
            board = Board(9)
            for c, p in rec.moves[:t_idx]:
                board.play(p, c)
            o.analyze(board, board.to_play)
        dt = (time.perf_counter() - t) / args.positions
        o.close()
        print(f"oracle {spec:12s} {dt:6.2f} s/position (moves 20-{20 + 5 * (args.positions - 1)})")


if __name__ == "__main__":
    main()
