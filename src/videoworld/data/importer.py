"""Import game records (SGF files, folders, .tar/.zip archives, the authors' JSON) into a game store.

Parsing runs in parallel; every bad record is reported (file, move number, reason) and skipped.
"""

from __future__ import annotations

import os
import tarfile
import zipfile
from concurrent.futures import ProcessPoolExecutor
from dataclasses import dataclass, field
from pathlib import Path

from ..errors import NotFound
from ..go.records import GameRecord, RecordError
from ..go.sgf import read_gobench_json, read_sgf
from .store import write_shard

RECORD_SUFFIXES = (".sgf", ".json")


def corpus_tag(src: str | Path) -> str:
    """``sgf:<corpus>`` for a source argument: the folder's name, the archive's stem, a file's folder."""
    p = Path(src).resolve()
    if p.is_file() and not _is_archive(p):
        p = p.parent
    name = p.name
    for ext in (".tar.gz", ".tar.bz2", ".tar.xz", ".tgz", ".tar", ".zip"):
        if name.lower().endswith(ext):
            name = name[: -len(ext)]
            break
    return f"sgf:{name}"


def _iter_sources(sources) -> list[tuple[str, bytes]]:
    """(name, bytes) for every record file named by ``sources`` (files, folders, archives)."""
    out = []
    for src in sources:
        p = Path(src)
        if p.is_dir():
            for f in sorted(p.rglob("*")):
                if f.is_file() and (f.suffix.lower() in RECORD_SUFFIXES or _is_archive(f)):
                    out.extend(_iter_sources([f]))
        elif _is_archive(p):
            out.extend(_read_archive(p))
        elif p.is_file():
            out.append((str(p), p.read_bytes()))
        else:
            raise NotFound(f"no such file or folder: {src}")
    return out


def _is_archive(p: Path) -> bool:
    n = p.name.lower()
    return n.endswith((".zip", ".tar", ".tar.gz", ".tgz", ".tar.bz2", ".tar.xz"))


def _read_archive(p: Path) -> list[tuple[str, bytes]]:
    out = []
    if p.name.lower().endswith(".zip"):
        with zipfile.ZipFile(p) as z:
            for info in z.infolist():
                if not info.is_dir() and info.filename.lower().endswith(RECORD_SUFFIXES):
                    out.append((f"{p}:{info.filename}", z.read(info)))
    else:
        with tarfile.open(p) as t:
            for m in t.getmembers():
                if m.isfile() and m.name.lower().endswith(RECORD_SUFFIXES):
                    out.append((f"{p}:{m.name}", t.extractfile(m).read()))
    return out


def parse_record_file(item: tuple[str, bytes, str], size: int | None = 9) -> tuple[list[GameRecord], list[dict]]:
    """Parse one file's bytes (name, data, corpus tag); returns (records, errors as dicts). Never raises on bad input."""
    name, data, tag = item
    try:
        if name.lower().endswith(".json"):
            recs, errs = read_gobench_json(data, name, size=size or 9)
            errors = [e.as_dict() for e in errs]
        else:
            recs, errors = [read_sgf(data, name)], []
    except RecordError as e:
        return [], [e.as_dict()]
    except Exception as e:  # noqa: BLE001 - a parser bug on one file must not stop an import
        return [], [{"file": name, "reason": f"unreadable record: {type(e).__name__}: {e}"}]
    good = []
    for r in recs:
        if size is not None and r.size != size:
            errors.append({"file": r.name or name, "reason": f"board size {r.size}, expected {size}"})
        else:
            if not r.source:
                r.source = tag
            good.append(r)
    return good, errors


@dataclass
class ImportReport:
    imported: int = 0
    duplicates: int = 0
    skipped: list = field(default_factory=list)
    shards: list = field(default_factory=list)

    def as_dict(self) -> dict:
        return {"imported": self.imported, "duplicates": self.duplicates, "skipped": self.skipped,
                "shards": [str(s) for s in self.shards]}


def import_records(sources, out: str | Path, size: int | None = 9, workers: int | None = None,
                   games_per_shard: int = 50_000, dedupe: bool = True, prefix: str = "import",
                   source_tag: str | None = None) -> ImportReport:
    items = [(name, data, corpus_tag(src)) for src in sources for name, data in _iter_sources([src])]
    workers = workers or os.cpu_count() or 1
    report = ImportReport()
    games: list[GameRecord] = []
    seen: set = set()
    chunk = max(1, len(items) // (workers * 8) or 1)
    if workers > 1 and len(items) > 1:
        with ProcessPoolExecutor(workers) as ex:
            results = list(ex.map(parse_record_file, items, [size] * len(items), chunksize=chunk))
    else:
        results = [parse_record_file(it, size) for it in items]
    for recs, errs in results:
        report.skipped.extend(errs)
        for r in recs:
            k = r.key()
            if dedupe and k in seen:
                report.duplicates += 1
                continue
            seen.add(k)
            if source_tag:
                r.source = source_tag
            games.append(r)
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    for i in range(0, len(games), games_per_shard):
        report.shards.append(write_shard(out / f"{prefix}-{i // games_per_shard:05d}", games[i : i + games_per_shard]))
    report.imported = len(games)
    return report
