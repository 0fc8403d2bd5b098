"""The robot IDM: shapes, ResNet-18's size, the masked loss, and that it can fit a few examples."""

import torch

from videoworld.models.robot_idm import PRESETS, RobotIDM, RobotIDMConfig


def test_shapes_and_resnet18_size():
    m = RobotIDM(PRESETS["tiny"])
    out = m(torch.randn(2, 3, 64, 64), torch.randn(2, 3, 64, 64), torch.randn(2, 10, len(PRESETS["tiny"].levels)))
    assert out.shape == (2, 10, 7)
    full = RobotIDM(RobotIDMConfig(width=64))
    n_encoder = sum(p.numel() for p in full.encoder.parameters())
    assert 11.1e6 < n_encoder < 11.3e6  # ResNet-18's convolutional trunk (6 input channels)


def test_masked_loss_ignores_unknown_actions():
    pred, target = torch.zeros(1, 3, 7), torch.ones(1, 3, 7)
    assert RobotIDM.loss(pred, target, torch.tensor([[1.0, 0.0, 0.0]])) == 1.0
    target[0, 1:] = 100.0  # unknown steps may hold anything
    assert RobotIDM.loss(pred, target, torch.tensor([[1.0, 0.0, 0.0]])) == 1.0
    assert RobotIDM.loss(pred, target, torch.zeros(1, 3)) == 0.0


def test_fits_a_small_batch():
    torch.manual_seed(0)
    m = RobotIDM(RobotIDMConfig(width=8, hidden=64, horizon=4))
    x, y, z = torch.randn(8, 3, 32, 32), torch.randn(8, 3, 32, 32), torch.randn(8, 4, len(m.cfg.levels))
    target = torch.rand(8, 4, 7) * 2 - 1
    mask = torch.ones(8, 4)
    opt = torch.optim.AdamW(m.parameters(), lr=3e-3)
    first = None
    for _ in range(150):
        loss = RobotIDM.loss(m(x, y, z), target, mask)
        first = first if first is not None else loss.item()
        opt.zero_grad()
        loss.backward()
        opt.step()
    assert loss.item() < 0.2 * first
