"""The trained agents shipped with the package: ``videoworld:pretrained``, ``video:pretrained``, ``state:pretrained``.

The bundle is one folder of half-precision safetensors files (``videoworld/pretrained/``; the largest may hold
int8 rows, ``store_int8``): the transformers,
the frame tokenizer, the LDM and the IDM they read moves with, every dependency recorded by a file name
relative to the folder, and ``bundle.json`` naming each agent's model and default options (options given
after ``@`` override them). ``export_bundle`` writes such a folder from trained run folders.
"""

from __future__ import annotations

import json
from pathlib import Path

import torch
from safetensors.torch import load_file, save_file

from ..data.sequences import Vocab
from ..errors import BadValue
from ..io import atomic_path, write_json_atomic
from ..models.checkpoint import (dependency, from_int8_rows, int8_rows, read_metadata, resolve_checkpoint,
                                with_dependencies)

BUNDLE = Path(__file__).resolve().parent.parent / "pretrained"
PATH_OPTIONS = ("idm", "ldm")  # player options that name a file of the bundle


def manifest(folder: str | Path = BUNDLE) -> dict:
    path = Path(folder) / "bundle.json"
    try:
        return json.loads(path.read_text())
    except (OSError, json.JSONDecodeError) as e:
        raise BadValue(f"{path}: no readable pretrained bundle ({e})") from None


def pretrained_player(kind: str, options: dict, folder: str | Path = BUNDLE) -> tuple[str, dict]:
    """``KIND:pretrained[@options]`` -> the bundled model file and its options (the bundle's defaults,
    then ``options``)."""
    agents = manifest(folder)["agents"]
    if kind not in agents:
        raise BadValue(f"no pretrained {kind} agent (the bundle has {', '.join(sorted(agents))})")
    entry = agents[kind]
    kw = {k: str(Path(folder) / v) if k in PATH_OPTIONS else v for k, v in entry.get("options", {}).items()}
    return str(Path(folder) / entry["model"]), {**kw, **options}


def named_player(kind: str, path: str, options: dict, make):
    """``make(path, options)`` for ``KIND:PATH``; ``KIND:pretrained`` takes the bundle's model and defaults
    (then ``options``) and is named ``KIND:pretrained``."""
    if path != "pretrained":
        return make(path, options)
    player = make(*pretrained_player(kind, options))
    player.name = f"{kind}:pretrained"
    return player


def _own_names(folder: Path, files) -> dict:
    """Resolved path -> file name for the bundle files ``files`` of ``folder`` (what a model may name as a dependency)."""
    return {str((folder / f).resolve()): f for f in files}


def _save_manifest(folder: Path, m: dict) -> dict:
    """``m`` with its total ``bytes`` recounted from its ``files``, written as ``folder/bundle.json``; returns it."""
    m["bytes"] = sum(m["files"].values())
    write_json_atomic(folder / "bundle.json", m)
    return m


def export_model(src: str | Path, dst: str | Path, names: dict, dtype=torch.float16, int8: bool = False) -> int:
    """Write the model of checkpoint ``src`` to the file ``dst``: floating weights as ``dtype`` (``int8``: its
    large weights as int8 rows with a scale each, ``models.checkpoint.int8_rows``) and the tokenizer / LDM its
    tokens name replaced by their file names in the bundle (``names``: resolved path -> file name). ``src`` may
    be a bundle file itself (int8 or not). Returns the file's size in bytes."""
    file = resolve_checkpoint(src)
    meta = dict(read_metadata(file))
    def bundled(recorded: str) -> str:
        path = str(Path(dependency(recorded, file)).resolve())
        if path not in names:
            raise BadValue(f"{file}: it depends on {path}, which is not part of the bundle")
        return names[path]

    if "tokens" in meta:
        meta["tokens"] = json.dumps(with_dependencies(json.loads(meta["tokens"]), bundled))
    if "vocab" in meta:  # written as this version writes it (the compact tables as steps)
        meta["vocab"] = json.dumps(Vocab.from_dict(json.loads(meta["vocab"])).to_dict(), separators=(",", ":"))
    state = from_int8_rows(load_file(str(file)), json.loads(meta.pop("int8", "[]")))
    state = {k: v.to(dtype) if v.is_floating_point() else v for k, v in state.items()}
    if int8:
        state, stored = int8_rows(state)
        meta["int8"] = json.dumps(stored)
    with atomic_path(dst) as tmp:
        save_file(state, str(tmp), metadata=meta)
    return Path(dst).stat().st_size


def export_bundle(models: dict, agents: dict, out: str | Path, cards: dict | None = None) -> dict:
    """``models`` {file stem: run folder or checkpoint}, ``agents`` {kind: {"model": stem, "options": {...}}}
    (option values in ``PATH_OPTIONS`` are stems too) -> the bundle folder ``out``; returns its manifest."""
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    names = {str(resolve_checkpoint(src).resolve()): f"{stem}.safetensors" for stem, src in models.items()}
    sizes = {}
    for stem in models:
        sizes[f"{stem}.safetensors"] = export_model(models[stem], out / f"{stem}.safetensors", names)
    entries = {}
    for kind, a in agents.items():
        opts = {k: f"{v}.safetensors" if k in PATH_OPTIONS else v for k, v in a.get("options", {}).items()}
        entries[kind] = {"model": f"{a['model']}.safetensors", "options": opts, **(cards or {}).get(kind, {})}
    return _save_manifest(out, {"format": "videoworld-pretrained", "version": 1, "agents": entries, "files": sizes})


def add_agent(kind: str, src: str | Path, options: dict | None = None, folder: str | Path = BUNDLE,
              card: dict | None = None, files: dict | None = None) -> dict:
    """Add (or replace) one agent whose model needs no other model, or only the bundle's own files (a ``state``
    model's tokens name the bundle's tokenizer), e.g. the reference ``policy``: its model written as
    ``KIND.safetensors`` and its entry in ``bundle.json``; returns the manifest. ``files`` {stem: run or
    checkpoint}: models it needs that the bundle lacks (a tokenizer of its own), written first as ``STEM.safetensors``."""
    folder = Path(folder)
    m = manifest(folder)
    name = f"{kind}.safetensors"
    sizes = {f"{stem}.safetensors": export_model(path, folder / f"{stem}.safetensors", {})
             for stem, path in (files or {}).items()}  # the models it depends on (themselves depending on none)
    named = {**m["files"], **sizes}
    own = _own_names(folder, [f for f in named if f != name])  # it may name the bundle's own files
    own.update({str(resolve_checkpoint(path).resolve()): f"{stem}.safetensors" for stem, path in (files or {}).items()})
    size = export_model(src, folder / name, own)
    m["agents"] = {**m["agents"], kind: {"model": name, "options": dict(options or {}), **(card or {})}}
    m["files"] = {**named, name: size}
    return _save_manifest(folder, m)


def store_int8(stems, folder: str | Path = BUNDLE) -> dict:
    """Rewrite the bundle files ``STEM.safetensors`` with their large weights as int8 rows (a scale per row; about
    half the bytes of float16, ``models.checkpoint.int8_rows``); returns the manifest with the new sizes."""
    folder = Path(folder)
    m = manifest(folder)
    own = _own_names(folder, m["files"])
    for stem in stems:
        name = f"{stem}.safetensors"
        if name not in m["files"]:
            raise BadValue(f"{folder}: no {name} in the bundle (it has {', '.join(sorted(m['files']))})")
        m["files"][name] = export_model(folder / name, folder / name, own, int8=True)
    return _save_manifest(folder, m)
