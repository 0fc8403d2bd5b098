"""The committed `cpu` Video-GoBench (``data/gobench-cpu``): intact, loadable, and honest."""

import json
from pathlib import Path

import pytest

from videoworld.data.build import PRESETS, verify
from videoworld.data.stats import state_key
from videoworld.data.store import GameStore
from videoworld.data.testset import Testset, game_states

ROOT = Path(__file__).resolve().parents[2] / "data" / "gobench-cpu"


@pytest.fixture(scope="module")
def build():
    if not (ROOT / "build.json").exists():
        pytest.fail(f"{ROOT} is missing: the committed cpu benchmark (videoworld gobench build --preset cpu)")
    return json.loads((ROOT / "build.json").read_text())


def test_files_match_their_recorded_hashes(build):
    assert verify(ROOT) == []
    assert build["preset"] == "cpu" and build["command"].startswith("videoworld gobench build --preset cpu")
    assert build["config"]["train"]["seed"] == PRESETS["cpu"].train.seed
    assert {"python", "numpy", "torch", "videoworld"} <= set(build["versions"])


def test_sizes_and_no_test_state_occurs_in_training(build):
    train = GameStore(ROOT / "train")
    assert len(train) >= 4000
    ts = Testset(ROOT / "testset")
    assert len(ts) >= 500 and ts.meta["oracle"] == "katanet"
    assert ts.meta["removed_in_exclude_games"] == build["steps"]["testset"]["removed_in_exclude_games"]
    a = ts.arrays
    assert (a["move_number"] > PRESETS["cpu"].testset.skip_opening).all()
    seen = game_states(train)
    assert not any((state_key(a["boards"][i]), int(a["to_play"][i])) in seen for i in range(len(ts)))
