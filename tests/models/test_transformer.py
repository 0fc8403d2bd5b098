import pytest
import torch
from tests_support import cached_forward

from videoworld.models.transformer import PRESETS, Transformer, TransformerConfig, hf_state_dict, non_embedding_params

CFG = TransformerConfig(vocab_size=97, block_size=64, n_layer=2, n_head=4, n_kv_head=2, dim=32, hidden=64)


def test_shapes_and_causality():
    torch.manual_seed(0)
    m = Transformer(CFG).eval()
    x = torch.randint(0, 97, (2, 20))
    y = m(x)
    assert y.shape == (2, 20, 97)
    x2 = x.clone()
    x2[:, 12:] = (x2[:, 12:] + 5) % 97
    assert torch.allclose(m(x2)[:, :12], y[:, :12], atol=1e-5)
    assert not torch.allclose(m(x2)[:, 12:], y[:, 12:])


@pytest.mark.parametrize("chunks", [[20], [1] * 20, [7, 1, 1, 5, 6]])
def test_kv_cache_equals_full_forward(chunks):
    torch.manual_seed(1)
    m = Transformer(CFG).eval()
    x = torch.randint(0, 97, (3, sum(chunks)))
    assert torch.allclose(cached_forward(m, x, chunks), m(x), atol=1e-5)


def test_too_long_is_an_error():
    with pytest.raises(ValueError, match="block_size"):
        Transformer(CFG)(torch.zeros(1, 65, dtype=torch.long))


def test_logits_match_hugging_face_llama():
    transformers = pytest.importorskip("transformers")
    torch.manual_seed(2)
    m = Transformer(CFG).eval()
    hf_cfg = transformers.LlamaConfig(vocab_size=97, hidden_size=32, intermediate_size=64, num_hidden_layers=2,
                                      num_attention_heads=4, num_key_value_heads=2, max_position_embeddings=64,
                                      rms_norm_eps=CFG.norm_eps, rope_theta=CFG.rope_theta, tie_word_embeddings=False,
                                      attention_bias=False, mlp_bias=False)
    hf = transformers.LlamaForCausalLM(hf_cfg).eval()
    missing, unexpected = hf.load_state_dict(hf_state_dict(m), strict=False)
    assert not unexpected and all("rotary" in k for k in missing)
    x = torch.randint(0, 97, (2, 30))
    with torch.no_grad():
        ref = hf(input_ids=x).logits
    assert torch.allclose(m(x), ref, atol=1e-4)


def test_tied_head_shares_the_embedding():
    m = Transformer(TransformerConfig(vocab_size=50, block_size=8, n_layer=1, n_head=2, dim=16, tie_embeddings=True))
    assert m.lm_head.weight is m.embed_tokens.weight


def test_preset_sizes_read_as_their_names():
    for name, target in (("50m", 50e6), ("150m", 150e6), ("300m", 300e6)):
        n = non_embedding_params(PRESETS[name])
        assert 0.85 * target < n < 1.15 * target, (name, n)


def test_left_padded_prompts_give_the_unpadded_logits():
    torch.manual_seed(3)
    m = Transformer(CFG).eval()
    a, b = torch.randint(0, 97, (12,)), torch.randint(0, 97, (7,))
    from videoworld.models.sampling import left_pad

    toks, valid = left_pad([a, b], pad=0)
    with torch.no_grad():
        out = m(toks, key_valid=valid)
        assert torch.allclose(out[1, -7:], m(b[None])[0], atol=1e-5)
        assert torch.allclose(out[0], m(a[None])[0], atol=1e-5)


def test_generation_with_cache_equals_without_and_respects_the_template():
    from videoworld.models.sampling import Slot, generate

    torch.manual_seed(4)
    m = Transformer(CFG).eval()
    prompts = [torch.randint(0, 97, (9,)), torch.randint(0, 97, (4,))]
    template = [Slot(lo=10, hi=20)] * 3 + [Slot(forced=5)] + [Slot(lo=50, hi=97)] * 4
    outs = [generate(m, prompts, template, pad=0, temperature=1.0, use_cache=c,
                     generator=torch.Generator().manual_seed(7)) for c in (True, False)]
    assert torch.equal(outs[0], outs[1])
    g = outs[0]
    assert g.shape == (2, 8) and ((g[:, :3] >= 10) & (g[:, :3] < 20)).all() and (g[:, 3] == 5).all()
    assert ((g[:, 4:] >= 50) & (g[:, 4:] < 97)).all()
    greedy = generate(m, prompts, template, pad=0, temperature=0)
    assert torch.equal(greedy, generate(m, prompts, template, pad=0, temperature=0, use_cache=False))


def test_top_k_and_top_p_filtering():
    from videoworld.models.sampling import filter_logits

    logits = torch.tensor([[4.0, 3.0, 2.0, 1.0, 0.0]])
    assert torch.isinf(filter_logits(logits, top_k=2)[0, 2:]).all() and not torch.isinf(filter_logits(logits, 2)[0, :2]).any()
    p = logits.softmax(-1)[0]
    kept = ~torch.isinf(filter_logits(logits, top_p=float(p[0]) + 1e-3)[0])
    assert kept.tolist() == [True, True, False, False, False]


def test_per_position_nll_takes_the_head_only_where_a_loss_is():
    torch.manual_seed(3)
    m = Transformer(CFG).eval()
    x = torch.randint(0, 97, (2, 16))
    t = torch.randint(0, 97, (2, 16))
    t[:, :9] = -100
    full = torch.nn.functional.cross_entropy(m(x).flatten(0, 1), t.flatten(), ignore_index=-100, reduction="none")
    assert torch.allclose(m(x, targets=t), full, atol=1e-5) and (m(x, targets=t)[t.flatten() == -100] == 0).all()
