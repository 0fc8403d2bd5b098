"""Training throughput (samples/s) of the frame tokenizer and the LDM through the project's trainer
(frames rendered on the fly from a game store, logging, checkpoint at the end) against the same model
and optimizer stepping on one in-memory batch in a bare PyTorch loop (reference, the ceiling), in the
same run. The ratio is the share of the bare speed the full pipeline keeps.

    python benchmarks/train.py [--presets tiny] [--steps 30] [--device cpu|cuda]
"""

import argparse
import platform
import statistics
import tempfile
import time
from dataclasses import replace
from pathlib import Path

import torch

from videoworld.data.store import write_shard
from videoworld.go.match import play_game
from videoworld.go.players import RandomPlayer
from videoworld.models.checkpoint import model_kinds
from videoworld.train.recipes import get_recipe, run
from videoworld.train.trainer import read_csv
from benchmarks_common import machine_line


def random_store(folder: Path, games: int = 12) -> Path:
    recs = [play_game(RandomPlayer(2 * k), RandomPlayer(2 * k + 1), max_moves=60, seed=k) for k in range(games)]
    write_shard(folder / "random", recs)
    return folder


def bare_loop(task: str, recipe, steps: int, device: str) -> float:
    cfg_cls, model_cls = model_kinds()[task]
    torch.manual_seed(0)
    model = model_cls(recipe.model).to(device)
    opt = torch.optim.AdamW(model.parameters(), lr=1e-4)
    s, b = recipe.data.image_size, recipe.train.batch_size
    shape = (b, 3, s, s) if task == "tokenizer" else (b, recipe.model.horizon + 1, 3, s, s)
    x = torch.rand(shape, device=device) * 2 - 1
    amp = torch.autocast("cuda", dtype=torch.bfloat16) if device.startswith("cuda") else torch.autocast("cpu", enabled=False)
    times = []
    for i in range(steps + 3):
        t = time.perf_counter()
        with amp:
            loss = model(x)[-1]
        opt.zero_grad()
        loss.backward()
        opt.step()
        if device.startswith("cuda"):
            torch.cuda.synchronize()
        if i >= 3:
            times.append(time.perf_counter() - t)
    return b / statistics.median(times)


def trainer_speed(task: str, recipe, steps: int, device: str, data: Path, tmp: Path) -> float:
    r = replace(recipe, train=replace(recipe.train, steps=steps + 5, log_every=1, eval_every=0,
                                      ckpt_every=10**9, warmup=1),
                data=replace(recipe.data, synthetic=min(recipe.data.synthetic, 1000)))
    out = tmp / f"{task}-{time.time_ns()}"
    run(task, r, str(data), str(out), device=device, progress=False)
    rows = read_csv(out / "train.csv")[5:]  # past warm-up
    return statistics.median(float(row["samples_per_s"]) for row in rows)


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--presets", default=None, help="comma list (default: tiny on CPU; tiny,small,paper on CUDA)")
    ap.add_argument("--steps", type=int, default=30)
    ap.add_argument("--device", default="cuda" if torch.cuda.is_available() else "cpu")
    a = ap.parse_args()
    print(machine_line())
    presets = (a.presets or ("tiny,small,paper" if a.device.startswith("cuda") else "tiny")).split(",")
    dev_name = torch.cuda.get_device_name() if a.device.startswith("cuda") else platform.processor() or "cpu"
    print(f"device {a.device} ({dev_name}), torch {torch.__version__}, {torch.get_num_threads()} threads")
    print(f"{'model':10s} {'preset':7s} {'params':>8s} {'batch':>5s} {'trainer samples/s':>18s} "
          f"{'bare loop samples/s':>20s} {'ratio':>6s}")
    with tempfile.TemporaryDirectory() as tmp:
        tmp = Path(tmp)
        data = random_store(tmp / "games")
        for preset in presets:
            for task in ("tokenizer", "ldm"):
                recipe = get_recipe(task, preset)
                n = sum(p.numel() for p in model_kinds()[task][1](recipe.model).parameters())
                ours = trainer_speed(task, recipe, a.steps, a.device, data, tmp)
                bare = bare_loop(task, recipe, a.steps, a.device)
                print(f"{task:10s} {preset:7s} {n / 1e6:7.2f}M {recipe.train.batch_size:5d} {ours:18.1f} "
                      f"{bare:20.1f} {ours / bare:5.2f}x", flush=True)


if __name__ == "__main__":
    main()
