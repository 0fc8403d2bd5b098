"""The tournament report's own-eye fills: each player's moves into its own one-point eyes, read from the SGFs."""

from videoworld.eval.report import eye_fill_table
from videoworld.go.board import BLACK, PASS, WHITE
from videoworld.go.coords import from_gtp
from videoworld.go.records import GameRecord
from videoworld.go.sgf import write_sgf


def _fills_as(filler: int) -> list:
    """A 5x5 game where ``filler`` makes an eye at A5 and fills it; the other side plays along the far edge."""
    p = lambda s: from_gtp(s, 5)  # noqa: E731
    mine, theirs = ["B5", "A4", "B4", "A5"], ["E1", "E2", "D1", "pass"]
    order = (mine, theirs) if filler == BLACK else (theirs, mine)
    moves = []
    for b, w in zip(*order):
        moves += [(BLACK, PASS if b == "pass" else p(b)), (WHITE, PASS if w == "pass" else p(w))]
    return moves


def test_the_table_counts_each_player_by_the_colour_it_played(tmp_path):
    (tmp_path / "games").mkdir()
    rows = []
    for i, (black, white, filler) in enumerate([("filler", "other", BLACK), ("other", "filler", WHITE)]):
        rec = GameRecord(size=5, moves=_fills_as(filler), black=black, white=white)
        (tmp_path / "games" / f"{i}.sgf").write_bytes(write_sgf(rec))
        rows.append({"black": black, "white": white, "sgf": f"games/{i}.sgf"})
    table = eye_fill_table(tmp_path, rows).splitlines()
    assert table[2].startswith("| filler | 8 | 25.0% [")  # 4 moves a game, its last one into its own eye
    assert table[3].startswith("| other | 6 | 0.0% [")  # 3 moves a game and a pass
