"""Reading a move off a generated board: which legal move turns the current board into the new one?"""

from __future__ import annotations

import numpy as np

from .board import PASS, Board
from .render import layout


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


def move_from_new_stone(before: np.ndarray, after: np.ndarray, colour: int) -> int | None:
    """The one point empty in ``before`` that holds a stone of ``colour`` in ``after``, whatever else differs (a
    generated board whose other points are copied imperfectly still names its move); ``PASS`` when nothing
    changed; None when no point or several do (legality is the caller's check)."""
    before, after = np.asarray(before).ravel(), np.asarray(after).ravel()
    if np.array_equal(before, after):
        return PASS
    new = np.flatnonzero((before == 0) & (after == colour))
    return int(new[0]) if len(new) == 1 else None


def _morph(mask: np.ndarray, k: int, close: bool = False) -> np.ndarray:
    """Morphological opening (erode, dilate) or closing (dilate, erode) with a (2k+1)^2 square, numpy only."""
    if k <= 0:
        return mask

    def shift_all(m, op):
        p = np.pad(m, k, constant_values=op is np.logical_and)
        out = m.copy() if op is np.logical_and else np.zeros_like(m)
        h, w = m.shape
        for dy in range(-k, k + 1):
            for dx in range(-k, k + 1):
                win = p[k + dy : k + dy + h, k + dx : k + dx + w]
                out = op(out, win)
        return out

    if close:
        return shift_all(shift_all(mask, np.logical_or), np.logical_and)
    return shift_all(shift_all(mask, np.logical_and), np.logical_or)


def _largest_blob(mask: np.ndarray) -> np.ndarray | None:
    """Pixels (y, x) of the largest 4-connected component, or None."""
    seen = np.zeros_like(mask, dtype=bool)
    best = None
    h, w = mask.shape
    for y0, x0 in zip(*np.nonzero(mask)):
        if seen[y0, x0]:
            continue
        stack, comp = [(y0, x0)], []
        seen[y0, x0] = True
        while stack:
            y, x = stack.pop()
            comp.append((y, x))
            for yy, xx in ((y - 1, x), (y + 1, x), (y, x - 1), (y, x + 1)):
                if 0 <= yy < h and 0 <= xx < w and mask[yy, xx] and not seen[yy, xx]:
                    seen[yy, xx] = True
                    stack.append((yy, xx))
        if best is None or len(comp) > len(best):
            best = comp
    return None if best is None else np.array(best)


def move_from_pixels(current: np.ndarray, generated: np.ndarray, n: int = 9, threshold: float = 60.0) -> int | None:
    """The authors' reader: |generated - current| -> grey -> threshold -> morphology (a closing fills the
    grid lines that cross a black stone, an opening drops specks) -> centroid of the largest blob ->
    nearest intersection. Frames are uint8 ``[S, S, 3]``; None when nothing changed."""
    diff = np.abs(generated.astype(np.float32) - current.astype(np.float32)).mean(-1)  # grey (S, S)
    size = diff.shape[0]
    pos, _, _ = layout(n, size)
    mask = _morph(_morph(diff > threshold, 1, close=True), max(0, int(round(size / 256 * 3))))
    blob = _largest_blob(mask)
    if blob is None:
        return None
    cy, cx = blob.mean(0)
    r, c = int(np.abs(pos - cy).argmin()), int(np.abs(pos - cx).argmin())
    return r * n + c
