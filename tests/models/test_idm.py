import numpy as np
import torch

from videoworld.data.clips import frames_to_tensor
from videoworld.go.render import render_boards
from videoworld.models.idm import IDMConfig, InverseDynamicsModel


def test_learns_the_move_between_two_frames():
    torch.manual_seed(0)
    rng = np.random.default_rng(0)
    before = np.where(rng.random((1280, 9, 9)) < 0.3, rng.integers(1, 3, (1280, 9, 9)), 0).astype(np.int8)
    moves = np.array([rng.choice(np.flatnonzero(b.ravel() == 0)) for b in before])
    after = before.copy()
    after.reshape(1280, -1)[np.arange(1280), moves] = 1
    x0, x1 = frames_to_tensor(render_boards(before, 32)), frames_to_tensor(render_boards(after, 32))
    m = InverseDynamicsModel(IDMConfig(image_size=32, pool=32, horizon=0, hidden=512, layers=2))
    opt = torch.optim.AdamW(m.parameters(), lr=1e-3)
    y = torch.from_numpy(moves)
    g = torch.Generator().manual_seed(0)
    for _ in range(200):
        i = torch.randint(0, 1024, (128,), generator=g)
        loss = torch.nn.functional.cross_entropy(m(x0[i], x1[i]), y[i])
        opt.zero_grad()
        loss.backward()
        opt.step()
    with torch.no_grad():
        acc = (m(x0[1024:], x1[1024:]).argmax(-1) == y[1024:]).float().mean()
    assert acc > 0.8  # held-out boards (measured 0.90): the change image names the point


def test_codes_enter_as_fsq_vectors():
    m = InverseDynamicsModel(IDMConfig(image_size=16, pool=8, horizon=3, hidden=32, layers=2))
    x = torch.zeros(2, 3, 16, 16)
    out = m(x, x, torch.tensor([[0, 5, 63_999], [1, 2, 3]]))
    assert out.shape == (2, 82)
