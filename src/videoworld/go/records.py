"""Game records: one dataclass for every source (SGF, the authors' JSON, engine self-play)."""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from ..errors import BadValue
from .board import BLACK, PASS, WHITE, Board, IllegalMove, replay
from .coords import colour_to_str, to_gtp


class RecordError(BadValue):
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
        try:
            return np.stack([b.array() for b in replay(self.initial_board(superko), self.moves)])
        except IllegalMove as e:
            colour, point = self.moves[e.index]
            raise RecordError(self.name or "<game>", f"illegal move {colour_to_str(colour)} "
                              f"{to_gtp(point, self.size)}: {e}", move=e.index + 1) from None

    def branch_states(self, alternatives, superko: bool = False) -> np.ndarray:
        """``[T, N, N]``: the board after ``alternatives[t]`` (flat point, ``N*N`` or PASS = pass) is played
        instead of move ``t`` (captures applied), e.g. the oracle's best moves of ``gobench annotate``."""
        n2 = self.size * self.size
        out = np.empty((len(self.moves), self.size, self.size), dtype=np.int8)
        for t, ((colour, _), board) in enumerate(zip(self.moves, replay(self.initial_board(superko), self.moves))):
            alt = int(alternatives[t])
            branch = board.copy()
            try:
                branch.play(PASS if alt in (n2, PASS) else alt, colour)
            except IllegalMove as e:
                raise RecordError(self.name or "<game>", f"alternative move {to_gtp(alt, self.size)} is illegal: {e}",
                                  move=t + 1) from None
            out[t] = branch.array()
        return out

    def board_at(self, t: int, superko: bool = False) -> Board:
        """The position before move ``t`` (0-based) with its history, ready to play."""
        *_, board = replay(self.initial_board(superko), self.moves[:t])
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
