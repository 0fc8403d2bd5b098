import pytest
import torch

from videoworld.models.fsq import FSQ


def test_round_trip_indices_codes_indices():
    fsq = FSQ()
    assert fsq.codebook_size == 64_000
    idx = torch.arange(fsq.codebook_size)
    assert torch.equal(fsq.codes_to_indices(fsq.indices_to_codes(idx)), idx)


def test_quantized_codes_are_on_the_grid_and_round_trip():
    fsq = FSQ((8, 5, 3))
    z = torch.randn(4, 10, 3) * 3
    codes, idx = fsq(z)
    assert idx.min() >= 0 and idx.max() < 120
    assert torch.allclose(fsq.indices_to_codes(idx), codes)
    assert codes.abs().max() <= 1.0


def test_straight_through_gradient():
    fsq = FSQ((8, 8, 8, 5, 5, 5))
    z = torch.randn(2, 6, requires_grad=True)
    codes, _ = fsq(z)
    codes.sum().backward()
    assert z.grad is not None and (z.grad != 0).all()


def test_float32_under_bf16_autocast():
    fsq = FSQ()
    z = torch.randn(3, 6)
    with torch.autocast("cpu", dtype=torch.bfloat16):
        _, idx_bf16 = fsq(z)
    _, idx = fsq(z)
    assert torch.equal(idx, idx_bf16)


def test_parity_with_vector_quantize_pytorch():
    vqp = pytest.importorskip("vector_quantize_pytorch")
    levels = [8, 8, 8, 5, 5, 5]
    ref = vqp.FSQ(levels=levels)
    ours = FSQ(levels)
    z = torch.randn(2, 50, 6) * 2
    ref_codes, ref_idx = ref(z)
    codes, idx = ours(z)
    assert torch.equal(idx, ref_idx)
    assert torch.allclose(codes, ref_codes, atol=1e-6)
    assert torch.allclose(ours.indices_to_codes(idx), ref.indices_to_codes(ref_idx), atol=1e-6)


def test_two_even_digits_give_one_code_per_index_and_round_trip():
    """The 100-code LDM's levels (10, 10): even levels are shifted by half a step, so each digit still takes all ten
    values and every index is one code."""
    fsq = FSQ((10, 10))
    assert fsq.codebook_size == 100
    idx = torch.arange(100)
    assert torch.equal(fsq.codes_to_indices(fsq.indices_to_codes(idx)), idx)
    z = torch.cartesian_prod(torch.linspace(-6, 6, 61), torch.linspace(-6, 6, 61))  # (3721, 2)
    _, got = fsq(z)
    assert set(got.tolist()) == set(range(100))
