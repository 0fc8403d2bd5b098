"""Does the transformer generate Go? Sample the next step at held-out positions and read the board."""

from __future__ import annotations

import numpy as np
import torch

from ..data.sequences import board_colours, step_values, window_perspective
from ..go.board import Board
from ..go.reader import move_from_boards, new_stones


def board_at(boards: np.ndarray, t: int, to_play: int, size: int) -> Board:
    """A ``Board`` holding the stones of state ``t`` (ko history is not kept)."""
    arr = boards[t].reshape(size, size)
    b = Board(size)
    b.setup(black=np.flatnonzero(arr.ravel() == 1).tolist(), white=np.flatnonzero(arr.ravel() == 2).tolist())
    b.to_play = int(to_play)
    return b


def next_step_stats(gen, store, positions: list[tuple[int, int]], batch_size: int = 16, temperature: float = 1.0,
                    seed: int = 0) -> dict:
    """Share of samples that add exactly one stone, that a legal move explains, and that repeat the game's move."""
    g = torch.Generator(device=gen.device).manual_seed(seed)
    twin = store.swapped() if gen.vocab.draws_sides else None  # relative video windows
    one, legal, same, n = 0, 0, 0, 0
    for i in range(0, len(positions), batch_size):
        chunk = positions[i : i + batch_size]
        prompts, ctx, after, sides = [], [], [], []
        for game, t in chunk:
            arrays = store.game(game)
            colours = board_colours(arrays)  # the side to move at each board
            sides.append(window_perspective(colours, max(0, t + 1 - gen.context)) if twin is not None else 1)
            frames, codes = step_values(gen.layout, twin.game(game) if sides[-1] == 2 else arrays)
            prompts.append(gen.prompt(frames[: t + 1], codes[:t], colours[: t + 1]))
            after.append(colours[t + 1])
            ctx.append((arrays, t))
        size = int(round(np.sqrt(ctx[0][0]["boards"].shape[1])))
        out = gen.sample(prompts, size, temperature=temperature, generator=g, next_to_move=after, perspective=sides)
        for (arrays, t), after in zip(ctx, out["boards"]):
            before = board_at(arrays["boards"], t, arrays["colours"][t], size)
            one += new_stones(before.array(), after) == 1
            mv = move_from_boards(before, after)
            legal += mv is not None and mv >= 0
            played = int(arrays["moves"][t])
            same += mv is not None and mv == (played if played < size * size else -1)
            n += 1
    return {"one_new_stone": one / max(n, 1), "legal_move": legal / max(n, 1), "game_move": same / max(n, 1),
            "samples": n}


def spaced_positions(store, games, n: int) -> list[tuple[int, int]]:
    allpos = [(g, t) for g in games for t in range(store.num_moves(g))]
    idx = np.linspace(0, len(allpos) - 1, min(n, len(allpos))).round().astype(int)
    return [allpos[i] for i in idx]
