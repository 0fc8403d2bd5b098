"""The annotated Video-GoBench test set: unique mid-game positions with the oracle's best move and values.

A test set is a folder:
- ``testset.json``: format version, oracle name and settings, source games, selection settings;
- ``testset.npz``: per position ``boards`` int8 [P, N, N], ``to_play`` int8, ``ko`` int16 (-1 none),
  ``move_number`` int16 (1-based), ``played`` int16 (the move the game went on with; N*N = pass),
  ``best`` int16 (N*N = pass), ``values`` float32 [P, N*N + 1] (NaN: no value), ``legal`` bool
  [P, N*N + 1], ``game`` int32 and ``t`` int32 (index into ``games.games.npz`` and move index, so the
  frames before the position can be rebuilt for a model's context);
- ``games.games.npz``: the games the positions come from.
Annotation runs in parallel chunks written under ``parts/`` (resumable); the final files are written
atomically once all chunks are done.
"""

from __future__ import annotations

import io
import json
import random
import shutil
import time
from dataclasses import asdict, dataclass
from pathlib import Path

import numpy as np

from ..go.board import PASS
from ..go.oracle import describe_oracle, make_oracle
from ..go.records import RecordError
from ..io import write_bytes_atomic, write_json_atomic
from .parallel import run_units
from .stats import state_key
from .store import GameStore, write_shard

FORMAT_VERSION = 1


@dataclass(frozen=True)
class TestsetConfig:
    __test__ = False  # not a pytest class
    oracle: str = "pachi:5000"
    skip_opening: int = 10  # positions before this move number are openings (dropped, as the paper does)
    positions: int = 1000
    seed: int = 0
    chunk: int = 4


def game_states(store: GameStore) -> set:
    """Every (state, side to move) of a store's games: the position before each move and the final one."""
    out = set()
    for rec in store:
        states = rec.replay()
        for t, (colour, _) in enumerate(rec.moves):
            out.add((state_key(states[t]), colour))
        if rec.moves:
            out.add((state_key(states[-1]), 3 - rec.moves[-1][0]))
    return out


def select_positions(store: GameStore, cfg: TestsetConfig, exclude: set | None = None) -> tuple[list, int]:
    """Unique (state, side to move) positions past the opening, sampled reproducibly: (game, t) pairs, and
    how many unique candidates were left out because ``exclude`` (e.g. the training games' states) has them."""
    seen, cands, removed = set(), [], 0
    exclude = exclude or set()
    for g in range(len(store)):
        rec = store[g]
        states = rec.replay()
        for t in range(cfg.skip_opening, len(rec.moves)):
            key = (state_key(states[t]), rec.moves[t][0])
            if key not in seen:
                seen.add(key)
                if key in exclude:
                    removed += 1
                else:
                    cands.append((g, t))
    random.Random(cfg.seed).shuffle(cands)
    return sorted(cands[: cfg.positions]), removed


def analyze_positions(games_path: str, positions: list[tuple[int, int]], oracle_spec: str):
    """Yield ``(g, t, record, board, colour, analysis)`` for each (game, move) of a store, one oracle for all."""
    store = GameStore(games_path)
    oracle = make_oracle(oracle_spec)
    try:
        for g, t in positions:
            rec = store[g]
            board = rec.board_at(t)
            colour = rec.moves[t][0]
            yield g, t, rec, board, colour, oracle.analyze(board, colour)
    finally:
        oracle.close()


def annotate_chunk(games_path: str, positions: list[tuple[int, int]], oracle_spec: str, part: str) -> float:
    """Label ``positions`` and write them to ``part`` atomically (in the worker, so finished work survives
    a failure elsewhere); returns the oracle's seconds."""
    rows = {k: [] for k in ("boards", "to_play", "ko", "move_number", "played", "best", "values", "legal", "game", "t")}
    t0 = time.time()
    for g, t, rec, board, colour, an in analyze_positions(games_path, positions, oracle_spec):
        n2 = rec.size * rec.size
        vals = np.full(n2 + 1, np.nan, dtype=np.float32)
        for p, v in an.values.items():
            vals[n2 if p == PASS else p] = v
        legal = np.append(board.legal_mask(colour), True)
        played = rec.moves[t][1]
        rows["boards"].append(board.array())
        rows["to_play"].append(colour)
        rows["ko"].append(board.ko)
        rows["move_number"].append(t + 1)
        rows["played"].append(n2 if played == PASS else played)
        rows["best"].append(n2 if an.best == PASS else an.best)
        rows["values"].append(vals)
        rows["legal"].append(legal)
        rows["game"].append(g)
        rows["t"].append(t)
    seconds = time.time() - t0
    out = _as_arrays(rows)
    out["seconds"] = np.array(seconds)
    write_bytes_atomic(part, _npz_bytes(out))
    return seconds


_DTYPES = {"boards": np.int8, "to_play": np.int8, "ko": np.int16, "move_number": np.int16, "played": np.int16,
           "best": np.int16, "values": np.float32, "legal": bool, "game": np.int32, "t": np.int32}


def _as_arrays(rows: dict) -> dict:
    return {k: np.array(v, dtype=_DTYPES[k]) for k, v in rows.items()}


def _npz_bytes(arrays: dict) -> bytes:
    buf = io.BytesIO()
    np.savez(buf, **arrays)
    return buf.getvalue()


def build_testset(games_dir: str | Path, out: str | Path, cfg: TestsetConfig, workers: int | None = None,
                  progress: bool = True, exclude_games: str | Path | None = None) -> dict:
    """Label ``cfg.positions`` positions of ``games_dir``; with ``exclude_games`` (the training games) no
    test position's (stones, side to move) occurs anywhere in those games."""
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    if (out / "testset.npz").exists() and (out / "testset.json").exists():
        meta = json.loads((out / "testset.json").read_text())
        if (meta.get("config") == asdict(cfg) and meta.get("exclude_games") == _str(exclude_games)
                and meta.get("exclude_game_count") == _count(exclude_games)):
            return meta  # already built with these settings
    store = GameStore(games_dir)
    exclude = game_states(GameStore(exclude_games)) if exclude_games else None
    picked, removed = select_positions(store, cfg, exclude)
    used = sorted({g for g, _ in picked})
    remap = {g: i for i, g in enumerate(used)}
    games_file = out / "games.games.npz"
    if not games_file.exists():
        write_shard(games_file, [store[g] for g in used])
    positions = [(remap[g], t) for g, t in picked]
    parts = out / "parts"
    parts.mkdir(exist_ok=True)
    chunks = [positions[i : i + cfg.chunk] for i in range(0, len(positions), cfg.chunk)]
    todo = [k for k in range(len(chunks)) if not (parts / f"part-{k:05d}.npz").exists()]
    run_units(annotate_chunk, [((str(out), chunks[k], cfg.oracle, str(parts / f"part-{k:05d}.npz")), len(chunks[k]))
                               for k in todo], workers, f"annotate ({cfg.oracle})", progress=progress)
    oracle_seconds = 0.0
    merged = {k: [] for k in _DTYPES}
    for k in range(len(chunks)):
        with np.load(parts / f"part-{k:05d}.npz", allow_pickle=False) as z:
            oracle_seconds += float(z["seconds"])
            for name in _DTYPES:
                merged[name].append(z[name])
    arrays = {k: np.concatenate(v) if v else np.zeros((0,), _DTYPES[k]) for k, v in merged.items()}
    write_bytes_atomic(out / "testset.npz", _npz_bytes(arrays))
    meta = {
        "format": "videoworld-gobench-testset",
        "version": FORMAT_VERSION,
        "oracle": cfg.oracle,
        "oracle_settings": describe_oracle(cfg.oracle),
        "config": asdict(cfg),
        "source_games": str(games_dir),
        "source_game_count": len(store),
        "exclude_games": _str(exclude_games),
        "exclude_game_count": _count(exclude_games),
        "removed_in_exclude_games": removed,  # unique candidate positions dropped: their state is in those games
        "positions": int(len(arrays["best"])),
        "board_size": int(arrays["boards"].shape[1]) if len(arrays["best"]) else None,
        "annotate_seconds_total": oracle_seconds,
        "seconds_per_position": oracle_seconds / max(len(arrays["best"]), 1),
    }
    write_json_atomic(out / "testset.json", meta)
    shutil.rmtree(parts, ignore_errors=True)
    return meta


def _count(folder) -> int | None:
    return None if folder is None else len(GameStore(folder))


def _str(path) -> str | None:
    return None if path is None else str(path)


class Testset:
    """A loaded test set (arrays plus metadata)."""

    __test__ = False

    def __init__(self, folder: str | Path):
        self.folder = Path(folder)
        try:
            self.meta = json.loads((self.folder / "testset.json").read_text())
            with np.load(self.folder / "testset.npz", allow_pickle=False) as z:
                self.arrays = {k: z[k] for k in z.files}
        except (OSError, ValueError, json.JSONDecodeError) as e:
            raise RecordError(str(self.folder), f"not a readable test set: {e}") from None
        if self.meta.get("version") != FORMAT_VERSION:
            raise RecordError(str(self.folder), f"test set format {self.meta.get('version')}, expected {FORMAT_VERSION}")

    def __len__(self) -> int:
        return len(self.arrays["best"])

    def games(self) -> GameStore:
        return GameStore(self.folder)
