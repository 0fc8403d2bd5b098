"""Inputs shared by the benchmark scripts (random mid-game boards from random legal games) and the machine line
every script prints first (BENCHMARKS.md names the CPU kind beside every CPU figure)."""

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


def machine_line() -> str:
    """"cpu AMD EPYC (AVX2), 2 cores, torch 2.13.0+cpu, 2 threads; CPU default: float32" (and the GPU, if any)."""
    import torch

    from videoworld.hardware import cpu_info, speed_choices

    cpu = cpu_info()
    gpu = f"; cuda {torch.cuda.get_device_name()}" if torch.cuda.is_available() else ""
    default = "bfloat16 autocast" if speed_choices("cpu").bf16 else "float32"
    return (f"cpu {cpu.kind}, {cpu.cores} cores, torch {torch.__version__}, {torch.get_num_threads()} threads; "
            f"CPU default: {default}{gpu}")

