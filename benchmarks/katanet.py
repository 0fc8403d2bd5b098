"""KataGo's network in PyTorch against Pachi, per position, same positions, same run.

- features: our KataGo input planes (ladders, Benson area) per position;
- katanet forward: positions/s at batch 1, 16 and 64 (CPU float32; CUDA bfloat16 when ``--device cuda``); at
  batch 64 float32 against bfloat16 autocast and, with ``--compile``, ``torch.compile`` (the speed choices);
- katanet oracle: one root evaluation plus every legal child in one batch (what ``--oracle katanet`` does);
- reference: Pachi's ``genmove`` at 5,000 playouts and ``pachi-evaluate`` (Pachi's oracle), seconds per position.

Prints ratios ``pachi seconds / katanet seconds`` per position (higher: katanet faster).

    python benchmarks/katanet.py [--positions 16] [--device cpu|cuda] [--no-pachi] [--compile]
"""

import argparse
import random
import time

import numpy as np
import torch

from videoworld.go.board import Board
from benchmarks_common import machine_line


def midgame_boards(n: int, seed: int = 0) -> list[Board]:
    """Positions from the net's own sampled play (realistic shapes, unlike random games)."""
    from videoworld.agent.katanet import KataNetPlayer

    p = KataNetPlayer(temperature=1.0, seed=seed, device="cpu")
    rng = random.Random(seed)
    out = []
    while len(out) < n:
        b = Board(9)
        for _ in range(rng.randrange(10, 50)):
            m = p.genmove(b, b.to_play)
            b.play(m)
            if b.passes >= 2:
                break
        out.append(b)
    return out


def sync(dev):
    if dev.startswith("cuda"):
        torch.cuda.synchronize()


def forward_time(ev, sp, gl, dev: str, reps: int = 4) -> float:
    """Seconds per position of ``ev``'s forward on the batch (after two warm-up calls)."""
    ev.raw(sp, gl)
    ev.raw(sp, gl)
    sync(dev)
    t = time.perf_counter()
    for _ in range(reps):
        ev.raw(sp, gl)
    sync(dev)
    return (time.perf_counter() - t) / (reps * len(sp))


def precision_rows(feats, dev: str, compile: bool) -> None:
    """Batch-64 forward (what batched self-play runs) in float32 (reference), bfloat16 autocast and, with
    ``--compile``, compiled float32 / bfloat16: the speed choices ``videoworld.hardware`` makes, measured."""
    from videoworld.agent.katanet import KataNetEvaluator

    sp = np.stack([feats[i % len(feats)][0] for i in range(64)])
    gl = np.stack([feats[i % len(feats)][1] for i in range(64)])
    ref = forward_time(KataNetEvaluator(device=dev, bf16=False), sp, gl, dev)
    rows = [("float32 (reference)", ref), ("bfloat16 autocast", forward_time(KataNetEvaluator(device=dev, bf16=True), sp, gl, dev))]
    if compile:
        for bf16 in (False, True):
            t0 = time.perf_counter()
            ev = KataNetEvaluator(device=dev, bf16=bf16, compile=True)
            ev.raw(sp, gl)
            build = time.perf_counter() - t0
            rows.append((f"compiled, {'bfloat16' if bf16 else 'float32'} (build {build:.0f} s)", forward_time(ev, sp, gl, dev)))
    for name, t in rows:
        print(f"katanet forward batch 64, {name:38s} {1 / t:8.1f} positions/s  {ref / t:5.2f}x float32")


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--positions", type=int, default=16)
    ap.add_argument("--device", default="cuda" if torch.cuda.is_available() else "cpu")
    ap.add_argument("--no-pachi", action="store_true")
    ap.add_argument("--compile", action="store_true", help="also time torch.compile (about a minute to build)")
    args = ap.parse_args()
    print(machine_line())
    from videoworld.agent.katanet import KataNetEvaluator, KataNetOracle
    from videoworld.go.katafeatures import features

    boards = midgame_boards(args.positions)
    ev = KataNetEvaluator(device=args.device)
    print(f"katanet {ev.net.name}: {ev.net.n_params / 1e6:.1f} M parameters on {args.device}, "
          f"{len(boards)} positions, torch {torch.__version__}, {torch.get_num_threads()} threads")

    t = time.perf_counter()
    feats = [features(b) for b in boards]
    t_feat = (time.perf_counter() - t) / len(boards)
    print(f"features: {t_feat * 1e3:.2f} ms / position")

    res = {}
    for batch in (1, 16, 64):
        sp = np.stack([feats[i % len(feats)][0] for i in range(batch)])
        gl = np.stack([feats[i % len(feats)][1] for i in range(batch)])
        ev.raw(sp, gl)  # warm-up
        sync(args.device)
        reps = max(1, 64 // batch)
        t = time.perf_counter()
        for _ in range(reps):
            ev.raw(sp, gl)
        sync(args.device)
        per = (time.perf_counter() - t) / (reps * batch)
        res[batch] = per
        print(f"katanet forward, batch {batch:3d}: {1 / per:8.1f} positions/s ({per * 1e3:.2f} ms / position)")

    precision_rows(feats, args.device, args.compile)
    oracle = KataNetOracle(device=args.device)
    t = time.perf_counter()
    for b in boards:
        oracle.analyze(b, b.to_play)
    t_oracle = (time.perf_counter() - t) / len(boards)
    print(f"katanet oracle (root + all legal children): {t_oracle:.3f} s / position")
    t_move = res[1] + t_feat
    print(f"katanet genmove (features + batch-1 forward): {t_move * 1e3:.1f} ms / move")

    if args.no_pachi:
        return
    from videoworld.go.engines import find_pachi
    from videoworld.go.oracle import PachiOracle
    from videoworld.go.players import make_player

    if find_pachi() is None:
        print("Pachi not installed: no reference (run `videoworld engines --install`)")
        return
    n_ref = min(4, len(boards))
    pachi = make_player("pachi:5000", seed=1)
    pachi.genmove(Board(9), 1)  # start the engine
    t = time.perf_counter()
    for b in boards[:n_ref]:
        pachi.genmove(b, b.to_play)
    t_pachi = (time.perf_counter() - t) / n_ref
    pachi.close()
    po = PachiOracle(5000, seed=1)
    po.analyze(Board(9), 1)
    t = time.perf_counter()
    for b in boards[:n_ref]:
        po.analyze(b, b.to_play)
    t_pachi_eval = (time.perf_counter() - t) / n_ref
    po.close()
    print(f"reference pachi:5000 genmove: {t_pachi:.3f} s / move; pachi-evaluate (5000): {t_pachi_eval:.3f} s / position "
          f"({n_ref} positions)")
    print(f"ratio genmove: pachi / katanet = {t_pachi / t_move:.1f}x")
    print(f"ratio oracle: pachi-evaluate / katanet oracle = {t_pachi_eval / t_oracle:.1f}x; "
          f"pachi-evaluate / katanet batched forward (batch 64) = {t_pachi_eval / res[64]:.0f}x")


if __name__ == "__main__":
    main()
