"""Training checkpoints: a model file (``models/checkpoint.py``) plus a ``weights_only``-loadable training
state (optimizer, RNG, step) and its metadata, written into a temporary folder and renamed into place.
"""

from __future__ import annotations

import shutil
from pathlib import Path

import torch

from ..io import atomic_folder, remove_stale_temporaries, write_json_atomic
from ..models.checkpoint import save_model_file


def save_checkpoint(run: str | Path, step: int, kind: str, cfg, model_state: dict, train_state: dict,
                    meta: dict, keep: int = 3, extra: dict | None = None) -> Path:
    """Write ``run/checkpoints/step_N`` atomically (temp folder, then rename); keep the last ``keep``."""
    ckdir = Path(run) / "checkpoints"
    ckdir.mkdir(parents=True, exist_ok=True)
    final = ckdir / f"step_{step:08d}"
    with atomic_folder(final) as tmp:
        save_model_file(tmp / "model.safetensors", kind, cfg, model_state, {"step": step, **(extra or {})})
        torch.save(train_state, tmp / "state.pt")
        write_json_atomic(tmp / "meta.json", {"step": step, "kind": kind, **meta})
    remove_partial_checkpoints(run)
    steps = sorted(p for p in ckdir.glob("step_*") if p.is_dir())
    for old in steps[:-keep] if keep > 0 else []:
        shutil.rmtree(old, ignore_errors=True)
    return final


def remove_partial_checkpoints(run: str | Path) -> list[Path]:
    """Delete the temporary folders of checkpoints whose writer died (one writer per run: rank 0)."""
    return remove_stale_temporaries(Path(run) / "checkpoints", ".step_*.tmp")


def load_train_state(ckpt_dir: str | Path) -> dict:
    return torch.load(Path(ckpt_dir) / "state.pt", weights_only=True, map_location="cpu")
