"""Model files without pickle: safetensors weights with the model's kind and config as metadata, written
to a temporary name and renamed into place; the run folders training writes them into; loading any of them.

A run folder looks like::

    run/config.json                      what was trained (task, preset, model and train config)
    run/checkpoints/step_00000200/       model.safetensors, state.pt (optimizer, RNG, step), meta.json
    run/train.csv, run/eval.csv, run/tb/ logs; run/summary.json at the end

Every ``--checkpoint`` flag accepts a ``model.safetensors`` file, a ``step_*`` folder or a run folder
(its latest checkpoint). Writing checkpoints with their training state is ``train/checkpoint.py``'s job.
"""

from __future__ import annotations

import dataclasses
import json
import os
import typing
from pathlib import Path

import torch
from safetensors import safe_open
from safetensors.torch import load_file, save_file

from ..errors import BadValue
from ..io import atomic_path
from .idm import IDMConfig, InverseDynamicsModel
from .ldm import LatentDynamicsModel, LDMConfig
from .policy import PolicyConfig, PolicyNet
from .robot_idm import RobotIDM, RobotIDMConfig
from .robot_bc import RobotBC, RobotBCConfig
from .tokenizer import FrameTokenizer, TokenizerConfig
from .transformer import Transformer, TransformerConfig


class CheckpointError(BadValue):
    """A file or folder that is not a readable videoworld checkpoint (names the path and the reason)."""


def model_kinds() -> dict:
    """Every model the project trains: kind -> (config dataclass, module class)."""
    return {"tokenizer": (TokenizerConfig, FrameTokenizer), "ldm": (LDMConfig, LatentDynamicsModel),
            "transformer": (TransformerConfig, Transformer), "idm": (IDMConfig, InverseDynamicsModel),
            "robot_idm": (RobotIDMConfig, RobotIDM), "robot_ldm": (LDMConfig, LatentDynamicsModel),
            "robot_bc": (RobotBCConfig, RobotBC),
            "policy": (PolicyConfig, PolicyNet)}


def config_to_dict(cfg) -> dict:
    return dataclasses.asdict(cfg)


def config_from_dict(cls, d: dict, where: str = "config"):
    """Rebuild a frozen config dataclass from JSON (lists back to tuples); unknown keys are an error."""
    hints = typing.get_type_hints(cls)
    names = {f.name for f in dataclasses.fields(cls)}
    unknown = set(d) - names
    if unknown:
        raise CheckpointError(f"{where}: unknown {cls.__name__} fields {sorted(unknown)}")
    kw = {}
    for k, v in d.items():
        hint = hints.get(k)
        if isinstance(v, list) and (hint is tuple or "tuple" in str(hint)):
            v = tuple(v)
        want = {int: (int,), float: (int, float), bool: (bool,), str: (str,), tuple: (tuple,)}.get(hint)
        if want and (not isinstance(v, want) or (bool not in want and isinstance(v, bool))):
            raise CheckpointError(f"{where}: {cls.__name__}.{k} should be {hint.__name__}, got {v!r}")
        kw[k] = v
    return cls(**kw)


def _dedupe(state: dict) -> tuple[dict, dict]:
    """safetensors stores no shared tensors: keep one name per storage, return the aliases."""
    out, seen, aliases = {}, {}, {}
    for k, v in state.items():
        key = (v.untyped_storage().data_ptr(), v.storage_offset(), tuple(v.shape)) if v.numel() else None
        if key is not None and key in seen:
            aliases[k] = seen[key]
            continue
        if key is not None:
            seen[key] = k
        out[k] = v.detach().contiguous().cpu()
    return out, aliases


INT8_MIN = 16384  # the smallest tensor ``int8_rows`` stores as int8 (biases, norms and small tables stay float)


def int8_rows(state: dict, min_numel: int = INT8_MIN) -> tuple[dict, list]:
    """Weight-only int8 storage: each floating tensor of >= 2 dims and >= ``min_numel`` entries as int8 rows (along
    its first dim: a linear layer's outputs, a convolution's filters, an embedding's tokens) times a float16 scale
    per row (``max |w| / 127``, symmetric, so a zero stays zero); returns the state (the scale of ``name`` as
    ``name#scale``) and the names stored so. ``from_int8_rows`` inverts it to within half a step of each row."""
    out, names = {}, []
    for k, v in state.items():
        if not (v.is_floating_point() and v.ndim >= 2 and v.numel() >= min_numel):
            out[k] = v
            continue
        w = v.detach().float().reshape(len(v), -1)
        scale = (w.abs().amax(1) / 127).to(torch.float16).float()  # the stored scale, so rows round with it
        scale = torch.where(scale > 0, scale, torch.ones_like(scale))
        out[k] = (w / scale[:, None]).round().clamp(-127, 127).to(torch.int8).reshape(v.shape)
        out[f"{k}#scale"] = scale.to(torch.float16)
        names.append(k)
    return out, names


def from_int8_rows(state: dict, names: list) -> dict:
    """``int8_rows``' state and names -> float32 tensors in place of the int8 rows (the scales dropped)."""
    out = dict(state)
    for k in names:
        q, scale = out.pop(k), out.pop(f"{k}#scale")
        out[k] = (q.float().reshape(len(q), -1) * scale.float()[:, None]).reshape(q.shape)
    return out


def save_model_file(path: str | Path, kind: str, cfg, state: dict, extra: dict | None = None) -> None:
    tensors, aliases = _dedupe(state)
    meta = {"kind": kind, "config": json.dumps(config_to_dict(cfg)), "aliases": json.dumps(aliases)}
    for k, v in (extra or {}).items():
        meta[k] = json.dumps(v, separators=(",", ":"))
    with atomic_path(path) as tmp:
        save_file(tensors, str(tmp), metadata=meta)


def run_folder(file: str | Path) -> Path:
    """What a model file's recorded dependencies are relative to: the run folder of
    ``run/checkpoints/step_N/model.safetensors``, else the file's own folder (an exported model)."""
    file = Path(file).resolve()
    return file.parents[2] if file.parent.parent.name == "checkpoints" else file.parent


def relative_dependency(path: str | Path, run: str | Path) -> str:
    """``path`` (a model this run depends on) recorded relative to the run folder, so the two move together."""
    return os.path.relpath(Path(path).resolve(), Path(run).resolve())


DEPENDENCIES = ("tokenizer", "ldm")  # the models a token folder's metadata names by path


def with_dependencies(tokens: dict, fn) -> dict:
    """``tokens`` metadata with each recorded dependency path replaced by ``fn(path)``."""
    return {**tokens, **{k: fn(tokens[k]) for k in DEPENDENCIES if tokens.get(k)}}


def dependency(recorded: str, file: str | Path) -> str:
    """A dependency path recorded in ``file``'s metadata, resolved: relative to its run folder (see
    ``run_folder``); a relative path that only exists from the working folder (older runs) is kept."""
    p = Path(recorded)
    anchored = run_folder(file) / p
    return str(p) if p.is_absolute() or (not anchored.exists() and p.exists()) else str(anchored)


def list_checkpoints(run: str | Path) -> list[tuple[int, Path]]:
    """``(step, folder)`` of every complete checkpoint of a run, oldest first."""
    steps = sorted(p for p in (Path(run) / "checkpoints").glob("step_*") if (p / "model.safetensors").exists())
    return [(int(p.name.split("_")[1]), p) for p in steps]


def latest_checkpoint(run: str | Path) -> Path | None:
    steps = list_checkpoints(run)
    return steps[-1][1] if steps else None


def resolve_checkpoint(path: str | Path) -> Path:
    """A model file, a checkpoint folder or a run folder -> the ``model.safetensors`` to load."""
    p = Path(path)
    if p.is_file():
        return p
    if (p / "model.safetensors").is_file():
        return p / "model.safetensors"
    if p.is_dir():
        last = latest_checkpoint(p)
        if last is not None:
            return last / "model.safetensors"
        raise CheckpointError(f"{p}: no checkpoint in this folder (expected checkpoints/step_*/model.safetensors)")
    raise CheckpointError(f"{p}: no such checkpoint file or folder")


def read_metadata(path: str | Path) -> dict:
    path = resolve_checkpoint(path)
    try:
        with safe_open(str(path), "pt") as f:
            meta = f.metadata() or {}
    except Exception as e:  # safetensors raises its own error types for bad headers
        raise CheckpointError(f"{path}: not a readable safetensors file ({e})") from e
    if "kind" not in meta or "config" not in meta:
        raise CheckpointError(f"{path}: no videoworld metadata (kind, config) in this safetensors file")
    return meta


def load_model(path: str | Path, kind: str | None = None, device: str | torch.device = "cpu"):
    """Load any project model from a checkpoint; returns ``(model, metadata)`` with the model in eval mode."""
    file = resolve_checkpoint(path)
    meta = read_metadata(file)
    if kind is not None and meta["kind"] != kind:
        raise CheckpointError(f"{file}: a {meta['kind']} checkpoint, expected a {kind}")
    kinds = model_kinds()
    if meta["kind"] not in kinds:
        raise CheckpointError(f"{file}: unknown model kind {meta['kind']!r}")
    cfg_cls, model_cls = kinds[meta["kind"]]
    cfg = config_from_dict(cfg_cls, json.loads(meta["config"]), where=str(file))
    model = model_cls(cfg)
    try:
        state = from_int8_rows(load_file(str(file)), json.loads(meta.get("int8", "[]")))
    except KeyError as e:  # an int8 tensor named without its scale
        raise CheckpointError(f"{file}: int8 weights without their scale ({e})") from e
    for alias, name in json.loads(meta.get("aliases", "{}")).items():
        state[alias] = state[name]
    try:
        missing, unexpected = model.load_state_dict(state, strict=False)
    except RuntimeError as e:  # shape mismatches
        raise CheckpointError(f"{file}: weights do not match the {meta['kind']} config: {e}") from e
    if missing or unexpected:
        raise CheckpointError(f"{file}: weights do not match the {meta['kind']} config "
                              f"(missing {missing[:5]}, unexpected {unexpected[:5]})")
    return model.to(device).eval(), meta
