"""Expert demonstrations as unlabeled video (VideoWorld Sec. 5): recorded on every local core, sharded
for any job scheduler (``--shard i/n``), merged into one CALVIN split.

Episode ``k`` of a recording is every task of every environment rolled out with seed ``seed + k``, in
task order, so episodes interleave tasks and environments and the labelled subset (the first
``labelled`` episodes) covers every task. Shard ``i`` of ``n`` records the episodes ``k`` with
``k % n == i``; ``merge_demos`` puts shards back in ``k`` order, so shards 0..n-1 merged equal the
unsharded recording. A folder is written under a temporary name and renamed when complete, with
``demos.json`` (the settings, the ``k`` of each episode) beside the split; a rerun with the same
settings is a no-op, other settings are refused.
"""

from __future__ import annotations

import json
import multiprocessing
import os
import shutil
from concurrent.futures import FIRST_COMPLETED, ProcessPoolExecutor, wait
from pathlib import Path

import numpy as np

from ..data.calvin import CalvinSplit, write_index, write_split
from ..errors import BadValue, NotFound
from ..io import atomic_folder, write_json_atomic
from .experts import env_of, instruction, make_env, rollout
from .language import embed


def record_chunk(tasks: list[str], ks: list[int], seed: int, image_size: int, progress=None,
                 env: str | None = None) -> list[tuple[int, list[dict], int]]:
    """Episodes ``ks``: for each ``k``, the successful rollouts of every task (in order) and the failures;
    ``progress(task, k)`` after each rollout. ``env``: every task's environment (default: by task name)."""
    by_env: dict[str, list] = {}
    for t in tasks:
        by_env.setdefault(env or env_of(t), []).append(t)
    envs = {name: make_env(name, image_size=image_size) for name in by_env}
    out = []
    try:
        for k in ks:
            eps, failed = [], 0
            for name, ts in by_env.items():
                for t in ts:
                    ep = rollout(envs[name], t, seed + k, record=True)
                    if progress:
                        progress(t, k)
                    if ep["success"]:
                        eps.append({**ep, "instruction": instruction(name, t)})
                    else:
                        failed += 1
            out.append((k, eps, failed))
    finally:
        for e in envs.values():
            e.close()
    return out


def _existing(out: Path, want: dict) -> dict | None:
    """The stored meta of a finished folder with the same settings; None when there is none."""
    meta_path = out / "demos.json"
    if not out.exists():
        return None
    if not meta_path.is_file():
        raise BadValue(f"{out}: exists and holds no demos.json (not a finished recording); choose another --out")
    meta = json.loads(meta_path.read_text())
    have = meta.get("settings")
    if have is None:
        raise BadValue(f"{out}: demonstrations recorded by an older version (no settings in demos.json); "
                         "record them again in a new folder")
    if have != want:
        diff = ", ".join(f"{k} {have.get(k)!r} (asked {want[k]!r})" for k in want if have.get(k) != want[k])
        raise BadValue(f"{out}: already holds demonstrations with other settings: {diff}")
    return meta


def record_demos(out, tasks, episodes: int, labelled: int = 0, image_size: int = 64, seed: int = 0,
                 progress=None, shard: tuple[int, int] = (0, 1), workers: int | None = 1,
                 env: str | None = None) -> dict:
    """Expert demonstrations of ``tasks`` (of one or several environments), ``episodes`` per task (this
    shard's share of them), written as one CALVIN split with ``demos.json``; ``workers`` processes
    (None: every core). Failed rollouts are dropped (counted in ``failed_dropped``). ``env`` names the
    environment of every task (needed for CALVIN's drawer tasks, whose names the tabletop shares)."""
    out, (i, n) = Path(out), shard
    if not 0 <= i < n:
        raise BadValue(f"shard {i}/{n}: need 0 <= i < n")
    tasks = list(tasks)
    want = {"tasks": tasks, "episodes_per_task": int(episodes), "seed": int(seed), "image_size": int(image_size),
            "labelled": int(labelled), "shard": [i, n], **({"env": env} if env else {})}
    done = _existing(out, want)
    if done is not None:
        return {**done, "recorded_now": 0}
    ks = [k for k in range(episodes) if k % n == i]
    workers = max(1, min(workers or os.cpu_count() or 1, len(ks) or 1))
    if workers == 1:
        results = record_chunk(tasks, ks, seed, image_size, progress, env)
    else:  # contiguous chunks, a few per worker (one environment start per chunk); spawn: no forked GL state
        chunks = [c.tolist() for c in np.array_split(np.array(ks), min(len(ks), 4 * workers)) if len(c)]
        results = []
        with ProcessPoolExecutor(workers, mp_context=multiprocessing.get_context("spawn")) as ex:
            pending = {ex.submit(record_chunk, tasks, c, seed, image_size, None, env) for c in chunks}
            while pending:
                finished, pending = wait(pending, return_when=FIRST_COMPLETED)
                for f in finished:
                    part = f.result()
                    results += part
                    for k, _, _ in part:
                        for t in tasks if progress else ():
                            progress(t, k)
    results.sort(key=lambda r: r[0])
    episodes_out = [ep for _, eps, _ in results for ep in eps]
    envs = [env] if env else list(dict.fromkeys(env_of(t) for t in tasks))
    with atomic_folder(out) as tmp:  # demos.json last: a folder without it is not a finished recording
        meta = write_split(tmp, episodes_out, scene="videoworld_" + "+".join(envs), labelled=labelled, embed=embed)
        meta.update(settings=want, envs=envs, failed_dropped=sum(f for _, _, f in results),
                    keys=[k for k, eps, _ in results for _ in eps], out=str(out))
        write_json_atomic(tmp / "demos.json", meta)
    return {**meta, "recorded_now": len(episodes_out)}


def merge_demos(out, shards) -> dict:
    """One split from the folders of shards 0..n-1 of one recording, episodes in ``k`` order (= the
    unsharded recording); the labelled subset is the first ``labelled`` episodes of the merged order.
    Step files are hard-linked where the file system allows, else copied."""
    out, metas = Path(out), []
    for d in map(Path, shards):
        if not (d / "demos.json").is_file():
            raise NotFound(f"{d}: no demos.json (not a finished `videoworld robot demos` folder)")
        metas.append((d, json.loads((d / "demos.json").read_text())))
        if "settings" not in metas[-1][1]:
            raise BadValue(f"{d}: recorded by an older version (no settings in demos.json)")
    first = metas[0][1]["settings"]
    n = first["shard"][1]
    for d, m in metas:
        bad = [k for k in first if k != "shard" and m["settings"].get(k) != first[k]]
        if bad or m["settings"]["shard"][1] != n:
            raise BadValue(f"{d}: a shard of another recording (differs in {', '.join(bad) or 'shard count'})")
    have = sorted(m["settings"]["shard"][0] for _, m in metas)
    if have != list(range(n)):
        missing = sorted(set(range(n)) - set(have))
        raise BadValue(f"shards of {n}: missing {missing}, repeated {sorted({i for i in have if have.count(i) > 1})}")
    want = {**first, "shard": [0, 1]}
    done = _existing(out, want)
    if done is not None:
        return done
    rows = []  # (k, shard, episode index in its split, split, its annotations)
    for d, m in metas:
        split = CalvinSplit(d)
        notes = split.annotations()
        if len(m["keys"]) != len(split) or len(notes) != len(split):
            raise BadValue(f"{d}: demos.json and the split disagree on the episodes (a damaged shard)")
        rows += [(k, m["settings"]["shard"][0], j, split, notes) for j, k in enumerate(m["keys"])]
    rows.sort(key=lambda r: r[:3])
    with atomic_folder(out) as tmp:
        ids, anns, tasks, embs, idx, scene = [], [], [], [], 0, {}
        for _, _, j, split, notes in rows:
            s, e = (int(v) for v in split.ep_ids[j])
            for t in range(s, e + 1):
                src, dst = split.folder / f"episode_{t:07d}.npz", tmp / f"episode_{idx + t - s:07d}.npz"
                try:
                    os.link(src, dst)
                except OSError:
                    shutil.copyfile(src, dst)
            ids.append((idx, idx + e - s))
            idx += e - s + 1
            a = notes[j]
            anns.append(a["instruction"])
            tasks.append(a["task"])
            embs.append(np.zeros(0, np.float32) if a["emb"] is None else a["emb"])
            scene.update({name: [0, idx - 1] for name in split.scene_info})
        emb = np.stack(embs).astype(np.float32)[:, None, :] if embs else np.zeros((0, 1, 0), np.float32)
        meta = write_index(tmp, ids, anns, tasks, emb, scene, first["labelled"])
        meta.update(settings=want, envs=metas[0][1]["envs"], failed_dropped=sum(m["failed_dropped"] for _, m in metas),
                    keys=[r[0] for r in rows], merged_from=[str(d) for d, _ in metas], out=str(out))
        write_json_atomic(tmp / "demos.json", meta)
    return meta
