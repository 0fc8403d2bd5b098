import json

from videoworld.cli import main


def test_train_and_eval_tokenizer_and_ldm_from_the_cli(tiny_store, tmp_path, capsys):
    for task, steps in (("tokenizer", 6), ("ldm", 3)):
        out = tmp_path / task
        args = ["train", task, "--preset", "tiny", "--data", str(tiny_store), "--out", str(out), "--steps", str(steps),
                "--batch-size", "4", "--eval-every", "0", "--ckpt-every", "1", "--keep-checkpoints", "2", "--no-progress",
                "--json"]
        assert main(args) == 0
        capsys.readouterr()
        kept = sorted(d.name for d in (out / "checkpoints").iterdir())
        assert kept == [f"step_{steps - 1:08d}", f"step_{steps:08d}"]  # --keep-checkpoints: the latest two
        summary = json.loads((out / "summary.json").read_text())
        assert summary["steps"] == steps and 0 <= summary["board_recovery"] <= 1
        assert main(["eval", task, "--checkpoint", str(out), "--data", str(tiny_store), "--limit", "8", "--json"]) == 0
        res = json.loads(capsys.readouterr().out)
        assert {"board_recovery", "code_usage"} <= set(res) and 0 < res["code_usage"] <= 1
        if task == "ldm":  # per step h, and the move read from frame t and the first code alone
            assert len(res["board_recovery_by_step"]) == 5 and 0 <= res["move_from_code"] <= 1
            assert abs(sum(res["board_recovery_by_step"]) / 5 - res["board_recovery"]) < 1e-9
            assert main(["eval", task, "--checkpoint", str(out), "--data", str(tiny_store), "--limit", "8", "--json",
                         "--table-data", str(tiny_store), "--table-limit", "8"]) == 0
            table = json.loads(capsys.readouterr().out)["move_from_code_table"]
            assert table["train_clips"] == 8 and table["unseen"] == 0  # the same clips: every code was seen
            assert 0 < table["accuracy"] <= 1 and 1 <= table["codes"] <= 8
        assert main(args) == 2  # the folder holds a run: refused without --resume
        assert "--resume" in capsys.readouterr().err
    out = tmp_path / "idm"
    assert main(["train", "idm", "--preset", "tiny", "--data", str(tiny_store), "--ldm", str(tmp_path / "ldm"),
                 "--labelled", "3", "--out", str(out), "--steps", "3", "--batch-size", "4", "--eval-every", "0",
                 "--no-progress"]) == 0
    assert 0 <= json.loads((out / "summary.json").read_text())["move_accuracy"] <= 1
    usage = json.loads((tmp_path / "ldm" / "code_usage.json").read_text())
    assert len(usage["by_position"]) == 5
    assert (tmp_path / "ldm" / "ldm_samples.png").stat().st_size > 0



def test_presets_lists_every_recipe_with_its_size():
    from videoworld.train.recipes import RECIPES, describe_presets

    lines = describe_presets()
    assert len(lines) == sum(len(p) for p in RECIPES.values())
    assert any(line.startswith("policy") and "board planes" in line for line in lines)
    assert any(line.startswith("robot_tokenizer") for line in lines)  # a task whose model kind is another's


def test_an_idm_reads_the_codes_of_clips_drawn_as_its_ldm_draws_them(tiny_store, tmp_path):
    """An IDM's frames are drawn as played; the codes beside them are the LDM's own: clips re-drawn at the LDM's
    frame size and from its perspective (each clip's first mover white), equal to the LDM's reading of its own clips."""
    from dataclasses import replace

    import torch
    from torch.utils.data import DataLoader

    from videoworld.data.clips import GoClipDataset
    from videoworld.models.checkpoint import save_model_file
    from videoworld.models.ldm import PRESETS, LatentDynamicsModel
    from videoworld.train.tasks import FrozenLDM

    torch.manual_seed(0)
    ldm = LatentDynamicsModel(replace(PRESETS["tiny"], image_size=36, perspective="mover")).eval()
    save_model_file(tmp_path / "ldm.safetensors", "ldm", ldm.cfg, ldm.state_dict())
    frozen = FrozenLDM(str(tmp_path / "ldm.safetensors"), horizon=5)
    idm_clips = GoClipDataset(tiny_store, horizon=5, size=32)  # what an IDM reads: frames as played, 32 px
    own = GoClipDataset(tiny_store, horizon=5, size=36, perspective="mover")
    batch, mine = (next(iter(DataLoader(d, batch_size=12, shuffle=False))) for d in (idm_clips, own))
    assert batch["swapped"].sum() == 0 and 0 < mine["swapped"].sum() < 12  # both drawings among the clips
    with torch.no_grad():
        want = ldm.encode(mine["frames"])
    assert torch.equal(frozen.go_codes(batch, "cpu"), want)
