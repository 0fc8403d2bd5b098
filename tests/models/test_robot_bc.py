"""The behaviour-cloning reference: H actions from one frame and the instruction; the masked loss."""

import torch

from videoworld.models.robot_bc import PRESETS, RobotBC


def test_plans_h_actions_from_the_frame_and_the_instruction():
    torch.manual_seed(0)
    m = RobotBC(PRESETS["tiny"]).eval()
    frame, goal = torch.rand(2, 3, 32, 32) * 2 - 1, torch.randn(2, 384)
    out = m(frame, goal)
    assert out.shape == (2, m.cfg.horizon, 7)
    assert not torch.allclose(out, m(frame, torch.randn(2, 384)))  # the instruction matters
    assert not torch.allclose(out[:, 0], out[:, 1])  # each step its own action


def test_the_loss_counts_known_actions_only():
    pred, target = torch.zeros(1, 3, 7), torch.ones(1, 3, 7)
    target[0, 2] = 100.0
    mask = torch.tensor([[1.0, 1.0, 0.0]])
    assert float(RobotBC.loss(pred, target, mask)) == 1.0
    assert float(RobotBC.loss(pred, target, torch.zeros(1, 3))) == 0.0
