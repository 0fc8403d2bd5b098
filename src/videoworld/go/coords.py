"""Coordinates and ASCII boards.

Three spellings of a point on an ``N x N`` board:
- flat index ``p = row * N + col`` with row 0 at the top (what ``Board`` uses);
- GTP vertex ``"D4"``: column letter (``I`` skipped), row number counted from the *bottom*;
- SGF ``"dd"``: column then row letter, both from the top-left.
``PASS`` (-1) is ``"pass"`` in GTP and ``None`` for sgfmill.
"""

from __future__ import annotations

from ..errors import BadValue
from .board import BLACK, EMPTY, PASS, WHITE, Board

GTP_COLUMNS = "ABCDEFGHJKLMNOPQRSTUVWXYZ"


def to_gtp(point: int, size: int) -> str:
    if point == PASS:
        return "pass"
    r, c = divmod(point, size)
    return f"{GTP_COLUMNS[c]}{size - r}"


def from_gtp(vertex: str, size: int) -> int:
    """Parse a GTP vertex (case-insensitive, ``pass`` allowed); ``ValueError`` if malformed or off board."""
    v = vertex.strip().upper()
    if v == "PASS":
        return PASS
    if len(v) < 2 or v[0] not in GTP_COLUMNS or not v[1:].isdigit():
        raise BadValue(f"invalid vertex {vertex!r}")
    c, row = GTP_COLUMNS.index(v[0]), int(v[1:])
    if c >= size or not 1 <= row <= size:
        raise BadValue(f"vertex {vertex!r} is off the {size}x{size} board")
    return (size - row) * size + c


def from_rc(row: int, col: int, size: int) -> int:
    if not (0 <= row < size and 0 <= col < size):
        raise BadValue(f"({row}, {col}) is off the {size}x{size} board")
    return row * size + col


def to_sgfmill(point: int, size: int) -> tuple[int, int] | None:
    """sgfmill's (row, col) counts rows from the bottom."""
    if point == PASS:
        return None
    r, c = divmod(point, size)
    return size - 1 - r, c


def from_sgfmill(move: tuple[int, int] | None, size: int) -> int:
    if move is None:
        return PASS
    r, c = move
    return from_rc(size - 1 - r, c, size)


def colour_from_str(s: str) -> int:
    """``b``/``black``/``w``/``white`` (any case) -> BLACK/WHITE."""
    t = s.strip().lower()
    if t in ("b", "black"):
        return BLACK
    if t in ("w", "white"):
        return WHITE
    raise BadValue(f"invalid colour {s!r}")


def colour_to_str(c: int) -> str:
    return {BLACK: "b", WHITE: "w"}[c]


_CHARS = {EMPTY: ".", BLACK: "X", WHITE: "O"}


def board_to_ascii(board: Board, labels: bool = False) -> str:
    """Rows top to bottom: ``X`` black, ``O`` white, ``.`` empty."""
    n = board.size
    rows = []
    for r in range(n):
        line = " ".join(_CHARS[board.stones[r * n + c]] for c in range(n))
        rows.append(f"{n - r:2d} {line}" if labels else line)
    if labels:
        rows.append("   " + " ".join(GTP_COLUMNS[:n]))
    return "\n".join(rows)


def board_from_ascii(text: str, to_play: int = BLACK, komi: float = 7.5, superko: bool = False) -> Board:
    """Inverse of ``board_to_ascii`` (spaces optional). A group without liberties is an error."""
    rows = [ln.replace(" ", "") for ln in text.strip().splitlines() if ln.strip()]
    n = len(rows)
    if any(len(r) != n for r in rows):
        raise BadValue(f"ASCII board is not square: {[len(r) for r in rows]} columns in {n} rows")
    black, white = [], []
    for r, line in enumerate(rows):
        for c, ch in enumerate(line):
            if ch in "Xx#":
                black.append(r * n + c)
            elif ch in "Oo":
                white.append(r * n + c)
            elif ch not in ".+":
                raise BadValue(f"ASCII board row {r + 1}: unexpected character {ch!r}")
    board = Board(n, komi=komi, superko=superko, to_play=to_play)
    board.setup(black, white)
    return board
