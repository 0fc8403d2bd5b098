"""Resigned games played on to their end: a game store whose endgames are on the board.

Self-play that resigns (the ``cpu`` benchmark's training games: 3,821 of 4,059 end so, at 49 moves on average)
never shows a model the last third of a game, the part a player meets whenever its opponent does not resign.
``play_on_store`` copies a store shard by shard, each resigned game played on by the katanet network to two
passes or the move cap (``agent.katanet_selfplay.play_on``), every other game unchanged; an output shard keeps
its input's file name and is written atomically, so a killed run loses at most the shards in flight and a rerun
only does what is missing. Shards split over ``--shard i/n`` and the local cores like ``gobench generate``.
"""

from __future__ import annotations

import os
import time
from concurrent.futures import FIRST_COMPLETED, wait
from pathlib import Path

from ..data.store import GameStore, Shard, write_shard
from ..parallel import process_pool
from .katanet_selfplay import play_on

ENGINE = "katanet"


def play_on_shard(src: str, dst: str, engine: str, max_moves: int) -> tuple[int, int, int]:
    """Write ``dst``: shard ``src`` with its resigned games played on. Returns (games, played on, moves added)."""
    shard = Shard(src)
    records = [shard[j] for j in range(len(shard))]
    out = play_on(records, engine, max_moves)
    write_shard(dst, out)
    added = sum(len(b.moves) - len(a.moves) for a, b in zip(records, out))
    return len(out), sum(a is not b for a, b in zip(records, out)), added


def play_on_store(games: str | Path, out: str | Path, engine: str = ENGINE, max_moves: int = 160,
                  max_games: int | None = None, shard: tuple[int, int] = (0, 1), workers: int | None = None,
                  progress: bool = True) -> dict:
    """Play on the resigned games of the store ``games`` into ``out`` (its first shards covering ``max_games``)."""
    store, out = GameStore(games), Path(out)
    out.mkdir(parents=True, exist_ok=True)
    paths, seen = [], 0
    for path, s in zip(store.paths, store.shards):
        if max_games is not None and seen >= max_games:
            break
        paths.append(Path(path))
        seen += len(s)
    i, n = shard
    todo = [p for k, p in enumerate(paths) if k % n == i and not (out / p.name).exists()]
    report = {"shards": len(paths), "shards_done": 0, "games": 0, "played_on": 0, "moves_added": 0}
    bar = None
    if progress:
        from tqdm import tqdm

        bar = tqdm(total=len(todo), unit="shard", desc=f"play on {i}/{n}", dynamic_ncols=True)
    t0 = time.time()
    with process_pool(max(1, min(workers or os.cpu_count() or 1, len(todo) or 1))) as ex:
        pending = {ex.submit(play_on_shard, str(p), str(out / p.name), engine, max_moves) for p in todo}
        while pending:
            finished, pending = wait(pending, return_when=FIRST_COMPLETED)
            for f in finished:
                games_n, played, added = f.result()
                report["shards_done"] += 1
                report["games"] += games_n
                report["played_on"] += played
                report["moves_added"] += added
                if bar:
                    bar.update(1)
    if bar:
        bar.close()
    report["seconds"] = time.time() - t0
    report["store_games"] = len(GameStore(out))
    return report
