"""KataGo's network in PyTorch, on a tiny random net in KataGo's file format (every block kind)."""

import gzip
import math

import pytest
import torch
from tests_support import KataGoNetWriter

from videoworld.go.katanet import read_model
from videoworld.models import katago as K


@pytest.fixture(scope="module")
def net(tmp_path_factory):
    p = tmp_path_factory.mktemp("kn") / "tiny.bin.gz"
    p.write_bytes(gzip.compress(KataGoNetWriter(seed=11).build()))
    desc = read_model(p)
    n = K.KataNet(desc).eval()
    assert n.n_params == desc.n_params
    return n


def _inputs(size, batch=3, seed=0):
    g = torch.Generator().manual_seed(seed)
    sp = (torch.rand(batch, 22, size, size, generator=g) < 0.3).float()
    sp[:, 0] = 1.0
    return sp, torch.randn(batch, 19, generator=g)


@torch.no_grad()
def test_output_shapes(net):
    out = net(*_inputs(5))
    assert out["policy"].shape == (3, 26) and torch.isfinite(out["policy"]).all()
    assert out["value"].shape == (3, 3) and out["misc"].shape == (3, 6) and out["ownership"].shape == (3, 5, 5)


@torch.no_grad()
def test_board_in_a_bigger_tensor_gives_the_same_outputs(net):
    """Masking: a 5x5 board placed in a 7x7 tensor (plane 0 = 1 on the board only) evaluates as 5x5."""
    sp, gl = _inputs(5)
    big = torch.zeros(3, 22, 7, 7)
    big[:, :, :5, :5] = sp
    a, b = net(sp, gl), net(big, gl)
    pol_big = torch.cat([b["policy"][:, :49].view(3, 7, 7)[:, :5, :5].flatten(1), b["policy"][:, 49:]], 1)
    torch.testing.assert_close(a["policy"], pol_big, rtol=1e-4, atol=1e-4)
    torch.testing.assert_close(a["value"], b["value"], rtol=1e-4, atol=1e-4)
    torch.testing.assert_close(a["misc"], b["misc"], rtol=1e-4, atol=1e-4)
    assert torch.isinf(b["policy"][:, :49].view(3, 7, 7)[:, 5:, :]).all()  # off-board points never chosen


@torch.no_grad()
def test_batch_items_are_independent(net):
    sp, gl = _inputs(5, batch=4)
    full = net(sp, gl)
    one = net(sp[2:3], gl[2:3])
    torch.testing.assert_close(full["policy"][2:3], one["policy"], rtol=1e-5, atol=1e-5)


def test_gpool_matches_its_definition():
    x = torch.randn(2, 3, 4, 4)
    mask = torch.ones(2, 1, 4, 4)
    mask[1, :, 3, :] = 0
    x = x * mask
    ms = mask.sum(dim=(2, 3))
    out = K.gpool(x, mask, ms)
    for b in range(2):
        on = x[b][:, mask[b, 0] > 0]  # [C, points]
        mean = on.mean(1)
        width = math.sqrt(on.shape[1]) - 14
        torch.testing.assert_close(out[b], torch.cat([mean, mean * width / 10, on.max(1).values]))


def test_rmsnorms_are_scale_invariant(net):
    tip = net.tip
    x, mask = torch.randn(2, 8, 5, 5), torch.ones(2, 1, 5, 5)
    for spatial in (True, False):
        tip.spatial = spatial
        torch.testing.assert_close(tip(3.7 * x, mask), tip(x, mask), rtol=1e-4, atol=1e-5)
    tip.spatial = True
    # the spatial norm shares one statistic per board: per-point rescaling changes the result
    y = x.clone()
    y[:, :, 0, 0] *= 5
    assert not torch.allclose(tip(y, mask)[:, :, 1, 1], tip(x, mask)[:, :, 1, 1])


def test_rope_rotates_each_pair_by_its_angle():
    t = torch.tensor([[[[1.0, 0.0, 0.0, 2.0]]]])  # [B=1, h=1, N=1, D=4]: two pairs
    ang = torch.tensor([[[math.pi / 2, math.pi]]])  # [h, N, D/2]
    out = K.Attention._rotate(None, t, ang.cos(), ang.sin())
    torch.testing.assert_close(out, torch.tensor([[[[0.0, 1.0, 0.0, -2.0]]]]), atol=1e-6, rtol=0)


@torch.no_grad()
def test_attention_equals_plain_softmax_attention_without_rope(net):
    att = net.blocks[2].blocks[0]
    saved = att.rope_kind
    att.rope_kind = None
    try:
        x = torch.randn(1, 4, 3, 3)
        ctx = {"mask": torch.ones(1, 1, 3, 3), "xs": torch.zeros(9), "ys": torch.zeros(9)}
        out = att(x, ctx)
        tok = x.flatten(2).transpose(1, 2)[0]  # [N, C]
        h = att.norm(tok)
        q, k, v = (m(h).view(9, att.heads, att.q_dim).transpose(0, 1) for m in (att.q, att.k, att.v))
        w = torch.softmax(q @ k.transpose(1, 2) / math.sqrt(att.q_dim), -1)
        ref = att.out((w @ v).transpose(0, 1).reshape(9, -1))
        torch.testing.assert_close(out[0].flatten(1).T - tok, ref, rtol=1e-4, atol=1e-5)
    finally:
        att.rope_kind = saved


@pytest.mark.gpu
@torch.no_grad()
def test_cuda_bf16_close_to_cpu(net):
    sp, gl = _inputs(9)
    ref = torch.softmax(net(sp, gl)["policy"], -1)
    gpu = net.to("cuda")
    with torch.autocast("cuda", dtype=torch.bfloat16):
        out = gpu(sp.cuda(), gl.cuda())
    net.to("cpu")
    assert (torch.softmax(out["policy"].float().cpu(), -1) - ref).abs().sum(-1).max() < 0.05
