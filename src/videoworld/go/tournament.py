"""Tournaments: every pair plays ``games_per_pair`` games, colours alternating; a round robin, or with
``versus`` only the pairs that include one of those reference players (each player against each reference).

Each game is saved as ``games/<id>.sgf`` and one JSON line in ``results.jsonl`` (``black``, ``white``,
``winner`` ``"B"``/``"W"``/null, ``result``, ``moves``, ``sgf``). A rerun plays only the games missing
from ``results.jsonl``. A game whose engine crashes or hangs beyond its own restart is replayed from the
start (up to ``retries`` times) and never counted as a result; the log says so. Games run in parallel
processes, one game per process at a time.
"""

from __future__ import annotations

import json
import os
import sys
from concurrent.futures import as_completed
from dataclasses import dataclass
from pathlib import Path

from tqdm.auto import tqdm

from ..errors import BadValue
from ..io import drop_torn_tail, remove_stale_temporaries, write_bytes_atomic
from ..parallel import process_pool
from .gtp import EngineError
from .match import play_game
from .players import make_player
from .sgf import write_sgf


@dataclass(frozen=True)
class TournamentConfig:
    players: tuple
    games_per_pair: int = 4
    komi: float = 7.5
    max_moves: int = 160
    scorer: str = "gnugo:10"
    seed: int = 0
    retries: int = 2
    workers: int | None = None
    versus: tuple = ()  # reference players: only pairs with one of them play (empty: the round robin)


def schedule(cfg: TournamentConfig) -> list[dict]:
    """Every game of the round robin (or of the pairs with a ``versus`` player): id, black, white, seed."""
    out = []
    ps = list(cfg.players)
    if len(set(ps)) != len(ps):
        raise BadValue(f"players listed twice: {ps}")
    missing = [v for v in cfg.versus if v not in ps]
    if missing:
        raise BadValue(f"versus players not among the players: {missing}")
    for i, a in enumerate(ps):
        for j in range(i + 1, len(ps)):
            b = ps[j]
            if cfg.versus and a not in cfg.versus and b not in cfg.versus:
                continue
            for k in range(cfg.games_per_pair):
                black, white = (a, b) if k % 2 == 0 else (b, a)
                gid = f"{i:02d}-{j:02d}-{k:03d}"
                out.append({"id": gid, "black": black, "white": white, "seed": cfg.seed * 100_003 + len(out)})
    return out


def read_results(path: str | Path) -> list[dict]:
    """Result lines of a JSONL file; a torn last line (a killed writer) is ignored, other bad lines are errors."""
    path = Path(path)
    if not path.exists():
        return []
    lines = path.read_text().splitlines()
    out = []
    for n, line in enumerate(lines, 1):
        if not line.strip():
            continue
        try:
            row = json.loads(line)
        except json.JSONDecodeError:
            if n == len(lines):
                break
            raise BadValue(f"{path}:{n}: not a JSON line") from None
        for k in ("black", "white", "winner"):
            if k not in row:
                raise BadValue(f"{path}:{n}: missing {k!r}")
        out.append(row)
    return out


def _play(game: dict, cfg: TournamentConfig, out: str) -> dict:
    players = []
    try:
        black = make_player(game["black"], seed=game["seed"])
        players.append(black)
        white = make_player(game["white"], seed=game["seed"] + 1)
        players.append(white)
        scorer = make_player(cfg.scorer) if cfg.scorer != "none" else None
        if scorer is not None:
            players.append(scorer)
        rec = play_game(black, white, komi=cfg.komi, max_moves=cfg.max_moves, scorer=scorer, seed=game["seed"])
        restarts = sum(p.restarts for p in players)
    finally:
        for p in players:
            p.close()
    rec.name = rec.name or game["id"]
    sgf = Path(out) / "games" / f"{game['id']}.sgf"
    write_bytes_atomic(sgf, write_sgf(rec))
    winner = {1: "B", 2: "W"}.get(rec.winner)
    return {"game": game["id"], "black": game["black"], "white": game["white"], "winner": winner,
            "result": rec.result, "moves": len(rec.moves), "sgf": str(sgf.relative_to(out)),
            "engine_restarts": restarts}


def run_tournament(cfg: TournamentConfig, out: str | Path, progress: bool = True, log=None) -> list[dict]:
    """Play the missing games of the round robin into ``out``; returns every result line."""
    out = Path(out)
    (out / "games").mkdir(parents=True, exist_ok=True)
    log = log or (lambda msg: print(msg, file=sys.stderr, flush=True))
    results_path = out / "results.jsonl"
    if drop_torn_tail(results_path):
        log(f"[tournament] {results_path}: dropped a torn last line (a killed run); that game is replayed")
    remove_stale_temporaries(out / "games")  # SGFs a killed run was writing
    done = {r["game"]: r for r in read_results(results_path) if "game" in r}
    todo = [g for g in schedule(cfg) if g["id"] not in done]
    if done:
        log(f"[tournament] resuming: {len(done)} games already in {results_path}, {len(todo)} to play")
    workers = cfg.workers or max(1, min(len(todo), os.cpu_count() or 1))
    attempts = dict.fromkeys((g["id"] for g in todo), 0)
    bar = tqdm(total=len(todo), desc="tournament", unit="game", disable=not progress)
    with open(results_path, "a") as fh, process_pool(workers) as pool:
        pending = {pool.submit(_play, g, cfg, str(out)): g for g in todo}
        while pending:
            for fut in as_completed(list(pending)):
                g = pending.pop(fut)
                try:
                    row = fut.result()
                except EngineError as e:
                    attempts[g["id"]] += 1
                    if attempts[g["id"]] > cfg.retries:
                        log(f"[tournament] game {g['id']} ({g['black']} vs {g['white']}) failed "
                            f"{attempts[g['id']]} times, left unplayed: {e}")
                        bar.update(1)
                    else:
                        log(f"[tournament] game {g['id']} lost an engine ({e}); replaying it from the start")
                        pending[pool.submit(_play, g, cfg, str(out))] = g
                    continue
                fh.write(json.dumps(row) + "\n")
                fh.flush()
                os.fsync(fh.fileno())
                done[row["game"]] = row
                bar.update(1)
                break  # re-list the pending set (a replay may have been added)
    bar.close()
    order = {g["id"]: i for i, g in enumerate(schedule(cfg))}
    return sorted(done.values(), key=lambda r: order.get(r["game"], 1 << 30))
