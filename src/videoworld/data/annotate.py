"""``videoworld gobench annotate``: the oracle's best move for every position of a game store (paper Sec. 4.1).

The paper re-annotates human games: for every board state the training target is the oracle's best
next move, not the move played. ``annotate_store`` labels every position of a store and writes, beside
each game shard ``NAME.games.npz`` of the output folder, ``NAME.oracle.npz``:

- ``best`` int16 ``[M]``: the oracle's best move before each move of the shard (aligned with the shard's
  ``moves``; flat point, ``N*N`` = pass);
- ``version``.

and ``annotate.json`` (oracle and settings, counts, timings, agreement of played and oracle moves).
``GameStore`` reads the labels (``store.oracle_moves(i)``), so the folder is a game store with a second
target. Positions are labelled once per *position key* (stones, side to move, ko point): a state met twice
(in one game or across games) costs one oracle call. Work is split into chunks of unique positions,
each written to ``parts/`` atomically by the worker that labelled it; a rerun (after a kill) reads
every finished part as a cache and labels only the positions still missing.
"""

from __future__ import annotations

import hashlib
import json
import shutil
import time
from pathlib import Path

import numpy as np

from ..errors import BadValue
from ..go.board import PASS, Board, replay
from ..go.oracle import describe_oracle
from ..io import write_bytes_atomic, write_json_atomic
from .parallel import run_units
from .store import ORACLE_SUFFIX, SHARD_SUFFIX, GameStore
from .testset import _npz_bytes, analyze_positions

FORMAT_VERSION = 1


def position_key(board: Board, colour: int) -> bytes:
    """16 bytes identifying what an oracle sees: stones, side to move, ko point."""
    h = hashlib.blake2b(digest_size=16)
    h.update(np.asarray(board.stones, np.int8).tobytes())
    h.update(bytes([colour]))
    h.update(int(board.ko + 1).to_bytes(2, "little"))
    return h.digest()


def store_positions(store: GameStore) -> tuple[list[bytes], dict]:
    """The key of every position (before every move) in store order, and the first ``(game, t)`` of each key."""
    keys, first = [], {}
    for g in range(len(store)):
        rec = store[g]
        for t, ((colour, _), board) in enumerate(zip(rec.moves, replay(rec.initial_board(), rec.moves))):
            k = position_key(board, colour)
            keys.append(k)
            first.setdefault(k, (g, t))
    return keys, first


def annotate_chunk(games: str, positions: list[tuple[int, int]], oracle_spec: str, part: str) -> dict:
    """Label ``positions`` ((game, t) of ``games``) and write ``part`` atomically (keys, best moves)."""
    keys, best = [], []
    t0 = time.time()
    for _, _, _, board, colour, an in analyze_positions(games, positions, oracle_spec):
        keys.append(np.frombuffer(position_key(board, colour), np.uint8))
        best.append(board.n_points if an.best == PASS else an.best)
    seconds = time.time() - t0
    write_bytes_atomic(part, _npz_bytes({"keys": np.array(keys, np.uint8).reshape(-1, 16),
                                         "best": np.array(best, np.int16), "seconds": np.array(seconds)}))
    return {"positions": len(positions), "seconds": seconds}


CACHE = "oracle-cache.npz"


def _read_cache(out: Path) -> tuple[dict, float]:
    """Every label made so far in ``out``: the merged cache of earlier runs plus finished parts."""
    cache, seconds = {}, 0.0
    merged = [out / CACHE] if (out / CACHE).exists() else []
    for p in merged + sorted((out / "parts").glob("part-*.npz")):
        with np.load(p, allow_pickle=False) as z:
            seconds += float(z["seconds"])
            for k, b in zip(z["keys"], z["best"]):
                cache[k.tobytes()] = int(b)
    return cache, seconds


def annotate_store(games: str | Path, out: str | Path, oracle: str = "gnugo:10", workers: int | None = None,
                   chunk: int = 16, progress: bool = True) -> dict:
    """Label every position of the store ``games``; the labelled store is written to ``out`` (may be ``games``)."""
    games, out = Path(games), Path(out)
    store = GameStore(games)
    out.mkdir(parents=True, exist_ok=True)
    parts = out / "parts"
    parts.mkdir(exist_ok=True)
    prev = out / "annotate.json"
    if prev.exists():
        old = json.loads(prev.read_text())
        if old.get("oracle") != oracle:
            raise BadValue(f"{out} is labelled by {old.get('oracle')}, not {oracle}; choose another --out")
    keys, first = store_positions(store)
    cache, _ = _read_cache(out)
    todo = [gt for k, gt in first.items() if k not in cache]
    chunks = [todo[i : i + chunk] for i in range(0, len(todo), chunk)]
    start = max((int(p.stem.split("-")[1]) for p in parts.glob("part-*.npz")), default=-1) + 1
    t0 = time.time()
    run_units(annotate_chunk, [((str(games), c, oracle, str(parts / f"part-{start + i:06d}.npz")), len(c))
                               for i, c in enumerate(chunks)], workers, f"annotate ({oracle})", progress=progress)
    wall = time.time() - t0
    cache, oracle_seconds = _read_cache(out)
    n_pos = agree = 0
    offset = 0
    for path, shard in zip(store.paths, store.shards):
        m = len(shard.moves)
        best = np.array([cache[k] for k in keys[offset : offset + m]], np.int16)
        offset += m
        n2 = np.array([shard.meta[i]["size"] ** 2 for i in range(len(shard)) for _ in range(shard.num_moves(i))], np.int64)
        played = np.where(shard.moves < 0, n2, shard.moves)
        agree += int((played == best).sum())
        n_pos += m
        name = path.name[: -len(SHARD_SUFFIX)]
        if out.resolve() != games.resolve():
            write_bytes_atomic(out / path.name, path.read_bytes())
        write_bytes_atomic(out / (name + ORACLE_SUFFIX),
                           _npz_bytes({"version": np.array(FORMAT_VERSION, np.int32), "best": best}))
    meta = {
        "format": "videoworld-oracle-labels", "version": FORMAT_VERSION, "oracle": oracle,
        "oracle_settings": describe_oracle(oracle), "source_games": str(games), "games": len(store),
        "positions": n_pos, "unique_positions": len(first), "labelled_now": len(todo),
        "cache_hits": n_pos - len(first), "oracle_seconds": oracle_seconds, "wall_seconds_now": wall,
        "seconds_per_unique_position": oracle_seconds / max(len(first), 1),
        "played_equals_oracle": agree / max(n_pos, 1),
    }
    ck = sorted(cache)
    write_bytes_atomic(out / CACHE, _npz_bytes({
        "keys": np.frombuffer(b"".join(ck), np.uint8).reshape(-1, 16), "best": np.array([cache[k] for k in ck], np.int16),
        "seconds": np.array(oracle_seconds)}))
    write_json_atomic(prev, meta)
    shutil.rmtree(parts, ignore_errors=True)  # merged into the cache
    return meta
