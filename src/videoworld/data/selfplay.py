"""Engine games for Video-GoBench: parallel, sharded (``--shard i/n``), resumable, de-duplicated.

The ``games`` wanted are cut into chunks of ``chunk`` games; chunk ``k`` belongs to shard ``k % n``.
Each finished chunk is one game-store shard written atomically, so a killed run loses at most the
chunks in flight and a rerun of the same command only plays what is missing. Game ``j``'s engines,
settings and seeds come from ``seed`` and ``j`` alone, so reruns reproduce the same games.

Self-play of one engine kind that has a batched runner (``katanet``: ``agent.katanet_selfplay``) plays
a whole chunk together in one process (one network forward per move for all its boards); worker
processes then split the machine's cores between them.
"""

from __future__ import annotations

import os
import random
import time
from concurrent.futures import FIRST_COMPLETED, wait
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Callable

from ..errors import BadValue
from ..go.match import play_game
from ..go.players import make_player
from ..go.records import GameRecord
from ..parallel import process_pool
from ..registry import Registry
from .store import GameStore, write_shard


@dataclass(frozen=True)
class GenerateConfig:
    engine: tuple[str, ...] = ("pachi:1000",)
    vs: tuple[str, ...] | None = None  # None: self-play with the ``engine`` mix
    games: int = 100
    size: int = 9
    komi: float = 7.5
    max_moves: int = 160
    opening_moves: int = 0  # random legal moves before the engines take over (diversity)
    scorer: str | None = "gnugo:10"  # dead stones for area scoring; None: score the board as it is
    seed: int = 0
    chunk: int = 8
    prefix: str = "selfplay"


# ``fn(cfg, js) -> (records, repeats replayed)`` that plays self-play games ``js`` together, per engine kind
BATCHED: Registry[Callable] = Registry("batched self-play runner", lazy={"katanet": "videoworld.agent.katanet_selfplay"})
register_batched = BATCHED.register


def batched_runner(cfg: GenerateConfig) -> Callable | None:
    """The batched runner for ``cfg``'s self-play, if its one engine kind has one."""
    kinds = {e.partition(":")[0] for e in cfg.engine}
    if cfg.vs or len(kinds) != 1:
        return None
    kind = kinds.pop()
    return BATCHED.get(kind)


def resolve_scorer(cfg: GenerateConfig) -> GenerateConfig:
    """``scorer="auto"``: the network for batched self-play, ``gnugo:10`` otherwise."""
    if cfg.scorer != "auto":
        return cfg
    return replace(cfg, scorer="katanet" if batched_runner(cfg) else "gnugo:10")


def _game_plan(cfg: GenerateConfig, j: int, attempt: int = 0) -> dict:
    rng = random.Random(f"{cfg.seed}/{j}/{attempt}")
    a = rng.choice(cfg.engine)
    b = rng.choice(cfg.vs) if cfg.vs else rng.choice(cfg.engine)
    if rng.random() < 0.5:
        a, b = b, a
    return {"black": a, "white": b, "seed_b": rng.randrange(1, 2**31), "seed_w": rng.randrange(1, 2**31),
            "seed_open": rng.randrange(2**31)}


def play_planned(cfg: GenerateConfig, j: int, attempt: int = 0) -> GameRecord:
    plan = _game_plan(cfg, j, attempt)
    black = make_player(plan["black"], seed=plan["seed_b"])
    white = make_player(plan["white"], seed=plan["seed_w"])
    scorer = make_player(cfg.scorer) if cfg.scorer else None
    try:
        rec = play_game(black, white, size=cfg.size, komi=cfg.komi, max_moves=cfg.max_moves, scorer=scorer,
                        opening_moves=cfg.opening_moves, seed=plan["seed_open"])
    finally:
        for p in (black, white, scorer):
            if p is not None:
                p.close()
    rec.name = f"{cfg.prefix}-{j:07d}"
    rec.black, rec.white = plan["black"], plan["white"]
    rec.source = plan["black"] if plan["black"] == plan["white"] else f"{plan['black']}|{plan['white']}"
    return rec


def chunk_path(out: Path, cfg: GenerateConfig, k: int) -> Path:
    return out / f"{cfg.prefix}-c{k:05d}.games.npz"


def run_chunk(cfg: GenerateConfig, out: str, k: int) -> tuple[int, int]:
    """Play chunk ``k`` and write it; returns (games written, duplicates replaced)."""
    out = Path(out)
    lo, hi = k * cfg.chunk, min((k + 1) * cfg.chunk, cfg.games)
    batched = batched_runner(cfg)
    if batched is not None:
        games, dups = batched(cfg, list(range(lo, hi)))
        write_shard(chunk_path(out, cfg, k), games)
        return len(games), dups
    games, seen, dups = [], set(), 0
    for j in range(lo, hi):
        for attempt in range(4):
            rec = play_planned(cfg, j, attempt)
            if rec.key() not in seen:
                break
            dups += 1
        if rec.key() in seen:
            continue
        seen.add(rec.key())
        games.append(rec)
    write_shard(chunk_path(out, cfg, k), games)
    return len(games), dups


@dataclass
class GenerateReport:
    chunks_done: int = 0
    chunks_skipped: int = 0
    games_played: int = 0
    duplicates_replaced: int = 0
    seconds: float = 0.0
    cross_chunk_duplicates: int = 0
    store_games: int = 0

    def as_dict(self) -> dict:
        d = dict(self.__dict__)
        d["games_per_s"] = self.games_played / self.seconds if self.seconds else 0.0
        return d


def generate(cfg: GenerateConfig, out: str | Path, shard: tuple[int, int] = (0, 1), workers: int | None = None,
             progress: bool = True) -> GenerateReport:
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    cfg = resolve_scorer(cfg)
    i, n = shard
    if not 0 <= i < n:
        raise BadValue(f"shard {i}/{n}: need 0 <= i < n")
    n_chunks = -(-cfg.games // cfg.chunk)
    mine = [k for k in range(n_chunks) if k % n == i]
    todo = [k for k in mine if not chunk_path(out, cfg, k).exists()]
    report = GenerateReport(chunks_skipped=len(mine) - len(todo))
    workers = max(1, min(workers or os.cpu_count() or 1, len(todo) or 1))
    bar = None
    if progress:
        from tqdm import tqdm

        total_games = sum(min((k + 1) * cfg.chunk, cfg.games) - k * cfg.chunk for k in todo)
        bar = tqdm(total=total_games, unit="game", desc=f"generate {i}/{n}", dynamic_ncols=True)
    t0 = time.time()
    with process_pool(workers) as ex:
        pending = {ex.submit(run_chunk, cfg, str(out), k) for k in todo}
        while pending:
            finished, pending = wait(pending, return_when=FIRST_COMPLETED)
            for f in finished:
                played, dups = f.result()
                report.chunks_done += 1
                report.games_played += played
                report.duplicates_replaced += dups
                if bar:
                    bar.update(played)
    report.seconds = time.time() - t0
    if bar:
        bar.close()
    report.cross_chunk_duplicates = drop_duplicates(out)
    report.store_games = len(GameStore(out))
    return report


def drop_duplicates(folder: str | Path) -> int:
    """Rewrite (atomically) every shard that repeats a game of an earlier shard without it; returns the count."""
    store = GameStore(folder)
    seen, dropped = set(), 0
    for path, shard in zip(store.paths, store.shards):
        games = [shard[j] for j in range(len(shard))]
        keep = []
        for g in games:
            if g.key() not in seen:
                seen.add(g.key())
                keep.append(g)
        if len(keep) < len(games):
            dropped += len(games) - len(keep)
            write_shard(path, keep)
    return dropped
