"""Frame rendering speed at 256 px: ours (numpy table look-up) vs matplotlib drawing the same boards
in the same style (Agg, no antialiasing), measured in this run on one core; the ratio is printed.
    python benchmarks/render.py [--frames 200] [--big 2000]
"""

import argparse
import os
import platform
import time

os.environ.setdefault("OMP_NUM_THREADS", "1")

import matplotlib  # noqa: E402

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
from benchmarks_common import random_boards  # noqa: E402

from videoworld.go.render import BACKGROUND, layout, render_boards  # noqa: E402


def matplotlib_frames(boards, size=256):
    n = boards.shape[1]
    pos, _, _ = layout(n, size)
    fig = plt.figure(figsize=(size / 100, size / 100), dpi=100)
    ax = fig.add_axes([0, 0, 1, 1])
    out = []
    for b in boards:
        ax.clear()
        ax.set_xlim(0, size)
        ax.set_ylim(size, 0)
        ax.axis("off")
        fig.patch.set_facecolor(np.array(BACKGROUND) / 255)
        for p in pos:
            ax.plot([pos[0], pos[-1]], [p, p], color="k", lw=1, antialiased=False)
            ax.plot([p, p], [pos[0], pos[-1]], color="k", lw=1, antialiased=False)
        for r in range(n):
            for c in range(n):
                if b[r, c]:
                    ax.add_patch(plt.Circle((pos[c], pos[r]), 13.5 * size / 256,
                                            color="k" if b[r, c] == 1 else "w", antialiased=False))
        fig.canvas.draw()
        out.append(np.asarray(fig.canvas.buffer_rgba())[..., :3].copy())
    plt.close(fig)
    return np.stack(out)


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--frames", type=int, default=200)
    ap.add_argument("--big", type=int, default=2000, help="frames in the one large call")
    args = ap.parse_args()
    boards = random_boards(args.frames)
    render_boards(boards[:2])  # warm the layout cache
    t = time.perf_counter()
    for i in range(0, len(boards), 32):
        render_boards(boards[i : i + 32], 256)
    ours = len(boards) / (time.perf_counter() - t)
    big = random_boards(args.big)  # one call of many frames (a whole store's games): the same speed is the goal
    render_boards(big[:2])
    t = time.perf_counter()
    render_boards(big, 256)
    ours_big = len(big) / (time.perf_counter() - t)
    buf = np.zeros((len(big), 256, 256, 3), np.uint8)  # pages already touched
    t = time.perf_counter()
    render_boards(big, 256, out=buf)
    ours_buf = len(big) / (time.perf_counter() - t)
    k = min(len(boards), 40)
    t = time.perf_counter()
    matplotlib_frames(boards[:k])
    ref = k / (time.perf_counter() - t)
    print(f"machine: {platform.machine()}, python {platform.python_version()}, 1 core")
    print(f"ours (numpy, batches of 32): {ours:,.0f} frames/s at 256 px")
    print(f"matplotlib (same style): {ref:,.1f} frames/s at 256 px")
    print(f"ours (numpy, one call of {len(big):,}): {ours_big:,.0f} frames/s at 256 px "
          f"({ours_big / ours:.2f}x the batches of 32); into a reused buffer: {ours_buf:,.0f} frames/s "
          f"({ours_buf / ours:.2f}x)")
    print(f"ratio ours/matplotlib: {ours / ref:.0f}x (batches of 32), {ours_big / ref:.0f}x (one call of {len(big):,})")
    try:
        import torch

        tb = torch.from_numpy(boards.astype(np.int64))
        from videoworld.go.render import render_boards_torch

        render_boards_torch(tb[:2])
        t = time.perf_counter()
        for i in range(0, len(tb), 32):
            render_boards_torch(tb[i : i + 32], 256)
        print(f"torch CPU (same pixels): {len(tb) / (time.perf_counter() - t):,.0f} frames/s at 256 px")
    except ImportError:
        pass


if __name__ == "__main__":
    main()
