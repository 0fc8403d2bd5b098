"""Engine game generation and oracle speed, one core per game.

For each engine setting: seconds per game and moves/s of self-play through our match harness (two
engine processes kept in sync by our rules engine), against the named reference measured in the same
run: the *same engine alone*, one process answering ``genmove b`` / ``genmove w`` in turn for the same
number of moves (no synchronisation, no rules checks). The ratio is our harness's overhead.
Then oracle seconds per position for ``pachi:N`` (pachi-evaluate) and ``gnugo:L`` (top_moves).
First, katanet self-play: batched (``gobench generate``: whole chunks advance together, one forward per
move for all their boards, a worker per core) against batch-1 katanet self-play through the match harness,
in games/hour and positions/s.
    python benchmarks/selfplay.py [--games 3] [--max-moves 80] [--katanet-games 100] [--katanet-compile]
"""

import argparse
import platform
import time

from videoworld.go.board import Board
from videoworld.go.gtp import GTPClient
from videoworld.go.match import play_game
from videoworld.go.oracle import make_oracle
from videoworld.go.players import gnugo_argv, make_player, pachi_argv
from videoworld.specs import parse_spec
from benchmarks_common import machine_line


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
    ap.add_argument("--katanet-games", type=int, default=100, help="batched katanet self-play games (0: skip)")
    ap.add_argument("--katanet-ref-games", type=int, default=4, help="batch-1 katanet games (the reference)")
    ap.add_argument("--katanet-compile", action="store_true", help="also time the compiled network (~1 min to build)")
    args = ap.parse_args()
    print(machine_line())
    print(f"machine: {platform.machine()}, python {platform.python_version()}, one core per game")
    if args.katanet_games:
        katanet_rows(args.katanet_games, args.katanet_ref_games, 160, args.katanet_compile)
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


def katanet_rows(games: int, ref_games: int, max_moves: int, compile_: bool) -> None:
    """Batched katanet self-play (``gobench generate``, every core) against batch-1 katanet self-play through
    the match harness (one process, all threads, the same sampling and move cap), same run."""
    import tempfile

    from videoworld.agent.katanet import KataNetPlayer
    from videoworld.data.selfplay import GenerateConfig, generate
    from videoworld.data.store import GameStore

    spec = "katanet:@temperature=0.8@temperature_moves=12"
    moves, t = 0, time.perf_counter()
    for k in range(ref_games):
        a = KataNetPlayer(temperature=0.8, seed=10 + k)
        rec = play_game(a, a, max_moves=max_moves, scorer=a)
        moves += len(rec.moves)
    ref_s = time.perf_counter() - t
    ref = (ref_games / ref_s, moves / ref_s)
    print(f"katanet batch-1 (match harness, 1 process): {3600 * ref[0]:8.0f} games/h {ref[1]:7.1f} positions/s")
    for label, opts in [("batched, bf16", "")] + ([("batched, bf16, compiled", "@compile=1")] if compile_ else []):
        with tempfile.TemporaryDirectory() as d:
            cfg = GenerateConfig(engine=(spec + opts,), games=games, max_moves=max_moves, scorer="katanet",
                                 chunk=max(1, games // 2), prefix="bench")
            t = time.perf_counter()
            generate(cfg, d, progress=False)
            s = time.perf_counter() - t
            pos = sum(len(r.moves) for r in GameStore(d))
        print(f"katanet {label} ({games} games, chunks of {cfg.chunk}, start-up included): {3600 * games / s:8.0f} "
              f"games/h {pos / s:7.1f} positions/s | ratio batched/batch-1: {games / s / ref[0]:.1f}x games/h, "
              f"{pos / s / ref[1]:.1f}x positions/s")


if __name__ == "__main__":
    main()
