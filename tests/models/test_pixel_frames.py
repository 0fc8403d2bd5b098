"""``pixel_width``: each step's camera frame added at its ``<act>`` token, causally; ``plan_camera``: the plan read
beside that frame's feature."""

import pytest
import torch

from videoworld.models.transformer import Transformer, TransformerConfig

ACT = 5


def model(plan_camera: int = 0):
    torch.manual_seed(0)
    cfg = TransformerConfig(vocab_size=16, block_size=32, n_layer=2, n_head=2, dim=32, pixel_width=4, act_id=ACT,
                            plan_dim=6, plan_camera=plan_camera)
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


def test_the_camera_plan_reads_the_state_and_the_frame_feature_it_was_given():
    m = model(plan_camera=8)
    idx = torch.tensor([[1, 2, ACT, 3, 4, ACT, 7]])
    px = torch.rand(1, 2, 3, 16, 16) * 2 - 1
    with torch.no_grad():
        camera = m.camera(px)  # (1, 2, F)
        h = m.hidden(idx, camera=camera)
        torch.testing.assert_close(h, m.hidden(idx, pixels=px))  # features given = frames given
        at = torch.tensor([2, 5])
        plan = m.plan(h[0, at], camera[0])  # (2, 6)
        head = m.plan_head
        torch.testing.assert_close(plan, head.mlp(head.state_in(h[0, at]) + head.frame_in(camera[0])))
        other = m.plan(h[0, at], camera[0] + 10)  # the same states, other features
    assert plan.shape == (2, 6) and not torch.allclose(plan, other)
    with pytest.raises(ValueError, match="camera="):
        m.plan(h[0, at])


def test_the_camera_plan_needs_a_camera_and_a_plan():
    with pytest.raises(ValueError, match="plan_camera"):
        Transformer(TransformerConfig(vocab_size=16, plan_dim=6, plan_camera=8))
    with pytest.raises(ValueError, match="plan_camera"):
        Transformer(TransformerConfig(vocab_size=16, pixel_width=4, act_id=ACT, plan_camera=8))
    with pytest.raises(ValueError, match="pixel_width = 0"):
        Transformer(TransformerConfig(vocab_size=16)).camera(torch.zeros(1, 1, 3, 16, 16))
