"""``pixel_width``: each step's camera frame added at its ``<act>`` token, causally."""

import pytest
import torch

from videoworld.models.transformer import Transformer, TransformerConfig

ACT = 5


def model():
    torch.manual_seed(0)
    cfg = TransformerConfig(vocab_size=16, block_size=32, n_layer=2, n_head=2, dim=32, pixel_width=4, act_id=ACT,
                            plan_dim=6)
    return Transformer(cfg).eval()


def test_a_frame_reaches_the_states_from_its_act_on_and_no_earlier():
    m = model()
    idx = torch.tensor([[1, 2, ACT, 3, 4, ACT, 7, 8]])  # (1, 8): two steps
    px = torch.rand(1, 2, 3, 16, 16) * 2 - 1
    changed = px.clone()
    changed[:, 1] = -changed[:, 1]  # the second step's frame only
    with torch.no_grad():
        a, b = m.hidden(idx, pixels=px), m.hidden(idx, pixels=changed)
    same = (a - b).abs().amax(-1)[0] < 1e-6  # (8,)
    assert same[:5].all() and not same[5:].any()


def test_frames_and_acts_must_agree():
    m = model()
    with pytest.raises(ValueError, match="<act> tokens"):
        m.hidden(torch.tensor([[1, ACT, 2]]), pixels=torch.zeros(1, 2, 3, 16, 16))
    with pytest.raises(ValueError, match="camera frames"):
        m.hidden(torch.tensor([[1, ACT, 2]]))
    with pytest.raises(ValueError, match="act_id"):
        Transformer(TransformerConfig(vocab_size=16, pixel_width=4))
