"""Robot tokens and windows: action bins, the tokenize pass over a CALVIN split, layouts H steps apart."""

from dataclasses import replace

import numpy as np
import pytest
import torch

from videoworld.data.calvin import write_split
from videoworld.data.robot_sequences import RobotSequenceDataset, collate_robot, robot_vocab, step_actions
from videoworld.data.robot_tokens import ActionBins, RobotTokens, preprocess, tokenize_split
from videoworld.models.ldm import PRESETS as LDM_PRESETS
from videoworld.models.ldm import LatentDynamicsModel
from videoworld.models.tokenizer import PRESETS as TOK_PRESETS
from videoworld.models.tokenizer import FrameTokenizer

H = 3


def test_action_bins_round_trip():
    bins = ActionBins(21)
    centres = bins.decode(np.arange(21))
    np.testing.assert_array_equal(bins.encode(centres), np.arange(21))  # centres are fixed points
    a = np.random.default_rng(0).uniform(-1.5, 1.5, (100, 7))
    err = np.abs(bins.decode(bins.encode(a)) - np.clip(a, -1, 1))
    assert err.max() <= 1 / 20 + 1e-6  # half a bin width (2 / 20 / 2)
    assert centres[0] == -1 and centres[-1] == 1 and centres[10] == 0


def _episode(rng, T, task):
    frames = rng.integers(0, 255, (T + 1, 16, 16, 3), dtype=np.uint8)
    return {"task": task, "instruction": f"do {task}", "frames": frames,
            "actions": rng.uniform(-1, 1, (T, 7)).astype(np.float32),
            "robot_obs": np.zeros((T + 1, 15), np.float32), "scene_obs": np.zeros((T + 1, 24), np.float32)}


@pytest.fixture(scope="module")
def tokens(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("robot_tokens")
    rng = np.random.default_rng(0)
    eps = [_episode(rng, 7, "open_drawer"), _episode(rng, 5, "turn_on_light"), _episode(rng, 6, "open_drawer")]
    write_split(tmp / "split", eps, labelled=1, embed=lambda texts: np.eye(len(texts), 8))
    torch.manual_seed(0)
    tok = FrameTokenizer(TOK_PRESETS["tiny"]).eval()
    ldm = LatentDynamicsModel(replace(LDM_PRESETS["tiny"], horizon=H)).eval()
    meta = tokenize_split(tok, ldm, tmp / "split", tmp / "tokens", {"tokenizer": "t", "ldm": "l"}, batch=4,
                          progress=False)
    return tmp, eps, tok, ldm, meta


def test_tokenize_split(tokens):
    tmp, eps, tok, ldm, meta = tokens
    assert meta["episodes"] == 3 and meta["steps"] == 7 + 5 + 6 and meta["tokenized_now"] == 3
    t = RobotTokens(tmp / "tokens")
    assert t.frame_tokens.shape == (18, 16) and t.codes.shape == (18, H) and t.actions.shape == (18, 7)
    assert t.ep_ids.tolist() == [[0, 6], [7, 11], [12, 17]] and t.labelled.tolist() == [0]
    assert t.step_task.tolist() == [0] * 7 + [1] * 5 + [0] * 6 and t.step_emb.tolist() == [0] * 7 + [1] * 5 + [2] * 6
    np.testing.assert_array_equal(t.actions[7:12], eps[1]["actions"])
    with torch.no_grad():  # episode 1, step 3 of 0..4: the clip is frames 3, 4, 4, 4 (replicate padding)
        x = preprocess(eps[1]["frames"][:5], 32)
        np.testing.assert_array_equal(t.frame_tokens[7:12], tok.encode(x)[1].numpy())
        clip = x[torch.tensor([3, 4, 4, 4])][None]
        np.testing.assert_array_equal(t.codes[10], ldm.encode(clip)[0].numpy())
    again = tokenize_split(tok, ldm, tmp / "split", tmp / "tokens", {"tokenizer": "t", "ldm": "l"}, progress=False)
    assert again["tokenized_now"] == 0  # finished: nothing redone
    with pytest.raises(ValueError, match="other inputs"):
        tokenize_split(tok, ldm, tmp / "split", tmp / "tokens", {"tokenizer": "other", "ldm": "l"}, progress=False)
    with pytest.raises(FileNotFoundError, match="robot tokenize"):
        RobotTokens(tmp / "split")


def test_windows_are_h_steps_apart_in_every_layout(tokens):
    tmp, eps, *_ = tokens
    t = RobotTokens(tmp / "tokens")
    bins = ActionBins()
    for layout in ("videoworld", "video", "actions"):
        vocab = robot_vocab(t, layout, range(3), bins)
        ds = RobotSequenceDataset(t, layout, vocab, context=2, bins=bins)
        assert len(ds) == 18
        it = ds[1]  # episode 0 (rows 0..6), t = 1: frames at rows 1, 4, 6 (clipped at the end)
        toks = np.concatenate([it["tokens"].numpy(), it["targets"].numpy()[-1:]])
        assert len(toks) == ds.max_len
        frames = [vocab.tokens_to_frames(toks[i + 1 : i + 17]) for i in np.flatnonzero(toks == vocab.special("<im>"))]
        for f, row in zip(frames, (1, 4, 6)):
            np.testing.assert_array_equal(f, t.frame_tokens[row])
        assert it["cond"].tolist() == np.eye(3, 8)[0].tolist()
        acts = np.flatnonzero(toks == vocab.special("<act>"))
        if layout == "video":
            assert len(acts) == 0 and set(it["kind"].tolist()) <= {0, 2}
        elif layout == "videoworld":
            np.testing.assert_array_equal(vocab.tokens_to_codes(toks[acts[1] + 1 : acts[1] + 1 + H]), t.codes[4])
        else:
            second = vocab.tokens_to_codes(toks[acts[1] + 1 : acts[1] + 1 + 7 * H]).reshape(H, 7)
            np.testing.assert_array_equal(second, bins.encode(step_actions(t, 4, 6, H)))
        batch = collate_robot([ds[0], ds[17]], vocab.special("<pad>"))
        assert batch["cond"].shape == (2, 8) and batch["tokens"].shape[0] == 2


def test_step_actions_past_the_end_hold_still(tokens):
    tmp, eps, *_ = tokens
    t = RobotTokens(tmp / "tokens")
    a = step_actions(t, 5, 6, 4)  # rows 5, 6 real; then nothing moves, the gripper keeps its last command
    np.testing.assert_array_equal(a[:2], eps[0]["actions"][5:7])
    assert (a[2:, :6] == 0).all() and (a[2:, 6] == eps[0]["actions"][6][6]).all()
