"""``videoworld play``: a person plays any player (neural or engine) in a terminal.

After every move the board is drawn with the last move in brackets and the captures counted. The
person types a vertex (``D4``), ``pass``, ``undo`` (takes back their last move and the reply),
``resign``, ``hint`` (what the hint player would play), ``imagine`` (a neural player's imagined next
boards: its latent codes decoded from the current frame, new stones in brackets), or ``help``; anything
else is answered with the reason and the prompt comes back. The game ends with two passes or a
resignation, is scored by area (dead stones from a scoring engine, if one is given) and saved as SGF.
"""

from __future__ import annotations

import sys
from typing import Callable

import numpy as np

from .board import BLACK, PASS, WHITE, Board, IllegalMove, replay
from .coords import GTP_COLUMNS, colour_to_str, from_gtp, to_gtp
from .players import RESIGN, EnginePlayer, Player
from .records import GameRecord

_STONE = {0: ".", BLACK: "X", WHITE: "O"}
_NAME = {BLACK: "Black", WHITE: "White"}
HELP = ("moves: a vertex like D4 (columns A-J without I, rows from the bottom), pass, undo, resign, "
        "hint, imagine, help")


def draw_board(stones: np.ndarray, marks=()) -> list[str]:
    """Text lines of an ``(N, N)`` board; points in ``marks`` (flat) are drawn in brackets."""
    n = stones.shape[0]
    marks = set(marks)
    lines = ["    " + "  ".join(GTP_COLUMNS[:n])]
    for r in range(n):
        row = ""
        for c in range(n):
            ch = _STONE[int(stones[r, c])]
            row += f"({ch})" if r * n + c in marks else f" {ch} "
        lines.append(f"{n - r:2d} {row} {n - r:<2d}")
    lines.append(lines[0])
    return lines


def side_by_side(boards: list[list[str]], titles: list[str], gap: int = 3, per_row: int = 3) -> str:
    """Drawn boards next to each other, ``per_row`` to a row (fits an 80-120 column terminal)."""
    width = max(len(line) for b in boards for line in b)
    out = []
    for k in range(0, len(boards), per_row):
        row, heads = boards[k : k + per_row], titles[k : k + per_row]
        out.append((" " * gap).join(t.ljust(width) for t in heads).rstrip())
        for i in range(max(len(b) for b in row)):
            out.append((" " * gap).join((b[i] if i < len(b) else "").ljust(width) for b in row).rstrip())
    return "\n".join(out)


class TerminalGame:
    """One game between a person (``read_line``/``write``) and ``opponent``."""

    def __init__(self, opponent: Player, human: int = BLACK, size: int = 9, komi: float = 7.5,
                 read_line: Callable[[str], str] = input, write: Callable[[str], None] = print,
                 scorer: EnginePlayer | None = None, hint: Player | None = None, max_moves: int = 400):
        self.opponent, self.human, self.scorer = opponent, human, scorer
        self.hint = hint or opponent
        self.read_line, self.write = read_line, write
        self.size, self.komi, self.max_moves = size, komi, max_moves
        self.board = Board(size, komi=komi)
        self.result = ""

    # --------------------------------------------------------------------- display
    def show(self) -> None:
        b = self.board
        last = b.history[-1] if b.history else None
        marks = [last[1]] if last and last[1] != PASS else []
        self.write("\n".join(draw_board(b.array(), marks)))
        said = (f"last: {colour_to_str(last[0]).upper()} {to_gtp(last[1], b.size)}" if last else "no moves yet")
        self.write(f"move {len(b.history)}, {said}; captures: Black {b.captures[BLACK]}, White {b.captures[WHITE]}")

    def imagine(self) -> None:
        if self.opponent.imagine is None:
            self.write(f"{self.opponent.name} has no latent codes to decode (imagine needs a videoworld player)")
            return
        boards = self.opponent.imagine(self.board, self.board.to_play)
        prev, drawn = self.board.array(), []
        for arr in boards:
            new = np.flatnonzero((arr.ravel() != 0) & (arr.ravel() != prev.ravel()))
            drawn.append(draw_board(arr, new.tolist()))
            prev = arr
        self.write(f"{self.opponent.name} imagines the next {len(boards)} boards (new stones in brackets):")
        self.write(side_by_side(drawn, [f"+{h + 1}" for h in range(len(boards))]))

    # --------------------------------------------------------------------- moves
    def _replay(self, moves) -> None:
        *_, self.board = replay(Board(self.size, komi=self.komi), moves)

    def undo(self) -> bool:
        hist = list(self.board.history)
        mine = [i for i, (c, _) in enumerate(hist) if c == self.human]
        if not mine:
            self.write("nothing to undo: you have not moved yet")
            return False
        self._replay(hist[: mine[-1]])
        self.write(f"took back your move {to_gtp(hist[mine[-1]][1], self.size)}"
                   + (" and the reply" if mine[-1] < len(hist) - 1 else ""))
        return True

    def human_turn(self) -> bool:
        """Read until a move is made (True) or the person resigns (False)."""
        colour = self.board.to_play
        while True:
            try:
                text = self.read_line(f"{_NAME[colour]} ({_STONE[colour]}) to play> ").strip()
            except EOFError:
                text = "resign"
                self.write("end of input: resigning")
            word = text.lower()
            if not word:
                self.write(f"type a move; {HELP}")
            elif word in ("help", "?"):
                self.write(HELP)
            elif word == "resign":
                self.result = f"{'W' if colour == BLACK else 'B'}+R"
                return False
            elif word == "undo":
                if self.undo():
                    self.show()
            elif word == "hint":
                mv = self.hint.genmove(self.board.copy(), colour)
                self.write(f"hint ({self.hint.name}): " + ("resign" if mv == RESIGN else to_gtp(mv, self.size)))
            elif word in ("imagine", "show"):
                self.imagine()
            else:
                try:
                    point = PASS if word == "pass" else from_gtp(word, self.size)
                except ValueError:
                    self.write(f"not a move: {text!r}: a vertex is a column A-{GTP_COLUMNS[self.size - 1]} (no I) and a row "
                               f"1-{self.size}, e.g. D4; or type help")
                    continue
                try:
                    self.board.play(point, colour)
                except IllegalMove as e:
                    self.write(f"illegal move {word.upper()}: {e}")
                    continue
                return True

    def engine_turn(self) -> bool:
        colour = self.board.to_play
        mv = self.opponent.genmove(self.board.copy(), colour)
        if mv == RESIGN:
            self.write(f"{self.opponent.name} resigns")
            self.result = f"{'W' if colour == BLACK else 'B'}+R"
            return False
        try:
            self.board.play(mv, colour)
        except IllegalMove as e:
            self.write(f"{self.opponent.name} played an illegal move {to_gtp(mv, self.size)} ({e}) and forfeits")
            self.result = f"{'W' if colour == BLACK else 'B'}+F"
            return False
        fallback = " (it read no legal move from its samples: its reader's best legal move)" \
            if self.opponent.last_fallback else ""
        self.write(f"{self.opponent.name} plays {to_gtp(mv, self.size)}{fallback}")
        return True

    def run(self) -> GameRecord:
        self.write(f"You are {_NAME[self.human]} ({_STONE[self.human]}) against {self.opponent.name}; "
                   f"komi {self.komi:g}. {HELP}")
        self.opponent.reset()
        self.show()
        while len(self.board.history) < self.max_moves:
            go_on = self.human_turn() if self.board.to_play == self.human else self.engine_turn()
            if not go_on:
                break
            self.show()
            if self.board.passes >= 2:
                break
        if not self.result:
            dead = self.scorer.dead_stones(self.board) if self.scorer is not None else []
            score = self.board.score(dead)
            self.result = score.result()
            self.write(f"final score: Black {score.black:g}, White {score.white:g} + komi {score.komi:g}"
                       + (f" ({len(dead)} dead stones removed)" if dead else ""))
        self.write(f"result: {self.result}")
        names = {self.human: "human", 3 - self.human: self.opponent.name}
        return GameRecord(size=self.size, komi=self.komi, moves=list(self.board.history), result=self.result,
                          black=names[BLACK], white=names[WHITE], rules="chinese",
                          source=f"play:{self.opponent.name}")


def read_line_from(stream=sys.stdin, echo=sys.stdout) -> Callable[[str], str]:
    """``input`` that also works when stdin is a pipe (prompt written and flushed)."""
    def read(prompt: str) -> str:
        echo.write(prompt)
        echo.flush()
        line = stream.readline()
        if not line:
            raise EOFError
        return line

    return read
