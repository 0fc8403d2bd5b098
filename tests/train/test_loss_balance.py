"""``loss_balance``: every loss token alike, or the step's codes and its frame weighing the same."""

import pytest
import torch

from videoworld.models.transformer import Transformer, TransformerConfig
from videoworld.train.tasks import _sequence_losses


def test_parts_balance_is_the_mean_of_the_code_and_frame_means():
    torch.manual_seed(0)
    model = Transformer(TransformerConfig(vocab_size=50, block_size=16, n_layer=1, n_head=2, dim=16))
    toks = torch.randint(0, 50, (2, 12))
    tgt = torch.randint(0, 50, (2, 12))
    tgt[:, :3] = -100
    kind = torch.tensor([[0, 0, 0, 1, 2, 2, 2, 2, 2, 2, 2, 2]] * 2)  # one code, eight frame tokens per row
    ce = model(toks, targets=tgt)
    on = tgt.flatten() != -100
    code, frame = (ce[on & (kind.flatten() == k)].mean().detach() for k in (1, 2))
    batch = {"tokens": toks, "targets": tgt, "kind": kind}
    by_token, logs, n = _sequence_losses(model, batch, "cpu")
    assert n == 18 and torch.allclose(by_token, ce[on].mean())
    assert logs["code_loss"] == pytest.approx(float(code)) and logs["frame_loss"] == pytest.approx(float(frame))
    by_part, _, _ = _sequence_losses(model, batch, "cpu", "parts")
    assert torch.allclose(by_part, (code + frame) / 2)
    with pytest.raises(ValueError, match="loss_balance"):
        _sequence_losses(model, batch, "cpu", "moves")
