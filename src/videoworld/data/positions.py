"""Board positions of a game store with the move played from each: what the reference policy trains on.

``PositionDataset`` replays the chosen games once and keeps, for every move, the board before it ``(N, N)``
int8, the side to move and the move (flat point, ``N*N`` for a pass): about 100 bytes a position, so the
`cpu` benchmark's 199k training positions take 17 MB.
"""

from __future__ import annotations

import numpy as np
import torch
from torch.utils.data import Dataset

from ..go.board import PASS
from .store import GameStore


def game_positions(rec) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(boards ``(T, N, N)`` int8 before each move, sides to move ``(T,)``, moves ``(T,)``) of one record."""
    n2 = rec.size * rec.size
    states = rec.replay()[:-1]  # the board before each move
    colours = np.array([c for c, _ in rec.moves], np.int8)
    moves = np.array([n2 if p == PASS else p for _, p in rec.moves], np.int64)
    return states.astype(np.int8), colours, moves


class PositionDataset(Dataset):
    """Every position of games ``games`` (default: all) of ``store``: items ``{"boards": (N, N) int64,
    "to_play": (), "moves": ()}``."""

    def __init__(self, store: GameStore | str, games=None):
        store = store if isinstance(store, GameStore) else GameStore(store)
        games = range(len(store)) if games is None else games
        parts = [game_positions(store[g]) for g in games]
        parts = [p for p in parts if len(p[2])]
        size = store[games[0]].size if len(games) else 9
        self.boards = np.concatenate([p[0] for p in parts]) if parts else np.zeros((0, size, size), np.int8)
        self.to_play = np.concatenate([p[1] for p in parts]) if parts else np.zeros(0, np.int8)
        self.moves = np.concatenate([p[2] for p in parts]) if parts else np.zeros(0, np.int64)

    def __len__(self) -> int:
        return len(self.moves)

    def __getitem__(self, i: int) -> dict:
        return {"boards": torch.from_numpy(self.boards[i].astype(np.int64)),
                "to_play": torch.tensor(int(self.to_play[i])), "moves": torch.tensor(int(self.moves[i]))}
