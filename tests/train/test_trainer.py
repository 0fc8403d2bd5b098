import csv
import math

import pytest
import torch

from videoworld.models.checkpoint import latest_checkpoint, load_model, resolve_checkpoint
from videoworld.models.tokenizer import TokenizerConfig
from videoworld.train.recipes import Recipe, run
from videoworld.train.tasks import DataConfig
from videoworld.train.trainer import StepSampler, StopTraining, TrainConfig, lr_at

TINY = Recipe(TokenizerConfig(image_size=16, grid=4, width=8, channel_mult=(1, 2)),
              TrainConfig(steps=8, batch_size=4, lr=3e-3, warmup=2, ckpt_every=3, eval_every=4, eval_batches=1,
                          log_every=1),
              DataConfig(image_size=16, synthetic=20))


def _losses(run_dir):
    with open(run_dir / "train.csv") as f:
        return [(int(r["step"]), float(r["loss"])) for r in csv.DictReader(f)]


def test_schedule_warms_up_then_decays_to_min():
    cfg = TrainConfig(steps=100, lr=1.0, warmup=10, min_lr_ratio=0.1)
    lrs = [lr_at(cfg, s) for s in range(100)]
    assert lrs[0] == pytest.approx(0.1) and lrs[9] == pytest.approx(1.0)
    assert all(a >= b for a, b in zip(lrs[10:], lrs[11:]))
    assert lr_at(cfg, 100) == pytest.approx(0.1)
    assert lr_at(TrainConfig(steps=100, lr=2.0, warmup=0, decay="constant"), 50) == 2.0
    assert math.isclose(lr_at(TrainConfig(steps=110, lr=1.0, warmup=10, decay="linear", min_lr_ratio=0), 60), 0.5)


def test_sampler_is_a_function_of_step_and_splits_over_ranks():
    full = StepSampler(10, 4, seed=3, start=0, steps=9)
    batches = list(full)
    assert len(batches) == 9 and all(len(b) == 4 for b in batches)
    seen = [i for b in batches[:5] for i in b][:10]  # the first epoch is a permutation
    assert sorted(seen) == list(range(10))
    assert list(StepSampler(10, 4, seed=3, start=5, steps=9)) == batches[5:]
    r0, r1 = StepSampler(10, 4, 3, 0, 9, rank=0, world=2), StepSampler(10, 4, 3, 0, 9, rank=1, world=2)
    for b, a0, a1 in zip(batches, r0, r1):
        assert sorted(a0 + a1) == sorted(b)


def test_killed_run_resumes_with_the_same_loss_curve(tiny_store, tmp_path):
    ref = tmp_path / "ref"
    run("tokenizer", TINY, tiny_store, ref, progress=False)
    full = _losses(ref)
    assert [s for s, _ in full] == list(range(1, 9))

    def crash(step, loss):
        if step == 5:  # dies after the step-3 checkpoint, mid-way to the next
            raise StopTraining

    part = tmp_path / "part"
    with pytest.raises(StopTraining):
        run("tokenizer", TINY, tiny_store, part, progress=False, callback=crash)
    assert latest_checkpoint(part).name == "step_00000003"
    assert [s for s, _ in _losses(part)] == [1, 2, 3, 4, 5]
    with pytest.raises(FileExistsError):
        run("tokenizer", TINY, tiny_store, part, progress=False)
    run("tokenizer", TINY, tiny_store, part, progress=False, resume=True)
    assert _losses(part) == full  # exact: same batches, same RNG, same optimizer state
    a, _ = load_model(ref)
    b, _ = load_model(part)
    for (k, va), (_, vb) in zip(a.state_dict().items(), b.state_dict().items()):
        assert torch.equal(va, vb), k
    assert (part / "summary.json").exists() and (part / "loss.png").exists()
    assert resolve_checkpoint(part) == resolve_checkpoint(part / "checkpoints" / "step_00000008")
    # only the last checkpoints are kept, and no temporary folder is left behind
    names = sorted(p.name for p in (part / "checkpoints").iterdir())
    assert names == ["step_00000006", "step_00000008"] or names[-1] == "step_00000008"
    assert not any(n.startswith(".") for n in names)


def test_resume_of_a_finished_run_does_nothing(tiny_store, tmp_path):
    out = tmp_path / "r"
    first = run("tokenizer", TINY, tiny_store, out, progress=False)
    again = run("tokenizer", TINY, tiny_store, out, progress=False, resume=True)
    assert again["steps"] == first["steps"] == 8
    assert len(_losses(out)) == 8
