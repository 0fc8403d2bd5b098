"""``videoworld play``: a person's game in the terminal (scripted, and on a real pseudo-terminal)."""

import os
import pty
import select
import subprocess
import sys
import time

import numpy as np
import pytest

from videoworld.go.board import BLACK, PASS, WHITE
from videoworld.go.coords import from_gtp
from videoworld.go.play import TerminalGame, draw_board
from videoworld.go.players import Player
from videoworld.go.sgf import read_sgf


class Scripted:
    def __init__(self, lines):
        self.lines, self.prompts, self.out = list(lines), [], []

    def read(self, prompt):
        self.prompts.append(prompt)
        if not self.lines:
            raise EOFError
        return self.lines.pop(0)

    def write(self, text):
        self.out.append(text)


class Passer(Player):
    name = "passer"

    def genmove(self, board, colour):
        return PASS

    def reset(self):
        pass

    def close(self):
        pass


def test_draw_board_marks_and_labels():
    arr = np.zeros((9, 9), np.int8)
    arr[5, 3] = BLACK  # D4
    lines = draw_board(arr, [5 * 9 + 3])
    assert lines[0].split() == list("ABCDEFGHJ") and lines[-1] == lines[0]
    assert lines[6].startswith(" 4 ") and "(X)" in lines[6] and lines[6].index("(X)") + 1 == lines[0].index("D")


def test_undo_illegal_and_two_pass_scoring():
    io = Scripted(["D4", "D4", "undo", "E5", "pass"])
    game = TerminalGame(Passer(), human=BLACK, read_line=io.read, write=io.write)
    rec = game.run()
    text = "\n".join(io.out)
    assert "illegal move D4" in text  # occupied: answered, then the prompt comes back
    assert "took back your move D4 and the reply" in text
    assert rec.moves == [(BLACK, from_gtp("E5", 9)), (WHITE, PASS), (BLACK, PASS)]
    assert rec.result == "B+73.5"  # one black stone owns the board: 81 - 7.5
    assert "final score: Black 81, White 0 + komi 7.5" in text


def test_human_white_and_engine_resign():
    class Resigner(Passer):
        def genmove(self, board, colour):
            from videoworld.go.players import RESIGN

            return RESIGN if board.history else from_gtp("C3", 9)

    io = Scripted(["G7"])
    rec = TerminalGame(Resigner(), human=WHITE, read_line=io.read, write=io.write).run()
    assert rec.moves == [(BLACK, from_gtp("C3", 9)), (WHITE, from_gtp("G7", 9))] and rec.result == "W+R"
    assert rec.white == "human" and rec.black == "passer"


def _run_on_pty(argv, answers, timeout=60.0):
    """Run ``argv`` on a pseudo-terminal; answer each prompt with the next line of ``answers``."""
    master, slave = pty.openpty()
    proc = subprocess.Popen(argv, stdin=slave, stdout=slave, stderr=slave, close_fds=True)
    os.close(slave)
    buf, prompts, deadline = b"", 0, time.time() + timeout
    try:
        while time.time() < deadline:
            r, _, _ = select.select([master], [], [], 0.5)
            if r:
                try:
                    chunk = os.read(master, 4096)
                except OSError:  # the child closed the terminal
                    break
                if not chunk:
                    break
                buf += chunk
                if buf.count(b"to play> ") > prompts and answers:
                    prompts += 1
                    os.write(master, (answers.pop(0) + "\n").encode())
            elif proc.poll() is not None:
                break
        proc.wait(timeout=10)
    finally:
        if proc.poll() is None:
            proc.kill()
        os.close(master)
    return proc.returncode, buf.decode(errors="replace")


@pytest.mark.parametrize("opponent", ["random"])
def test_play_whole_game_on_a_pty(tmp_path, opponent):
    sgf = tmp_path / "game.sgf"
    answers = ["D4", "Z99", "E5", "undo", "C3", "hint", "imagine", "G7", "resign"]
    rc, text = _run_on_pty([sys.executable, "-m", "videoworld.cli", "play", "--player", opponent, "--seed", "3",
                            "--scorer", "none", "--sgf", str(sgf)], answers)
    assert rc == 0, text
    assert "not a move: 'Z99'" in text and "took back your move E5 and the reply" in text
    assert "hint (random):" in text and "no latent codes" in text and "result: W+R" in text
    rec = read_sgf(sgf.read_bytes(), str(sgf))
    assert rec.result == "W+R" and rec.black == "human" and rec.white == "random"
    ours = [p for c, p in rec.moves if c == BLACK]
    assert ours == [from_gtp(v, 9) for v in ("D4", "C3", "G7")] and len(rec.moves) == 6
    assert f"saved {sgf}" in text
