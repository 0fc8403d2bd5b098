"""``videoworld ablate``: variants from one config, shared stages, one table, resumable."""

import json

import pytest
from tests_support import random_store

from videoworld.train.ablate import parse_vary, plan_variants, stage_recipe


def test_parse_and_typed_overrides():
    assert parse_vary("ldm.horizon=1,3,5") == ("ldm.horizon", ["1", "3", "5"])
    assert parse_vary("data=a,b") == ("data", ["a", "b"])
    for bad in ("ldm.horizon", "foo.bar=1", "ldm=1", "ldm.horizon="):
        with pytest.raises(ValueError):
            parse_vary(bad)
    plans = plan_variants(["ldm.horizon=1,3", "data=A,B+transformer.target=oracle"])
    assert plans[0] == ("baseline", "-", {}) and plans[1] == ("ldm.horizon", "1", {"ldm": {"horizon": "1"}})
    assert plans[4] == ("data", "B+transformer.target=oracle", {"data": {"": "B"}, "transformer": {"target": "oracle"}})
    r = stage_recipe("ldm", "tiny", {"horizon": "3", "levels": "8x5x5x5", "lr": "0.01"}, steps=7)
    assert r.model.horizon == 3 and r.data.horizon == 3 and r.model.levels == (8, 5, 5, 5)
    assert r.train.lr == 0.01 and r.train.steps == 7
    t = stage_recipe("transformer", "tiny", {"layout": "codes-only", "dim": "64"}, steps=None)
    assert t.data.layout == "codes-only" and t.model.dim == 64
    assert stage_recipe("transformer", "paper", {}, steps=None).model == stage_recipe("transformer", "300m", {}, None).model
    with pytest.raises(ValueError, match="not a field"):
        stage_recipe("ldm", "tiny", {"colour": "3"}, steps=None)


@pytest.mark.slow
def test_ablation_runs_shares_stages_and_resumes(tmp_path, gnugo, capsys):
    from videoworld.cli import main
    from videoworld.data.testset import TestsetConfig, build_testset

    gb = tmp_path / "gb"
    random_store(gb / "train", games=3, max_moves=20)
    random_store(gb / "test_games", games=2, seed=5, max_moves=20)
    build_testset(gb / "test_games", gb / "testset", TestsetConfig(oracle="gnugo:1", skip_opening=4, positions=3, chunk=3),
                  workers=1, progress=False)
    argv = ["ablate", "--gobench", str(gb), "--vary", "ldm.horizon=1,2", "--vary", "transformer.layout=video",
            "--out", str(tmp_path / "abl"), "--tokenizer-steps", "2", "--ldm-steps", "2", "--transformer-steps", "2",
            "--games", "2",
            "--json"]
    assert main(argv) == 0
    rows = json.loads(capsys.readouterr().out)
    assert [(r["vary"], r["value"]) for r in rows] == [("baseline", "-"), ("ldm.horizon", "1"), ("ldm.horizon", "2"),
                                                      ("transformer.layout", "video")]
    for r in rows:
        assert r["positions"] == 3 and 0 <= r["legal_rate"] <= 1 and r["val_loss"] > 0
    shared = tmp_path / "abl" / "shared"
    assert len(list(shared.glob("tokenizer-*"))) == 1  # one tokenizer for all variants
    assert len(list(shared.glob("ldm-*"))) == 3  # baseline (H=5), H=1, H=2; the layout variant reuses the baseline's
    table = (tmp_path / "abl" / "ablation.md").read_text()
    assert "| ldm.horizon | 1 |" in table and "| transformer.layout | video |" in table
    # a rerun trains nothing again and gives the same table rows
    before = {p: p.stat().st_mtime for p in (tmp_path / "abl").rglob("summary.json")}
    assert main(argv) == 0
    again = json.loads(capsys.readouterr().out)
    assert [r["val_loss"] for r in again] == [r["val_loss"] for r in rows]
    assert {p: p.stat().st_mtime for p in (tmp_path / "abl").rglob("summary.json")} == before
