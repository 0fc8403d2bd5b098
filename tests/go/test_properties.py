"""Property-based tests (hypothesis): the rules engine against a slow reference, SGF round trips and any
bytes fed to the SGF reader and the GTP server."""

import io

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from videoworld.go.board import _ZOBRIST, BLACK, EMPTY, PASS, WHITE, Board
from videoworld.go.gtp_engine import GTPEngine
from videoworld.go.players import RandomPlayer
from videoworld.go.records import GameRecord, RecordError
from videoworld.go.sgf import read_sgf, write_sgf

FAST = settings(max_examples=60, deadline=None, suppress_health_check=[HealthCheck.too_slow])


def _groups(stones: list[int], n: int) -> list[tuple[int, set, set]]:
    """Slow reference: flood-fill every group, with its liberties."""
    seen, out = set(), []
    for p in range(n * n):
        if stones[p] == EMPTY or p in seen:
            continue
        colour, group, libs, todo = stones[p], set(), set(), [p]
        while todo:
            q = todo.pop()
            if q in group:
                continue
            group.add(q)
            r, c = divmod(q, n)
            for rr, cc in ((r - 1, c), (r + 1, c), (r, c - 1), (r, c + 1)):
                if 0 <= rr < n and 0 <= cc < n:
                    nb = rr * n + cc
                    if stones[nb] == EMPTY:
                        libs.add(nb)
                    elif stones[nb] == colour:
                        todo.append(nb)
        seen |= group
        out.append((colour, group, libs))
    return out


@FAST
@given(st.integers(2, 9), st.lists(st.integers(0, 10**6), min_size=1, max_size=120))
def test_random_legal_games_never_corrupt_the_board(size, choices):
    b = Board(size)
    for k in choices:
        colour = b.to_play
        legal = b.legal_moves(colour) + [PASS]
        move = legal[k % len(legal)]
        before = list(b.stones)
        captured = b.play(move, colour)
        # stone counts: one more of the mover's (unless a pass), `captured` fewer of the opponent's
        opp = WHITE if colour == BLACK else BLACK
        assert b.stones.count(colour) == before.count(colour) + (move != PASS)
        assert b.stones.count(opp) == before.count(opp) - captured
        # every group has a liberty, and the engine's liberty counts equal the flood fill's
        for _, group, libs in _groups(b.stones, size):
            assert libs
            for q in group:
                assert b.liberties(q) == len(libs)
        # the incremental Zobrist hash equals one computed from scratch
        h = 0
        for p, c in enumerate(b.stones):
            if c != EMPTY:
                h ^= _ZOBRIST[c][p]
        assert b.hash == h
        if b.passes >= 2:
            break


@FAST
@given(st.integers(2, 9), st.lists(st.integers(0, 10**6), max_size=60), st.floats(-50, 50).map(lambda x: round(x * 2) / 2),
       st.text(st.characters(blacklist_categories=("Cs", "Cc", "Zl", "Zp")), max_size=20))
def test_sgf_round_trip(size, choices, komi, name):
    """Player names are SGF SimpleText: any character but line breaks and controls (the spec turns those into spaces)."""
    b = Board(size, komi=komi)
    for k in choices:
        legal = b.legal_moves() + [PASS]
        b.play(legal[k % len(legal)])
    rec = GameRecord(size=size, komi=komi, moves=list(b.history), result="B+R", black=name, white="w")
    back = read_sgf(write_sgf(rec), "x.sgf")
    assert (back.size, back.komi, back.moves, back.black, back.result) == (size, komi, rec.moves, name, "B+R")


@FAST
@given(st.binary(max_size=300))
def test_sgf_reader_any_bytes_gives_a_record_or_a_record_error(data):
    try:
        read_sgf(data, "fuzz.sgf")
    except RecordError as e:
        assert str(e).startswith("fuzz.sgf")


_SGF_PARTS = st.sampled_from(["(;", ")", ";", "SZ[9]", "SZ[19]", "SZ[x]", "KM[7.5]", "KM[abc]", "B[aa]", "W[bb]",
                              "B[zz]", "B[]", "W[tt]", "AB[cc][dd]", "AW[cc]", "B[cc]", "PL[W]", "[", "]", "\\]",
                              "C[comment\n]", "B[ee]", "W[ee]", "(;B[ff]", "RE[W+R]"])


@FAST
@given(st.lists(_SGF_PARTS, max_size=30))
def test_sgf_reader_sgf_like_junk_gives_a_record_or_a_record_error(parts):
    try:
        rec = read_sgf("".join(parts), "junk.sgf")
    except RecordError as e:
        assert str(e).startswith("junk.sgf")
    else:
        rec.replay()  # a record that is returned is playable (illegal moves are reported, not returned)


_GTP_WORDS = st.sampled_from(["play", "genmove", "boardsize", "clear_board", "komi", "undo", "showboard",
                              "final_score", "final_status_list", "known_command", "list_commands", "name",
                              "protocol_version", "b", "w", "black", "white", "pass", "D4", "Z9", "A0", "J9",
                              "T19", "19", "9", "-1", "7.5", "nan", "inf", "dead", "alive", "#", "\t", "1", "é",
                              "\x00", "\x1b[2J", "resign"])


@FAST
@given(st.lists(st.one_of(st.lists(_GTP_WORDS, max_size=4).map(" ".join), st.binary(max_size=40)), max_size=25))
def test_gtp_server_answers_every_line_and_keeps_serving(lines):
    eng = GTPEngine(RandomPlayer(0))
    for line in lines:
        if isinstance(line, bytes) and b"\n" in line:
            line = line.replace(b"\n", b" ")
        ans = eng.handle(line)
        assert ans is None or (ans[0] in "=?" and ans.endswith("\n\n"))
        assert "internal error" not in (ans or "")
        eng.quit = False  # `quit` may be among the words: the server would stop; keep probing
        assert sum(1 for c in eng.board.stones if c != EMPTY) <= eng.board.size ** 2
    assert eng.handle("protocol_version") == "= 2\n\n"  # still serving


def test_gtp_server_survives_a_huge_line_and_binary_input():
    eng = GTPEngine(RandomPlayer(0))
    stdin = io.BytesIO(b"name\n" + b"x" * 10_000_000 + b"\n\xff\xfe\x00garbage\nplay b D4\nquit\n")
    out = io.StringIO()
    eng.serve(stdin, out)
    answers = out.getvalue().split("\n\n")
    assert answers[0].startswith("= videoworld")
    assert answers[1].startswith("? syntax error (line too long)")
    assert answers[2].startswith("? unknown command")
    assert answers[3] == "=" and answers[4] == "="
    assert eng.board.stones.count(BLACK) == 1


@pytest.mark.parametrize("bad", [b"(;SZ[9];B[aa];W[aa])", b"(;SZ[9]KM[7.5];B[ee]", b"(;SZ[25];B[aa])",
                                 b"(;SZ[9];B[a", b""])
def test_malformed_sgf_names_file_and_reason(bad):
    with pytest.raises(RecordError) as e:
        read_sgf(bad, "games/bad.sgf").replay()
    assert str(e.value).startswith("games/bad.sgf") and len(str(e.value)) > len("games/bad.sgf: ")
