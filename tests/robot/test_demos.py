"""Demonstrations recorded in parallel and in shards equal the serial recording, step for step."""

import json

import numpy as np
import pytest

from videoworld.data.calvin import CalvinSplit
from videoworld.robot.demos import merge_demos, record_demos

TASKS = ["turn_on_light", "push_block_left"]
KW = {"labelled": 3, "image_size": 32, "seed": 4}


def _same_split(a, b):
    sa, sb = CalvinSplit(a), CalvinSplit(b)
    assert (sa.ep_ids == sb.ep_ids).all() and sa.labelled == sb.labelled
    na, nb = sa.annotations(), sb.annotations()
    assert [(x["task"], x["instruction"], x["start"], x["end"]) for x in na] == \
           [(x["task"], x["instruction"], x["start"], x["end"]) for x in nb]
    assert all(np.allclose(x["emb"], y["emb"]) for x, y in zip(na, nb))
    for i in range(int(sa.ep_ids[-1, 1]) + 1):
        x, y = sa.step(i), sb.step(i)
        assert all(np.array_equal(x[k], y[k]) for k in x), f"step {i} differs"


@pytest.fixture(scope="module")
def serial(tmp_path_factory):
    out = tmp_path_factory.mktemp("demos") / "serial"
    meta = record_demos(out, TASKS, 3, workers=1, **KW)
    return out, meta


@pytest.mark.slow
def test_shards_merged_equal_the_serial_recording(serial, tmp_path):
    out, meta = serial
    assert meta["recorded_now"] == meta["episodes"] == 6 - meta["failed_dropped"] and meta["labelled"] == 3
    assert meta["keys"] == sorted(meta["keys"])
    s0 = record_demos(tmp_path / "s0", TASKS, 3, shard=(0, 2), workers=2, **KW)  # episodes k = 0, 2: two processes
    s1 = record_demos(tmp_path / "s1", TASKS, 3, shard=(1, 2), workers=1, **KW)  # k = 1
    assert set(s0["keys"]) <= {0, 2} and set(s1["keys"]) <= {1}
    merged = merge_demos(tmp_path / "merged", [tmp_path / "s1", tmp_path / "s0"])  # any order
    assert merged["episodes"] == meta["episodes"] and merged["keys"] == meta["keys"]
    _same_split(out, tmp_path / "merged")
    assert not list(tmp_path.glob(".*partial"))  # temporaries renamed away


def test_reruns_are_no_ops_and_other_settings_are_refused(serial, tmp_path):
    out, meta = serial
    assert record_demos(out, TASKS, 3, workers=1, **KW)["recorded_now"] == 0
    with pytest.raises(ValueError, match="other settings: episodes_per_task 3 \\(asked 4\\)"):
        record_demos(out, TASKS, 4, workers=1, **KW)
    (tmp_path / "junk").mkdir()
    with pytest.raises(ValueError, match="no demos.json"):
        record_demos(tmp_path / "junk", TASKS, 1, **KW)
    with pytest.raises(ValueError, match="shard 2/2"):
        record_demos(tmp_path / "x", TASKS, 1, shard=(2, 2), **KW)


def test_merge_checks_its_shards(tmp_path):
    kw = {**KW, "labelled": 0}
    record_demos(tmp_path / "a0", TASKS[:1], 2, shard=(0, 2), **kw)
    with pytest.raises(ValueError, match="missing \\[1\\]"):
        merge_demos(tmp_path / "m", [tmp_path / "a0"])
    record_demos(tmp_path / "b1", TASKS[:1], 2, shard=(1, 2), **{**kw, "seed": 5})
    with pytest.raises(ValueError, match="another recording \\(differs in seed\\)"):
        merge_demos(tmp_path / "m", [tmp_path / "a0", tmp_path / "b1"])
    meta = json.loads((tmp_path / "a0" / "demos.json").read_text())
    (tmp_path / "a0" / "demos.json").write_text(json.dumps({**meta, "keys": meta["keys"] + [4]}))
    record_demos(tmp_path / "a1", TASKS[:1], 2, shard=(1, 2), **kw)
    with pytest.raises(ValueError, match="damaged shard"):
        merge_demos(tmp_path / "m", [tmp_path / "a0", tmp_path / "a1"])
    assert not (tmp_path / "m").exists()


def test_cli_records_shards_and_merges_them(tmp_path, capsys):
    from videoworld.cli import main

    base = ["robot", "demos", "--tasks", "turn_on_light", "--episodes", "2", "--image-size", "32", "--workers", "1"]
    for i in (0, 1):
        assert main([*base, "--shard", f"{i}/2", "--out", str(tmp_path / f"s{i}")]) == 0
    assert main([*base, "--shard", "1/2", "--out", str(tmp_path / "s1")]) == 0  # finished: nothing to do
    assert "nothing to do" in capsys.readouterr().out
    assert main(["robot", "merge-demos", str(tmp_path / "s0"), str(tmp_path / "s1"), "--out", str(tmp_path / "m"),
                 "--json"]) == 0
    meta = json.loads(capsys.readouterr().out)
    assert meta["keys"] == [0, 1] and meta["settings"]["shard"] == [0, 1] and len(CalvinSplit(tmp_path / "m")) == 2
