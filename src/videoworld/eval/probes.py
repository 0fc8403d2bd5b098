"""What the latent codes learnt (paper Sec. 5.5-5.6): maps of the codes, decoded predictions, interventions.

- ``ldm_code_points``: the LDM's continuous (pre-quantization) codes ``z_h`` of training clips, each
  labelled by the move it encodes: a pass, or the distance (Chebyshev, in points) from the move before.
- ``predicted_code_points``: the FSQ vectors of the codes the transformer samples at test positions,
  labelled the same way from the moves read off their decoded frames.
- ``code_map_figure``: one 2-D map per code index h (UMAP with ``umap-learn``, the ``probes`` extra;
  PCA otherwise, and the figure says which).
- ``imagination``: the predicted codes decoded by the LDM from the current frame (the model's imagined
  next H boards): a strip figure with new stones ringed, and how often the imagined *reply* (h = 2)
  is the oracle's best answer to the imagined move (the paper: 74.3% accuracy, 71.2% value).
Interventions are a player option (``@intervene=K|all``, ``agent.players``) measured with
``evaluate_player``.
"""

from __future__ import annotations

import inspect
from pathlib import Path

import numpy as np
import torch

from ..data.testset import Testset
from ..errors import BadValue
from ..go.board import PASS
from ..go.reader import move_from_pixels
from ..go.render import layout
from ..io import write_figure_atomic
from .figures import image_grid, save_png

BUCKETS = ("pass", "d<=1", "d=2", "d=3-4", "d>=5", "first/none")


def move_bucket(prev: int | None, move: int | None, size: int) -> int:
    """Label of a move by its distance from the move before (``None``: no move, e.g. past the game's end)."""
    n2 = size * size
    if move is None or move < 0 and move != PASS:
        return 5
    if move in (PASS, n2):
        return 0
    if prev is None or prev < 0 or prev >= n2:
        return 5
    d = max(abs(move // size - prev // size), abs(move % size - prev % size))
    return 1 if d <= 1 else 2 if d == 2 else 3 if d <= 4 else 4


@torch.no_grad()
def ldm_code_points(ldm, ds, n: int = 512, batch: int = 32, device="cpu") -> tuple[np.ndarray, np.ndarray]:
    """``z (N, H, d)`` pre-quantization codes of ``n`` evenly spaced clips of a ``GoClipDataset`` and their
    labels ``(N, H)`` (``BUCKETS`` indices)."""
    ldm.eval()
    idx = np.linspace(0, len(ds) - 1, min(n, len(ds))).round().astype(int)
    zs, labels = [], []
    size = int(ds[0]["boards"].shape[-1])
    for i in range(0, len(idx), batch):
        items = [ds[int(j)] for j in idx[i : i + batch]]
        clip = torch.stack([it["frames"] for it in items]).to(device)  # (b, H+1, 3, S, S)
        zs.append(ldm.queries(ldm.features(clip)).float().cpu().numpy())  # (b, H, d)
        for it in items:
            moves = it["moves"].tolist()
            _, played, _, _, _ = ds._states(it["game"])
            prev = int(played[it["t"] - 1]) if it["t"] > 0 else None
            row = []
            for m in moves:
                row.append(move_bucket(prev, None if m == -1 else m, size))
                prev = m
            labels.append(row)
    return np.concatenate(zs), np.asarray(labels, np.int64)


def embed_2d(x: np.ndarray, method: str = "auto", seed: int = 0) -> tuple[np.ndarray, str]:
    """``(N, d)`` -> ``(N, 2)`` with UMAP (``umap-learn``) or PCA; returns the points and the method used."""
    if method in ("auto", "umap"):
        try:
            import umap
        except ImportError:
            if method == "umap":
                raise ImportError("UMAP needs umap-learn: pip install 'videoworld[probes]'") from None
        else:
            kw = {"n_components": 2, "n_neighbors": min(15, len(x) - 1), "random_state": seed, "n_jobs": 1}
            if "compatibility_layout" in inspect.signature(umap.UMAP).parameters:
                kw["compatibility_layout"] = True  # newer umap-learn: keep the layout, without a warning per call
            reducer = umap.UMAP(**kw)
            return reducer.fit_transform(x), "UMAP"
    xc = x - x.mean(0, keepdims=True)
    _, _, vt = np.linalg.svd(xc, full_matrices=False)
    return xc @ vt[:2].T, "PCA"


def code_map_figure(z: np.ndarray, labels: np.ndarray, path: str | Path, title: str, method: str = "auto") -> Path:
    """One scatter per code index h of ``z (N, H, d)``, coloured by ``labels (N, H)``."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    h = z.shape[1]
    fig, axes = plt.subplots(1, h, figsize=(3.2 * h, 3.2), squeeze=False)
    colours = plt.get_cmap("tab10")
    used = "PCA"
    for k in range(h):
        pts, used = embed_2d(z[:, k], method)
        ax = axes[0, k]
        for b, name in enumerate(BUCKETS):
            sel = labels[:, k] == b
            if sel.any():
                ax.scatter(pts[sel, 0], pts[sel, 1], s=6, color=colours(b), label=name)
        ax.set_title(f"code h={k + 1}")
        ax.set_xticks([])
        ax.set_yticks([])
    axes[0, -1].legend(fontsize=7, markerscale=2, loc="best")
    fig.suptitle(f"{title} ({used})")
    fig.tight_layout()
    return write_figure_atomic(path, fig, dpi=90)


def _read_moves(frames: np.ndarray, size: int) -> list[int | None]:
    """Moves between consecutive frames (the authors' pixel difference); None where nothing is readable."""
    return [move_from_pixels(frames[h], frames[h + 1], size) for h in range(len(frames) - 1)]


@torch.no_grad()
def predicted_code_points(player, testset, n: int = 64) -> tuple[np.ndarray, np.ndarray]:
    """FSQ vectors ``(N, H, d)`` of codes a ``videoworld`` player samples at test positions, labelled by the
    moves read off their decoded frames."""
    ts, games, a = _testset(testset)
    zs, labels = [], []
    for i in np.linspace(0, len(ts) - 1, min(n, len(ts))).round().astype(int):
        rec = games[int(a["game"][i])]
        t = int(a["t"][i])
        board = rec.board_at(t)
        im = player.imagination(board, int(a["to_play"][i]))
        if im["codes"] is None:
            raise BadValue(f"{player.name} predicts no latent codes")
        zs.append(player.ldm.fsq.indices_to_codes(torch.from_numpy(im["codes"])[None])[0].float().numpy())
        prev = rec.moves[t - 1][1] if t > 0 else None
        row = []
        for m in _read_moves(im["frames"], board.size):
            row.append(move_bucket(prev, m, board.size))
            prev = m
        labels.append(row)
    return np.stack(zs), np.asarray(labels, np.int64)


def _testset(testset):
    ts = testset if isinstance(testset, Testset) else Testset(testset)
    return ts, ts.games(), ts.arrays


def ring_new_stones(frames: np.ndarray, size: int) -> np.ndarray:
    """Copy of ``frames (H+1, S, S, 3)`` with a red ring around the points where a stone appears from one
    frame to the next (read by brightness, as the pixel reader does)."""
    out = frames.copy()
    s = frames.shape[1]
    pos = layout(size, s)[0]
    radius = 0.5 * (pos[-1] - pos[0]) / (size - 1)
    gray = frames.astype(np.float32).mean(-1)
    yy, xx = np.mgrid[0:s, 0:s]
    for h in range(1, len(frames)):
        for p in range(size * size):
            cy, cx = int(pos[p // size]), int(pos[p % size])
            if abs(gray[h, cy, cx] - gray[h - 1, cy, cx]) > 60:
                ring = np.abs(np.hypot(yy - cy, xx - cx) - radius) < 0.8
                out[h][ring] = (230, 30, 30)
    return out


def imagination(player, testset, oracle=None, n: int = 12, strip: str | Path | None = None, rows: int = 4) -> dict:
    """Decode the codes a player predicts at ``n`` test positions; with an ``oracle`` (``go.oracle``), how
    often the imagined reply (move 2 of the imagined boards) is the oracle's best answer to the imagined
    move 1, and its value relative to the best. Writes a strip figure of the first ``rows`` positions."""
    ts, games, a = _testset(testset)
    res = {"positions": 0, "first_readable": 0, "reply_readable": 0, "reply_best": 0, "reply_values": []}
    strips = []
    for i in np.linspace(0, len(ts) - 1, min(n, len(ts))).round().astype(int):
        rec = games[int(a["game"][i])]
        board = rec.board_at(int(a["t"][i]))
        colour = int(a["to_play"][i])
        im = player.imagination(board, colour)
        res["positions"] += 1
        if len(strips) < rows:
            strips.append(ring_new_stones(im["frames"], board.size))
        moves = _read_moves(im["frames"], board.size)
        m1 = moves[0] if moves else None
        if m1 is None or not (m1 == PASS or board.is_legal(m1, colour)):
            continue
        res["first_readable"] += 1
        after = board.copy()
        after.play(m1, colour)
        m2 = moves[1] if len(moves) > 1 else None
        if m2 is None or not (m2 == PASS or after.is_legal(m2, 3 - colour)):
            continue
        res["reply_readable"] += 1
        if oracle is not None:
            an = oracle.analyze(after, 3 - colour)
            res["reply_best"] += m2 == an.best
            vb, vm = an.values.get(an.best), an.values.get(m2)
            if vb and vm is not None and vb > 0:
                res["reply_values"].append(vm / vb)
    n_r = res["reply_readable"]
    vals = res.pop("reply_values")
    res.update({"first_readable_rate": res["first_readable"] / max(res["positions"], 1),
                "reply_readable_rate": n_r / max(res["positions"], 1),
                "reply_accuracy": res["reply_best"] / n_r if (oracle is not None and n_r) else None,
                "reply_action_value": float(np.mean(vals)) if vals else None,
                "oracle": getattr(oracle, "name", None)})
    if strip is not None and strips:
        scale = max(1, 96 // strips[0].shape[1])
        save_png(strip, image_grid(list(strips)), scale)
        res["strip"] = str(strip)
    return res
