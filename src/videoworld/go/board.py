"""Go rules: captures, no suicide, simple ko, optional positional superko, area scoring.

Points are flat indices ``row * size + col`` with row 0 at the *top* of the board (image rows),
col 0 at the left (GTP column ``A``). ``PASS`` is ``-1``. Colours: ``EMPTY=0``, ``BLACK=1``,
``WHITE=2``.

Groups are tracked incrementally (stones and liberties as Python sets, one object shared by all
stones of a group), so a move costs a few set operations instead of a flood fill; positions are
hashed with Zobrist keys, which also gives positional superko for free.
"""

from __future__ import annotations

import random
from collections.abc import Iterator
from dataclasses import dataclass, field

import numpy as np

from ..errors import BadValue

EMPTY, BLACK, WHITE = 0, 1, 2
PASS = -1
MAX_SIZE = 19


def opponent(colour: int) -> int:
    return 3 - colour


class IllegalMove(ValueError):
    """A move that the rules forbid (occupied, suicide, ko, superko) or that is off the board."""

    index: int | None = None  # set by ``replay``: the move's position in the replayed list


_rng = random.Random(20240611)
_ZOBRIST = [[0] * (MAX_SIZE * MAX_SIZE) for _ in range(3)]
for _c in (BLACK, WHITE):
    for _p in range(MAX_SIZE * MAX_SIZE):
        _ZOBRIST[_c][_p] = _rng.getrandbits(64)
_NEIGHBOURS: dict[int, list[tuple[int, ...]]] = {}


def neighbours(size: int) -> list[tuple[int, ...]]:
    """Orthogonal neighbours of every point of a ``size`` board (cached)."""
    if size not in _NEIGHBOURS:
        table = []
        for p in range(size * size):
            r, c = divmod(p, size)
            nb = []
            if r > 0:
                nb.append(p - size)
            if r < size - 1:
                nb.append(p + size)
            if c > 0:
                nb.append(p - 1)
            if c < size - 1:
                nb.append(p + 1)
            table.append(tuple(nb))
        _NEIGHBOURS[size] = table
    return _NEIGHBOURS[size]


class _Group:
    __slots__ = ("colour", "stones", "libs")

    def __init__(self, colour: int, stones: set, libs: set):
        self.colour = colour
        self.stones = stones
        self.libs = libs


@dataclass
class Score:
    black: float
    white: float
    komi: float

    @property
    def margin(self) -> float:
        """Black's area minus white's area minus komi (positive: black wins)."""
        return self.black - self.white - self.komi

    @property
    def winner(self) -> int | None:
        m = self.margin
        return BLACK if m > 0 else WHITE if m < 0 else None

    def result(self) -> str:
        """SGF/GTP result string, e.g. ``B+3.5``, ``W+0.5`` or ``0`` (draw)."""
        m = self.margin
        if m == 0:
            return "0"
        return f"{'B' if m > 0 else 'W'}+{abs(m):g}"


@dataclass
class Board:
    """A Go position with its history. ``Board(9)`` is an empty 9x9 board, black to play."""

    size: int = 9
    komi: float = 7.5
    superko: bool = False
    to_play: int = BLACK
    stones: list = field(init=False, repr=False)
    ko: int = field(default=PASS, init=False)
    passes: int = field(default=0, init=False)
    hash: int = field(default=0, init=False)
    captures: list = field(default_factory=lambda: [0, 0, 0], init=False)
    history: list = field(default_factory=list, init=False, repr=False)
    setup_stones: list = field(default_factory=list, init=False, repr=False)  # (colour, point) placed by setup()

    def __post_init__(self):
        if not 2 <= self.size <= MAX_SIZE:
            raise BadValue(f"board size must be 2..{MAX_SIZE}, got {self.size}")
        n = self.size * self.size
        self.stones = [EMPTY] * n
        self._group: list[_Group | None] = [None] * n
        self._nb = neighbours(self.size)
        self._seen: set[int] = {0}

    # ----------------------------------------------------------------- inspection
    def __getitem__(self, point: int) -> int:
        return self.stones[point]

    @property
    def n_points(self) -> int:
        return self.size * self.size

    def array(self) -> np.ndarray:
        """The stones as an int8 array ``[size, size]`` (0 empty, 1 black, 2 white)."""
        return np.array(self.stones, dtype=np.int8).reshape(self.size, self.size)

    def liberties(self, point: int) -> int:
        g = self._group[point]
        return 0 if g is None else len(g.libs)

    def copy(self) -> Board:
        """An independent copy (groups cloned, history and hashes kept)."""
        b = Board(self.size, self.komi, self.superko, self.to_play)
        b.ko, b.passes, b.captures = self.ko, self.passes, list(self.captures)
        b.history = list(self.history)
        b.setup_stones = list(self.setup_stones)
        b._seen = set(self._seen)
        b.stones = list(self.stones)
        clones: dict[int, _Group] = {}
        for p, g in enumerate(self._group):
            if g is not None:
                c = clones.get(id(g))
                if c is None:
                    c = clones[id(g)] = _Group(g.colour, set(g.stones), set(g.libs))
                b._group[p] = c
        b.hash = self.hash
        return b

    # ----------------------------------------------------------------- setup
    def _set_stones(self, stones) -> None:
        """Replace the position by ``stones`` (flat list), rebuilding groups and the hash."""
        n = self.n_points
        self.stones = [int(s) for s in stones]
        self._group = [None] * n
        self.hash = 0
        for p in range(n):
            c = self.stones[p]
            if c != EMPTY:
                self.hash ^= _ZOBRIST[c][p]
            if c != EMPTY and self._group[p] is None:
                stones_, libs, stack = {p}, set(), [p]
                while stack:
                    q = stack.pop()
                    for r in self._nb[q]:
                        s = self.stones[r]
                        if s == EMPTY:
                            libs.add(r)
                        elif s == c and r not in stones_:
                            stones_.add(r)
                            stack.append(r)
                g = _Group(c, stones_, libs)
                for q in stones_:
                    self._group[q] = g

    def setup(self, black=(), white=(), empty=()) -> None:
        """Place setup stones (SGF ``AB``/``AW``/``AE``, handicap). Groups without liberties are an error."""
        st = list(self.stones)
        for pts, c in ((black, BLACK), (white, WHITE), (empty, EMPTY)):
            for p in pts:
                if not 0 <= p < self.n_points:
                    raise IllegalMove(f"setup point {p} is off the {self.size}x{self.size} board")
                st[p] = c
        self._set_stones(st)
        for p, c in enumerate(self.stones):
            if c != EMPTY and not self._group[p].libs:
                raise IllegalMove(f"setup leaves a group without liberties at point {p}")
        self.ko = PASS
        self._seen.add(self.hash)
        placed = {p: c for c, p in self.setup_stones}
        placed.update({p: c for pts, c in ((black, BLACK), (white, WHITE), (empty, EMPTY)) for p in pts})
        self.setup_stones = [(c, p) for p, c in sorted(placed.items()) if c != EMPTY]

    # ----------------------------------------------------------------- moves
    def _check(self, point: int, colour: int) -> tuple[list, int]:
        """Legality of ``point`` for ``colour``: returns (captured groups, hash after) or raises."""
        if not 0 <= point < self.n_points:
            raise IllegalMove(f"point {point} is off the {self.size}x{self.size} board")
        if self.stones[point] != EMPTY:
            raise IllegalMove("occupied")
        if point == self.ko and colour == self.to_play:
            raise IllegalMove("ko")
        stones, groups, opp = self.stones, self._group, 3 - colour
        captured: list[_Group] = []
        breathes = False
        for q in self._nb[point]:
            s = stones[q]
            if s == EMPTY:
                breathes = True
            else:
                g = groups[q]
                if s == opp:
                    if len(g.libs) == 1 and g not in captured:
                        captured.append(g)
                elif len(g.libs) > 1:
                    breathes = True
        if not breathes and not captured:
            raise IllegalMove("suicide")
        h = self.hash ^ _ZOBRIST[colour][point]
        for g in captured:
            zo = _ZOBRIST[opp]
            for q in g.stones:
                h ^= zo[q]
        if self.superko and h in self._seen:
            raise IllegalMove("superko")
        return captured, h

    def is_legal(self, point: int, colour: int | None = None) -> bool:
        if point == PASS:
            return True
        try:
            self._check(point, self.to_play if colour is None else colour)
        except IllegalMove:
            return False
        return True

    def play(self, point: int, colour: int | None = None) -> int:
        """Play ``point`` (or ``PASS``) for ``colour`` (default: side to move); returns stones captured.

        Raises ``IllegalMove`` and leaves the board unchanged if the move is illegal. Playing out of
        turn is allowed (as GTP and SGF allow); simple ko then applies to the side whose turn it was.
        """
        colour = self.to_play if colour is None else colour
        if point == PASS:
            self.history.append((colour, PASS))
            self.passes += 1
            self.ko = PASS
            self.to_play = 3 - colour
            return 0
        captured, new_hash = self._check(point, colour)
        stones, groups, nb, opp = self.stones, self._group, self._nb[point], 3 - colour
        # place the stone and merge it with friendly neighbours
        g = _Group(colour, {point}, set())
        stones[point] = colour
        groups[point] = g
        for q in nb:
            s = stones[q]
            if s == EMPTY:
                g.libs.add(q)
            elif s == colour:
                f = groups[q]
                if f is not g:
                    if len(f.stones) > len(g.stones):
                        f, g = g, f
                    g.stones |= f.stones
                    g.libs |= f.libs
                    for r in f.stones:
                        groups[r] = g
            else:
                groups[q].libs.discard(point)
        g.libs.discard(point)
        # remove captured groups; their points become liberties of the groups around them
        n_cap = 0
        for cg in captured:
            n_cap += len(cg.stones)
            for q in cg.stones:
                stones[q] = EMPTY
                groups[q] = None
            for q in cg.stones:
                for r in self._nb[q]:
                    h = groups[r]
                    if h is not None:
                        h.libs.add(q)
        self.ko = PASS
        if n_cap == 1 and len(g.stones) == 1 and len(g.libs) == 1:
            self.ko = next(iter(captured[0].stones))
        self.captures[colour] += n_cap
        self.hash = new_hash
        self._seen.add(new_hash)
        self.history.append((colour, point))
        self.passes = 0
        self.to_play = opp
        return n_cap

    def legal_mask(self, colour: int | None = None) -> np.ndarray:
        """Boolean array ``[size*size]``: True where ``colour`` may play (pass is always legal)."""
        colour = self.to_play if colour is None else colour
        mask = np.zeros(self.n_points, dtype=bool)
        for p, s in enumerate(self.stones):
            if s == EMPTY:
                try:
                    self._check(p, colour)
                    mask[p] = True
                except IllegalMove:
                    pass
        return mask

    def legal_moves(self, colour: int | None = None) -> list[int]:
        return [int(p) for p in np.flatnonzero(self.legal_mask(colour))]

    def is_eye(self, point: int, colour: int) -> bool:
        """A one-point eye of ``colour``: empty, all neighbours ``colour``, and enough diagonals."""
        if self.stones[point] != EMPTY:
            return False
        if any(self.stones[q] != colour for q in self._nb[point]):
            return False
        r, c = divmod(point, self.size)
        diag = [(r + dr, c + dc) for dr in (-1, 1) for dc in (-1, 1)]
        on = [(a, b) for a, b in diag if 0 <= a < self.size and 0 <= b < self.size]
        bad = sum(self.stones[a * self.size + b] == 3 - colour for a, b in on)
        return bad == 0 if len(on) < 4 else bad <= 1

    # ----------------------------------------------------------------- scoring
    def area(self, dead=()) -> tuple[int, int]:
        """Tromp-Taylor area (stones + empty regions reaching one colour only) after removing ``dead``."""
        st = list(self.stones)
        for p in dead:
            st[p] = EMPTY
        counts = [0, 0, 0]
        for s in st:
            counts[s] += 1
        seen = [False] * self.n_points
        for p in range(self.n_points):
            if st[p] != EMPTY or seen[p]:
                continue
            region, borders, stack = 0, set(), [p]
            seen[p] = True
            while stack:
                q = stack.pop()
                region += 1
                for r in self._nb[q]:
                    if st[r] == EMPTY:
                        if not seen[r]:
                            seen[r] = True
                            stack.append(r)
                    else:
                        borders.add(st[r])
            if len(borders) == 1:
                counts[borders.pop()] += region
        return counts[BLACK], counts[WHITE]

    def score(self, dead=()) -> Score:
        b, w = self.area(dead)
        return Score(float(b), float(w), self.komi)


def replay(board: Board, moves) -> Iterator[Board]:
    """The one game replay: play ``moves`` (``(colour, point)`` pairs) on ``board`` in place, yielding it
    before each move and once more after the last (``len(moves) + 1`` yields of the same object).

    ``zip(moves, replay(board, moves))`` walks the positions before each move; ``*_, board = replay(...)``
    is the board after all of them. An illegal move raises ``IllegalMove`` with ``index``, its position in
    ``moves``.
    """
    for i, (colour, point) in enumerate(moves):
        yield board
        try:
            board.play(point, colour)
        except IllegalMove as e:
            e.index = i
            raise
    yield board


def own_eye_fills(board: Board, moves) -> dict[int, tuple[int, int]]:
    """Per colour, ``(moves played, moves played into one of its own one-point eyes)`` over ``moves`` replayed
    on ``board`` (in place; passes are not moves here): the self-harm of a player that lets its groups die."""
    counts = {BLACK: [0, 0], WHITE: [0, 0]}
    for (colour, point), b in zip(moves, replay(board, moves)):
        if point == PASS:
            continue
        counts[colour][0] += 1
        counts[colour][1] += b.is_eye(point, colour)
    return {c: (n, k) for c, (n, k) in counts.items()}
