import json

import pytest

from videoworld.go.board import BLACK, PASS, WHITE
from videoworld.go.coords import from_gtp, from_sgfmill, to_gtp, to_sgfmill
from videoworld.go.records import GameRecord, RecordError
from videoworld.go.sgf import read_gobench_json, read_sgf, write_sgf

GAME = b"(;GM[1]FF[4]SZ[9]KM[7.5]RU[Chinese]PB[a]PW[b]RE[B+3.5];B[ee];W[cc];B[gc];W[];B[cg])"


def test_coordinates_round_trip():
    for p in range(81):
        assert from_gtp(to_gtp(p, 9), 9) == p
        assert from_sgfmill(to_sgfmill(p, 9), 9) == p
    assert to_gtp(0, 9) == "A9" and to_gtp(80, 9) == "J1" and from_gtp("pass", 9) == PASS
    assert from_gtp("d4", 9) == from_gtp("D4", 9)
    for bad in ("I5", "Z1", "A10", "A0", "", "44"):
        with pytest.raises(ValueError):
            from_gtp(bad, 9)


def test_read_sgf_fields_and_passes():
    rec = read_sgf(GAME, "g.sgf")
    assert (rec.size, rec.komi, rec.result, rec.black, rec.white, rec.rules) == (9, 7.5, "B+3.5", "a", "b", "chinese")
    assert rec.moves[0] == (BLACK, from_gtp("E5", 9))
    assert rec.moves[3] == (WHITE, PASS)
    assert len(rec.replay()) == 6


def test_sgf_round_trip_with_setup_stones():
    rec = GameRecord(size=9, komi=0.5, setup_black=[from_gtp("C3", 9), from_gtp("G7", 9)], first=WHITE,
                     moves=[(WHITE, from_gtp("E5", 9)), (BLACK, PASS), (WHITE, from_gtp("D4", 9))],
                     result="W+R", black="x", white="y")
    back = read_sgf(write_sgf(rec))
    assert back.setup_black == sorted(rec.setup_black) and back.moves == rec.moves
    assert (back.komi, back.result, back.first) == (0.5, "W+R", WHITE)


def test_variations_keep_main_line_only():
    sgf = b"(;SZ[9];B[ee](;W[cc];B[gc])(;W[gg]))"
    rec = read_sgf(sgf)
    assert [to_gtp(p, 9) for _, p in rec.moves] == ["E5", "C7", "G7"]


def test_malformed_and_illegal_records_name_file_and_move():
    with pytest.raises(RecordError, match="bad.sgf"):
        read_sgf(b"(;SZ[9];B[ee", "bad.sgf")
    # a move on an occupied point at move 3, on line 3
    with pytest.raises(RecordError) as e:
        read_sgf(b"(;SZ[9]\n;B[ee];W[cc]\n;B[ee])", "ill.sgf")
    assert e.value.move == 3 and e.value.line == 3 and "occupied" in e.value.reason
    with pytest.raises(RecordError, match="x.sgf"):
        read_sgf(b"(;SZ[9];B[zz])", "x.sgf")


def test_authors_json_format():
    doc = {"battles": [
        {"idx": 0, "moves": [[[4, 4], "b"], [[2, 2], "w"], [None, "b"]], "captured": [], "extra_moves": []},
        {"idx": 1, "moves": [[[4, 4], "b"], [[4, 4], "w"]]},  # illegal: occupied
    ]}
    recs, errs = read_gobench_json(json.dumps(doc), "a.json")
    assert len(recs) == 1 and len(errs) == 1
    assert recs[0].moves == [(BLACK, 40), (WHITE, 20), (BLACK, PASS)]
    assert errs[0].move == 2 and "a.json#1" in str(errs[0])
    with pytest.raises(RecordError, match="malformed JSON"):
        read_gobench_json("{", "b.json")
