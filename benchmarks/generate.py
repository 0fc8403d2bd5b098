"""Transformer generation speed: one VideoWorld step (H latent codes + a 16-token frame + markers) per
prompt, sampled with the KV cache against the same sampling recomputing the whole sequence for every
token (reference), same model, same prompts, same run. Also per-step latency at batch 1 and training
throughput (tokens/s; MFU on CUDA).

    python benchmarks/generate.py [--presets tiny] [--batch 8] [--device cpu|cuda]
"""

import argparse
import statistics
import time
from dataclasses import replace

import torch

from videoworld.models.sampling import Slot, generate
from videoworld.models.transformer import PRESETS, Transformer
from benchmarks_common import machine_line

H, G, CONTEXT = 5, 16, 6  # Go: 5 codes, 16 frame tokens, 6 frames of context
FRAME_V, CODE_V = 4096, 4096
SPECIAL = FRAME_V + CODE_V
STEP_LEN = (G + 2) + (H + 2)
SEQ = (CONTEXT + 1) * (G + 2) + CONTEXT * (H + 2)

PEAK_BF16 = {"H100": 989e12, "H200": 989e12, "A100": 312e12}  # dense bf16 tensor-core peak


def template():
    return ([Slot(lo=FRAME_V, hi=FRAME_V + CODE_V)] * H + [Slot(forced=SPECIAL + 1), Slot(forced=SPECIAL)]
            + [Slot(lo=0, hi=FRAME_V)] * G + [Slot(forced=SPECIAL + 1)])


def sync(dev):
    if dev.startswith("cuda"):
        torch.cuda.synchronize()


def time_generate(model, prompts, use_cache, dev, reps=3):
    times = []
    for _ in range(reps):
        sync(dev)
        t = time.perf_counter()
        generate(model, prompts, template(), pad=SPECIAL + 2, use_cache=use_cache,
                 generator=torch.Generator(device=dev).manual_seed(0))
        sync(dev)
        times.append(time.perf_counter() - t)
    return statistics.median(times)


def train_throughput(model, batch, dev, steps=6):
    opt = torch.optim.AdamW(model.parameters(), lr=1e-4, fused=dev.startswith("cuda") or None)
    x = torch.randint(0, FRAME_V, (batch, SEQ), device=dev)
    amp = torch.autocast("cuda", dtype=torch.bfloat16) if dev.startswith("cuda") else torch.autocast("cpu", enabled=False)
    times = []
    for i in range(steps + 2):
        sync(dev)
        t = time.perf_counter()
        with amp:
            loss = model.loss(x, x)
        opt.zero_grad()
        loss.backward()
        opt.step()
        sync(dev)
        if i >= 2:
            times.append(time.perf_counter() - t)
    tok_s = batch * SEQ / statistics.median(times)
    return tok_s, tok_s * model.flops_per_token(SEQ)


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--presets", default=None)
    ap.add_argument("--batch", type=int, default=8)
    ap.add_argument("--train-batch", type=int, default=None)
    ap.add_argument("--device", default="cuda" if torch.cuda.is_available() else "cpu")
    ap.add_argument("--compile", action="store_true")
    a = ap.parse_args()
    print(machine_line())
    dev = a.device
    presets = (a.presets or ("tiny,50m,300m" if dev.startswith("cuda") else "tiny")).split(",")
    name = torch.cuda.get_device_name() if dev.startswith("cuda") else "cpu"
    peak = next((v for k, v in PEAK_BF16.items() if k in name), None)
    print(f"device {dev} ({name}), torch {torch.__version__}; vocab {SPECIAL + 5}, sequence {SEQ} tokens, "
          f"step = {H} codes + {G} frame tokens + 3 markers")
    print(f"{'preset':7s} {'batch':>5s} {'cached steps/s':>15s} {'uncached steps/s':>17s} {'ratio':>6s} "
          f"{'latency b=1 ms':>15s} {'train tok/s':>12s} {'MFU':>6s}")
    for p in presets:
        torch.manual_seed(0)
        cfg = replace(PRESETS[p], vocab_size=SPECIAL + 5, block_size=SEQ)
        model = Transformer(cfg).to(dev).eval()
        if dev.startswith("cuda"):
            model = model.to(torch.bfloat16)
        prompts = [torch.randint(0, FRAME_V, (SEQ - STEP_LEN,)) for _ in range(a.batch)]
        cached = time_generate(model, prompts, True, dev)
        uncached = time_generate(model, prompts, False, dev, reps=1)
        lat = time_generate(model, prompts[:1], True, dev)
        model = Transformer(cfg).to(dev).train()
        if a.compile:
            model = torch.compile(model)
        tb = a.train_batch or (32 if dev.startswith("cuda") else 8)
        tok_s, flops = train_throughput(model, tb, dev)
        mfu = f"{flops / peak:6.1%}" if peak else "     -"
        print(f"{p:7s} {a.batch:5d} {a.batch / cached:15.1f} {a.batch / uncached:17.1f} {uncached / cached:5.1f}x "
              f"{lat * 1000:15.1f} {tok_s:12.0f} {mfu}", flush=True)


if __name__ == "__main__":
    main()
