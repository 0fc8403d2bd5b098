"""``videoworld gobench build``: the whole Video-GoBench recipe at a named size.

Steps: training games -> test games (other seeds) -> annotated test set -> statistics (with the
repetition rate of test states in the training set). Every step is resumable, so rerunning the command
finishes what a killed run left. With ``--shard i/n`` only the game generation of that shard runs (for
a cluster); run once more without ``--shard`` to make the test set and statistics.
"""

from __future__ import annotations

import hashlib
import json
import time
from dataclasses import asdict, dataclass
from pathlib import Path

from ..io import write_json_atomic
from .selfplay import GenerateConfig, generate
from .stats import dataset_stats, plot_stats
from .testset import TestsetConfig, build_testset


@dataclass(frozen=True)
class GoBenchPreset:
    name: str
    train: GenerateConfig
    test: GenerateConfig
    testset: TestsetConfig
    note: str = ""


PRESETS = {
    "tiny": GoBenchPreset(
        "tiny",
        train=GenerateConfig(engine=("gnugo:1", "pachi:500"), games=24, max_moves=100, scorer="gnugo:1",
                             seed=1, chunk=4, prefix="train", opening_moves=2),
        test=GenerateConfig(engine=("gnugo:1", "pachi:500"), games=4, max_moves=100, scorer="gnugo:1",
                            seed=2, chunk=2, prefix="test", opening_moves=2),
        testset=TestsetConfig(oracle="katanet", skip_opening=10, positions=12, seed=0, chunk=3),
        note="minutes on 2 cores; used by `make demo`",
    ),
    "small": GoBenchPreset(
        "small",
        train=GenerateConfig(engine=("pachi:1000", "pachi:2000"), vs=("pachi:1000", "gnugo:8", "gnugo:10"),
                             games=5000, max_moves=160, scorer="gnugo:10", seed=1, chunk=16, prefix="train"),
        test=GenerateConfig(engine=("pachi:2000",), vs=("gnugo:10", "pachi:2000"), games=100, max_moves=160,
                            scorer="gnugo:10", seed=2, chunk=4, prefix="test"),
        testset=TestsetConfig(oracle="katanet", skip_opening=10, positions=1000, seed=0, chunk=4),
        note="hours on one machine",
    ),
    "cpu": GoBenchPreset(
        "cpu",
        train=GenerateConfig(engine=("katanet:@temperature=0.8@temperature_moves=12@resign=0.02@resign_moves=3"
                                     "@compile=1",), games=4900, max_moves=160, scorer="katanet", seed=1, chunk=50,
                             prefix="train"),
        test=GenerateConfig(engine=("katanet:@temperature=0.8@temperature_moves=12@compile=1",), games=200,
                            max_moves=160, scorer="katanet", seed=2, chunk=50, prefix="test"),
        testset=TestsetConfig(oracle="katanet", skip_opening=10, positions=600, seed=0, chunk=20),
        note="batched katanet self-play (strong, raw policy), about 45 min on 2 cores; committed as "
             "data/gobench-cpu",
    ),
    "paper": GoBenchPreset(
        "paper",
        train=GenerateConfig(engine=("katago",), games=10_000_000, max_moves=160, scorer="gnugo:10", seed=1,
                             chunk=1000, prefix="train"),
        test=GenerateConfig(engine=("katago",), games=1000, max_moves=160, scorer="gnugo:10", seed=2, chunk=10,
                            prefix="test"),
        testset=TestsetConfig(oracle="katago", skip_opening=10, positions=56_000, seed=0, chunk=64),
        note="the paper's target (10M games, 56k test positions); run sharded: --shard i/n on each node",
    ),
}


def build(preset: GoBenchPreset, out: str | Path, shard: tuple[int, int] = (0, 1), workers: int | None = None,
          log=print) -> dict:
    out = Path(out)
    summary: dict = {"preset": preset.name, "out": str(out), "steps": {}}
    t0 = time.time()
    log(f"[build {preset.name}] 1/4 training games: {preset.train.games} x {'/'.join(preset.train.engine)}"
        + (f" vs {'/'.join(preset.train.vs)}" if preset.train.vs else " self-play") + f" -> {out / 'train'}")
    summary["steps"]["train"] = generate(preset.train, out / "train", shard=shard, workers=workers).as_dict()
    log(f"[build {preset.name}] 2/4 test games: {preset.test.games} (other seeds) -> {out / 'test_games'}")
    summary["steps"]["test_games"] = generate(preset.test, out / "test_games", shard=shard, workers=workers).as_dict()
    if shard != (0, 1):
        log(f"[build {preset.name}] shard {shard[0]}/{shard[1]} done; rerun without --shard for the test set")
        return summary
    ts = preset.testset
    log(f"[build {preset.name}] 3/4 test set: {ts.positions} positions past move {ts.skip_opening}, "
        f"oracle {ts.oracle} -> {out / 'testset'}")
    summary["steps"]["testset"] = build_testset(out / "test_games", out / "testset", ts, workers=workers,
                                                exclude_games=out / "train")
    log(f"[build {preset.name}] 4/4 statistics")
    st = dataset_stats(out / "train")
    st_test = dataset_stats(out / "test_games", against=out / "train")
    plot_stats(st_test, out / "stats.png")
    summary["stats"] = {"train": st, "test": st_test}
    summary["seconds"] = time.time() - t0
    summary["config"] = asdict(preset)
    summary["command"] = f"videoworld gobench build --preset {preset.name} --out {out.name}"
    summary["versions"] = versions()
    summary["files"] = file_hashes(out)
    write_json_atomic(out / "build.json", summary)
    removed = summary["steps"]["testset"].get("removed_in_exclude_games", 0)
    log(f"[build {preset.name}] train: {st['games']} games, {st['positions']} positions, {st['unique_states']} "
        f"unique states; test set: {summary['steps']['testset']['positions']} positions "
        f"({removed} candidates removed: their state occurs in the training games); "
        f"test states seen in train: {100 * st_test['repetition_rate']:.1f}%; {summary['seconds']:.0f} s")
    return summary


def versions() -> dict:
    """The versions a build ran with (Python, this package, the numeric libraries)."""
    import platform
    from importlib import metadata

    out = {"python": platform.python_version(), "machine": platform.machine()}
    for pkg in ("videoworld", "numpy", "torch"):
        try:
            out[pkg] = metadata.version(pkg)
        except metadata.PackageNotFoundError:
            out[pkg] = None
    return out


def file_hashes(folder: str | Path) -> dict:
    """sha256 of every data file under ``folder`` (``.npz`` and ``.json``, not ``build.json``), by relative path."""
    folder = Path(folder)
    files = sorted(p for p in folder.rglob("*") if p.is_file() and p.suffix in (".npz", ".json")
                   and p.name != "build.json" and not p.name.startswith("."))
    return {str(p.relative_to(folder)): hashlib.sha256(p.read_bytes()).hexdigest() for p in files}


def verify(folder: str | Path) -> list[str]:
    """Differences between a built benchmark and the hashes its ``build.json`` recorded (empty: intact)."""
    folder = Path(folder)
    recorded = json.loads((folder / "build.json").read_text())["files"]
    found = file_hashes(folder)
    bad = [f"{name}: missing" for name in sorted(set(recorded) - set(found))]
    bad += [f"{name}: not in build.json" for name in sorted(set(found) - set(recorded))]
    bad += [f"{name}: sha256 differs" for name in sorted(set(recorded) & set(found)) if recorded[name] != found[name]]
    return bad
