"""How often a neural player's samples read a pass, in play and once the game is over.

Replays the tournament games of PLAYER against OPPONENT (``videoworld tournament --out DIR``) and, at the player's
turns, draws ``--samples`` steps in one batch (the player's own prompt, sampler and reader) and counts the readings
that are a pass. Two kinds of position: *in play* (the opponent's last move was a stone; every ``--every``-th such
turn) and *over* (the opponent has just passed: for ``random``, which passes only when nothing but its own eyes is
left, the board is settled). A player that knows when the game is over reads more passes there than in play; the
threshold a pass rule needs lies between the two shares (printed: the mean share, its quartiles over positions, and
the positions where most samples pass, Wilson 95%).

    python scripts/pass_share.py DIR PLAYER [--opponent random] [--samples 32] [--every 8] [--games 20]
"""

import argparse
from pathlib import Path

import numpy as np

from videoworld.agent.players import NeuralPlayer
from videoworld.go.board import PASS, replay
from videoworld.go.players import make_player
from videoworld.go.sgf import read_sgf
from videoworld.go.tournament import read_results
from videoworld.stats import wilson


def pass_share(player: NeuralPlayer, board, colour: int, samples: int) -> tuple[int, int]:
    """(pass readings, readings) of one batch of ``samples`` steps at ``board``."""
    moves = player.read_samples(board, colour, samples)
    return sum(m == PASS for m in moves), len(moves)


def games(folder: Path, name: str, opponent: str):
    for r in read_results(folder / "results.jsonl"):
        if {r["black"], r["white"]} == {name, opponent}:
            yield read_sgf((folder / r["sgf"]).read_bytes(), r["sgf"]), (1 if r["black"] == name else 2)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("folder", type=Path)
    ap.add_argument("player", help="the player spec as the tournament named it, e.g. videoworld:pretrained")
    ap.add_argument("--opponent", default="random")
    ap.add_argument("--samples", type=int, default=32)
    ap.add_argument("--every", type=int, default=8)
    ap.add_argument("--games", type=int, default=20)
    args = ap.parse_args()
    player = make_player(args.player, seed=0)
    shares = {"in play": [], "over": []}
    for g, (rec, colour) in enumerate(games(args.folder, args.player, args.opponent)):
        if g == args.games:
            break
        turn = 0
        for (c, _), board in zip(rec.moves, replay(rec.initial_board(), rec.moves)):
            if c != colour or not board.history:
                continue
            over = board.history[-1][1] == PASS
            turn += not over
            if over or turn % args.every == 0:
                p, n = pass_share(player, board, colour, args.samples)
                shares["over" if over else "in play"].append(p / n)
    for kind, s in shares.items():
        if not s:
            print(f"{kind:8s} no positions")
            continue
        s = np.array(s)
        most = s > 0.5
        lo, hi = wilson(int(most.sum()), len(s))
        print(f"{kind:8s} {len(s):5d} positions: pass readings {100 * s.mean():5.1f}% of the samples, quartiles "
              f"{', '.join(f'{100 * q:.0f}' for q in np.quantile(s, [0.25, 0.5, 0.75]))}%; "
              f"positions where most samples pass {100 * most.mean():.1f}% [{100 * lo:.1f}, {100 * hi:.1f}]")


if __name__ == "__main__":
    main()
