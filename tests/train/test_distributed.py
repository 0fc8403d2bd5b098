import csv
import importlib.util
import subprocess
import sys

import pytest
import torch

from videoworld.models.checkpoint import load_model


def _losses(d):
    with open(d / "train.csv") as f:
        return [float(r["loss"]) for r in csv.DictReader(f)]


@pytest.mark.skipif(importlib.util.find_spec("torch.distributed.run") is None or not torch.distributed.is_available(),
                    reason="torch without distributed support")
def test_torchrun_ddp_matches_one_process(tiny_store, tmp_path):
    """The same command line under torchrun (2 CPU ranks, gloo): each rank takes half of every global
    batch, gradients are averaged, so the loss curve is the single-process one. In float32 on every CPU
    (``--bf16 0``): half a batch and a whole one may take kernels that round bfloat16 differently."""
    args = ["train", "tokenizer", "--preset", "tiny", "--data", str(tiny_store), "--steps", "4", "--batch-size", "8",
            "--eval-every", "0", "--ckpt-every", "2", "--log-every", "1", "--no-progress", "--device", "cpu",
            "--bf16", "0"]
    one = tmp_path / "one"
    subprocess.run([sys.executable, "-m", "videoworld.cli", *args, "--out", str(one)], check=True, capture_output=True)
    two = tmp_path / "two"
    r = subprocess.run([sys.executable, "-m", "torch.distributed.run", "--standalone", "--nproc_per_node", "2",
                        "-m", "videoworld.cli", *args, "--out", str(two)], capture_output=True, text=True, timeout=300)
    assert r.returncode == 0, r.stderr[-3000:]
    assert "world 2" in r.stdout
    a, b = _losses(one), _losses(two)
    assert len(a) == len(b) == 4
    assert a == pytest.approx(b, rel=1e-4, abs=1e-5)
    m1, _ = load_model(one)
    m2, _ = load_model(two)
    for (k, v1), v2 in zip(m1.state_dict().items(), m2.state_dict().values()):
        assert torch.allclose(v1, v2, atol=1e-4), k


@pytest.mark.gpu
def test_bf16_training_on_cuda(tiny_store, tmp_path):
    from videoworld.train.recipes import get_recipe, run

    r = get_recipe("tokenizer", "tiny", steps=20, batch_size=16, eval_every=0)
    s = run("tokenizer", r, tiny_store, tmp_path / "gpu", device="cuda", progress=False)
    losses = _losses(tmp_path / "gpu")
    assert s["steps"] == 20 and losses[-1] < losses[0]
