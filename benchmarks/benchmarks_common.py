"""Inputs shared by the benchmark scripts (random mid-game boards from random legal games)."""

import random

import numpy as np

from videoworld.go.board import Board


def random_boards(n: int, size: int = 9, seed: int = 0, max_moves: int = 80) -> np.ndarray:
    rng = random.Random(seed)
    out = []
    while len(out) < n:
        b = Board(size)
        for _ in range(rng.randrange(5, max_moves)):
            legal = [p for p in b.legal_moves() if not b.is_eye(p, b.to_play)]
            if not legal:
                break
            b.play(rng.choice(legal))
        out.append(b.array())
    return np.stack(out)
