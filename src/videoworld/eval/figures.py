"""Figures people look at: reconstructions and decoded latent codes as image grids (PNG)."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import torch
from PIL import Image

from ..data.clips import tensor_to_frames
from ..io import atomic_path


def image_grid(rows: list[np.ndarray], pad: int = 2) -> np.ndarray:
    """Rows of frames ``[k, S, S, 3]`` (uint8; rows may be shorter) -> one image, white gaps."""
    s = rows[0].shape[1]
    cols = max(len(r) for r in rows)
    out = np.full((len(rows) * (s + pad) + pad, cols * (s + pad) + pad, 3), 255, np.uint8)
    for i, r in enumerate(rows):
        for j, f in enumerate(r):
            y, x = pad + i * (s + pad), pad + j * (s + pad)
            out[y : y + s, x : x + s] = f
    return out


def save_png(path: str | Path, img: np.ndarray, scale: int = 1) -> Path:
    im = Image.fromarray(img)
    if scale > 1:
        im = im.resize((im.width * scale, im.height * scale), Image.NEAREST)
    with atomic_path(path) as tmp:
        im.save(tmp, format="PNG")
    return Path(path)


@torch.no_grad()
def ldm_reconstruction_figure(model, ds, path: str | Path, device="cpu", clips: int = 4) -> Path:
    """For a few clips: the true frames t..t+H, then ``decode(x_t, codes)`` under them (blank first cell)."""
    model.eval()
    idx = np.linspace(0, len(ds) - 1, min(clips, len(ds))).round().astype(int)
    rows = []
    for i in idx:
        clip = ds[int(i)]["frames"][None].to(device)  # (1, H+1, 3, S, S)
        codes = model.encode(clip)
        recon = model.decode(clip[:, 0], codes)[0]  # (H, 3, S, S)
        truth = tensor_to_frames(clip[0].cpu())
        rows.append(truth)
        rows.append(np.concatenate([np.full_like(truth[:1], 255), tensor_to_frames(recon.float().cpu())]))
    scale = max(1, 128 // truth.shape[1])
    return save_png(path, image_grid(rows), scale)
