"""How sharply a ``code_pointer`` table points at the move, counted on some training games and read on others.

The table ``A`` (``models.code_pointer.code_slot_table``) is counted from frames and codes alone; here the moves
are used, for this analysis only, to say where each move lies in the frame's slots: a point's slot is the one that
changes most often when that point is played in the counting games (its own cell for a token per intersection; the
4 x 4 grid's patch). Read on the steps of the other games, for the shares (``min_rate = 0``) and the thresholded
table (``--min-rate``): the share of a step's row on the move's slot, how many steps' codes have a non-empty row,
and of the rows that name one slot, how often it is the move's; and whether a first code names a point at all
(the share of its steps at its most frequent point) and the tokenizer shows each move (the move's slot changes).

    python scripts/pointer_table.py RUN TOKENS [--fit 0-599] [--read 600-799] [--min-rate 0.9]
"""

import argparse
import json

import numpy as np

from videoworld.data.sequences import Vocab
from videoworld.data.tokens import TokenStore
from videoworld.models.checkpoint import load_model
from videoworld.models.code_pointer import code_slot_table
from videoworld.robot.imagine import parse_episodes


def games_in(store: TokenStore, span: str) -> list:
    """The token-store games ``A-B`` (inclusive; a bad or out-of-range span is a clear error)."""
    return [store.game(g) for g in parse_episodes(span, len(store))]


def played_steps(games, vocab: Vocab, slot_of: np.ndarray):
    """The steps that play a point with a slot: ``(frames, t, first code's token, move)`` (passes left out)."""
    for g in games:
        frames, codes, moves = np.asarray(g["frame_tokens"]), np.asarray(g["codes"]), np.asarray(g["moves"])
        for t, (c, m) in enumerate(zip(vocab.codes_to_tokens(codes[:, 0]), moves)):
            if 0 <= m < len(slot_of) and slot_of[m] >= 0:
                yield frames, t, int(c), int(m)


def move_slots(games, slots: int, points: int) -> np.ndarray:
    """Each point's slot ``(points,)``: the slot that changes most often over the steps that play it (-1: never)."""
    count = np.zeros((points, slots))
    for g in games:
        frames, moves = np.asarray(g["frame_tokens"]), np.asarray(g["moves"])
        changed = frames[1 : len(moves) + 1] != frames[: len(moves)]
        on = (moves >= 0) & (moves < points)  # the pass (points) changes nothing
        np.add.at(count, moves[on], changed[on])
    return np.where(count.sum(1) > 0, count.argmax(1), -1)


def read(table: np.ndarray, games, vocab: Vocab, slot_of: np.ndarray) -> dict:
    """The table's rows at the read games' steps, scored against the move's slot."""
    lo = vocab.code_range[0]
    mass, nonempty, single, single_right = [], 0, 0, 0
    for _, _, c, m in played_steps(games, vocab, slot_of):
        row = table[c - lo]
        mass.append(row[slot_of[m]])
        nonempty += row.sum() > 0
        if (row > 0).sum() == 1:
            single += 1
            single_right += row.argmax() == slot_of[m]
    n = max(len(mass), 1)
    return {"steps": len(mass), "mass_on_move_slot": round(float(np.sum(mass)) / n, 4),
            "nonempty_rows": round(nonempty / n, 4), "one_slot_rows": round(single / n, 4),
            "one_slot_is_move": round(single_right / max(single, 1), 4)}


def code_points(games, vocab: Vocab, slot_of: np.ndarray) -> dict:
    """Whether a first code names a point: over the read games' steps, the share of a code's steps (codes of >= 3
    steps) at its most frequent point, and how often the move's slot changes at all (the tokenizer shows the stone)."""
    by_code, changed, n = {}, 0, 0
    for frames, t, c, m in played_steps(games, vocab, slot_of):
        by_code.setdefault(c, []).append(m)
        changed += frames[t + 1, slot_of[m]] != frames[t, slot_of[m]]
        n += 1
    steps = [v for v in by_code.values() if len(v) >= 3]
    top = sum(np.bincount(v).max() for v in steps) / max(sum(len(v) for v in steps), 1)
    return {"codes": len(steps), "steps_at_codes_top_point": round(float(top), 4),
            "move_slot_changes": round(changed / max(n, 1), 4)}


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("run", help="a transformer run (its vocabulary and pointer size)")
    ap.add_argument("tokens", help="the training token folder")
    ap.add_argument("--fit", default="0-599", help="games the table and the moves' slots are counted on")
    ap.add_argument("--read", default="600-799", help="games whose steps read the table")
    ap.add_argument("--min-rate", type=float, default=0.9)
    args = ap.parse_args()
    model, meta = load_model(args.run, kind="transformer")
    vocab = Vocab.from_dict(json.loads(meta["vocab"]))
    slots = model.cfg.code_pointer
    store = TokenStore(args.tokens)
    fit, held = games_in(store, args.fit), games_in(store, args.read)
    slot_of = move_slots(fit, slots, np.asarray(fit[0]["boards"]).shape[1])
    out = {"fit": args.fit, "read": args.read, "slots": slots}
    for name, rate in (("shares", 0.0), (f"min_rate={args.min_rate}", args.min_rate)):
        out[name] = read(code_slot_table(fit, vocab, slots, rate), held, vocab, slot_of)
    out["code_points"] = code_points(held, vocab, slot_of)
    print(json.dumps(out))


if __name__ == "__main__":
    main()
