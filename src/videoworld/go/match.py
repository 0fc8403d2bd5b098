"""Play one game between two players and score it.

Scoring: the game ends with two passes, a resignation or the move cap. Area scoring (Tromp-Taylor)
after removing the stones that a scoring engine lists as dead (``final_status_list dead``); without a
scoring engine, the board is scored as it stands. A player that returns an illegal move loses.
"""

from __future__ import annotations

import random

from .board import BLACK, WHITE, Board, IllegalMove
from .coords import to_gtp
from .players import RESIGN, EnginePlayer, Player, RandomPlayer
from .records import GameRecord


def score_board(board: Board, scorer: EnginePlayer | None = None) -> tuple[str, list[int]]:
    dead = scorer.dead_stones(board) if scorer is not None else []
    return board.score(dead).result(), dead


def play_game(black: Player, white: Player, size: int = 9, komi: float = 7.5, max_moves: int = 160,
              scorer: EnginePlayer | None = None, opening_moves: int = 0, seed: int | None = None,
              superko: bool = False) -> GameRecord:
    """Play a game; ``opening_moves`` random legal moves first (for diversity) if asked."""
    board = Board(size, komi=komi, superko=superko)
    players = {BLACK: black, WHITE: white}
    for p in players.values():
        p.reset()
    rng = random.Random(seed)
    opener = RandomPlayer(rng.randrange(2**31))
    result, note = "", ""
    while len(board.history) < max_moves:
        colour = board.to_play
        mover = opener if len(board.history) < opening_moves else players[colour]
        move = mover.genmove(board, colour)
        if move == RESIGN:
            result = f"{'W' if colour == BLACK else 'B'}+R"
            break
        try:
            board.play(move, colour)
        except IllegalMove as e:
            result = f"{'W' if colour == BLACK else 'B'}+F"
            note = f"{mover.name} played illegal {to_gtp(move, size)} ({e})"
            break
        if board.passes >= 2:
            break
    if not result:
        result, _ = score_board(board, scorer)
    rec = GameRecord(size=size, komi=komi, moves=list(board.history), result=result,
                     black=black.name, white=white.name, rules="chinese", source=f"{black.name}|{white.name}")
    if note:
        rec.name = note
    return rec

