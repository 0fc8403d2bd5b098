"""Game records: one dataclass for every source (SGF, the authors' JSON, engine self-play)."""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from .board import BLACK, PASS, WHITE, Board, IllegalMove
from .coords import colour_to_str, to_gtp


class RecordError(ValueError):
    """A game record that cannot be used: names the file, the move number (if any) and the reason."""

    def __init__(self, file: str, reason: str, move: int | None = None, line: int | None = None):
        self.file, self.reason, self.move, self.line = str(file), reason, move, line
        where = self.file
        if line is not None:
            where += f":{line}"
        if move is not None:
            where += f" (move {move})"
        super().__init__(f"{where}: {reason}")

    def as_dict(self) -> dict:
        d = {"file": self.file, "reason": self.reason}
        if self.move is not None:
            d["move"] = self.move
        if self.line is not None:
            d["line"] = self.line
        return d


@dataclass
class GameRecord:
    """A main line of a game. Moves are ``(colour, point)``; ``point`` is flat (row from top) or PASS."""

    size: int = 9
    komi: float = 7.5
    moves: list = field(default_factory=list)
    setup_black: list = field(default_factory=list)
    setup_white: list = field(default_factory=list)
    first: int = BLACK
    result: str = ""
    black: str = ""
    white: str = ""
    source: str = ""
    rules: str = "chinese"
    name: str = ""

    def initial_board(self, superko: bool = False) -> Board:
        board = Board(self.size, komi=self.komi, superko=superko, to_play=self.first)
        if self.setup_black or self.setup_white:
            board.setup(self.setup_black, self.setup_white)
        return board

    def replay(self, superko: bool = False) -> np.ndarray:
        """All board states ``[T + 1, N, N]`` int8; ``RecordError`` names the first illegal move."""
        board = self.initial_board(superko)
        states = np.empty((len(self.moves) + 1, self.size, self.size), dtype=np.int8)
        states[0] = board.array()
        for i, (colour, point) in enumerate(self.moves):
            try:
                board.play(point, colour)
            except IllegalMove as e:
                raise RecordError(
                    self.name or "<game>",
                    f"illegal move {colour_to_str(colour)} {to_gtp(point, self.size)}: {e}",
                    move=i + 1,
                ) from None
            states[i + 1] = board.array()
        return states

    def branch_states(self, alternatives, superko: bool = False) -> np.ndarray:
        """``[T, N, N]``: the board after ``alternatives[t]`` (flat point, ``N*N`` or PASS = pass) is played
        instead of move ``t`` (captures applied), e.g. the oracle's best moves of ``gobench annotate``."""
        board = self.initial_board(superko)
        n2 = self.size * self.size
        out = np.empty((len(self.moves), self.size, self.size), dtype=np.int8)
        for t, (colour, point) in enumerate(self.moves):
            alt = int(alternatives[t])
            branch = board.copy()
            try:
                branch.play(PASS if alt in (n2, PASS) else alt, colour)
            except IllegalMove as e:
                raise RecordError(self.name or "<game>", f"alternative move {to_gtp(alt, self.size)} is illegal: {e}",
                                  move=t + 1) from None
            out[t] = branch.array()
            board.play(point, colour)
        return out

    def board_at(self, t: int, superko: bool = False) -> Board:
        """The position before move ``t`` (0-based) with its history, ready to play."""
        board = self.initial_board(superko)
        for colour, point in self.moves[:t]:
            board.play(point, colour)
        board.to_play = self.moves[t][0] if t < len(self.moves) else board.to_play
        return board

    def key(self) -> tuple:
        """Identity of the game for de-duplication: size, setup and the move sequence."""
        return (self.size, tuple(self.setup_black), tuple(self.setup_white), tuple(self.moves))

    @property
    def winner(self) -> int | None:
        r = self.result.upper()
        return BLACK if r.startswith("B+") else WHITE if r.startswith("W+") else None


__all__ = ["GameRecord", "RecordError"]
