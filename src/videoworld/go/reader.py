"""Reading a move off a generated board: which legal move turns the current board into the new one?"""

from __future__ import annotations

import numpy as np

from .board import PASS, Board


def new_stones(before: np.ndarray, after: np.ndarray) -> int:
    """How many points are empty before and hold a stone after."""
    return int(((np.asarray(before) == 0) & (np.asarray(after) != 0)).sum())


def move_from_boards(board: Board, after: np.ndarray, colour: int | None = None) -> int | None:
    """The move of ``colour`` (default: the side to move) that turns ``board`` into ``after`` exactly
    (captures included), ``PASS`` when nothing changed, or None when no legal move explains ``after``."""
    colour = board.to_play if colour is None else colour
    after = np.asarray(after).reshape(board.size, board.size)
    before = board.array()
    if np.array_equal(before, after):
        return PASS
    for p in np.flatnonzero((before.ravel() == 0) & (after.ravel() == colour)).tolist():
        if board.is_legal(p, colour):
            b = board.copy()
            b.play(p, colour)
            if np.array_equal(b.array(), after):
                return p
    return None
