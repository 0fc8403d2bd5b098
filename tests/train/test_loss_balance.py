"""``loss_balance``: every loss token alike, the step's codes and its frame weighing the same, or the codes alone."""

import pytest
import torch

from videoworld.models.transformer import Transformer, TransformerConfig
from videoworld.train.tasks import _sequence_losses


def test_balances_weigh_codes_and_frames_as_documented():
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
    by_code, logs, n = _sequence_losses(model, batch, "cpu", "codes")  # the frames are context only
    assert n == 2 and torch.allclose(by_code, code) and "frame_loss" not in logs
    code_only = {**batch, "targets": tgt.masked_fill(kind != 1, -100)}
    assert torch.allclose(_sequence_losses(model, code_only, "cpu")[0], by_code)  # = frame targets switched off
    with pytest.raises(ValueError, match="loss_balance"):
        _sequence_losses(model, batch, "cpu", "moves")


def test_tokens_after_the_last_target_are_not_run_and_change_no_loss():
    torch.manual_seed(1)
    model = Transformer(TransformerConfig(vocab_size=50, block_size=16, n_layer=1, n_head=2, dim=16))
    toks = torch.randint(0, 50, (2, 12))
    tgt = torch.randint(0, 50, (2, 12))
    kind = torch.tensor([[0, 0, 1, 1, 1, 2, 2, 2, 1, 1, 2, 2]] * 2)  # the row ends with a frame
    batch = {"tokens": toks, "targets": tgt, "kind": kind}
    seen = []
    handle = model.register_forward_pre_hook(lambda m, args: seen.append(args[0].shape[1]))
    loss, _, n = _sequence_losses(model, batch, "cpu", "codes")
    handle.remove()
    assert seen == [10] and n == 2 * 5  # the trailing frame is not run; 5 code targets a row
    on = kind == 1
    want = model(toks, targets=tgt.masked_fill(~on, -100))[on.flatten()].mean()
    assert torch.allclose(loss, want, atol=1e-6)
