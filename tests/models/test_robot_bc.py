"""The behaviour-cloning reference: H actions from one frame and the instruction; the masked loss."""

import torch

from videoworld.models.robot_bc import PRESETS, RobotBC, random_shift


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


def test_a_random_shift_translates_each_frame_by_at_most_pad_pixels():
    frames = torch.arange(2 * 3 * 8 * 8, dtype=torch.float32).view(2, 3, 8, 8)
    assert torch.equal(random_shift(frames, 0), frames)
    g = torch.Generator().manual_seed(0)
    seen = set()
    for _ in range(20):
        out = random_shift(frames, 2, generator=g)
        assert out.shape == frames.shape
        for b in range(2):
            # the shift that explains this frame: some (dy, dx) in [-2, 2]^2 with the interior moved by it
            hits = [(dy, dx) for dy in range(-2, 3) for dx in range(-2, 3)
                    if torch.equal(out[b, :, 2:6, 2:6], frames[b, :, 2 + dy:6 + dy, 2 + dx:6 + dx])]
            assert len(hits) == 1
            seen.add(hits[0])
            # edges replicate the frame's border: every value is one of the frame's own
            assert set(out[b].flatten().tolist()) <= set(frames[b].flatten().tolist())
    assert len(seen) > 5  # shifts differ from frame to frame and draw to draw
