"""scripts/pointer_table.py: each point's slot and the table's reading, on hand-made 2 x 2-slot games."""

import importlib.util
from pathlib import Path

import numpy as np

from videoworld.data.sequences import Vocab
from videoworld.models.code_pointer import code_slot_table

SCRIPT = Path(__file__).resolve().parents[2] / "scripts" / "pointer_table.py"


def _script():
    spec = importlib.util.spec_from_file_location("pointer_table", SCRIPT)
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


def _game(steps):
    """``steps``: (point, first code, slots that change); 4 points, 4 slots, a pass is point 4."""
    frames = [np.zeros(4, np.int64)]
    for _, _, changed in steps:
        f = frames[-1].copy()
        f[list(changed)] += 1
        frames.append(f)
    return {"frame_tokens": np.stack(frames), "codes": np.array([[c, 0] for _, c, _ in steps]),
            "moves": np.array([p for p, _, _ in steps]), "boards": np.zeros((len(frames), 4), np.int8)}


def test_move_slots_and_reading():
    pt = _script()
    # point 0 changes slot 0 always, slot 1 once; point 2 changes slot 3; code 7 plays point 0, code 9 point 2
    fit = [_game([(0, 7, {0, 1}), (0, 7, {0}), (0, 7, {0}), (2, 9, {3}), (4, 5, set())])]
    slot_of = pt.move_slots(fit, 4, 4)
    np.testing.assert_array_equal(slot_of, [0, -1, 3, -1])  # unplayed points have no slot; the pass changes none
    vocab = Vocab.build(16, 16, codes=np.array([5, 7, 9]))
    held = [_game([(0, 7, {0}), (2, 9, {3}), (2, 7, {3}), (4, 5, set())])]
    shares = pt.read(code_slot_table(fit, vocab, 4), held, vocab, slot_of)
    # code 7's shares: slot 0 3/4, slot 1 1/4; code 9's: slot 3 1; the third step (code 7 at point 2) gets 0
    assert shares["steps"] == 3 and abs(shares["mass_on_move_slot"] - (0.75 + 1 + 0) / 3) < 1e-4
    assert shares["nonempty_rows"] == 1.0 and abs(shares["one_slot_rows"] - 1 / 3) < 1e-4
    sharp = pt.read(code_slot_table(fit, vocab, 4, 0.9), held, vocab, slot_of)
    # thresholded: code 7 -> slot 0 alone, code 9 -> slot 3 alone; two of the three rows name the move's slot
    assert abs(sharp["mass_on_move_slot"] - 2 / 3) < 1e-4 and sharp["one_slot_rows"] == 1.0
    assert abs(sharp["one_slot_is_move"] - 2 / 3) < 1e-4


def test_code_points():
    pt = _script()
    vocab = Vocab.build(16, 16, codes=np.array([5, 7, 9]))
    slot_of = np.array([0, 1, 3, -1])
    # code 7: points 0, 0, 1 (2 of 3 at its top point); code 9 has fewer than 3 steps; point 1's slot never changes
    held = [_game([(0, 7, {0}), (0, 7, {0}), (1, 7, {2}), (2, 9, {3}), (4, 5, set())])]
    out = pt.code_points(held, vocab, slot_of)
    assert out["codes"] == 1 and abs(out["steps_at_codes_top_point"] - 2 / 3) < 1e-4
    assert out["move_slot_changes"] == 0.75  # 3 of the 4 moves change their point's slot
