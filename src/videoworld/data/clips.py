"""Go board videos rendered on the fly: the clips the tokenizer, the LDM and the IDM train on.

Item ``i`` is a position ``(game g, move t)``: the frame before move ``t`` and the next ``H`` frames
(replicate padding past the game's end), the boards under them and the moves between them. No frame is
stored on disk; a game's board states are replayed once and cached.

``target="oracle"`` (a store labelled by ``gobench annotate``): the frame after ``x_t`` is ``x_t`` plus the
oracle's best move (captures applied), the re-annotated video of the paper; the oracle gives one move
per position, so the frames after it repeat it (as the padding at a game's end does).
"""

from __future__ import annotations

import functools

import numpy as np
import torch
from torch.utils.data import Dataset

from ..errors import BadValue
from ..go.board import BLACK, PASS, WHITE
from ..go.render import render_boards
from .store import GameStore


def frames_to_tensor(frames: np.ndarray) -> torch.Tensor:
    """uint8 ``[..., S, S, 3]`` -> float32 ``[..., 3, S, S]`` in [-1, 1] (the authors' scaling)."""
    t = torch.from_numpy(np.ascontiguousarray(frames)).float().div_(127.5).sub_(1.0)
    return t.movedim(-1, -3)


def tensor_to_frames(x: torch.Tensor) -> np.ndarray:
    """Inverse of ``frames_to_tensor`` (clamped, rounded)."""
    x = ((x.detach().float().clamp(-1, 1) + 1) * 127.5).round().to(torch.uint8)
    return x.movedim(-3, -1).cpu().numpy()


TARGETS = ("played", "oracle")
# how an LDM's clips are drawn: as played, or with the side to move at the clip's first frame drawn white
# (``LDMConfig.perspective``): at 36 px a white stone changes its whole intersection, a black one only the
# four pixels between the black grid lines, and the LDMs drawn as played never learn black's moves (RESULTS.md)
PERSPECTIVES = ("played", "mover")


def swap_colours(boards: np.ndarray) -> np.ndarray:
    """Boards (any shape) of 0 empty / 1 black / 2 white with black and white exchanged."""
    b = np.asarray(boards)
    return np.where(b == 0, b, 3 - b).astype(b.dtype)


def clip_drawing(movers, perspective: str) -> np.ndarray:
    """Which clips an LDM of ``perspective`` sees with the colours exchanged: ``movers`` (the side to move at
    each clip's first frame, any shape) -> bool of the same shape (``"mover"``: where black moves first)."""
    if perspective not in PERSPECTIVES:
        raise BadValue(f"unknown LDM perspective {perspective!r}; choose from {PERSPECTIVES}")
    return np.asarray(movers) == BLACK if perspective == "mover" else np.zeros(np.shape(movers), bool)


def ldm_clip_frames(boards: np.ndarray, steps: np.ndarray, movers, perspective: str, size: int,
                    device="cpu") -> tuple[torch.Tensor, torch.Tensor]:
    """What an LDM reads of clips given as frame indices ``steps (..., H+1)`` into ``boards (F, N, N)``, whose
    first movers are ``movers (...)``: the frames ``(F or 2F, 3, S, S)`` and each clip's indices into them, a
    clip drawn with the colours exchanged indexing the exchanged copy (``F + i``)."""
    swap = clip_drawing(movers, perspective)
    drawn = np.concatenate([boards, swap_colours(boards)]) if swap.any() else boards
    steps = np.asarray(steps) + swap[..., None] * len(boards)
    return frames_to_tensor(render_boards(drawn, size)).to(device), torch.from_numpy(steps).to(device)


def check_target(store: GameStore, target: str) -> None:
    if target not in TARGETS:
        raise BadValue(f"unknown target {target!r}; choose from {TARGETS}")
    if target == "oracle" and not store.labelled:
        raise BadValue(f"{store.folder}: target 'oracle' needs oracle labels (run `videoworld gobench annotate`)")


class GoClipDataset(Dataset):
    """Clips ``frames [H+1, 3, S, S]`` (float, [-1, 1]) with ``boards [H+1, N, N]`` and ``moves [H]``.

    ``moves[h]`` is the flat point played between frame h and h+1 (``N*N`` for a pass, ``-1`` for the
    padding after the game's end); ``colour`` is the side to move at frame 0. ``colour="black"`` or
    ``"white"`` keeps only positions where that side moves. ``perspective`` (``PERSPECTIVES``): how the clip is
    drawn for an LDM; ``boards`` are what its frames show and ``swapped`` says whether the colours were exchanged
    (``moves`` and ``colour`` stay as played).
    """

    def __init__(self, store: GameStore | str, horizon: int = 5, size: int = 64, colour: str = "both",
                 games: range | list | None = None, render: bool = True, cache_games: int = 4096,
                 target: str = "played", perspective: str = "played"):
        clip_drawing(BLACK, perspective)  # an unknown perspective fails here, not at the first item
        self.perspective = perspective
        self.store = GameStore(store) if not isinstance(store, GameStore) else store
        check_target(self.store, target)
        self.target = target
        self.horizon, self.size, self.render = horizon, size, render
        want = {"both": None, "black": BLACK, "white": WHITE}[colour]
        games = range(len(self.store)) if games is None else games
        index = []
        for g in games:
            rec_colours = None
            n = self.store.num_moves(g)
            if want is not None:
                rec_colours = [c for c, _ in self.store[g].moves]
            for t in range(n):
                if want is None or rec_colours[t] == want:
                    index.append((g, t))
        self.index = np.array(index, dtype=np.int64).reshape(-1, 2)
        self._states = functools.lru_cache(maxsize=cache_games)(self._replay)

    def _replay(self, g: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        rec = self.store[g]
        states = rec.replay()
        n2 = rec.size * rec.size
        moves = np.array([n2 if p == PASS else p for _, p in rec.moves], dtype=np.int64)
        colours = np.array([c for c, _ in rec.moves], dtype=np.int64)
        if self.target == "oracle":
            best = self.store.oracle_moves(g)
            return states, moves, colours, rec.branch_states(best), best
        return states, moves, colours, None, None

    def __len__(self) -> int:
        return len(self.index)

    def __getitem__(self, i: int) -> dict:
        g, t = (int(x) for x in self.index[i])
        states, moves, colours, branch, best = self._states(g)
        mv = np.full(self.horizon, -1, dtype=np.int64)
        if branch is not None:  # x_t, then x_t + the oracle's move, repeated
            boards = np.concatenate([states[t : t + 1], np.repeat(branch[t : t + 1], self.horizon, 0)])
            mv[:1] = best[t]
        else:
            last = len(states) - 1
            steps = np.minimum(np.arange(t, t + self.horizon + 1), last)  # replicate padding at the end
            boards = states[steps]  # (H+1, N, N)
            k = min(self.horizon, len(moves) - t)
            mv[:k] = moves[t : t + k]
        swapped = bool(clip_drawing(colours[t], self.perspective))
        boards = swap_colours(boards) if swapped else boards
        item = {
            "boards": torch.from_numpy(boards.astype(np.int64)),
            "swapped": swapped,
            "moves": torch.from_numpy(mv),
            "colour": int(colours[t]),
            "game": g,
            "t": t,
        }
        if self.render:
            item["frames"] = frames_to_tensor(render_boards(boards, self.size))  # (H+1, 3, S, S)
        return item
