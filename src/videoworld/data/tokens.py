"""``videoworld tokenize``: run the frozen tokenizer (and LDM) once over a game store.

For every shard of the store a part folder is written (to a temporary name, then renamed; a rerun
skips finished parts, so a killed run resumes)::

    tokens/tokens.json                     what made the tokens (checkpoints, grid, horizon, code counts)
    tokens/<shard>/frame_tokens.npy        int32 (states, g*g): tokenizer codes of every board frame
    tokens/<shard>/codes.npy               int32 (positions, H): LDM codes of the clip at each move
    tokens/<shard>/context_codes.npy       int32 (positions, H-1, H): at move t, the codes of steps
                                           t-1 .. t-H+1 as a player computes them (clip cut at x_t)
    tokens/<shard>/boards.npy              int8  (states, N*N): the board under each frame
    tokens/<shard>/moves.npy               int16 (positions,): flat point, N*N = pass
    tokens/<shard>/colours.npy             int8  (positions,): side to move
    tokens/<shard>/state_offsets.npy       int64 (games+1,); positions of game i are
                                           state_offsets[i]-i .. state_offsets[i+1]-i-1

With ``target="oracle"`` (a store labelled by ``gobench annotate``) each position also gets the oracle's
step: ``oracle_frame_tokens`` (positions, g*g) and ``oracle_boards`` (positions, N*N) of the board after
the oracle's best move, ``oracle_codes`` (positions, H) of the clip ``x_t, x_t + oracle move, ...``
(repeated, as at a game's end) and ``oracle_moves`` (positions,).

With ``colours="swapped"`` every frame is rendered with black and white exchanged before the tokenizer and the
LDM see it (``boards`` and ``moves`` stay as played): the game as the other side would see it drawn, what a
player that reads the board from its own side needs (``SequenceDataset``'s relative video windows). By
convention a token folder keeps its swapped twin in ``<folder>/swapped`` (``SWAPPED``); ``colours="both"``
writes the two. An LDM that draws its clips from the mover's side (``perspective="mover"``) gives both colourings
the same codes, so their twin takes its codes from the played folder (``codes_from``) and runs no LDM: the LDM is
~95% of a folder's tokenizing time.

``TokenStore`` reads them memory-mapped.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import torch
from tqdm.auto import tqdm

from ..errors import BadValue, NotFound
from ..go.board import PASS
from ..go.render import render_boards
from ..io import atomic_folder, remove_stale_temporaries, write_json_atomic
from .clips import check_target, frames_to_tensor, ldm_clip_frames, swap_colours  # noqa: F401 (swap_colours: re-exported)
from .store import SHARD_SUFFIX, GameStore

TOKENS_VERSION = 2  # 2: context_codes (the codes a player can compute), so windows train as play prompts
ORACLE_ARRAYS = ("oracle_frame_tokens", "oracle_codes", "oracle_boards", "oracle_moves")
COLOURS = ("played", "swapped", "both")
SWAPPED = "swapped"  # the subfolder holding a token folder's colour-swapped twin


@torch.no_grad()
def _frame_tokens(tokenizer, boards: np.ndarray, batch: int, device) -> np.ndarray:
    out = []
    for i in range(0, len(boards), batch):
        x = frames_to_tensor(render_boards(boards[i : i + batch], tokenizer.cfg.image_size)).to(device)
        out.append(tokenizer.encode(x)[1].cpu().numpy())
    return np.concatenate(out).astype(np.int32)


@torch.no_grad()
def _ldm_codes(ldm, boards: np.ndarray, movers: np.ndarray, batch: int, device,
               branch: np.ndarray | None = None) -> np.ndarray:
    """Codes of the clip at every move (``movers (n,)``: the side to move at each, for the LDM's drawing); with
    ``branch`` (n, N, N) the clip is ``x_t`` then ``branch[t]`` repeated."""
    n = len(boards) - 1  # positions
    h = ldm.cfg.horizon
    if branch is not None:
        boards = np.concatenate([boards[:-1], branch])  # (2n, N, N): x_0..x_{n-1}, then the branches
        steps = np.concatenate([np.arange(n)[:, None], np.repeat(np.arange(n, 2 * n)[:, None], h, 1)], 1)  # (n, H+1)
    else:
        steps = np.minimum(np.arange(n)[:, None] + np.arange(h + 1)[None], n)  # (n, H+1), replicate padding
    frames, steps = ldm_clip_frames(boards, steps, movers, ldm.cfg.perspective, ldm.cfg.image_size, device)
    out = [ldm.encode(frames[steps[i : i + batch]]).cpu().numpy() for i in range(0, n, batch)]
    return np.concatenate(out).astype(np.int32) if out else np.zeros((0, h), np.int32)


@torch.no_grad()
def _context_codes(ldm, boards: np.ndarray, movers: np.ndarray, batch: int, device,
                   depth: int | None = None) -> np.ndarray:
    """The codes a player at move ``t`` can compute for the steps just before it: ``(n, D, H)`` with
    ``D = min(depth, H-1)`` (default H-1; a window of ``K`` steps needs ``D >= min(K-1, H-1)``), entry
    ``(t, d-1)`` encodes the clip from ``x_{t-d}`` with every frame after ``x_t`` replaced by ``x_t``
    (what is not yet played looks like "nothing changes"); -1 where ``t - d < 0``. Steps ``d >= H``
    back have fully observed clips: their codes are the stored ``codes``. ``movers (n,)``: the side to move at
    each position (a clip is drawn as the LDM's ``perspective`` asks from its first mover)."""
    n, h = len(boards) - 1, ldm.cfg.horizon
    d = max(h - 1, 0) if depth is None else min(depth, max(h - 1, 0))
    out = np.full((n, d, h), -1, np.int32)
    t = np.arange(n)[:, None, None]
    j = t - np.arange(1, d + 1)[None, :, None]  # (n, D, 1) first step of each clip
    steps = np.minimum(j + np.arange(h + 1)[None, None, :], t)  # (n, D, H+1)
    valid = j[..., 0] >= 0
    rows = steps[valid]  # (m, H+1)
    if len(rows) == 0:
        return out
    frames, rows = ldm_clip_frames(boards, rows, np.asarray(movers)[j[..., 0][valid]], ldm.cfg.perspective,
                                   ldm.cfg.image_size, device)
    codes = [ldm.encode(frames[rows[i : i + batch]]).cpu().numpy() for i in range(0, len(rows), batch)]
    out[valid] = np.concatenate(codes)
    return out


def _write_part(final: Path, arrays: dict) -> None:
    with atomic_folder(final) as tmp:
        for k, v in arrays.items():
            np.save(tmp / f"{k}.npy", v)
        (tmp / "done").write_text("ok\n")


def _tokenize_shard(tokenizer, ldm, shard, target: str, batch_size: int, device, context_depth, bar,
                    swapped: bool = False) -> dict:
    """The arrays of one token part: per game its boards, frame tokens, LDM codes (the true future's and the
    play-time ones), moves and colours, and with ``target="oracle"`` the oracle's branch; ``state_offsets``
    delimit the games. ``swapped``: frames drawn with the colours exchanged (the boards stay as played)."""
    look = swap_colours if swapped else (lambda b: b)
    cols = {"frame_tokens": [], "codes": [], "context_codes": [], "boards": [], "moves": [], "colours": []}
    if target == "oracle":
        cols.update({k: [] for k in ORACLE_ARRAYS})
    h = ldm.cfg.horizon if ldm else 0
    offsets = [0]
    for j in range(len(shard)):
        rec = shard[j]
        boards = rec.replay()  # (n+1, N, N)
        n, n2 = len(boards) - 1, rec.size * rec.size
        cols["boards"].append(boards.reshape(len(boards), -1).astype(np.int8))
        seen = look(boards)
        movers = np.array([c for c, _ in rec.moves], np.int8)
        # an LDM that draws its clips from the mover's side draws them from the boards as played (its codes are the
        # same in both colourings); one that reads them as played reads the frames as this part draws them
        clips = seen if ldm is None or ldm.cfg.perspective == "played" else boards
        cols["frame_tokens"].append(_frame_tokens(tokenizer, seen, batch_size, device))
        cols["codes"].append(_ldm_codes(ldm, clips, movers, batch_size, device) if ldm else np.zeros((n, h), np.int32))
        cols["context_codes"].append(_context_codes(ldm, clips, movers, batch_size, device, context_depth) if ldm
                                     else np.zeros((n, 0, 0), np.int32))
        cols["moves"].append(np.array([n2 if p == PASS else p for _, p in rec.moves], np.int16))
        cols["colours"].append(movers)
        if target == "oracle":
            best = shard.oracle_moves(j)
            branch = rec.branch_states(best)  # (n, N, N)
            cols["oracle_boards"].append(branch.reshape(len(branch), -1).astype(np.int8))
            cols["oracle_frame_tokens"].append(_frame_tokens(tokenizer, look(branch), batch_size, device))
            branch_clips = look(branch) if clips is seen else branch
            cols["oracle_codes"].append(_ldm_codes(ldm, clips, movers, batch_size, device, branch_clips) if ldm
                                        else np.zeros((len(branch), h), np.int32))
            cols["oracle_moves"].append(best.astype(np.int16))
        offsets.append(offsets[-1] + len(boards))
        bar.update(1)
    arrays = {k: np.concatenate(v) for k, v in cols.items()}
    arrays["state_offsets"] = np.array(offsets, np.int64)
    return arrays


def tokenize(tokenizer, ldm, data: str | Path, out: str | Path, batch_size: int = 64, device="cpu",
             sources: dict | None = None, progress: bool = True, target: str = "played",
             max_games: int | None = None, context_depth: int | None = None, colours: str = "played",
             shard: tuple[int, int] = (0, 1), codes_from: str | Path | None = None) -> dict:
    """Tokenize every game of the store ``data`` into ``out``; ``ldm`` may be None (video / state layouts).
    ``max_games``: only the first shards, as many as hold at least that many games (a subset that stays a
    prefix of the store); ``context_depth``: how many steps back the play-time codes are kept (see
    ``_context_codes``; windows of ``K`` steps need ``K - 1``); ``colours``: frames as played, with black and
    white exchanged (``swap_colours``), or ``both`` (as played in ``out``, swapped in ``out/swapped``).
    ``shard (i, n)``: only the store shards ``k`` with ``k % n == i`` (jobs ``0..n-1`` into one ``out`` side by
    side, each writing its own parts; the folder is complete when all have run). ``codes_from`` (no ``ldm``): a
    token folder of the same games whose LDM codes are taken instead of running the LDM (``_borrowed_codes``): one
    of the same colours (frames by another tokenizer, the same codes), or for a swapped twin a played folder made
    by a mover-perspective LDM (the same codes in both colourings)."""
    if colours not in COLOURS:
        raise BadValue(f"colours must be one of {COLOURS}, got {colours!r}")
    if colours == "both":
        kw = {"batch_size": batch_size, "device": device, "sources": sources, "progress": progress, "target": target,
              "max_games": max_games, "context_depth": context_depth, "shard": shard}
        res = tokenize(tokenizer, ldm, data, out, colours="played", **kw)
        if ldm is not None and ldm.cfg.perspective == "mover":  # the same codes in both colourings: computed once
            twin = tokenize(tokenizer, None, data, Path(out) / SWAPPED, colours="swapped", codes_from=out, **kw)
        else:
            twin = tokenize(tokenizer, ldm, data, Path(out) / SWAPPED, colours="swapped", **kw)
        return {**res, "tokenized_now": res["tokenized_now"] + twin["tokenized_now"], "swapped": twin["out"]}
    store, out = GameStore(data), Path(out)
    check_target(store, target)
    out.mkdir(parents=True, exist_ok=True)
    tokenizer.eval()  # frozen: no batch statistics, no dropout
    if ldm is not None:
        ldm.eval()
    meta = {"version": TOKENS_VERSION, "data": str(data), "grid_tokens": tokenizer.cfg.grid ** 2,
            "frame_codebook": tokenizer.vocab_size, "horizon": ldm.cfg.horizon if ldm else 0,
            "code_codebook": ldm.codebook_size if ldm else 0, "target": target, "max_games": max_games,
            "context_depth": context_depth, "colours": colours, **(sources or {})}
    if ldm is not None:
        meta["ldm_perspective"] = ldm.cfg.perspective
    lender = _code_lender(codes_from, colours, ldm, meta) if codes_from is not None else None
    if lender is not None:
        meta.update({k: lender.get(k) for k in ("horizon", "code_codebook", "ldm", "ldm_perspective")},
                    codes_from=str(codes_from))
    prev = out / "tokens.json"
    if prev.exists():
        old = {"target": "played", "max_games": None, "context_depth": None, "colours": "played",
               "ldm_perspective": meta.get("ldm_perspective"), **json.loads(prev.read_text())}
        if {k: old.get(k) for k in meta} != meta:
            raise BadValue(f"{out} holds tokens made with other settings ({prev}); choose another --out")
    write_json_atomic(prev, meta)
    if shard[1] == 1:  # parts a killed run was writing (one job per folder; a sharded job cleans its own parts)
        remove_stale_temporaries(out)
    pairs = _store_prefix(store, max_games)[shard[0] :: shard[1]]
    total = sum(len(games) for _, games in pairs)
    bar = tqdm(total=total, desc="tokenize", unit="game", disable=not progress)
    done = 0
    for path, games in pairs:
        part = out / path.name[: -len(SHARD_SUFFIX)]
        if (part / "done").exists():
            bar.update(len(games))
            continue
        arrays = _tokenize_shard(tokenizer, ldm, games, target, batch_size, device, context_depth, bar,
                                 colours == "swapped")
        if lender is not None:
            arrays.update(_borrowed_codes(Path(codes_from) / part.name, arrays))
        _write_part(part, arrays)
        done += len(games)
    bar.close()
    return {**meta, "games": total, "tokenized_now": done, "out": str(out)}


def _code_lender(codes_from, colours: str, ldm, meta: dict) -> dict:
    """The tokens.json of a folder whose codes these tokens may take: of the same target and context depth, made in
    the same colours, or as played by an LDM drawing its clips from the mover's side for a swapped twin (the same
    codes in both colourings)."""
    if ldm is not None:
        raise BadValue("codes come from another token folder only for tokens made without an LDM (got an ldm)")
    path = Path(codes_from) / "tokens.json"
    try:
        lender = json.loads(path.read_text())
    except (OSError, json.JSONDecodeError) as e:
        raise NotFound(f"{codes_from}: not a token folder (tokens.json unreadable: {e})") from None
    if not lender.get("horizon"):
        raise BadValue(f"{path}: tokens made without an LDM hold no codes to take")
    got = {k: lender.get(k, "played" if k in ("colours", "target") else None)
           for k in ("colours", "ldm_perspective", "target", "context_depth")}
    same = {"target": meta["target"], "context_depth": meta["context_depth"]}
    if got["colours"] == colours and {k: got[k] for k in same} == same:
        return lender
    want = {"colours": "played", "ldm_perspective": "mover", **same}
    if colours != "swapped" or got != want:
        raise BadValue(f"{path}: its codes are not these tokens' ({got}; need colours {colours!r} and {same}, or for "
                       f"a swapped twin {want}: only an LDM of perspective 'mover' gives both colourings the same codes)")
    return lender


def _borrowed_codes(part: Path, arrays: dict) -> dict:
    """The LDM codes of the lending folder's part of the same games, checked to hold the same boards and moves."""
    if not (part / "done").exists():
        raise NotFound(f"{part}: no finished token part to take the codes from (tokenize that folder first)")
    names = ["codes", "context_codes"] + (["oracle_codes"] if "oracle_codes" in arrays else [])
    try:
        src = {k: np.load(part / f"{k}.npy") for k in names + ["boards", "moves", "state_offsets"]}
    except (OSError, ValueError) as e:
        raise BadValue(f"{part}: corrupt or incomplete token part: {e}") from None
    for k in ("boards", "moves", "state_offsets"):
        if not np.array_equal(src[k], arrays[k]):
            raise BadValue(f"{part}: holds other games than the twin being made ({k} differ)")
    return {k: src[k] for k in names}


def _store_prefix(store: GameStore, max_games: int | None) -> list:
    """(path, shard) of the store's first shards, as many as hold at least ``max_games`` games (all: None)."""
    pairs, total = [], 0
    for path, games in zip(store.paths, store.shards):
        if max_games is not None and total >= max_games:
            break
        pairs.append((path, games))
        total += len(games)
    return pairs


class TokenStore:
    """The token parts of a folder as one sequence of games (arrays memory-mapped)."""

    def __init__(self, folder: str | Path):
        self.folder = Path(folder)
        try:
            self.meta = json.loads((self.folder / "tokens.json").read_text())
        except (OSError, json.JSONDecodeError) as e:
            raise NotFound(f"{self.folder}: not a token folder (tokens.json unreadable: {e})") from None
        if self.meta.get("version") != TOKENS_VERSION:
            raise BadValue(f"{self.folder}: token format {self.meta.get('version')}, expected {TOKENS_VERSION}"
                             " (format 1 had no context codes: run `videoworld tokenize` again)")
        self.parts = []
        names = ["frame_tokens", "codes", "context_codes", "boards", "moves", "colours", "state_offsets"]
        if self.target == "oracle":
            names += list(ORACLE_ARRAYS)
        for p in sorted(d for d in self.folder.iterdir() if d.is_dir() and (d / "done").exists()):
            try:
                arr = {k: np.load(p / f"{k}.npy", mmap_mode="r") for k in names}
            except (OSError, ValueError) as e:
                raise BadValue(f"{p}: corrupt or incomplete token part: {e}") from None
            self.parts.append(arr)
        if not self.parts:
            raise BadValue(f"{self.folder}: no finished token parts (run `videoworld tokenize`)")
        self.games = [(k, i) for k, a in enumerate(self.parts) for i in range(len(a["state_offsets"]) - 1)]

    @property
    def target(self) -> str:
        return self.meta.get("target", "played")

    @property
    def horizon(self) -> int:
        return int(self.meta["horizon"])

    @property
    def colours(self) -> str:
        return self.meta.get("colours", "played")

    def swapped(self) -> TokenStore:
        """The colour-swapped twin kept in ``<folder>/swapped`` (``tokenize(colours="swapped")``), checked to hold
        the same games."""
        twin_dir = self.folder / SWAPPED
        if not (twin_dir / "tokens.json").exists():
            raise NotFound(f"{self.folder}: no colour-swapped twin in {twin_dir} (videoworld tokenize --colours both, "
                           f"or --colours swapped --out {twin_dir})")
        twin = TokenStore(twin_dir)
        if twin.colours != "swapped" or len(twin) != len(self) or twin.num_moves(len(self) - 1) != self.num_moves(len(self) - 1):
            raise BadValue(f"{twin_dir}: not the colour-swapped twin of {self.folder} (colours {twin.colours}, "
                           f"{len(twin)} games against {len(self)})")
        return twin

    def __len__(self) -> int:
        return len(self.games)

    def num_moves(self, g: int) -> int:
        k, i = self.games[g]
        off = self.parts[k]["state_offsets"]
        return int(off[i + 1] - off[i] - 1)

    def game(self, g: int) -> dict:
        """Arrays of game ``g``: frame_tokens (n+1, G), boards (n+1, N*N), codes (n, H), moves, colours (n,)."""
        k, i = self.games[g]
        a = self.parts[k]
        s0, s1 = int(a["state_offsets"][i]), int(a["state_offsets"][i + 1])
        p0, p1 = s0 - i, s1 - i - 1
        out = {"frame_tokens": np.asarray(a["frame_tokens"][s0:s1]), "boards": np.asarray(a["boards"][s0:s1]),
               "codes": np.asarray(a["codes"][p0:p1]), "context_codes": np.asarray(a["context_codes"][p0:p1]),
               "moves": np.asarray(a["moves"][p0:p1]),
               "colours": np.asarray(a["colours"][p0:p1])}
        if "oracle_moves" in a:
            out.update({k: np.asarray(a[k][p0:p1]) for k in ORACLE_ARRAYS})
        return out
