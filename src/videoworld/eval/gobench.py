"""Video-GoBench metrics of any player on an annotated test set (VideoWorld Sec. 4.1, Table 1).

- legal rate: share of positions where the player's move is legal (for neural players also at the
  first sample, before resampling);
- best-action accuracy: share where the move equals the oracle's best move;
- action-value: value of the chosen move / value of the oracle's best move (the oracle's per-move
  values, e.g. katanet or Pachi win rates); an illegal, unreadable or give-up move scores 0 (a player
  cannot gain by failing); legal moves the oracle did not value are left out, ``value_coverage`` says
  how many positions count. Each with a 95% interval (Wilson for shares, normal for the mean), and by
  move-number bucket.
"""

from __future__ import annotations

import functools
import math

import numpy as np
from tqdm.auto import tqdm

from ..data.stats import state_key
from ..data.store import GameStore
from ..data.testset import Testset, game_states
from ..go.board import PASS
from ..stats import mean_interval, wilson


def _summary(rows: list[dict]) -> dict:
    n = len(rows)
    legal = sum(r["legal"] for r in rows)
    best = sum(r["best"] for r in rows)
    vals = [r["value"] for r in rows if r["value"] is not None]
    out = {"positions": n, "legal_rate": legal / n if n else float("nan"), "legal_rate_ci": wilson(legal, n),
           "action_accuracy": best / n if n else float("nan"), "action_accuracy_ci": wilson(best, n),
           "action_value": float(np.mean(vals)) if vals else float("nan"), "value_coverage": len(vals) / n if n else 0.0}
    if len(vals) > 1:
        out["action_value_ci"] = mean_interval([float(v) for v in vals])
    return out


@functools.lru_cache(maxsize=2)
def _store_states(folder: str) -> frozenset:
    """A store's (state, side to move) set, read once per process (a curve scores every checkpoint against it)."""
    return frozenset(game_states(GameStore(folder)))


def disjoint_positions(ts: Testset, exclude_games: str | None) -> list[int]:
    """The test positions whose (stones, side to move) occurs nowhere in the store ``exclude_games`` (all without
    one): a test set built disjoint from one training set stays honest for a model trained on another."""
    a = ts.arrays
    if exclude_games is None:
        return list(range(len(ts)))
    seen = _store_states(str(exclude_games))
    return [i for i in range(len(ts)) if (state_key(a["boards"][i]), int(a["to_play"][i])) not in seen]


def evaluate_player(player, testset: Testset | str, limit: int | None = None, buckets: int = 20,
                    progress: bool = True, exclude_games: str | None = None) -> dict:
    ts = testset if isinstance(testset, Testset) else Testset(testset)
    games = ts.games()
    a = ts.arrays
    disjoint = disjoint_positions(ts, exclude_games)
    keep = disjoint if limit is None else disjoint[:limit]
    rows = []
    for i in tqdm(keep, desc=f"eval {player.name}", disable=not progress):
        rec = games[int(a["game"][i])]
        board = rec.board_at(int(a["t"][i]))
        colour = int(a["to_play"][i])
        n2 = board.size * board.size
        move = player.genmove(board, colour)
        k = n2 if move == PASS else move
        legal = move == PASS or (0 <= move < n2 and board.is_legal(move, colour))
        legal = legal and not player.last_fallback  # a neural player's give-up pass
        vals = a["values"][i]
        best = int(a["best"][i])
        value = None
        if not legal:
            value = 0.0
        elif 0 <= k <= n2 and not np.isnan(vals[k]) and not np.isnan(vals[best]) and vals[best] > 0:
            value = float(vals[k] / vals[best])
        rows.append({"legal": bool(legal), "best": k == best, "value": value, "move_number": int(a["move_number"][i])})
    res = _summary(rows)
    if exclude_games is not None:
        res["exclude_games"] = str(exclude_games)
        res["left_out_in_exclude_games"] = len(ts) - len(disjoint)
    by = {}
    for r in rows:
        lo = (r["move_number"] - 1) // buckets * buckets + 1
        by.setdefault(f"{lo}-{lo + buckets - 1}", []).append(r)
    res["by_move_number"] = {k: _summary(v) for k, v in sorted(by.items(), key=lambda kv: int(kv[0].split("-")[0]))}
    stats = player.stats
    if stats and stats.get("moves"):
        res["legal_rate_first_sample"] = stats["first_legal"] / stats["moves"]
        res["legal_rate_first_sample_ci"] = wilson(stats["first_legal"], stats["moves"])
        res["resamples_per_move"] = stats["resamples"] / stats["moves"]
        res["unreadable_after_resampling"] = stats["failures"] / stats["moves"]
    res["player"] = player.name
    res["oracle"] = ts.meta.get("oracle")
    return _no_nan(res)


def _no_nan(x):
    """NaN -> None, so the JSON is strict."""
    if isinstance(x, dict):
        return {k: _no_nan(v) for k, v in x.items()}
    if isinstance(x, (list, tuple)):
        return [_no_nan(v) for v in x]
    return None if isinstance(x, float) and math.isnan(x) else x


def metrics_markdown(res: dict) -> str:
    def pct(x):
        return "-" if x is None or (isinstance(x, float) and math.isnan(x)) else f"{100 * x:.1f}"

    lines = [f"# {res['player']} on Video-GoBench ({res['positions']} positions, oracle {res['oracle']})", "",
             "| moves | positions | legal % | best-action acc % | action-value % |", "|---|---|---|---|---|"]
    for k, v in [("all", res), *res["by_move_number"].items()]:
        lines.append(f"| {k} | {v['positions']} | {pct(v['legal_rate'])} | {pct(v['action_accuracy'])} | "
                     f"{pct(v['action_value'])} |")
    return "\n".join(lines) + "\n"
