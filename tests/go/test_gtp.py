import sys

import pytest

from videoworld.go.board import BLACK, WHITE
from videoworld.go.gtp import EngineError, GTPClient, GTPError
from videoworld.go.gtp_engine import GTPEngine
from videoworld.go.match import play_game
from videoworld.go.players import EnginePlayer, RandomPlayer, make_player

SERVER = [sys.executable, "-m", "videoworld.cli", "gtp", "--player", "random", "--seed", "3"]
REQUIRED = ["protocol_version", "name", "version", "known_command", "list_commands", "quit", "boardsize",
            "clear_board", "komi", "play", "genmove", "undo", "showboard", "final_score"]


@pytest.fixture
def server():
    with GTPClient(SERVER, name="videoworld-gtp", timeout=30) as c:
        yield c


def test_administrative_commands(server):
    assert server.send("protocol_version") == "2"
    assert "videoworld" in server.send("name")
    cmds = server.send("list_commands").split()
    assert all(c in cmds for c in REQUIRED)
    assert server.send("known_command genmove") == "true"
    assert server.send("known_command fly") == "false"


def test_errors_follow_the_spec_and_never_kill_the_engine(server):
    def err(cmd):
        with pytest.raises(GTPError) as e:
            server.send(cmd)
        return e.value.message

    assert err("boardsize 25") == "unacceptable size"
    assert err("boardsize x").startswith("syntax error")
    assert err("play b Z9").startswith("syntax error")
    assert err("play purple D4").startswith("syntax error")
    assert err("play b").startswith("syntax error")
    assert err("frobnicate") == "unknown command"
    assert err("undo") == "cannot undo"
    server.send("play b D4")
    assert err("play w D4") == "illegal move"
    assert server.send("protocol_version") == "2"  # still serving


def test_ids_comments_and_junk_in_process():
    eng = GTPEngine(RandomPlayer(1))
    assert eng.handle("12 protocol_version") == "=12 2\n\n"
    assert eng.handle("7 frobnicate").startswith("?7 unknown command")
    assert eng.handle("# just a comment") is None
    assert eng.handle("  \t ") is None
    assert eng.handle("name # trailing comment").startswith("= videoworld")
    assert eng.handle(b"\x00\x01pro\x02tocol_version").startswith("= 2")  # control characters dropped
    assert eng.handle(b"\xff\xfe\x80").startswith("? unknown command")
    assert eng.handle("x" * 100_000).startswith("? syntax error")
    assert eng.handle("boardsize 9 extra").startswith("? syntax error")


def _row(showboard: str, n: int) -> list[str]:
    line = next(ln for ln in showboard.splitlines() if ln.split() and ln.split()[0] == str(n))
    return line.split()[1:]


def test_capture_suicide_and_pass(server):
    s = server
    s.send("clear_board")
    for m in ("play w A9", "play b B9", "play b A8"):  # black captures the white corner stone
        s.send(m)
    assert _row(s.send("showboard"), 9)[:2] == [".", "X"]
    assert "captures B 1" in s.send("showboard")
    with pytest.raises(GTPError, match="illegal move"):
        s.send("play w A9")  # suicide
    s.send("play w pass")
    s.send("play b pass")
    assert s.send("final_score") == "B+73.5"  # black owns the whole board (81 - 7.5)


def test_simple_ko_over_gtp(server):
    s = server
    s.send("clear_board")
    # . X O .      (rows 9..8 of the board, columns A..D)
    # X O . O
    # . X O .
    for m in ("play b B9", "play w C9", "play b A8", "play w B8", "play w D8", "play b B7", "play w C7"):
        s.send(m)
    s.send("play b C8")  # black captures B8
    with pytest.raises(GTPError, match="illegal move"):
        s.send("play w B8")  # immediate retake: ko
    s.send("play w J1")
    s.send("play b J2")
    s.send("play w B8")  # legal after the exchange


def test_genmove_is_always_legal_and_undo_works(server):
    s = server
    s.send("clear_board")
    colour = "b"
    for _ in range(60):
        mv = s.send(f"genmove {colour}")
        assert mv == "pass" or len(mv) in (2, 3)
        colour = "w" if colour == "b" else "b"
    before = s.send("showboard")
    s.send("genmove b")
    s.send("undo")
    assert s.send("showboard") == before


def test_client_detects_death_and_hang():
    dead = GTPClient([sys.executable, "-c", "import sys; sys.stdin.readline(); sys.exit(3)"], name="dies", timeout=5)
    with pytest.raises(EngineError, match="died"):
        dead.send("name")
    dead.close()
    hang = GTPClient([sys.executable, "-c", "import time; time.sleep(60)"], name="hangs", timeout=0.5)
    with pytest.raises(EngineError, match="no answer"):
        hang.send("name")
    hang.close()
    garbage = GTPClient([sys.executable, "-c", "import sys; sys.stdin.readline(); print('hello'); print(); "
                         "sys.stdout.flush(); import time; time.sleep(5)"], name="garbage", timeout=5)
    with pytest.raises(EngineError, match="not a GTP answer"):
        garbage.send("name")
    garbage.close()
    with pytest.raises(EngineError, match="cannot start"):
        GTPClient(["/nonexistent/engine"], name="missing")


@pytest.mark.engines
def test_our_gtp_server_plays_a_match_against_gnugo(gnugo):
    ours = EnginePlayer("videoworld-gtp:random", SERVER, timeout=30)
    g = make_player("gnugo:1", seed=1)
    try:
        rec = play_game(ours, g, max_moves=120, scorer=g)
        assert rec.result and rec.winner in (BLACK, WHITE)
        assert len(rec.moves) > 10
        rec.replay()  # every move legal
        rec2 = play_game(g, ours, max_moves=120, scorer=g)
        assert rec2.winner == BLACK  # GNU Go beats random
    finally:
        ours.close()
        g.close()


@pytest.mark.engines
def test_engine_player_restarts_after_a_crash(gnugo):
    g = make_player("gnugo:1", seed=1)
    from videoworld.go.board import Board

    b = Board(9)
    b.play(g.genmove(b, BLACK), BLACK)
    g.client.proc.kill()
    g.client.proc.wait()
    mv = g.genmove(b, WHITE)  # restarted, position replayed
    assert b.is_legal(mv, WHITE) and g.restarts == 1
    g.close()


def test_tcp_only_when_asked_and_loopback_by_default(tmp_path):
    import re
    import socket
    import subprocess
    import time

    proc = subprocess.Popen([sys.executable, "-m", "videoworld.cli", "gtp", "--player", "random", "--port", "0"],
                            stdin=subprocess.DEVNULL, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)
    try:
        line = proc.stderr.readline()
        m = re.search(r"listening on 127\.0\.0\.1:(\d+)", line)
        assert m, line
        port = int(m.group(1))
        for _ in range(2):  # one controller after another, each from an empty board
            with socket.create_connection(("127.0.0.1", port), timeout=10) as s:
                f = s.makefile("rwb")
                f.write(b"play b D4\nshowboard\nquit\n")
                f.flush()
                out = b""
                t0 = time.time()
                while out.count(b"\n\n") < 3 and time.time() - t0 < 10:
                    chunk = s.recv(4096)
                    if not chunk:
                        break
                    out += chunk
                assert out.startswith(b"=\n\n= ") and out.count(b"X") == 1
    finally:
        proc.kill()
        proc.wait()
