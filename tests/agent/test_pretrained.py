"""The agents shipped with the package (``videoworld/pretrained/``): they load from any folder and play."""

import subprocess
import sys

import pytest

from videoworld.agent.pretrained import BUNDLE, manifest
from videoworld.go.board import BLACK, WHITE, Board
from videoworld.go.coords import from_gtp
from videoworld.go.gtp import GTPClient
from videoworld.go.match import play_game
from videoworld.go.players import EnginePlayer, make_player

KINDS = ("videoworld", "video", "state", "policy")  # policy: the reference learner, not a method of the paper


def gtp_server(kind: str) -> list[str]:
    return [sys.executable, "-m", "videoworld.cli", "gtp", "--player", f"{kind}:pretrained", "--seed", "0"]


def test_the_bundle_is_complete_and_small():
    m = manifest()
    assert set(m["agents"]) == set(KINDS)
    for name, size in m["files"].items():
        assert (BUNDLE / name).stat().st_size == size
    assert m["bytes"] <= 25_000_000
    for a in m["agents"].values():
        assert (BUNDLE / a["model"]).is_file() and all(
            (BUNDLE / v).is_file() for k, v in a["options"].items() if k in ("idm", "ldm"))


@pytest.mark.parametrize("kind", KINDS)
def test_pretrained_agents_play_legal_moves_in_positions_set_up_by_a_controller(kind, tmp_path):
    """Over GTP from a folder of its own: moves it did not choose, both colours, undo, clear_board mid-game;
    every answer a legal vertex (no pass while the board is nearly empty)."""
    with GTPClient(gtp_server(kind), name=f"{kind}:pretrained", timeout=120, cwd=tmp_path) as c:
        moves = []

        def board() -> Board:
            b = Board(9)
            for colour, p in moves:
                b.play(p, colour)
            return b

        def play(colour: int, vertex: str) -> None:
            c.send(f"play {'b' if colour == BLACK else 'w'} {vertex}")
            moves.append((colour, from_gtp(vertex, 9)))

        def genmove(colour: int) -> None:
            mv = c.send(f"genmove {'b' if colour == BLACK else 'w'}")
            assert board().is_legal(from_gtp(mv, 9), colour), mv
            moves.append((colour, from_gtp(mv, 9)))

        c.send("boardsize 9")
        c.send("clear_board")
        for colour, v in ((BLACK, "E5"), (WHITE, "D4"), (BLACK, "C3")):
            play(colour, v)
        genmove(WHITE)
        genmove(BLACK)
        c.send("undo")
        moves.pop()
        genmove(BLACK)
        play(BLACK, "G7")  # out of turn: black twice
        genmove(BLACK)
        c.send("clear_board")
        moves.clear()
        genmove(WHITE)  # white first on an empty board


def test_pretrained_videoworld_plays_a_complete_game_against_gnugo_over_gtp(gnugo, tmp_path):
    ours = EnginePlayer("videoworld:pretrained", gtp_server("videoworld"), timeout=120, cwd=tmp_path)
    g = make_player("gnugo:1", seed=1)
    try:
        rec = play_game(ours, g, max_moves=200, scorer=g)
        assert rec.result and rec.winner in (BLACK, WHITE) and len(rec.moves) > 20
        rec.replay()  # every move legal
    finally:
        ours.close()
        g.close()


def test_play_in_the_terminal_with_the_pretrained_agent(tmp_path):
    out = subprocess.run([sys.executable, "-m", "videoworld.cli", "play", "--player", "videoworld:pretrained",
                          "--scorer", "none", "--sgf", "game.sgf"], input="E5\nD5\nresign\n", text=True,
                         capture_output=True, cwd=tmp_path, timeout=300)
    assert out.returncode == 0, out.stderr
    assert "saved game.sgf" in out.stdout and (tmp_path / "game.sgf").stat().st_size > 0
