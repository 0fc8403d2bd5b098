import numpy as np
import pytest

from videoworld.go.board import BLACK, WHITE
from videoworld.go.coords import board_from_ascii, from_gtp
from videoworld.go.oracle import describe_oracle, make_oracle, parse_kata_analysis
from videoworld.go.records import GameRecord

# Six white stones in atari (their last liberty is F4), with stones elsewhere.
ATARI = """
. . . . . . . . .
. . . . . . . O .
. . . X X X . . .
. . X O O O X . .
. . X O O O X . .
. . . X X . . . .
. . . . . . . . .
. O . . . . . . .
. . . . . . . . .
"""


def _position():
    b = board_from_ascii(ATARI, to_play=BLACK)
    rec = GameRecord(size=9, setup_black=[p for p in range(81) if b[p] == BLACK],
                     setup_white=[p for p in range(81) if b[p] == WHITE])
    return b, rec


@pytest.mark.engines
def test_gnugo_oracle_agrees_with_its_genmove(gnugo):
    b, _ = _position()
    # engines see the position through moves: replay the setup as plays
    from videoworld.go.board import Board

    board = Board(9)
    blacks = [p for p in range(81) if b[p] == BLACK]
    whites = [p for p in range(81) if b[p] == WHITE]
    for i in range(max(len(blacks), len(whites))):
        if i < len(blacks):
            board.play(blacks[i], BLACK)
        if i < len(whites):
            board.play(whites[i], WHITE)
    o = make_oracle("gnugo:5")
    try:
        an = o.analyze(board, BLACK)
        genmove = o.engine.genmove(board, BLACK)
    finally:
        o.close()
    assert an.best == genmove and board.is_legal(an.best, BLACK)
    assert an.values[an.best] == max(an.values.values())
    assert from_gtp("F4", 9) in an.values  # the capture is among its candidates


@pytest.mark.engines
def test_pachi_oracle_values_every_legal_move(pachi):
    from videoworld.go.board import Board

    board = Board(9)
    for v, c in (("E5", BLACK), ("C3", WHITE), ("G6", BLACK)):
        board.play(from_gtp(v, 9), c)
    o = make_oracle("pachi:500")
    try:
        an = o.analyze(board, WHITE)
    finally:
        o.close()
    legal = set(np.flatnonzero(board.legal_mask(WHITE)))
    assert len(an.values) >= 0.9 * len(legal) and set(an.values) <= legal
    assert all(0.0 <= v <= 1.0 for v in an.values.values())
    assert an.best in legal and an.values[an.best] == max(an.values.values())


def test_kata_analysis_parser_and_descriptions():
    text = ("info move D4 visits 120 winrate 0.61 prior 0.30 pv D4 E5 "
            "info move E5 visits 300 winrate 0.58 prior 0.40 pv E5 D4")
    an = parse_kata_analysis(text, 9)
    assert an.best == from_gtp("E5", 9) and an.values[from_gtp("D4", 9)] == pytest.approx(0.61)
    assert an.policy[from_gtp("E5", 9)] == pytest.approx(0.40)
    assert describe_oracle("pachi:5000")["playouts"] == 5000
    with pytest.raises(ValueError):
        make_oracle("nonsense")


@pytest.mark.engines
def test_engines_see_setup_stones(gnugo):
    from videoworld.go.players import make_player

    b, rec = _position()
    board = rec.initial_board()
    assert board.setup_stones and board.stones == b.stones
    g = make_player("gnugo:1")
    try:
        shown = g.send("showboard", board=board)
    finally:
        g.close()
    assert shown.count("O") - shown.count("(O)") == 8  # all eight white stones reached the engine
