"""A tiny transformer trained a few hundred steps generates Go-like next boards.

Measured on the project's 2-core CPU (see RESULTS.md, "What a few hundred steps learn"): the `state`
layout on 5x5 random games, context 3, lr 3e-3, batch 16, places exactly one new stone in 86%, 86% and
81% of 64 samples after 1,000 steps (training seeds 0, 1, 2; 90 s each), 72% after 800, where the
untrained model does so in 1.6% and a pure copy of the board in 0%. The new stone sits on the point of
the move token the model sampled in 52 of 53 such samples. Before the cell tokens said which point they
are (one token per point and value), the same run gave 53% at 1,000 steps and 45% at 300: the model
copied the board but could not tell which cell its move token named. The threshold (60%) sits well
under the measured rate (P(< 39 of 64 | p = 0.81) < 0.1%); the run is seeded. That run (about 3 min on
2 AVX2 cores) is in the slow tier (``make test-all``); ``make test`` trains 200 steps (35 s on 2 AVX2
cores, AMD EPYC: 37.5% of 64 samples, 47% after 300) and asks for 20% (P(< 13 of 64 | p = 0.375) < 0.5%).
"""

import pytest

import numpy as np
import torch

from videoworld.data.sequences import state_vocab
from videoworld.data.store import write_shard
from videoworld.data.tokens import TokenStore, tokenize
from videoworld.go.match import play_game
from videoworld.go.players import RandomPlayer
from videoworld.models.tokenizer import FrameTokenizer, TokenizerConfig
from videoworld.train.recipes import get_recipe, run


def _trained_state_model(tmp_path, steps: int) -> dict:
    recs = [play_game(RandomPlayer(2 * k), RandomPlayer(2 * k + 1), size=5, max_moves=37, seed=k) for k in range(60)]
    write_shard(tmp_path / "games" / "g", recs)
    torch.manual_seed(0)
    tok = FrameTokenizer(TokenizerConfig(image_size=16, grid=4, width=8, channel_mult=(1, 2)))
    tokenize(tok, None, tmp_path / "games", tmp_path / "tokens", progress=False)  # the state layout reads boards
    r = get_recipe("transformer", "tiny", data={"layout": "state", "context": 3}, steps=steps, batch_size=16,
                   lr=3e-3, eval_every=steps // 4, bf16=False)  # the rates were measured in float32
    summary = run("transformer", r, tmp_path / "tokens", tmp_path / "run", progress=False)
    evals = [line.split(",") for line in (tmp_path / "run" / "eval.csv").read_text().splitlines()[1:]]
    assert float(evals[-1][1]) < float(evals[0][1])  # validation loss falls
    assert summary["val_frame_loss"] < 0.3  # the board is copied (uniform over a cell's 3 values: 1.10)
    return summary


def _untrained_one_new_stone(tmp_path) -> float:
    """The same positions from an untrained model of the same shape rarely give one new stone."""
    from dataclasses import replace

    from videoworld.agent.generator import Generator
    from videoworld.eval.generation import next_step_stats, spaced_positions
    from videoworld.models.transformer import Transformer

    store = TokenStore(tmp_path / "tokens")
    cfg = get_recipe("transformer", "tiny").model
    torch.manual_seed(1)
    vocab = state_vocab(25)
    blank = Transformer(replace(cfg, vocab_size=vocab.size, block_size=512))
    gen = Generator(blank, vocab, "state", 3, store.meta)
    games = sorted({int(g) for g in np.linspace(0, len(store) - 1, 6).round()})
    return next_step_stats(gen, store, spaced_positions(store, games, 64))["one_new_stone"]


def test_tiny_state_model_learns_to_place_one_new_stone(tmp_path):
    summary = _trained_state_model(tmp_path, 200)
    assert summary["samples"] == 64 and summary["one_new_stone"] >= 0.2
    assert _untrained_one_new_stone(tmp_path) < summary["one_new_stone"] - 0.15


@pytest.mark.slow
def test_tiny_state_model_places_one_new_stone_in_most_samples(tmp_path):
    summary = _trained_state_model(tmp_path, 1000)
    assert summary["samples"] == 64 and summary["one_new_stone"] >= 0.6  # most samples
    assert _untrained_one_new_stone(tmp_path) < summary["one_new_stone"] - 0.4
