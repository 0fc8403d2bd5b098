"""The instruction prefix of the transformer: cached generation equals the full forward, the prefix matters."""

import pytest
import torch

from videoworld.models.sampling import Slot, generate
from videoworld.models.transformer import Transformer, TransformerConfig


def _model():
    torch.manual_seed(0)
    return Transformer(TransformerConfig(vocab_size=50, block_size=40, n_layer=2, n_head=2, dim=32, cond_dim=6,
                                         cond_tokens=2)).eval()


def test_cond_prefix_cache_equals_full_forward():
    m = _model()
    idx = torch.randint(0, 50, (2, 12))
    cond = torch.randn(2, 6)
    with torch.no_grad():
        full = m(idx, cond=cond)
        cache = m.new_cache(2)
        first = m(idx[:, :5], cache=cache, cond=cond)
        rest = torch.cat([m(idx[:, i : i + 1], cache=cache) for i in range(5, 12)], 1)
        assert full.shape == (2, 12, 50)
        torch.testing.assert_close(torch.cat([first, rest], 1), full, atol=1e-5, rtol=1e-5)
        other = m(idx, cond=torch.randn(2, 6))
    assert (other - full).abs().max() > 1e-3  # the instruction changes the predictions
    with pytest.raises(ValueError, match="prefix goes first"):
        m(idx[:, :1], cache=cache, cond=cond)


def test_generate_with_cond_cached_equals_uncached():
    m = _model()
    cond = torch.randn(1, 6)
    tmpl = [Slot(None, 0, 40)] * 6
    p = [torch.randint(0, 50, (7,))]
    a = generate(m, p, tmpl, pad=49, temperature=0, cond=cond)
    b = generate(m, p, tmpl, pad=49, temperature=0, cond=cond, use_cache=False)
    assert torch.equal(a, b)
    plain = Transformer(TransformerConfig(vocab_size=50, block_size=40, n_layer=1, n_head=2, dim=16))
    with pytest.raises(ValueError, match="no conditioning"):
        plain(p[0][None], cond=cond)
