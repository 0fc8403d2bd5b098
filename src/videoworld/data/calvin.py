"""CALVIN's on-disk dataset format: our demonstrations written in it, and a reader for ours or the real release.

A split folder (``training/`` or ``validation/``) holds one ``episode_%07d.npz`` per step (``rgb_static``
``[H, W, 3]`` uint8, ``actions`` = absolute tcp xyz + euler + gripper, ``rel_actions`` = the 7-D relative
action, ``robot_obs`` [15], ``scene_obs`` [24]), ``ep_start_end_ids.npy`` (``[[start, end], ...]``,
inclusive step indices of each continuous episode), ``scene_info.npy`` and
``lang_annotations/auto_lang_ann.npy`` (``{"language": {"ann", "task", "emb"}, "info": {"indx"}}``: one
instruction, task name and sentence embedding per annotated ``(start, end)`` window).

``scene_info.npy`` and ``auto_lang_ann.npy`` are pickled numpy objects in CALVIN's release; the reader
loads them with ``allow_pickle`` (only open datasets you trust) and never unpickles anything else. Our
writer adds ``labelled_ids.npy``: the episodes whose actions the pipeline may use (the small labelled
subset); elsewhere actions are written (the format has them) but the video dataset ignores them.
Every file is written under a temporary name and renamed; ``ep_start_end_ids.npy`` is written last, so
a split without it is incomplete.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from ..errors import BadValue, NotFound
from ..io import atomic_path

STEP_KEYS = ("rgb_static", "actions", "rel_actions", "robot_obs", "scene_obs")


def _save_npy(path: Path, obj, pickle: bool = False) -> None:
    with atomic_path(path) as tmp, open(tmp, "wb") as f:
        np.save(f, obj, allow_pickle=pickle)


def save_step(path: Path, step: dict) -> None:
    with atomic_path(path) as tmp, open(tmp, "wb") as f:
        np.savez_compressed(f, **step)


def write_split(folder, episodes: list[dict], scene: str = "videoworld_tabletop", labelled: int = 0,
                embed=None) -> dict:
    """Write rollouts (``experts.rollout(..., record=True)`` dicts with ``instruction``) as a CALVIN split."""
    folder = Path(folder)
    folder.mkdir(parents=True, exist_ok=True)
    ids, idx = [], 0
    for ep in episodes:
        start = idx
        for t in range(len(ep["actions"])):
            absolute = np.concatenate([ep["robot_obs"][t + 1][:6], ep["actions"][t][6:7]]).astype(np.float32)
            save_step(folder / f"episode_{idx:07d}.npz", {
                "rgb_static": ep["frames"][t], "actions": absolute, "rel_actions": ep["actions"][t].astype(np.float32),
                "robot_obs": ep["robot_obs"][t].astype(np.float32), "scene_obs": ep["scene_obs"][t].astype(np.float32)})
            idx += 1
        ids.append((start, idx - 1))
    anns = [ep["instruction"] for ep in episodes]
    emb = np.asarray(embed(anns), dtype=np.float32)[:, None, :] if embed else np.zeros((len(anns), 1, 0), np.float32)
    return write_index(folder, ids, anns, [ep["task"] for ep in episodes], emb, {scene: [0, idx - 1]}, labelled)


def write_index(folder, ids: list, anns: list, tasks: list, emb: np.ndarray, scene_info: dict, labelled: int) -> dict:
    """The split's index files for step files already in ``folder``: one instruction per episode;
    ``ep_start_end_ids.npy`` last (a split without it is incomplete)."""
    folder = Path(folder)
    (folder / "lang_annotations").mkdir(parents=True, exist_ok=True)
    _save_npy(folder / "lang_annotations" / "auto_lang_ann.npy",
              {"language": {"ann": list(anns), "task": list(tasks), "emb": emb}, "info": {"episodes": [], "indx": ids}},
              pickle=True)
    _save_npy(folder / "scene_info.npy", scene_info, pickle=True)
    _save_npy(folder / "labelled_ids.npy", np.arange(min(labelled, len(ids)), dtype=np.int64))
    _save_npy(folder / "ep_start_end_ids.npy", np.array(ids, dtype=np.int64).reshape(-1, 2))
    return {"episodes": len(ids), "steps": int(ids[-1][1]) + 1 if ids else 0, "labelled": min(labelled, len(ids))}


class CalvinSplit:
    """A CALVIN split folder: continuous episodes and language-annotated windows."""

    def __init__(self, folder):
        self.folder = Path(folder)
        ids = self.folder / "ep_start_end_ids.npy"
        if not ids.is_file():
            raise NotFound(f"{self.folder}: no ep_start_end_ids.npy (not a CALVIN split, or incomplete)")
        self.ep_ids = np.load(ids).astype(np.int64).reshape(-1, 2)
        lang = self.folder / "lang_annotations" / "auto_lang_ann.npy"
        self.lang = np.load(lang, allow_pickle=True).item() if lang.is_file() else None
        info = self.folder / "scene_info.npy"
        self.scene_info = np.load(info, allow_pickle=True).item() if info.is_file() else {}
        lab = self.folder / "labelled_ids.npy"
        self.labelled = set(np.load(lab).tolist()) if lab.is_file() else set(range(len(self.ep_ids)))

    def __len__(self) -> int:
        return len(self.ep_ids)

    def step(self, i: int) -> dict:
        path = self.folder / f"episode_{i:07d}.npz"
        try:
            with np.load(path) as z:
                return {k: z[k] for k in z.files if k in STEP_KEYS}
        except (OSError, ValueError) as e:
            raise BadValue(f"{path}: unreadable step file ({e})") from None

    def window(self, start: int, end: int) -> dict:
        steps = [self.step(i) for i in range(start, end + 1)]
        return {k: np.stack([s[k] for s in steps]) for k in steps[0]}

    def episode(self, k: int) -> dict:
        start, end = self.ep_ids[k]
        return self.window(int(start), int(end))

    def annotations(self) -> list[dict]:
        """Language windows: ``{"start", "end", "task", "instruction", "emb"}`` (empty without annotations)."""
        if not self.lang:
            return []
        lang, info = self.lang["language"], self.lang["info"]
        emb = lang.get("emb")
        return [{"start": int(s), "end": int(e), "task": lang["task"][i], "instruction": lang["ann"][i],
                 "emb": None if emb is None or emb.shape[-1] == 0 else np.asarray(emb[i]).reshape(-1)}
                for i, (s, e) in enumerate(info["indx"])]


def open_dataset(root) -> dict:
    """The splits of a CALVIN dataset folder (``training``/``validation``) or the folder itself if it is one."""
    root = Path(root)
    if (root / "ep_start_end_ids.npy").is_file():
        return {"data": CalvinSplit(root)}
    splits = {name: CalvinSplit(root / name) for name in ("training", "validation") if (root / name).is_dir()}
    if not splits:
        raise NotFound(f"{root}: neither a CALVIN split nor a folder with training/ or validation/")
    return splits
