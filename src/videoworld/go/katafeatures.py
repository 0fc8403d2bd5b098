"""KataGo's network inputs (input version 7: 22 planes, 19 global values) from our rules engine.

Planes, from the side to move's (``pla``) point of view, on an ``S x S`` board:

==  =========================================================================================
0   on board (1 everywhere: we evaluate each board at its own size)
1   pla stones; 2: opponent stones
3   stones whose chain has 1 liberty; 4: 2 liberties; 5: 3 liberties
6   points where pla may not play because of ko (simple ko, and positional superko when the
    board plays superko)
7-8 encore ko marks (Japanese-rules clean-up phase: always 0 here, we play area scoring)
9   the opponent's last move; 10: pla's move before; 11, 12, 13: the three before that (a move
    plane is set only while colours alternate; passes go to globals 0-4 instead)
14  stones of chains that can be captured in a ladder: a 1-liberty chain whose owner cannot
    escape moving first, or a 2-liberty chain the attacker captures moving first
15  the same on the board one move ago; 16: two moves ago
17  moves that start a working ladder against an opponent 2-liberty chain
18  pla's area, 19: the opponent's: stones, plus empty regions that only one colour borders,
    plus Benson pass-alive chains and the regions they own (dead stones inside included)
20-21 second-encore starting stones (always 0)
==  =========================================================================================

Globals: 0-4 which of the last five moves were passes; 5 komi from pla's side / 20; 6-7 ko rule
(simple: 0, 0; positional superko: 1, 0.5); 8 multi-stone suicide (0); 9 territory scoring (0);
10-11 tax rule (0); 12-13 encore phase (0); 14 a pass would end the game (the opponent just
passed); 15-16 playout-doubling advantage (0); 17 button (0); 18 komi parity wave (area scoring).

Nothing is approximated in the version-7 definition for area scoring without encore; the ladder
search is our own (depth-first, both colours' chains, node budget ``LADDER_NODES`` and depth
``LADDER_DEPTH`` after which a ladder counts as not working) and matches KataGo's move rules (the defender extends or captures an
adjacent chain in atari; the attacker plays either liberty).
"""

from __future__ import annotations

import math

import numpy as np

from .board import BLACK, EMPTY, PASS, WHITE, Board, IllegalMove

N_SPATIAL, N_GLOBAL = 22, 19
LADDER_NODES = 2000
LADDER_DEPTH = 100  # defender moves; a real 9x9 ladder has under 20, a 19x19 one under 60


# ---------------------------------------------------------------------------------------- ladders
def _chain(board: Board, p: int):
    return board._group[p]


def _play(board: Board, point: int, colour: int) -> Board | None:
    b = board.copy()
    try:
        b.play(point, colour)
    except IllegalMove:
        return None
    return b


class _Budget:
    """Nodes left for one ladder search, and how deep it is (captures of attacker stones can make a
    ladder cycle through double kos; past ``LADDER_DEPTH`` defender moves it counts as not working)."""

    def __init__(self, n: int):
        self.n = n
        self.depth = 0


def _defender_to_move(board: Board, p: int, budget: _Budget) -> bool:
    """True if the chain at ``p`` (1 liberty, its owner to move) is captured whatever it does."""
    budget.n -= 1
    if budget.n < 0 or budget.depth >= LADDER_DEPTH:
        return False
    budget.depth += 1
    try:
        return _defender_escapes_none(board, p, budget)
    finally:
        budget.depth -= 1


def _defender_escapes_none(board: Board, p: int, budget: _Budget) -> bool:
    g = _chain(board, p)
    d = g.colour
    moves = list(g.libs)
    for q in sorted(g.stones):  # captures of adjacent attacker chains in atari gain liberties
        for r in board._nb[q]:
            h = board._group[r]
            if h is not None and h.colour != d and len(h.libs) == 1:
                moves.extend(h.libs)
    for m in dict.fromkeys(moves):
        b = _play(board, m, d)
        if b is None:
            continue
        libs = len(_chain(b, p).libs)
        if libs >= 3:
            return False
        if libs == 2 and not _attacker_to_move(b, p, budget):
            return False
    return True


def _attacker_to_move(board: Board, p: int, budget: _Budget) -> bool:
    """True if the attacker, moving first, captures the 2-liberty chain at ``p`` in a ladder."""
    return bool(working_ladder_moves(board, p, budget))


def working_ladder_moves(board: Board, p: int, budget: _Budget | None = None) -> list[int]:
    budget = budget or _Budget(LADDER_NODES)
    g = _chain(board, p)
    a = 3 - g.colour
    out = []
    for m in sorted(g.libs):
        b = _play(board, m, a)
        if b is None or b[p] == EMPTY:
            continue
        if len(_chain(b, p).libs) == 1 and _defender_to_move(b, p, budget):
            out.append(m)
            if budget.n < 0:
                break
    return out


def ladder_captured(board: Board, p: int) -> bool:
    """The chain at ``p`` (1 or 2 liberties) is lost to a ladder (1 liberty: its owner moves first)."""
    g = _chain(board, p)
    if g is None or len(g.libs) > 2:
        return False
    if len(g.libs) == 1:
        return _defender_to_move(board, p, _Budget(LADDER_NODES))
    return bool(working_ladder_moves(board, p))


def ladder_planes(board: Board, pla: int) -> tuple[np.ndarray, np.ndarray]:
    """(laddered stones [N], working ladder moves against the opponent [N]) for ``board``."""
    n = board.n_points
    laddered, working = np.zeros(n, np.float32), np.zeros(n, np.float32)
    seen = set()
    for p in range(n):
        g = board._group[p]
        if g is None or len(g.libs) > 2 or id(g) in seen:
            continue
        seen.add(id(g))
        if len(g.libs) == 1:
            hit = _defender_to_move(board, p, _Budget(LADDER_NODES))
        else:
            moves = working_ladder_moves(board, p)
            hit = bool(moves)
            if hit and g.colour != pla:
                working[moves] = 1.0
        if hit:
            laddered[list(g.stones)] = 1.0
    return laddered, working


# ---------------------------------------------------------------------------------------- area (Benson)
def _area_for(board: Board, pla: int, out: list) -> None:
    """Mark pla's pass-alive chains and the regions they own, and empty regions only pla borders."""
    st, nb, n = board.stones, board._nb, board.n_points
    opp = 3 - pla
    region_of = [-1] * n
    regions = []  # dicts: points, vital (chain ids), internal, borders_pla, contains_opp
    for p0 in range(n):
        if st[p0] != EMPTY or region_of[p0] >= 0:
            continue
        idx = len(regions)
        vital = {id(board._group[q]) for q in nb[p0] if st[q] == pla}
        pts, stack, internal, borders, has_opp = [], [p0], 0, False, False
        region_of[p0] = idx
        while stack:
            q = stack.pop()
            pts.append(q)
            adj_pla = {id(board._group[r]) for r in nb[q] if st[r] == pla}
            if st[q] == EMPTY:
                vital &= adj_pla
            if adj_pla:
                borders = True
            else:
                internal += 1
            has_opp |= st[q] == opp
            for r in nb[q]:
                if st[r] != pla and region_of[r] < 0:
                    region_of[r] = idx
                    stack.append(r)
        regions.append({"points": pts, "vital": vital, "internal": internal, "borders": borders,
                        "opp": has_opp, "bad": False})
    chains = {}
    for p in range(n):
        if st[p] == pla:
            chains.setdefault(id(board._group[p]), board._group[p])
    alive = set(chains)
    while True:
        count = dict.fromkeys(alive, 0)
        for r in regions:
            if not r["bad"]:
                for c in r["vital"]:
                    if c in count:
                        count[c] += 1
        dead = [c for c, k in count.items() if k < 2]
        if not dead:
            break
        for c in dead:
            alive.discard(c)
            for q in chains[c].stones:
                for r in nb[q]:
                    if st[r] != pla:
                        regions[region_of[r]]["bad"] = True
    for c in alive:
        for q in chains[c].stones:
            out[q] = pla
    for r in regions:
        mark = (r["internal"] <= 1 and r["borders"] and not r["bad"]) or (r["borders"] and not r["opp"])
        if mark:
            for q in r["points"]:
                out[q] = pla


def area(board: Board) -> list[int]:
    """KataGo's area map for area scoring without tax: 1 black, 2 white, 0 neither (per point)."""
    out = [EMPTY] * board.n_points
    _area_for(board, BLACK, out)
    _area_for(board, WHITE, out)
    return [o if o != EMPTY else s for o, s in zip(out, board.stones)]


def pass_alive(board: Board, colour: int) -> set[int]:
    """Stones of ``colour``'s Benson pass-alive chains."""
    out = [EMPTY] * board.n_points
    _area_for(board, colour, out)
    return {p for p in range(board.n_points) if out[p] == colour and board.stones[p] == colour}


# ---------------------------------------------------------------------------------------- the inputs
def recent_boards(board: Board, k: int = 2) -> list[Board]:
    """The positions 1..k moves ago (replayed from the setup; fewer when the game is shorter)."""
    hist = board.history
    out = []
    for back in range(1, k + 1):
        if back > len(hist):
            break
        b = Board(board.size, board.komi, board.superko)
        if board.setup_stones:
            b.setup(black=[p for c, p in board.setup_stones if c == BLACK],
                    white=[p for c, p in board.setup_stones if c == WHITE])
        for colour, point in hist[: len(hist) - back]:
            b.play(point, colour)
        out.append(b)
    return out


def komi_wave(self_komi: float, points: int) -> float:
    """KataGo's triangular wave of the komi's parity against the drawable komis of this board size."""
    if points % 2 == 0:
        floor = math.floor(self_komi / 2.0) * 2.0
    else:
        floor = math.floor((self_komi - 1.0) / 2.0) * 2.0 + 1.0
    delta = min(max(self_komi - floor, 0.0), 2.0)
    return delta if delta < 0.5 else 1.0 - delta if delta < 1.5 else delta - 2.0


def features(board: Board, pla: int | None = None) -> tuple[np.ndarray, np.ndarray]:
    """(spatial [22, S, S], global [19]) float32 inputs for ``pla`` (default: the side to move)."""
    pla = board.to_play if pla is None else pla
    opp = 3 - pla
    S, n = board.size, board.n_points
    sp = np.zeros((N_SPATIAL, n), np.float32)
    gl = np.zeros(N_GLOBAL, np.float32)
    st = board.stones
    sp[0] = 1.0
    for p, c in enumerate(st):
        if c == EMPTY:
            continue
        sp[1 if c == pla else 2, p] = 1.0
        libs = len(board._group[p].libs)
        if libs <= 3:
            sp[2 + libs, p] = 1.0
    if board.ko != PASS and pla == board.to_play:
        sp[6, board.ko] = 1.0
    if board.superko:
        for p in range(n):
            if st[p] == EMPTY and p != board.ko:
                try:
                    board._check(p, pla)
                except IllegalMove as e:
                    if str(e) == "superko":
                        sp[6, p] = 1.0
    hist = board.history
    want = opp
    included = 0
    for i in range(1, 6):
        if i > len(hist) or hist[-i][0] != want:
            break
        point = hist[-i][1]
        if point == PASS:
            gl[i - 1] = 1.0
        else:
            sp[8 + i, point] = 1.0
        included = i
        want = 3 - want
    lad, work = ladder_planes(board, pla)
    sp[14], sp[17] = lad, work
    prev = recent_boards(board, min(included, 2))
    b1 = prev[0] if len(prev) >= 1 else board
    b2 = prev[1] if len(prev) >= 2 else b1
    sp[15] = lad if b1 is board else ladder_planes(b1, pla)[0]
    sp[16] = sp[15] if b2 is b1 else ladder_planes(b2, pla)[0]
    ar = area(board)
    for p, a in enumerate(ar):
        if a == pla:
            sp[18, p] = 1.0
        elif a == opp:
            sp[19, p] = 1.0
    self_komi = board.komi if pla == WHITE else -board.komi
    self_komi = max(min(self_komi, n + 20.0), -n - 20.0)
    gl[5] = self_komi / 20.0
    if board.superko:
        gl[6], gl[7] = 1.0, 0.5
    gl[14] = 1.0 if hist and hist[-1][1] == PASS and hist[-1][0] == opp else 0.0
    gl[18] = komi_wave(self_komi, n)
    return sp.reshape(N_SPATIAL, S, S), gl
