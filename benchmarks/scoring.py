"""Area scoring of finished games: the katanet ownership head against GNU Go's dead-stone list.

For every game of a store that ended without a resignation, both scorers list the dead stones of the
final board (katanet: chains the ownership head, averaged over the 8 symmetries, gives to the other
colour; GNU Go 10: ``final_status_list dead``). Prints how often the dead sets are identical, how often
the results (winner, margin) agree, per-stone agreement, and seconds per game of each (ratio).
    python benchmarks/scoring.py STORE [--games 200] [--json OUT]
"""

import argparse
import json
import time

from videoworld.agent.katanet import KataNetEvaluator, dead_stones
from videoworld.data.store import GameStore
from videoworld.eval.gobench import wilson
from videoworld.go.players import make_player


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("store")
    ap.add_argument("--games", type=int, default=200)
    ap.add_argument("--json", default=None)
    args = ap.parse_args()
    store = GameStore(args.store)
    net = KataNetEvaluator(device="cpu", symmetries=8)
    gnugo = make_player("gnugo:10")
    rows, t_net, t_gnu = [], 0.0, 0.0
    for i in range(len(store)):
        rec = store[i]
        if rec.result.upper().endswith("+R") or len(rows) >= args.games:
            continue
        board = rec.board_at(len(rec.moves))
        t = time.perf_counter()
        a = set(dead_stones(board, net.evaluate([board])[0].ownership))
        t_net += time.perf_counter() - t
        t = time.perf_counter()
        b = set(gnugo.dead_stones(board))
        t_gnu += time.perf_counter() - t
        stones = sum(1 for s in board.stones if s)
        ra, rb = board.score(sorted(a)).result(), board.score(sorted(b)).result()
        rows.append({"game": rec.name, "moves": len(rec.moves), "same_dead": a == b, "same_result": ra == rb,
                     "same_winner": ra[:1] == rb[:1], "stones": stones, "disagree_stones": len(a ^ b),
                     "katanet_dead": len(a), "gnugo_dead": len(b),
                     "katanet": ra, "gnugo": rb, "recorded": rec.result})
    gnugo.close()
    n = len(rows)
    out = {"games": n, "store": args.store}
    for key in ("same_dead", "same_result", "same_winner"):
        k = sum(r[key] for r in rows)
        out[key] = {"rate": k / max(n, 1), "ci95": wilson(k, n), "count": k}
    stones = sum(r["stones"] for r in rows)
    out["stone_agreement"] = 1 - sum(r["disagree_stones"] for r in rows) / max(stones, 1)
    out["seconds_per_game"] = {"katanet": t_net / max(n, 1), "gnugo:10": t_gnu / max(n, 1)}
    print(f"{n} finished games of {args.store} (no resignations)")
    for key, label in (("same_dead", "identical dead-stone sets"), ("same_result", "identical results"),
                       ("same_winner", "same winner")):
        lo, hi = out[key]["ci95"]
        print(f"  {label}: {out[key]['count']}/{n} = {100 * out[key]['rate']:.1f}% [{100 * lo:.1f}, {100 * hi:.1f}]")
    print(f"  stones classified alike: {100 * out['stone_agreement']:.2f}% of {stones}")
    s = out["seconds_per_game"]
    print(f"  games with dead stones: katanet {sum(r['katanet_dead'] > 0 for r in rows)}, "
          f"gnugo:10 {sum(r['gnugo_dead'] > 0 for r in rows)}")
    print(f"  seconds per game: katanet (8 symmetries) {s['katanet']:.3f}, gnugo:10 {s['gnugo:10']:.3f} "
          f"(ratio katanet/gnugo {s['katanet'] / max(s['gnugo:10'], 1e-9):.2f}x)")
    for r in rows:
        if not r["same_result"]:
            print(f"  differs: {r['game']} ({r['moves']} moves): katanet {r['katanet']}, gnugo {r['gnugo']}, "
                  f"{r['disagree_stones']} stones")
    if args.json:
        out["rows"] = rows
        with open(args.json, "w") as f:
            json.dump(out, f, indent=1)


if __name__ == "__main__":
    main()
