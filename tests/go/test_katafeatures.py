"""KataGo's input features from our rules engine, on ASCII boards."""

import random

import numpy as np
import pytest

from videoworld.go.board import BLACK, PASS, WHITE, Board
from videoworld.go.coords import board_from_ascii
from videoworld.go.katafeatures import area, features, komi_wave, ladder_captured, ladder_planes, pass_alive


def rc(r, c, n=9):
    return r * n + c


LADDER = """
. . . . . . . . .
. . . . . . . . .
. . . . . . . . .
. . . . . . . . .
. . . . . . . . .
. . . X . . . . .
. X O . . . . . .
. . X . . . . . .
. . . . . . . . .
"""


def test_stone_liberty_and_ko_planes():
    b = board_from_ascii("""
    . X O . .
    X O . O .
    . X O . .
    . . . . .
    . . . . .
    """)
    b.play(rc(1, 2, 5), BLACK)  # captures B2 (1,1): ko
    sp, gl = features(b)  # white to move
    assert sp.shape == (22, 5, 5) and gl.shape == (19,)
    assert sp[0].all()
    assert sp[1, 0, 2] == 1 and sp[2, 0, 1] == 1  # own (white) and opponent (black) stones
    assert sp[3, 1, 2] == 1  # the capturing black stone has one liberty (the ko point)
    assert sp[6, 1, 1] == 1 and sp[6].sum() == 1  # white may not retake at once
    assert sp[9, 1, 2] == 1  # the opponent's last move


def test_history_planes_and_pass_globals():
    b = Board(9)
    moves = [rc(2, 2), rc(6, 6), PASS, rc(2, 6), rc(6, 2), rc(4, 4)]
    for m in moves:
        b.play(m)
    sp, gl = features(b)  # white to move; last move black (4,4)
    assert sp[9, 4, 4] == 1 and sp[10, 6, 2] == 1 and sp[11, 2, 6] == 1 and sp[13, 6, 6] == 1
    assert gl[3] == 1 and gl[:3].sum() == 0  # the fourth move back was a pass
    assert sp[12].sum() == 0
    b.play(PASS)
    sp, gl = features(b)  # black to move after white's pass
    assert gl[0] == 1 and gl[14] == 1  # a pass now would end the game


def test_komi_globals():
    b = Board(9, komi=7.5)
    _, g_black = features(b, BLACK)
    _, g_white = features(b, WHITE)
    assert g_black[5] == pytest.approx(-7.5 / 20) and g_white[5] == pytest.approx(7.5 / 20)
    # 81 points: drawable komis are odd; 7.5 sits half a point above 7 -> wave 0.5; -7.5 -> -0.5
    assert g_white[18] == pytest.approx(0.5) and g_black[18] == pytest.approx(-0.5)
    assert komi_wave(7.0, 81) == 0.0 and komi_wave(6.0, 80) == 0.0 and komi_wave(6.5, 80) == 0.5
    assert features(Board(9, superko=True))[1][6:8].tolist() == [1.0, 0.5]


def test_ladder_works_to_the_edge():
    b = board_from_ascii(LADDER)
    w = rc(6, 2)
    assert ladder_captured(b, w)  # two liberties, black (attacker) first
    lad, work = ladder_planes(b, BLACK)
    assert lad[w] == 1 and work[rc(5, 2)] == 1
    b.play(rc(5, 2), BLACK)
    assert ladder_captured(b, w)  # one liberty, white to move: extending does not help
    sp, _ = features(b)
    assert sp[14, 6, 2] == 1


def test_ladder_breaker_stops_it():
    text = LADDER.strip().splitlines()
    row = text[7].split()
    row[4] = "O"  # a white stone on the ladder's path
    text[7] = " ".join(row)
    b = board_from_ascii("\n".join(text))
    w = rc(6, 2)
    _, work = ladder_planes(b, BLACK)
    assert work[rc(5, 2)] == 0  # chasing toward the breaker fails
    assert work[rc(6, 3)] == 1  # chasing the other way, to the left edge, still works
    b.play(rc(5, 2), BLACK)
    assert not ladder_captured(b, w)
    sp, _ = features(b)
    assert sp[14, 6, 2] == 0


def test_benson_pass_alive_and_area():
    two_eyes = board_from_ascii("""
    . X . X .
    X X X X X
    . . . . .
    . . . . .
    . . . . .
    """)
    assert len(pass_alive(two_eyes, BLACK)) == 7
    assert set(area(two_eyes)) == {BLACK}  # eyes, chain and the region it alone borders
    one_eye = board_from_ascii("""
    . X O . .
    X X O . .
    O O O . .
    . . . . .
    . . . . .
    """)
    assert not pass_alive(one_eye, BLACK) and not pass_alive(one_eye, WHITE)
    a = area(one_eye)
    assert a[0] == BLACK and a[rc(4, 4, 5)] == WHITE  # regions one colour alone borders
    dead_inside = board_from_ascii("""
    X O . X .
    X X X X X
    . . . . .
    . . . . .
    . . . . .
    """)
    assert rc(0, 0, 5) in pass_alive(dead_inside, BLACK)
    assert area(dead_inside)[rc(0, 1, 5)] == BLACK  # the white stone sits in black's pass-alive eye space
    sp, _ = features(dead_inside, WHITE)
    assert sp[19, 0, 1] == 1 and sp[18].sum() == 0  # from white's side: the opponent's area


def _sym(a, k):
    if k & 4:
        a = np.swapaxes(a, -1, -2)
    return np.rot90(a, k & 3, axes=(-2, -1))


@pytest.mark.parametrize("k", range(8))
def test_features_are_equivariant(k):
    rng = random.Random(3)
    b = Board(9)
    moves = []
    for _ in range(40):
        legal = b.legal_moves()
        m = rng.choice(legal) if legal and rng.random() > 0.05 else PASS
        b.play(m)
        moves.append(m)
    idx = _sym(np.arange(81).reshape(9, 9), k).flatten()
    new_of = {int(old): new for new, old in enumerate(idx)}
    t = Board(9)
    for m in moves:
        t.play(PASS if m == PASS else new_of[m])
    sp, gl = features(b)
    sp_t, gl_t = features(t)
    np.testing.assert_array_equal(sp_t, _sym(sp, k))
    np.testing.assert_array_equal(gl_t, gl)


def test_ladder_search_is_bounded_in_depth(monkeypatch):
    """Captures of attacker stones can make a ladder cycle (double kos); the search stops at LADDER_DEPTH
    defender moves and counts the ladder as not working instead of recursing without end."""
    import videoworld.go.katafeatures as kf

    b = board_from_ascii(LADDER)
    b.play(rc(5, 2), BLACK)
    w = rc(6, 2)
    assert kf.ladder_captured(b, w)  # the chase to the edge takes a few defender moves
    monkeypatch.setattr(kf, "LADDER_DEPTH", 2)
    assert not kf.ladder_captured(b, w)  # cut off before the edge: treated like a ladder that fails
