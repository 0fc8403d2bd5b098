"""Dataset statistics (SPEC: board states by move number; repetition of test states in training data)."""

from __future__ import annotations

import hashlib
from collections import Counter
from pathlib import Path

import numpy as np

from ..io import write_figure_atomic
from .store import GameStore


def state_key(state: np.ndarray) -> bytes:
    """A compact identity of a board state (16 bytes of blake2b over the int8 stones)."""
    return hashlib.blake2b(np.ascontiguousarray(state, dtype=np.int8).tobytes(), digest_size=16).digest()


def _states_by_move(store: GameStore):
    """Yield (move number, state key, source tag) for every position before a move (move number from 1)."""
    for rec in store:
        states = rec.replay()
        tag = rec.source or "unknown"
        for t in range(len(rec.moves)):
            yield t + 1, state_key(states[t]), tag


def dataset_stats(folder: str | Path, against: str | Path | None = None) -> dict:
    store = GameStore(folder)
    by_move: Counter = Counter()
    unique_by_move: dict[int, set] = {}
    all_keys: set = set()
    sources: Counter = Counter(rec.source or "unknown" for rec in store)
    positions = 0
    for k, key, _ in _states_by_move(store):
        positions += 1
        by_move[k] += 1
        unique_by_move.setdefault(k, set()).add(key)
        all_keys.add(key)
    lengths = [store.num_moves(i) for i in range(len(store))]
    out = {
        "folder": str(folder),
        "games": len(store),
        "positions": positions,
        "unique_states": len(all_keys),
        "mean_length": float(np.mean(lengths)) if lengths else 0.0,
        "sources": dict(sorted(sources.items())),
        "positions_by_move": {int(k): by_move[k] for k in sorted(by_move)},
        "unique_by_move": {int(k): len(unique_by_move[k]) for k in sorted(unique_by_move)},
    }
    out.update(duplicate_pairs(store))
    if against is not None:
        ref = {key for _, key, _ in _states_by_move(GameStore(against))}
        rep = {}
        for k in sorted(unique_by_move):
            keys = unique_by_move[k]
            rep[int(k)] = sum(key in ref for key in keys) / len(keys)
        out["against"] = str(against)
        out["repetition_by_move"] = rep
        total = sum(len(v) for v in unique_by_move.values())
        out["repetition_rate"] = sum(rep[k] * len(unique_by_move[k]) for k in rep) / max(total, 1)
    return out


def duplicate_pairs(store: GameStore) -> dict:
    """Repeated (board, side to move, next move) training pairs, for the played moves and, where the store
    is labelled (``gobench annotate``), for the oracle's moves; and how often the two agree."""
    played, oracle, seen_p, seen_o, agree = 0, 0, set(), set(), 0
    labelled = store.labelled
    n = 0
    for g in range(len(store)):
        rec = store[g]
        states = rec.replay()
        best = store.oracle_moves(g) if labelled else None
        n2 = rec.size * rec.size
        for t, (colour, point) in enumerate(rec.moves):
            n += 1
            key = (state_key(states[t]), colour)
            mv = n2 if point < 0 else point
            played += (key, mv) in seen_p
            seen_p.add((key, mv))
            if best is not None:
                oracle += (key, int(best[t])) in seen_o
                seen_o.add((key, int(best[t])))
                agree += int(best[t]) == mv
    out = {"duplicate_pairs": {"played": played}, "pairs": n}
    if labelled:
        out["duplicate_pairs"]["oracle"] = oracle
        out["played_equals_oracle"] = agree / max(n, 1)
    return out


def plot_stats(stats: dict, path: str | Path) -> Path:
    """Two panels: positions / unique states by move number, and the repetition rate (if measured)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    n = 2 if "repetition_by_move" in stats else 1
    fig, axes = plt.subplots(1, n, figsize=(5 * n, 3.5), squeeze=False)
    ax = axes[0, 0]
    ks = list(stats["positions_by_move"])
    ax.plot(ks, [stats["positions_by_move"][k] for k in ks], label="positions")
    ax.plot(ks, [stats["unique_by_move"][k] for k in ks], label="unique states")
    ax.set_xlabel("move number")
    ax.set_ylabel("count")
    ax.set_yscale("log")
    ax.legend()
    ax.set_title(f"{stats['games']} games, {stats['unique_states']} unique states")
    if n == 2:
        ax = axes[0, 1]
        rep = stats["repetition_by_move"]
        ax.plot(list(rep), [100 * v for v in rep.values()])
        ax.set_xlabel("move number")
        ax.set_ylabel("% of states seen in reference")
        ax.set_title("repetition rate")
    fig.tight_layout()
    return write_figure_atomic(path, fig, dpi=100)
