"""kill -9 at random points of long commands, then the same command again: nothing partial is read as
valid, finished work is kept, and the final outputs equal an uninterrupted run's."""

import fnmatch
import json
import os
import random
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest
import torch

from videoworld.data.store import GameStore, write_shard

CLI = [sys.executable, "-m", "videoworld.cli"]


def _timed(argv) -> float:
    t0 = time.time()
    subprocess.run(argv, check=True, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    return time.time() - t0


def _kill_then_finish(argv, duration: float, kills: int, seed: int, out: Path | None = None,
                      finished: tuple[str, int] | None = None) -> int:
    """Start ``argv`` ``kills`` times, SIGKILL its whole process group (engines included) at a random point of a
    run's ``duration``, then run it to the end. Returns how many starts were killed.

    A rerun that resumes is shorter than the timed clean run, so a time point alone can land after the end.
    With ``finished=(pattern, total)`` a start is also killed as soon as it has finished a random number
    (1..total-1) of the ``total`` output files matching ``pattern`` under ``out``: a kill between finished units
    and mid-unit, whatever this machine's speed."""
    rng, killed = random.Random(seed), 0
    for _ in range(kills):
        deadline = time.time() + rng.uniform(0.3, 0.9) * duration
        target = rng.randint(1, finished[1] - 1) if finished else None
        p = subprocess.Popen(argv, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, start_new_session=True)
        while p.poll() is None and time.time() < deadline and not (target and _count(out, finished[0]) >= target):
            time.sleep(0.02)
        if p.poll() is None:
            os.killpg(p.pid, signal.SIGKILL)
            p.wait()
            killed += 1
    subprocess.run(argv, check=True, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    return killed


def _count(folder: Path, pattern: str) -> int:
    """Finished outputs: files matching ``pattern`` outside temporaries (a leading dot, files or folders). The
    run renames and removes its temporaries meanwhile: ``os.walk`` skips a folder that is gone."""
    n = 0
    for _, dirs, files in os.walk(folder):
        dirs[:] = [d for d in dirs if not d.startswith(".")]
        n += sum(1 for f in fnmatch.filter(files, pattern) if not f.startswith("."))
    return n


def _files(folder: Path, pattern: str) -> dict:
    return {p.relative_to(folder).as_posix(): p.read_bytes() for p in sorted(folder.rglob(pattern))}


def _no_temporaries(folder: Path):
    left = [p for p in folder.rglob("*") if p.name.startswith(".") or p.name.endswith(".tmp")]
    assert not left, left


@pytest.mark.slow
@pytest.mark.engines
def test_kill_generate(gnugo, tmp_path):
    def argv(out):
        return CLI + ["gobench", "generate", "--engine", "gnugo:1", "--vs", "random", "--games", "8", "--chunk", "1",
                      "--max-moves", "40", "--scorer", "none", "--seed", "3", "--workers", "2", "--out", str(out)]

    t = _timed(argv(tmp_path / "ref"))
    assert _kill_then_finish(argv(tmp_path / "run"), t, kills=3, seed=1, out=tmp_path / "run",
                             finished=("*.games.npz", 8)) >= 1
    assert _files(tmp_path / "run", "*.games.npz") == _files(tmp_path / "ref", "*.games.npz")  # byte-identical
    # (a temporary file a killed writer left is never read: shards may be written by several `--shard` jobs at
    # once, so generate does not sweep others' temporaries)


@pytest.mark.slow
def test_kill_batched_katanet_selfplay(katanet_model, tmp_path):
    """Batched self-play killed mid-run: the rerun plays only the missing chunks, the store equals a clean run's."""
    def argv(out):
        return CLI + ["gobench", "generate", "--engine", "katanet:@temperature=1@temperature_moves=6", "--games", "6",
                      "--chunk", "2", "--max-moves", "16", "--seed", "5", "--workers", "2", "--out", str(out)]

    t = _timed(argv(tmp_path / "ref"))
    assert _kill_then_finish(argv(tmp_path / "run"), t, kills=2, seed=2, out=tmp_path / "run",
                             finished=("*.games.npz", 3)) >= 1
    assert _files(tmp_path / "run", "*.games.npz") == _files(tmp_path / "ref", "*.games.npz")


def test_kill_tokenize(tmp_path):
    from tests_support import random_store

    from videoworld.models.checkpoint import save_model_file
    from videoworld.models.tokenizer import FrameTokenizer, TokenizerConfig

    random_store(tmp_path / "one", games=8, max_moves=40)
    store = GameStore(tmp_path / "one")
    for i in range(8):  # one game per shard: a part per game, so kills land between parts
        write_shard(tmp_path / "games" / f"s{i}", [store[i]])
    torch.manual_seed(0)
    cfg = TokenizerConfig(image_size=32, grid=4, width=16, channel_mult=(1, 2, 4, 4))
    save_model_file(tmp_path / "tok.safetensors", "tokenizer", cfg, FrameTokenizer(cfg).state_dict())

    def argv(out):
        return CLI + ["tokenize", "--tokenizer", str(tmp_path / "tok.safetensors"), "--data", str(tmp_path / "games"),
                      "--out", str(out), "--batch-size", "8", "--no-progress"]

    t = _timed(argv(tmp_path / "ref"))
    assert _kill_then_finish(argv(tmp_path / "run"), t, kills=3, seed=2, out=tmp_path / "run",
                             finished=("done", 8)) >= 1
    assert _files(tmp_path / "run", "*.npy") == _files(tmp_path / "ref", "*.npy")
    _no_temporaries(tmp_path / "run")


@pytest.mark.slow
def test_kill_train(tiny_store, tmp_path):
    from videoworld.models.checkpoint import load_model

    def argv(out):
        return CLI + ["train", "tokenizer", "--data", str(tiny_store), "--steps", "16", "--batch-size", "4",
                      "--ckpt-every", "2", "--eval-every", "0", "--workers", "0", "--no-progress", "--resume",
                      "--out", str(out)]

    t = _timed(argv(tmp_path / "ref"))
    assert _kill_then_finish(argv(tmp_path / "run"), t, kills=3, seed=3) >= 1
    a, b = load_model(tmp_path / "ref")[0].state_dict(), load_model(tmp_path / "run")[0].state_dict()
    assert all(torch.equal(a[k], b[k]) for k in a)  # resumed from the last complete checkpoint, exactly
    rows = (tmp_path / "run" / "train.csv").read_text().splitlines()[1:]
    steps = [int(r.split(",")[0]) for r in rows]
    assert steps == sorted(set(steps))  # no step logged twice after the resumes
    _no_temporaries(tmp_path / "run" / "checkpoints")


@pytest.mark.slow
@pytest.mark.engines
def test_kill_tournament(gnugo, tmp_path):
    def argv(out):
        return CLI + ["tournament", "--players", "random,gnugo:1", "--games-per-pair", "8", "--max-moves", "40",
                      "--scorer", "none", "--workers", "2", "--anchor", "gnugo:1=2000", "--no-progress", "--out", str(out)]

    t = _timed(argv(tmp_path / "ref"))
    assert _kill_then_finish(argv(tmp_path / "run"), t, kills=2, seed=4, out=tmp_path / "run",
                             finished=("*.sgf", 8)) >= 1

    def results(folder):
        rows = [json.loads(x) for x in (folder / "results.jsonl").read_text().splitlines()]
        return sorted((r["game"], r["black"], r["white"], r["winner"], r["result"], r["moves"]) for r in rows)

    assert results(tmp_path / "run") == results(tmp_path / "ref") and len(results(tmp_path / "ref")) == 8
    assert _files(tmp_path / "run", "*.sgf") == _files(tmp_path / "ref", "*.sgf")
    _no_temporaries(tmp_path / "run")


def test_truncated_token_part_and_checkpoint_are_clear_errors(tmp_path):
    from videoworld.data.tokens import TOKENS_VERSION, TokenStore
    from videoworld.models.checkpoint import CheckpointError, load_model

    part = tmp_path / "tokens" / "p0"
    part.mkdir(parents=True)
    (tmp_path / "tokens" / "tokens.json").write_text(json.dumps({"version": TOKENS_VERSION, "horizon": 0}))
    for k in ("frame_tokens", "codes", "context_codes", "boards", "moves", "colours", "state_offsets"):
        np.save(part / f"{k}.npy", np.zeros((4, 2), np.int32))
    (part / "done").write_text("ok\n")
    (part / "boards.npy").write_bytes((part / "boards.npy").read_bytes()[:40])  # truncated after the fact
    with pytest.raises(ValueError, match="p0: corrupt or incomplete token part"):
        TokenStore(tmp_path / "tokens")
    bad = tmp_path / "model.safetensors"
    bad.write_bytes(b"\x10\x00\x00\x00\x00\x00\x00\x00{not json")
    with pytest.raises(CheckpointError, match="model.safetensors"):
        load_model(bad)


def test_torn_results_line_and_stale_temporaries_are_cleaned(tmp_path):
    from videoworld.go.tournament import read_results
    from videoworld.io import drop_torn_tail, remove_stale_temporaries
    from videoworld.train.checkpoint import remove_partial_checkpoints

    p = tmp_path / "results.jsonl"
    p.write_text('{"black": "a", "white": "b", "winner": "B"}\n{"black": "a", "wh')
    assert len(read_results(p)) == 1  # the torn line is not a result
    assert drop_torn_tail(p) > 0 and drop_torn_tail(p) == 0
    with open(p, "a") as f:
        f.write('{"black": "b", "white": "a", "winner": "W"}\n')
    assert [r["black"] for r in read_results(p)] == ["a", "b"]  # the next append starts on its own line
    (tmp_path / "run" / "checkpoints" / ".step_00000004.123.tmp").mkdir(parents=True)
    (tmp_path / "run" / "checkpoints" / "step_00000002").mkdir()
    assert [x.name for x in remove_partial_checkpoints(tmp_path / "run")] == [".step_00000004.123.tmp"]
    assert [x.name for x in (tmp_path / "run" / "checkpoints").iterdir()] == ["step_00000002"]
    (tmp_path / "g").mkdir()
    (tmp_path / "g" / ".0001.sgf.abc.tmp").write_text("partial")
    (tmp_path / "g" / "0000.sgf").write_text("(;)")
    remove_stale_temporaries(tmp_path / "g")
    assert [x.name for x in (tmp_path / "g").iterdir()] == ["0000.sgf"]
