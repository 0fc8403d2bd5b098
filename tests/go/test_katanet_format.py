"""The KataGo model-file reader on small synthetic networks written in the same format."""

import gzip

import numpy as np
import pytest
from tests_support import KataGoNetWriter

from videoworld.go.katanet import ModelFormatError, read_model


def _write(tmp_path, data: bytes, gz=True):
    p = tmp_path / ("net.bin.gz" if gz else "net.bin")
    p.write_bytes(gzip.compress(data) if gz else data)
    return p


def test_reads_every_block_kind(tmp_path):
    w = KataGoNetWriter(seed=1)
    desc = read_model(_write(tmp_path, w.build()))
    assert (desc.name, desc.version, desc.n_spatial, desc.n_global) == ("tinynet", 15, 22, 19)
    assert desc.multipliers[:3] == (20.0, 20.0, 20.0)
    kinds = [b["kind"] for b in desc.trunk["blocks"]]
    assert kinds == ["ordinary_block", "gpool_block", "nested_bottleneck_block"]
    inner = desc.trunk["blocks"][2]["blocks"]
    assert [b["kind"] for b in inner] == ["transformer_attention_block", "transformer_ffn_block"]
    assert inner[0]["rope"]["freqs"].shape == (2, 1, 2) and inner[1]["swiglu"]
    assert desc.trunk["tip_norm"]["kind"] == "trunk_rmsnorm" and desc.trunk["tip_norm"]["spatial"]
    # conv stored y, x, in, out; read as [out, in, y, x]
    assert desc.trunk["conv"]["weight"].shape == (8, 22, 3, 3)
    assert desc.policy["conv2p"]["weight"].shape == (2, 4, 1, 1)
    assert read_model(_write(tmp_path, w.build(), gz=False)).name == "tinynet"  # plain .bin too


def test_conv_and_matmul_layouts(tmp_path):
    """The first stored conv value is (y=0, x=0, in=0, out=0), the next (…, out=1): out varies fastest."""
    w = KataGoNetWriter(seed=2)
    data = w.build()
    start = data.index(b"model.conv_spatial")
    blob = data.index(b"@BIN@", start) + 5
    raw = np.frombuffer(data, "<f4", count=3 * 3 * 22 * 8, offset=blob).reshape(3, 3, 22, 8)
    desc = read_model(_write(tmp_path, data))
    np.testing.assert_array_equal(desc.trunk["conv"]["weight"], raw.transpose(3, 2, 0, 1))
    start = data.index(b"model.linear_global")
    blob = data.index(b"@BIN@", start) + 5
    raw = np.frombuffer(data, "<f4", count=19 * 8, offset=blob).reshape(19, 8)
    np.testing.assert_array_equal(desc.trunk["global"]["weight"], raw.T)


def test_batch_norm_is_folded(tmp_path):
    w = KataGoNetWriter(seed=3)
    data = w.build()
    desc = read_model(_write(tmp_path, data))
    start = data.index(b"model.blocks.0.norm1")
    vals, pos = [], start
    for _ in range(4):
        pos = data.index(b"@BIN@", pos) + 5
        vals.append(np.frombuffer(data, "<f4", count=8, offset=pos))
    mean, var, scale, bias = vals
    n = desc.trunk["blocks"][0]["pre_norm"]
    x = np.linspace(-2, 2, 8).astype(np.float32)
    np.testing.assert_allclose(x * n["scale"] + n["shift"], (x - mean) / np.sqrt(var + 1e-20) * scale + bias, rtol=1e-5)


def test_truncated_file_names_file_and_offset(tmp_path):
    data = KataGoNetWriter(seed=4).build()
    p = _write(tmp_path, data[: len(data) // 2])
    with pytest.raises(ModelFormatError) as e:
        read_model(p)
    assert str(p) in str(e.value) and "byte" in str(e.value)


def test_bad_inputs_are_named(tmp_path):
    data = KataGoNetWriter(seed=5).build()
    with pytest.raises(ModelFormatError, match="unknown block kind 'mystery_block'"):
        read_model(_write(tmp_path, data.replace(b"gpool_block\n", b"mystery_block\n", 1)))
    with pytest.raises(ModelFormatError, match="version 9 is not supported"):
        read_model(_write(tmp_path, data.replace(b"tinynet 15", b"tinynet 9", 1)))
    with pytest.raises(ModelFormatError, match="unknown activation"):
        read_model(_write(tmp_path, data.replace(b"ACTIVATION_SILU", b"ACTIVATION_TANH", 1)))
    nan = data.replace(b"@BIN@", b"@BIN@" + np.float32(np.nan).tobytes(), 1)
    nan = nan[:nan.index(b"@BIN@") + 9] + nan[nan.index(b"@BIN@") + 13:]  # same length: first value NaN
    with pytest.raises(ModelFormatError, match="NaN"):
        read_model(_write(tmp_path, nan))
    with pytest.raises(ModelFormatError, match="unexpected bytes"):
        read_model(_write(tmp_path, data + b"junk\n"))
    (tmp_path / "bad.gz").write_bytes(b"\x1f\x8b" + b"not gzip")
    with pytest.raises(ModelFormatError, match="gzip"):
        read_model(tmp_path / "bad.gz")


def test_extract_from_a_wheel(tmp_path):
    import zipfile

    from videoworld.go.katanet import MODEL_MEMBER, extract_model

    wheel = tmp_path / "katrain-0-py3-none-any.whl"
    with zipfile.ZipFile(wheel, "w") as z:
        z.writestr(MODEL_MEMBER, gzip.compress(KataGoNetWriter(seed=6).build()))
        z.writestr("katrain-0.dist-info/licenses/LICENSE", "MIT, and the KataGo network licence")
    dest = extract_model(wheel, tmp_path / "cache" / "net.bin.gz")
    assert read_model(dest).name == "tinynet"
    assert "KataGo network licence" in (dest.parent / "LICENSE-katago.txt").read_text()
    bad = tmp_path / "bad.whl"
    with zipfile.ZipFile(bad, "w") as z:
        z.writestr(MODEL_MEMBER, gzip.compress(b"tinynet 15 22 19\n"))
    with pytest.raises(ModelFormatError):
        extract_model(bad, tmp_path / "cache2" / "net.bin.gz")
    assert not list((tmp_path / "cache2").iterdir())  # nothing half-written is left visible
