import random

import numpy as np
import pytest
from sgfmill import boards as sgfmill_boards

from videoworld.go.board import BLACK, EMPTY, PASS, WHITE, Board, IllegalMove, replay
from videoworld.go.coords import board_from_ascii, board_to_ascii, from_gtp, to_sgfmill


def gtp(v, n=9):
    return from_gtp(v, n)


def test_ascii_round_trip():
    text = """
    . X O . .
    X O . . .
    . . . . .
    . . . X .
    O . . . .
    """
    b = board_from_ascii(text)
    assert b.size == 5
    assert board_from_ascii(board_to_ascii(b)).stones == b.stones
    assert b[gtp("B5", 5)] == BLACK and b[gtp("C5", 5)] == WHITE


def test_single_capture_and_liberties():
    b = board_from_ascii("""
    . X . . .
    X O X . .
    . . . . .
    . . . . .
    . . . . .
    """)
    white = gtp("B4", 5)
    assert b.liberties(white) == 1
    assert b.play(gtp("B3", 5), BLACK) == 1
    assert b[white] == EMPTY
    assert b.captures[BLACK] == 1


def test_group_capture_in_corner():
    with pytest.raises(IllegalMove):  # a setup group without liberties
        board_from_ascii("O X\nX .")
    b2 = board_from_ascii("""
    O O X . .
    O . X . .
    X X . . .
    . . . . .
    . . . . .
    """)
    assert b2.play(gtp("B4", 5), BLACK) == 3
    assert b2.area() == (25, 0)


def test_suicide_is_illegal_but_capture_is_not():
    b = board_from_ascii("""
    . X . . .
    X . . . .
    . . . . .
    . . . . .
    . . . . .
    """, to_play=WHITE)
    corner = gtp("A5", 5)
    assert not b.is_legal(corner, WHITE)
    with pytest.raises(IllegalMove, match="suicide"):
        b.play(corner, WHITE)
    assert b[corner] == EMPTY and b.to_play == WHITE
    # a multi-stone suicide
    b = board_from_ascii("""
    . O X . .
    O O X . .
    X X . . .
    . . . . .
    . . . . .
    """, to_play=WHITE)
    assert not b.is_legal(gtp("A5", 5), WHITE)
    # filling the last liberty is fine when it captures
    b = board_from_ascii("""
    . X O . .
    X O . . .
    O . . . .
    . . . . .
    . . . . .
    """, to_play=WHITE)
    assert b.is_legal(gtp("A5", 5), WHITE)
    assert b.play(gtp("A5", 5), WHITE) == 2


def test_simple_ko():
    b = board_from_ascii("""
    . X O . .
    X O . O .
    . X O . .
    . . . . .
    . . . . .
    """, to_play=BLACK)
    assert b.play(gtp("C4", 5), BLACK) == 1  # black takes the ko
    retake = gtp("B4", 5)
    assert b.ko == retake
    assert not b.is_legal(retake, WHITE)
    with pytest.raises(IllegalMove, match="ko"):
        b.play(retake, WHITE)
    b.play(gtp("E1", 5), WHITE)  # ko threat
    b.play(gtp("D1", 5), BLACK)
    assert b.is_legal(retake, WHITE)  # now the retake is legal
    assert b.play(retake, WHITE) == 1


def test_capture_by_a_connected_stone_is_not_ko():
    b = board_from_ascii("""
    . X O .
    X O . O
    . X X .
    . . . .
    """, to_play=BLACK)
    assert b.play(gtp("C3", 4), BLACK) == 1
    assert b.ko == PASS
    assert not b.is_legal(gtp("B3", 4), WHITE)  # suicide, not ko


def test_positional_superko():
    # a triple-ko-free cycle: a simple ko recapture after both sides passed stones elsewhere is legal
    # under simple ko only if it recreates no earlier position; with superko, recreating is illegal.
    text = """
    . X O . .
    X O . O .
    . X O . .
    . . . . .
    . . . . .
    """
    for superko, legal in ((False, True), (True, False)):
        b = board_from_ascii(text, to_play=BLACK, superko=superko)
        b.play(gtp("C4", 5), BLACK)  # take
        b.play(PASS, WHITE)
        b.play(PASS, BLACK)  # the pass clears the ko point
        # white retakes: this recreates the position before black took -> superko violation
        assert b.is_legal(gtp("B4", 5), WHITE) == legal


def test_area_scoring_tromp_taylor():
    b = board_from_ascii("""
    . X O . .
    . X O . .
    . X O . .
    . X O . .
    . X O . .
    """, komi=0.5)
    s = b.score()
    assert (s.black, s.white) == (10, 15)
    assert s.result() == "W+5.5"
    # dead stones removed before scoring
    b = board_from_ascii("""
    . X . . .
    . X . O .
    . X . . .
    . X . . .
    . X . . .
    """, komi=0.5)
    assert b.score().result() == "B+8.5"
    assert b.score(dead=[gtp("D4", 5)]).result() == "B+24.5"


def test_legal_mask_matches_is_legal():
    rng = random.Random(3)
    b = Board(9)
    for _ in range(80):
        moves = b.legal_moves()
        if not moves:
            break
        mask = b.legal_mask()
        for p in range(81):
            assert mask[p] == b.is_legal(p)
        b.play(rng.choice(moves))
    assert b.legal_mask().dtype == np.bool_


def test_eye_detection():
    b = board_from_ascii("""
    . X . . .
    X X . . .
    . . . . .
    . . . . .
    . . . . .
    """)
    assert b.is_eye(gtp("A5", 5), BLACK)
    assert not b.is_eye(gtp("C5", 5), BLACK)


def test_own_eye_fills_count_each_side_s_moves_into_its_own_eyes():
    from videoworld.go.board import own_eye_fills

    b = board_from_ascii("""
    . X . . .
    X X . . .
    . . . . .
    . . . O O
    . . . O .
    """)
    moves = [(BLACK, gtp("A5", 5)), (WHITE, gtp("E4", 5)), (BLACK, PASS), (WHITE, gtp("E1", 5)), (BLACK, gtp("C3", 5))]
    # black filled A5 (its eye), passed (not a move), played C3; white's E4 was no eye, E1 was
    assert own_eye_fills(b, moves) == {BLACK: (2, 1), WHITE: (2, 1)}


def _random_game(rng, n=9, moves=150):
    b = Board(n)
    seq = []
    for _ in range(moves):
        legal = [p for p in b.legal_moves() if not b.is_eye(p, b.to_play)]
        p = rng.choice(legal) if legal else PASS
        seq.append((b.to_play, p))
        b.play(p)
    return seq, b


def test_agrees_with_sgfmill_on_random_games():
    rng = random.Random(7)
    for _ in range(5):
        seq, ours = _random_game(rng)
        ref = sgfmill_boards.Board(9)
        for colour, p in seq:
            if p != PASS:
                ref.play(*to_sgfmill(p, 9), "b" if colour == BLACK else "w")
        for p in range(81):
            got = ref.get(*to_sgfmill(p, 9))
            want = {EMPTY: None, BLACK: "b", WHITE: "w"}[ours[p]]
            assert got == want


def test_copy_is_independent_and_hash_consistent():
    rng = random.Random(11)
    _, b = _random_game(rng, moves=60)
    c = b.copy()
    assert c.hash == b.hash and c.stones == b.stones
    p = c.legal_moves()[0]
    c.play(p)
    assert c.stones != b.stones
    # a board rebuilt from its stones has the same hash
    d = Board(9)
    d.setup([q for q in range(81) if c[q] == BLACK], [q for q in range(81) if c[q] == WHITE])
    assert d.hash == c.hash


def test_bad_sizes_and_points():
    with pytest.raises(ValueError):
        Board(1)
    with pytest.raises(ValueError):
        Board(20)
    b = Board(9)
    with pytest.raises(IllegalMove):
        b.play(81)
    b.play(40)
    with pytest.raises(IllegalMove, match="occupied"):
        b.play(40)


def test_move_from_boards_reads_plays_captures_and_passes():
    from videoworld.go.reader import move_from_boards, new_stones

    b = board_from_ascii("""
        O X . . .
        . . . . .
        . . . . .
        . . . . .
        . . . . .
    """, to_play=BLACK)
    after = board_from_ascii("""
        . X . . .
        X . . . .
        . . . . .
        . . . . .
        . . . . .
    """).array()
    assert move_from_boards(b, after) == 5  # black at row 1, column 0 captures the corner stone
    assert move_from_boards(b, b.array()) == PASS
    assert new_stones(b.array(), after) == 1
    two = after.copy()
    two[4, 4] = BLACK
    assert move_from_boards(b, two) is None  # no single move makes two stones appear
    no_capture = after.copy()
    no_capture[0, 0] = 2  # the captured stone still on the board: not what the rules give
    assert move_from_boards(b, no_capture) is None
    white = b.array().copy()
    white[2, 2] = 2
    assert move_from_boards(b, white) is None and move_from_boards(b, white, colour=2) == 12


def test_move_from_new_stone_reads_the_movers_one_new_stone_whatever_else_differs():
    from videoworld.go.reader import move_from_new_stone

    b = board_from_ascii("""
        O X . . .
        . . . . .
        . . X . .
        . . . . .
        . . . . .
    """, to_play=BLACK)
    after = board_from_ascii("""
        O X . . .
        . . X . .
        . . . . .
        . . . . O
        . . . . .
    """).array()  # black's new stone at row 1, column 2; the stone at (2, 2) lost, a white one added
    assert move_from_new_stone(b.array(), after, BLACK) == 7
    assert move_from_new_stone(b.array(), after, 2) == 19  # read for white: its one new stone
    assert move_from_new_stone(b.array(), b.array(), BLACK) == PASS
    two = after.copy()
    two[4, 4] = BLACK
    assert move_from_new_stone(b.array(), two, BLACK) is None  # two new stones: which one?
    lost = b.array().copy()
    lost[2, 2] = 0
    assert move_from_new_stone(b.array(), lost, BLACK) is None  # changed, but no new stone


def test_replay_yields_before_each_move_and_after_the_last_and_names_the_illegal_one():
    moves = [(BLACK, gtp("E5", 9)), (WHITE, gtp("C3", 9)), (BLACK, gtp("E5", 9))]
    seen = []
    with pytest.raises(IllegalMove) as e:
        for b in replay(Board(9), moves):
            seen.append(int((b.array() != 0).sum()))
    assert seen == [0, 1, 2] and e.value.index == 2
    *_, last = replay(Board(9), moves[:2])
    assert last.history == moves[:2]
    before = [int((b.array() != 0).sum()) for _, b in zip(moves, replay(Board(9), moves))]
    assert before == [0, 1, 2]  # zip stops before the illegal third move is played
