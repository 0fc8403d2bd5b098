"""Board frames in the Video-GoBench style.

The authors' frames (256 px): orange background, 1 px black grid lines, black and white stones of about
27 px diameter on 29 px cells, a 12 px margin, no antialiasing. Other frame sizes scale every length by
``size / 256``. Rendering is a table look-up: each pixel is labelled once (per board size and frame
size) with the intersection whose stone would cover it, so a frame is "background, then paint the disk
pixels of every stone", for numpy (CPU) and torch (any device) alike, with identical pixels.
"""

from __future__ import annotations

import functools

import numpy as np

BACKGROUND = (255, 165, 0)
GRID = (0, 0, 0)
STONE_RGB = {1: (0, 0, 0), 2: (255, 255, 255)}
_MARGIN_256 = 12.0
_STONE_OVER_CELL = 27.0 / 29.0


@functools.lru_cache(maxsize=32)
def layout(n: int, size: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(grid positions ``[n]``, pixel labels ``[size, size]`` with ``n*n`` = no stone, background image).

    The background is read-only and shared: copy before drawing on it.
    """
    margin = _MARGIN_256 * size / 256.0
    cell = (size - 2 * margin) / (n - 1)
    pos = np.round(margin + cell * np.arange(n)).astype(np.int64)
    radius = _STONE_OVER_CELL * cell / 2.0
    bg = np.empty((size, size, 3), dtype=np.uint8)
    bg[:] = BACKGROUND
    lo, hi = pos[0], pos[-1]
    for p in pos:
        bg[p, lo : hi + 1] = GRID
        bg[lo : hi + 1, p] = GRID
    label = np.full((size, size), n * n, dtype=np.int64)
    yy, xx = np.mgrid[0:size, 0:size]
    for r in range(n):
        for c in range(n):
            disk = (yy - pos[r]) ** 2 + (xx - pos[c]) ** 2 <= radius * radius
            label[disk] = r * n + c
    bg.setflags(write=False)
    label.setflags(write=False)
    return pos, label, bg


@functools.lru_cache(maxsize=32)
def _disk_pixels(n: int, size: int) -> tuple[np.ndarray, np.ndarray]:
    """Flat pixel indices of every intersection's disk, concatenated, with offsets ``[n*n + 1]``."""
    _, label, _ = layout(n, size)
    flat = label.ravel()
    order = np.argsort(flat, kind="stable")
    counts = np.bincount(flat, minlength=n * n + 1)[: n * n]
    offsets = np.concatenate([[0], np.cumsum(counts)])
    return order[: offsets[-1]], offsets


RENDER_CHUNK = 32  # boards painted at a time: the index arrays of a chunk stay in the CPU caches


def render_boards(boards, size: int = 256, out: np.ndarray | None = None) -> np.ndarray:
    """Render boards ``[B, N, N]`` (or one ``[N, N]``; 0 empty, 1 black, 2 white) to ``[B, size, size, 3]`` uint8.

    Any ``B`` runs at the speed of small calls: the output is allocated once and painted ``RENDER_CHUNK``
    boards at a time (one call of 2,000 boards in one piece ran 2.6x slower per frame). ``out``: a
    C-contiguous uint8 ``[B, size, size, 3]`` buffer to paint into (a caller rendering many batches reuses
    one and saves the first-touch cost of fresh pages)."""
    boards = np.asarray(boards)
    single = boards.ndim == 2
    if single:
        boards = boards[None]
    if boards.ndim != 3 or boards.shape[1] != boards.shape[2]:
        raise ValueError(f"boards must be [B, N, N], got shape {boards.shape}")
    shape = (boards.shape[0], size, size, 3)
    if out is None:
        out = np.empty(shape, dtype=np.uint8)
    elif out.shape != shape or out.dtype != np.uint8 or not out.flags.c_contiguous:
        raise ValueError(f"out must be a C-contiguous uint8 array of shape {shape}, got {out.dtype} {out.shape}")
    for lo in range(0, len(boards), RENDER_CHUNK):
        _paint(boards[lo : lo + RENDER_CHUNK], out[lo : lo + RENDER_CHUNK])
    return out[0] if single else out


def _paint(boards: np.ndarray, out: np.ndarray) -> None:
    """Background, then the disk pixels of every stone: ``boards`` ``[b, N, N]`` into ``out`` ``[b, S, S, 3]``."""
    b, n, size = boards.shape[0], boards.shape[1], out.shape[1]
    _, _, bg = layout(n, size)
    pix, offsets = _disk_pixels(n, size)
    out[:] = bg
    flat_out = out.reshape(b * size * size, 3)  # (b*S*S, 3), a view of the contiguous chunk
    flat_boards = boards.reshape(b, n * n)
    for colour, rgb in STONE_RGB.items():
        bi, pi = np.nonzero(flat_boards == colour)
        if bi.size == 0:
            continue
        lengths = offsets[pi + 1] - offsets[pi]
        starts = np.repeat(offsets[pi] - np.concatenate([[0], np.cumsum(lengths)[:-1]]), lengths)
        idx = pix[np.arange(lengths.sum()) + starts] + np.repeat(bi * size * size, lengths)
        flat_out[idx] = rgb


def render_boards_torch(boards, size: int = 256):
    """Same pixels as ``render_boards`` for a torch tensor ``[B, N, N]`` on any device -> uint8 ``[B, S, S, 3]``."""
    import torch

    single = boards.dim() == 2
    if single:
        boards = boards[None]
    b, n = boards.shape[0], boards.shape[1]
    _, label, bg = layout(n, size)
    dev = boards.device
    label_t = torch.from_numpy(np.array(label)).to(dev).view(-1)  # (S*S,)
    bg_t = torch.from_numpy(np.array(bg)).to(dev)  # (S, S, 3)
    ext = torch.cat([boards.reshape(b, n * n).long(), torch.zeros(b, 1, dtype=torch.long, device=dev)], 1)
    v = ext[:, label_t].view(b, size, size)  # (B, S, S) colour under each pixel
    lut = torch.tensor([BACKGROUND, STONE_RGB[1], STONE_RGB[2]], dtype=torch.uint8, device=dev)
    out = torch.where((v == 0)[..., None], bg_t, lut[v])  # (B, S, S, 3)
    return out[0] if single else out


def intersection_colours(frames: np.ndarray, n: int = 9) -> np.ndarray:
    """Read a board back from frames ``[B, S, S, 3]``: mean colour of a small patch at each intersection.

    Returns ``[B, n, n]`` with 0 empty, 1 black, 2 white, by nearest of the three reference colours.
    """
    frames = np.asarray(frames, dtype=np.float32)
    if frames.ndim == 3:
        frames = frames[None]
    size = frames.shape[1]
    pos, _, _ = layout(n, size)
    k = max(1, int(round(size / 256 * 4)))
    offs = np.concatenate([np.arange(-k, 0), np.arange(1, k + 1)])  # skip the grid line itself
    ys = np.clip(pos[:, None] + offs[None, :], 0, size - 1)
    patch = frames[:, ys[:, None, :, None], ys[None, :, None, :]]  # (B, n, n, 2k, 2k, 3)
    mean = patch.mean(axis=(3, 4))  # (B, n, n, 3)
    refs = np.array([BACKGROUND, STONE_RGB[1], STONE_RGB[2]], dtype=np.float32)
    d = ((mean[..., None, :] - refs) ** 2).sum(-1)  # (B, n, n, 3)
    return d.argmin(-1).astype(np.int8)
