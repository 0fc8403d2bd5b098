"""Training throughput (samples/s) of the frame tokenizer and the LDM through the project's trainer
(frames rendered on the fly from a game store, logging, checkpoint at the end) against the same model
and optimizer stepping on one in-memory batch in a bare PyTorch loop (reference, the ceiling), in the
same run. The ratio is the share of the bare speed the full pipeline keeps.

The transformer (the ``cpu`` recipe, every layout's shapes): training tokens/s through the trainer and in
a bare loop, the bare loop's achieved FLOP/s (6 x parameters per token + causal attention), and the
ceiling: a plain matmul of the model's own shapes ``(batch x T, dim) @ (dim, ffn_hidden)`` timed in the
same run, float32 and, where the CPU has bfloat16 instructions (or on CUDA), bfloat16. The ratio is the
share of that ceiling a training step reaches (goal: >= 30%).

The move carrying the loss (``--loss-balance codes``, preset ``cpu-point-whole``, state layout): a training step
on a batch of windows, the tokens after the last target not run (as the trainer does) against the same step
over the whole windows (reference), same batch, same loss.

The loss over each slot's own ids (``slot_loss``, presets ``*-slots``): a training step of the ``videoworld`` layout's
windows (2 steps, 5 codes a step, the loss on the last step, the shapes of the 1,007-game runs: ~23,000 latent codes)
with the cells (``cpu-local-frames-pointer``: 81 cells of 9 codes) and with 4 x 4 frames by digit (``cpu-pointer``),
against the same step with the loss over the whole vocabulary (reference), same weights, same batch.

    python benchmarks/train.py [--presets tiny] [--steps 30] [--device cpu|cuda] [--models tokenizer,ldm,transformer]
"""

import argparse
import platform
import statistics
import tempfile
import time
from dataclasses import replace
from pathlib import Path

import numpy as np
import torch

from videoworld.data.sequences import Vocab, encode_window
from videoworld.data.store import write_shard
from videoworld.data.tokens import tokenize
from videoworld.hardware import speed_choices
from videoworld.go.match import play_game
from videoworld.go.players import RandomPlayer
from videoworld.models.checkpoint import model_kinds
from videoworld.models.tokenizer import DEFAULT_LEVELS, FrameTokenizer, TokenizerConfig
from videoworld.models.transformer import Transformer, non_embedding_params
from videoworld.train.recipes import ALL_TASKS, get_recipe, run
from videoworld.train.tasks import _sequence_losses
from videoworld.train.trainer import read_csv
from benchmarks_common import machine_line


def random_store(folder: Path, games: int = 12) -> Path:
    recs = [play_game(RandomPlayer(2 * k), RandomPlayer(2 * k + 1), max_moves=60, seed=k) for k in range(games)]
    write_shard(folder / "random", recs)
    return folder


def _timed_median(fn, steps: int, device: str) -> float:
    times = []
    for i in range(steps + 3):
        t = time.perf_counter()
        fn()
        if device.startswith("cuda"):
            torch.cuda.synchronize()
        if i >= 3:
            times.append(time.perf_counter() - t)
    return statistics.median(times)


def bare_loop(task: str, recipe, steps: int, device: str) -> float:
    cfg_cls, model_cls = model_kinds()[task]
    torch.manual_seed(0)
    model = model_cls(recipe.model).to(device)
    opt = torch.optim.AdamW(model.parameters(), lr=1e-4)
    s, b = recipe.data.image_size, recipe.train.batch_size
    shape = (b, 3, s, s) if task == "tokenizer" else (b, recipe.model.horizon + 1, 3, s, s)
    x = torch.rand(shape, device=device) * 2 - 1
    amp = torch.autocast("cuda", dtype=torch.bfloat16) if device.startswith("cuda") else torch.autocast("cpu", enabled=False)

    def step():
        with amp:
            loss = model(x)[-1]
        opt.zero_grad()
        loss.backward()
        opt.step()

    return b / _timed_median(step, steps, device)


def trainer_speed(task: str, recipe, steps: int, device: str, data: Path, tmp: Path) -> float:
    r = replace(recipe, train=replace(recipe.train, steps=steps + 5, log_every=1, eval_every=0,
                                      ckpt_every=10**9, warmup=1),
                data=replace(recipe.data, synthetic=min(recipe.data.synthetic, 1000)))
    out = tmp / f"{task}-{time.time_ns()}"
    run(task, r, str(data), str(out), device=device, progress=False)
    rows = read_csv(out / "train.csv")[5:]  # past warm-up
    return statistics.median(float(row["samples_per_s"]) for row in rows)


def token_store(games: Path, out: Path) -> Path:
    """Tokens of the random games by an untrained tiny tokenizer (the state and video layouts need no LDM)."""
    torch.manual_seed(0)
    tok = FrameTokenizer(TokenizerConfig(image_size=32, grid=4, width=16, channel_mult=(1, 2, 4, 4)))
    tokenize(tok, None, games, out, progress=False)
    return out


def transformer_flops_per_token(cfg, t: int) -> float:
    """Training FLOPs per token: 6 x (non-embedding parameters + the output head) + causal attention
    (QK^T and AV over on average t/2 keys, forward and backward: 6 x layers x dim x t)."""
    return 6 * (non_embedding_params(cfg) + cfg.dim * cfg.vocab_size) + 6 * cfg.n_layer * cfg.dim * t


def transformer_bare(cfg, batch: int, t: int, steps: int, device: str, bf16: bool) -> float:
    """Seconds per training step (forward, loss on every position, backward, AdamW) on one random batch."""
    torch.manual_seed(0)
    model = Transformer(cfg).to(device)
    opt = torch.optim.AdamW(model.parameters(), lr=1e-4)
    x = torch.randint(0, cfg.vocab_size, (batch, t), device=device)
    kind = "cuda" if device.startswith("cuda") else "cpu"

    def step():
        with torch.autocast(kind, dtype=torch.bfloat16, enabled=bf16):
            loss = model(x, targets=x).mean()
        opt.zero_grad()
        loss.backward()
        opt.step()

    return _timed_median(step, steps, device)


def matmul_ceiling(cfg, batch: int, t: int, device: str, bf16: bool) -> float:
    """FLOP/s of a plain matmul of the model's shapes: ``(batch x t, dim) @ (dim, ffn_hidden)``."""
    dt = torch.bfloat16 if bf16 else torch.float32
    a = torch.randn(batch * t, cfg.dim, device=device, dtype=dt)
    w = torch.randn(cfg.dim, cfg.ffn_hidden, device=device, dtype=dt)
    sec = _timed_median(lambda: a @ w, 20, device)
    return 2 * batch * t * cfg.dim * cfg.ffn_hidden / sec


def transformer_rows(tokens: Path, steps: int, device: str, tmp: Path, force_bf16: bool):
    """One row per layout and precision: trainer and bare tokens/s, achieved FLOP/s, the matmul ceiling."""
    precisions = [False] + ([True] if force_bf16 or speed_choices(device).bf16 else [])
    print(f"\n{'transformer':12s} {'layout':7s} {'batch x T':>10s} {'precision':9s} {'trainer tok/s':>13s} "
          f"{'bare tok/s':>11s} {'GFLOP/s':>8s} {'ceiling':>8s} {'of ceiling':>10s}")
    for layout in ("state", "video"):
        recipe = get_recipe("transformer", "cpu", data={"layout": layout})
        for bf16 in precisions:
            r = replace(recipe, train=replace(recipe.train, bf16=bf16))
            ours = trainer_speed("transformer", r, steps, device, tokens, tmp)  # samples/s
            task = ALL_TASKS.require("transformer")(r.model, data=str(tokens), val_data=None, dcfg=r.data)
            cfg, t, b = task.model_config, task.model_config.block_size, r.train.batch_size
            sec = transformer_bare(cfg, b, t, steps, device, bf16)
            achieved = transformer_flops_per_token(cfg, t) * b * t / sec
            ceiling = matmul_ceiling(cfg, b, t, device, bf16)
            print(f"{'cpu':12s} {layout:7s} {f'{b} x {t}':>10s} {'bfloat16' if bf16 else 'float32':9s} "
                  f"{ours * t:13.0f} {b * t / sec:11.0f} {achieved / 1e9:8.1f} {ceiling / 1e9:8.1f} "
                  f"{achieved / ceiling:9.0%}", flush=True)


def codes_trim_row(tokens: Path, steps: int, device: str):
    """``state`` windows with the loss on the codes: the trailing board not run against the whole window."""
    r = get_recipe("transformer", "cpu-point-whole", data={"layout": "state", "loss_balance": "codes"})
    task = ALL_TASKS.require("transformer")(r.model, data=str(tokens), val_data=None, dcfg=r.data)
    train, _ = task.datasets()
    batch = task.collate([train[i] for i in range(r.train.batch_size)])
    model = Transformer(task.model_config).to(device)
    opt = torch.optim.AdamW(model.parameters(), lr=1e-4)
    whole = {**batch, "targets": batch["targets"].masked_fill(batch["kind"] != 1, -100)}

    def trimmed():
        opt.zero_grad(set_to_none=True)
        _sequence_losses(model, batch, device, "codes")[0].backward()
        opt.step()

    def reference():
        opt.zero_grad(set_to_none=True)
        model.loss(whole["tokens"].to(device), whole["targets"].to(device)).backward()
        opt.step()

    ours, ref = _timed_median(trimmed, steps, device), _timed_median(reference, steps, device)
    t = batch["tokens"].shape[1]
    print(f"\nstate, loss on the codes (cpu-point-whole), batch {r.train.batch_size} x {t}: step {ours * 1e3:.0f} ms, "
          f"whole windows {ref * 1e3:.0f} ms: {ref / ours:.2f}x", flush=True)


def loss_step_seconds(cfg, x: torch.Tensor, targets: torch.Tensor, steps: int, device: str) -> float:
    """Seconds per training step (loss, backward, AdamW) of a fresh seed-0 transformer of ``cfg`` on one batch."""
    torch.manual_seed(0)
    model = Transformer(cfg).to(device)
    opt = torch.optim.AdamW(model.parameters(), lr=1e-4)

    def step():
        opt.zero_grad(set_to_none=True)
        model.loss(x[:, :-1], targets).backward()
        opt.step()

    return _timed_median(step, steps, device)


def slot_loss_rows(steps: int, device: str, codes: int = 23_220, batch: int = 32):
    """``slot_loss`` against the whole vocabulary's softmax: seconds per training step on synthetic windows."""
    rng = np.random.default_rng(0)
    for name, vocab, values in (("cpu-local-frames-pointer", Vocab((), tuple(range(codes)), 81 * 9, codes, cell_values=9), 9),
                                ("cpu-pointer", Vocab.build(64_000, codes), 64_000)):
        g = 81 if vocab.cell_values else 16
        wins = [encode_window(vocab, "videoworld", rng.integers(0, values, (3, g)), rng.integers(0, codes, (2, 5)))
                for _ in range(batch)]
        x = torch.as_tensor(np.stack([w[0] for w in wins]), device=device)
        start = int((x[0] == vocab.special("<act>")).nonzero()[-1, 0])  # the last step: its codes and frame
        targets = x[:, 1:].masked_fill(torch.arange(1, x.shape[1], device=device) < start, -100)
        model_cfg = get_recipe("transformer", name).model
        levels = () if vocab.cell_values else DEFAULT_LEVELS
        cfg = replace(model_cfg, vocab_size=vocab.size, block_size=x.shape[1], frame_levels=levels,
                      code_ids=vocab.code_range, act_id=vocab.special("<act>"), frame_ids=vocab.frame_range[1],
                      slot_starts=vocab.slot_starts())
        sec = {slot: loss_step_seconds(replace(cfg, slot_loss=slot), x, targets, steps, device) for slot in (True, False)}
        print(f"\nslot_loss, {name} windows, batch {batch} x {x.shape[1]}, {vocab.size:,} ids: step "
              f"{sec[True] * 1e3:.0f} ms, the whole vocabulary's softmax {sec[False] * 1e3:.0f} ms: "
              f"{sec[False] / sec[True]:.2f}x", flush=True)


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--presets", default=None, help="comma list (default: tiny on CPU; tiny,small,paper on CUDA)")
    ap.add_argument("--steps", type=int, default=30)
    ap.add_argument("--device", default="cuda" if torch.cuda.is_available() else "cpu")
    ap.add_argument("--models", default="tokenizer,ldm,transformer", help="comma list of tokenizer, ldm, transformer")
    ap.add_argument("--bf16", action="store_true", help="transformer: a bfloat16 row even where it is not the default")
    a = ap.parse_args()
    print(machine_line())
    models = a.models.split(",")
    presets = (a.presets or ("tiny,small,paper" if a.device.startswith("cuda") else "tiny")).split(",")
    dev_name = torch.cuda.get_device_name() if a.device.startswith("cuda") else platform.processor() or "cpu"
    print(f"device {a.device} ({dev_name}), torch {torch.__version__}, {torch.get_num_threads()} threads")
    with tempfile.TemporaryDirectory() as tmp:
        tmp = Path(tmp)
        data = random_store(tmp / "games")
        if {"tokenizer", "ldm"} & set(models):
            print(f"{'model':10s} {'preset':7s} {'params':>8s} {'batch':>5s} {'trainer samples/s':>18s} "
                  f"{'bare loop samples/s':>20s} {'ratio':>6s}")
        for preset in presets:
            for task in [m for m in ("tokenizer", "ldm") if m in models]:
                recipe = get_recipe(task, preset)
                n = sum(p.numel() for p in model_kinds()[task][1](recipe.model).parameters())
                ours = trainer_speed(task, recipe, a.steps, a.device, data, tmp)
                bare = bare_loop(task, recipe, a.steps, a.device)
                print(f"{task:10s} {preset:7s} {n / 1e6:7.2f}M {recipe.train.batch_size:5d} {ours:18.1f} "
                      f"{bare:20.1f} {ours / bare:5.2f}x", flush=True)
        if "transformer" in models:
            tokens = token_store(data, tmp / "tokens")
            transformer_rows(tokens, a.steps, a.device, tmp, a.bf16)
            codes_trim_row(tokens, a.steps, a.device)
            slot_loss_rows(a.steps, a.device)


if __name__ == "__main__":
    main()
