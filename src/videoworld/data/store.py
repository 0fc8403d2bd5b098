"""Compact game store: shards of games in ``.npz`` files (no pickle), written atomically.

A shard ``NAME.games.npz`` holds, for G games:
- ``moves`` int16 ``[M]`` (flat point, -1 pass), ``colours`` int8 ``[M]``, ``move_offsets`` int64 ``[G+1]``;
- ``setup`` int16 ``[S]`` (flat point), ``setup_colours`` int8 ``[S]``, ``setup_offsets`` int64 ``[G+1]``;
- ``meta``: UTF-8 JSON (uint8 array), one object per game (size, komi, first, result, players, source, name).
``GameStore(folder)`` indexes every shard of a folder (sorted by name) as one sequence of games.
A shard may have oracle labels beside it, ``NAME.oracle.npz`` (``videoworld gobench annotate``): ``best``
int16 ``[M]``, the oracle's best move before each move (``N*N`` = pass), read by ``oracle_moves``.
"""

from __future__ import annotations

import bisect
import io
import json
import zipfile
from pathlib import Path

import numpy as np

from ..errors import BadValue, NotFound
from ..go.records import GameRecord, RecordError
from ..io import write_bytes_atomic

SHARD_SUFFIX = ".games.npz"
ORACLE_SUFFIX = ".oracle.npz"
FORMAT_VERSION = 1


def encode_shard(games: list[GameRecord]) -> bytes:
    moves, colours, m_off = [], [], [0]
    setup, s_col, s_off = [], [], [0]
    meta = []
    for g in games:
        for c, p in g.moves:
            colours.append(c)
            moves.append(p)
        m_off.append(len(moves))
        for p in g.setup_black:
            setup.append(p)
            s_col.append(1)
        for p in g.setup_white:
            setup.append(p)
            s_col.append(2)
        s_off.append(len(setup))
        meta.append(
            {"size": g.size, "komi": g.komi, "first": g.first, "result": g.result, "black": g.black,
             "white": g.white, "source": g.source, "rules": g.rules, "name": g.name}
        )
    buf = io.BytesIO()
    np.savez(
        buf,
        version=np.array(FORMAT_VERSION, dtype=np.int32),
        moves=np.array(moves, dtype=np.int16),
        colours=np.array(colours, dtype=np.int8),
        move_offsets=np.array(m_off, dtype=np.int64),
        setup=np.array(setup, dtype=np.int16),
        setup_colours=np.array(s_col, dtype=np.int8),
        setup_offsets=np.array(s_off, dtype=np.int64),
        meta=np.frombuffer(json.dumps(meta).encode(), dtype=np.uint8),
    )
    return buf.getvalue()


def write_shard(path: str | Path, games: list[GameRecord]) -> Path:
    """Write games to ``path`` (``.games.npz`` appended if missing) atomically; returns the path."""
    path = Path(path)
    if not path.name.endswith(SHARD_SUFFIX):
        path = path.with_name(path.name + SHARD_SUFFIX)
    write_bytes_atomic(path, encode_shard(games))
    return path


class Shard:
    """One shard file, loaded into memory (games are a few hundred bytes each)."""

    def __init__(self, path: str | Path):
        self.path = Path(path)
        try:
            with np.load(self.path, allow_pickle=False) as z:
                version = int(z["version"])
                if version != FORMAT_VERSION:
                    raise RecordError(str(path), f"game shard format {version}, expected {FORMAT_VERSION}")
                self.moves, self.colours = z["moves"], z["colours"]
                self.move_offsets = z["move_offsets"]
                self.setup, self.setup_colours = z["setup"], z["setup_colours"]
                self.setup_offsets = z["setup_offsets"]
                self.meta = json.loads(z["meta"].tobytes().decode())
        except RecordError:
            raise
        except (OSError, ValueError, KeyError, zipfile.BadZipFile, EOFError, json.JSONDecodeError) as e:
            raise RecordError(str(path), f"corrupt or truncated game shard: {e}") from None
        if len(self.meta) + 1 != len(self.move_offsets) or len(self.move_offsets) != len(self.setup_offsets):
            raise RecordError(str(path), "inconsistent game shard: offsets and metadata disagree")
        self.oracle = None
        labels = self.path.with_name(self.path.name[: -len(SHARD_SUFFIX)] + ORACLE_SUFFIX)
        if labels.exists():
            try:
                with np.load(labels, allow_pickle=False) as z:
                    self.oracle = z["best"]
            except (OSError, ValueError, KeyError, zipfile.BadZipFile, EOFError) as e:
                raise RecordError(str(labels), f"corrupt or truncated oracle labels: {e}") from None
            if len(self.oracle) != len(self.moves):
                raise RecordError(str(labels), f"{len(self.oracle)} labels for {len(self.moves)} moves of {self.path.name}")

    def __len__(self) -> int:
        return len(self.meta)

    def num_moves(self, i: int) -> int:
        return int(self.move_offsets[i + 1] - self.move_offsets[i])

    def oracle_moves(self, i: int) -> np.ndarray | None:
        """The oracle's best move before each move of game ``i`` (``N*N`` = pass), or None if unlabelled."""
        if self.oracle is None:
            return None
        return np.asarray(self.oracle[self.move_offsets[i] : self.move_offsets[i + 1]], np.int64)

    def __getitem__(self, i: int) -> GameRecord:
        m = self.meta[i]
        a, b = self.move_offsets[i], self.move_offsets[i + 1]
        sa, sb = self.setup_offsets[i], self.setup_offsets[i + 1]
        setup, sc = self.setup[sa:sb].tolist(), self.setup_colours[sa:sb].tolist()
        return GameRecord(
            size=m["size"], komi=m["komi"], first=m["first"], result=m["result"], black=m["black"],
            white=m["white"], source=m["source"], rules=m["rules"], name=m["name"],
            moves=list(zip(self.colours[a:b].tolist(), self.moves[a:b].tolist())),
            setup_black=[p for p, c in zip(setup, sc) if c == 1],
            setup_white=[p for p, c in zip(setup, sc) if c == 2],
        )


class GameStore:
    """All shards of a folder as one indexable sequence of ``GameRecord``."""

    def __init__(self, folder: str | Path):
        self.folder = Path(folder)
        if not self.folder.is_dir():
            raise NotFound(f"game store folder not found: {self.folder}")
        self.paths = sorted(self.folder.glob("*" + SHARD_SUFFIX))
        self.shards = [Shard(p) for p in self.paths]
        self._starts = [0]
        for s in self.shards:
            self._starts.append(self._starts[-1] + len(s))

    def __len__(self) -> int:
        return self._starts[-1]

    def _locate(self, i: int) -> tuple[Shard, int]:
        if i < 0:
            i += len(self)
        if not 0 <= i < len(self):
            raise IndexError(i)
        k = bisect.bisect_right(self._starts, i) - 1
        return self.shards[k], i - self._starts[k]

    def __getitem__(self, i: int) -> GameRecord:
        shard, j = self._locate(i)
        return shard[j]

    def num_moves(self, i: int) -> int:
        shard, j = self._locate(i)
        return shard.num_moves(j)

    @property
    def labelled(self) -> bool:
        """True when every shard has oracle labels (``gobench annotate``)."""
        return bool(self.shards) and all(s.oracle is not None for s in self.shards)

    def oracle_moves(self, i: int) -> np.ndarray:
        shard, j = self._locate(i)
        best = shard.oracle_moves(j)
        if best is None:
            raise BadValue(f"{shard.path}: no oracle labels (run `videoworld gobench annotate`)")
        return best

    def __iter__(self):
        for s in self.shards:
            for j in range(len(s)):
                yield s[j]
