import pytest
import torch

from videoworld.models.checkpoint import (
    CheckpointError,
    config_from_dict,
    load_model,
    resolve_checkpoint,
    save_model_file,
)
from videoworld.models.ldm import LatentDynamicsModel, LDMConfig
from videoworld.models.tokenizer import FrameTokenizer, TokenizerConfig
from videoworld.train.checkpoint import save_checkpoint


def test_model_file_round_trip_keeps_kind_config_and_weights(tmp_path):
    torch.manual_seed(0)
    cfg = LDMConfig(image_size=16, horizon=3, width=8, channel_mult=(1, 2), dim=32, heads=2, depth=1)
    m = LatentDynamicsModel(cfg)
    save_model_file(tmp_path / "m.safetensors", "ldm", cfg, m.state_dict())
    m2, meta = load_model(tmp_path / "m.safetensors")
    assert meta["kind"] == "ldm" and m2.cfg == cfg
    for k, v in m.state_dict().items():
        assert torch.equal(v, m2.state_dict()[k])
    with pytest.raises(CheckpointError, match="expected a tokenizer"):
        load_model(tmp_path / "m.safetensors", kind="tokenizer")


def test_shared_tensors_are_stored_once():
    from videoworld.models.checkpoint import _dedupe

    w = torch.randn(4, 3)
    tensors, aliases = _dedupe({"a": w, "b": w, "c": w.clone()})
    assert set(tensors) == {"a", "c"} and aliases == {"b": "a"}


def test_weights_of_another_shape_are_a_clear_error(tmp_path):
    cfg = TokenizerConfig(image_size=16, grid=4, width=8, channel_mult=(1, 2))
    other = TokenizerConfig(image_size=16, grid=4, width=16, channel_mult=(1, 2))
    save_model_file(tmp_path / "t.safetensors", "tokenizer", cfg, FrameTokenizer(other).state_dict())
    with pytest.raises(CheckpointError, match="do not match"):
        load_model(tmp_path / "t.safetensors")


def test_resolution_of_files_checkpoint_folders_and_runs(tmp_path):
    cfg = TokenizerConfig(image_size=16, grid=4, width=8, channel_mult=(1, 2))
    m = FrameTokenizer(cfg)
    for step in (2, 4):
        save_checkpoint(tmp_path / "run", step, "tokenizer", cfg, m.state_dict(), {"step": step}, {})
    latest = tmp_path / "run" / "checkpoints" / "step_00000004" / "model.safetensors"
    assert resolve_checkpoint(tmp_path / "run") == latest
    assert resolve_checkpoint(latest.parent) == latest and resolve_checkpoint(latest) == latest
    with pytest.raises(CheckpointError, match="no checkpoint"):
        resolve_checkpoint(tmp_path)
    with pytest.raises(CheckpointError, match="no such"):
        resolve_checkpoint(tmp_path / "nope")
    bad = tmp_path / "bad.safetensors"
    bad.write_bytes(b"\x10\x00\x00\x00\x00\x00\x00\x00{not json}")
    with pytest.raises(CheckpointError, match="not a readable safetensors"):
        load_model(bad)


def test_state_is_loadable_without_pickle(tmp_path):
    cfg = TokenizerConfig(image_size=16, grid=4, width=8, channel_mult=(1, 2))
    m = FrameTokenizer(cfg)
    opt = torch.optim.AdamW(m.parameters())
    d = save_checkpoint(tmp_path, 1, "tokenizer", cfg, m.state_dict(),
                        {"step": 1, "optimizer": opt.state_dict(), "rng_cpu": torch.get_rng_state()}, {})
    st = torch.load(d / "state.pt", weights_only=True)
    assert st["step"] == 1


def test_config_from_dict_rejects_unknown_fields():
    assert config_from_dict(TokenizerConfig, {"channel_mult": [1, 2]}).channel_mult == (1, 2)
    with pytest.raises(CheckpointError, match="unknown"):
        config_from_dict(TokenizerConfig, {"colour": 3})
    with pytest.raises(CheckpointError, match=r"TokenizerConfig.width should be int, got '32'"):
        config_from_dict(TokenizerConfig, {"width": "32"})
    with pytest.raises(CheckpointError, match="grid should be int, got True"):
        config_from_dict(TokenizerConfig, {"grid": True})


def test_int8_rows_round_trip_within_half_a_step_of_each_row():
    from videoworld.models.checkpoint import from_int8_rows, int8_rows

    torch.manual_seed(0)
    w = torch.randn(300, 64) * torch.logspace(-3, 1, 300)[:, None]  # rows of very different sizes
    w[7] = 0  # a row of zeros stays zero
    conv = torch.randn(32, 16, 3, 3)
    state = {"w": w, "conv": conv, "bias": torch.randn(300), "small": torch.randn(8, 8), "ids": torch.arange(5)}
    stored, names = int8_rows(state, min_numel=1000)
    assert sorted(names) == ["conv", "w"] and stored["w"].dtype == torch.int8 and stored["w#scale"].shape == (300,)
    assert torch.equal(stored["small"], state["small"]) and torch.equal(stored["ids"], state["ids"])
    back = from_int8_rows(stored, names)
    assert set(back) == set(state)
    for k in ("w", "conv"):
        step = back[k].reshape(len(back[k]), -1).abs().amax(1).clamp(min=1e-30) / 127
        err = (back[k] - state[k]).reshape(len(back[k]), -1).abs().amax(1)
        assert torch.all(err <= step * 0.51 + 1e-3 * step), k  # the float16 scale rounds by < 0.1%
    assert torch.equal(back["w"][7], torch.zeros(64))


def test_a_model_file_of_int8_rows_loads_and_one_without_its_scales_is_a_clear_error(tmp_path):
    import json

    from safetensors.torch import load_file, save_file

    from videoworld.models.checkpoint import int8_rows, read_metadata

    torch.manual_seed(0)
    cfg = LDMConfig(image_size=16, horizon=3, width=8, channel_mult=(1, 2), dim=32, heads=2, depth=1)
    m = LatentDynamicsModel(cfg)
    save_model_file(tmp_path / "m.safetensors", "ldm", cfg, m.state_dict())
    meta = dict(read_metadata(tmp_path / "m.safetensors"))
    state, names = int8_rows(load_file(str(tmp_path / "m.safetensors")), min_numel=512)
    assert names
    save_file(state, str(tmp_path / "q.safetensors"), metadata={**meta, "int8": json.dumps(names)})
    q, _ = load_model(tmp_path / "q.safetensors")
    for k, v in m.state_dict().items():
        torch.testing.assert_close(q.state_dict()[k], v, atol=v.abs().max().item() / 127, rtol=0)
    del state[f"{names[0]}#scale"]
    save_file(state, str(tmp_path / "bad.safetensors"), metadata={**meta, "int8": json.dumps(names)})
    with pytest.raises(CheckpointError, match="without their scale"):
        load_model(tmp_path / "bad.safetensors")
