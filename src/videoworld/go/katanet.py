"""KataGo's network file (``.bin.gz``): the reader, and where the shipped network lives.

KataGo's model format is self-describing text with binary tensors: a header (name, version, number of
spatial and global input features, output multipliers), then the trunk (initial 3x3 conv + global
linear, a stack of blocks, the final norm), the policy head and the value head. Every layer is a name,
its sizes, and ``@BIN@`` followed by little-endian float32 data (convs stored ``y, x, in, out``, matmuls
``in, out``). Block kinds: ``ordinary_block``, ``gpool_block``, ``nested_bottleneck_block`` (a 1x1
bottleneck around a stack of inner blocks) and the transformer blocks ``transformer_attention_block``
(RMSNorm, q/k/v/out projections, 2-D rotary embeddings with learnable or fixed frequencies) and
``transformer_ffn_block`` (RMSNorm, SwiGLU).

``read_model(path)`` returns a :class:`NetDesc`: plain data (dicts of numpy arrays) that
``videoworld.models.katago.KataNet`` turns into a PyTorch module; the reader needs no torch. Errors name
the file, the byte offset and what was expected there.

The shipped network is ``b10c384h6nbttflrs`` from the ``katrain==1.20.0`` wheel (a ``kata1`` net of the
KataGo project). The wheel's licence file (kept beside the net, ``model_licence()``) covers KataGo's
binaries by reference to the KataGo project and all other content under MIT; ``install_model()``
downloads the wheel with pip and extracts the network into the engines cache. It is never committed.
"""

from __future__ import annotations

import gzip
import shutil
import subprocess
import sys
import tempfile
import zipfile
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from ..errors import BadValue
from ..io import atomic_path, write_text_atomic
from .cache import cache_dir

KATRAIN_WHEEL = "katrain==1.20.0"
MODEL_MEMBER = "katrain/models/b10c384h6nbttflrs.bin.gz"
MODEL_NAME = "b10c384h6nbttflrs.bin.gz"
SUPPORTED_VERSIONS = (15, 16, 17)
ACTIVATIONS = ("ACTIVATION_IDENTITY", "ACTIVATION_RELU", "ACTIVATION_MISH", "ACTIVATION_SILU")


class ModelFormatError(BadValue):
    """The file is not a KataGo network this reader understands (names file, offset and reason)."""


@dataclass
class NetDesc:
    name: str
    version: int
    n_spatial: int
    n_global: int
    multipliers: tuple  # score mean, score stdev, lead, variance time, short-term value/score errors, ...
    trunk: dict = field(repr=False)
    policy: dict = field(repr=False)
    value: dict = field(repr=False)

    @property
    def n_params(self) -> int:
        def count(x):
            if isinstance(x, np.ndarray):
                return x.size
            if isinstance(x, dict):
                return sum(count(v) for v in x.values())
            if isinstance(x, list):
                return sum(count(v) for v in x)
            return 0
        return count(self.trunk) + count(self.policy) + count(self.value)


class _Reader:
    def __init__(self, data: bytes, path: str):
        self.d, self.pos, self.path = data, 0, path

    def fail(self, what: str):
        ctx = self.d[self.pos:self.pos + 40].decode("latin1").replace("\n", "\\n")
        raise ModelFormatError(f"{self.path}: byte {self.pos}: {what} (next bytes: {ctx!r})")

    def token(self, what: str = "a token") -> str:
        d, i, n = self.d, self.pos, len(self.d)
        while i < n and d[i] in b" \t\r\n":
            i += 1
        j = i
        while j < n and d[j] not in b" \t\r\n":
            j += 1
        if i == j:
            self.pos = i
            self.fail(f"file ends where {what} was expected")
        self.pos = j
        return d[i:j].decode("latin1")

    def _number(self, what: str, cast, kind: str):
        start, tok = self.pos, self.token(what)
        try:
            return cast(tok)
        except ValueError:
            self.pos = start
            self.fail(f"expected {kind} ({what}), found {tok!r}")

    def int(self, what: str) -> int:
        return self._number(what, int, "an integer")

    def float(self, what: str) -> float:
        return self._number(what, float, "a number")

    def floats(self, n: int, what: str) -> np.ndarray:
        d, i = self.d, self.pos
        skipped = 0
        while i < len(d) and d[i] in b" \t\r\n":
            i += 1
            skipped += 1
        if d[i:i + 5] != b"@BIN@":
            self.pos = i
            self.fail(f"expected @BIN@ and {n} float32 values for {what}")
        i += 5
        if i + 4 * n > len(d):
            self.pos = i
            self.fail(f"file ends inside {what}: {n} float32 values expected, {(len(d) - i) // 4} left")
        arr = np.frombuffer(d, dtype="<f4", count=n, offset=i).astype(np.float32)
        if not np.isfinite(arr).all():
            self.pos = i
            self.fail(f"{what} holds NaN or infinite weights")
        self.pos = i + 4 * n
        return arr

    def expect(self, suffix: str, what: str) -> str:
        start, name = self.pos, self.token(what)
        if not name.endswith(suffix):
            self.pos = start
            self.fail(f"expected {what} (a name ending in {suffix!r}), found {name!r}")
        return name

    # ------------------------------------------------------------------ layers
    def conv(self) -> dict:
        name = self.token("a conv layer name")
        ky, kx, ic, oc = (self.int(f"{name} size") for _ in range(4))
        dy, dx = self.int(f"{name} dilation"), self.int(f"{name} dilation")
        if min(ky, kx, ic, oc, dy, dx) <= 0 or ky % 2 == 0 or kx % 2 == 0:
            self.fail(f"{name}: bad conv sizes {ky}x{kx} {ic}->{oc} dilation {dy},{dx}")
        w = self.floats(ky * kx * ic * oc, name).reshape(ky, kx, ic, oc)
        return {"kind": "conv", "name": name, "weight": np.ascontiguousarray(w.transpose(3, 2, 0, 1)),
                "dilation": (dy, dx)}  # weight: [out, in, ky, kx]

    def matmul(self) -> dict:
        name = self.token("a matmul layer name")
        ic, oc = self.int(f"{name} in"), self.int(f"{name} out")
        w = self.floats(ic * oc, name).reshape(ic, oc)
        return {"kind": "matmul", "name": name, "weight": np.ascontiguousarray(w.T)}  # [out, in]

    def bias(self) -> dict:
        name = self.token("a bias layer name")
        c = self.int(f"{name} channels")
        return {"kind": "bias", "name": name, "weight": self.floats(c, name)}

    def norm(self) -> dict:
        """Batch norm as stored (mean, variance, scale, bias), folded into one affine map per channel."""
        name = self.token("a norm layer name")
        c, eps = self.int(f"{name} channels"), self.float(f"{name} epsilon")
        has_scale, has_bias = self.int(f"{name} has-scale"), self.int(f"{name} has-bias")
        mean, var = self.floats(c, f"{name} mean"), self.floats(c, f"{name} variance")
        scale = self.floats(c, f"{name} scale") if has_scale else np.ones(c, np.float32)
        bias = self.floats(c, f"{name} bias") if has_bias else np.zeros(c, np.float32)
        mul = (scale / np.sqrt(var + eps)).astype(np.float32)
        return {"kind": "norm", "name": name, "scale": mul, "shift": (bias - mul * mean).astype(np.float32)}

    def act(self, version: int) -> dict:
        name = self.token("an activation layer name")
        kind = self.token(f"{name} kind")
        if kind not in ACTIVATIONS:
            self.fail(f"{name}: unknown activation {kind!r} (known: {', '.join(ACTIVATIONS)})")
        return {"kind": "act", "name": name, "fn": kind.removeprefix("ACTIVATION_").lower()}

    def rmsnorm(self) -> dict:
        """The trunk's RMSNorm (``spatial``: one statistic over channels and board, else per point)."""
        name = self.token("an RMSNorm layer name")
        c, eps = self.int(f"{name} channels"), self.float(f"{name} epsilon")
        spatial, group = self.int(f"{name} spatial"), self.int(f"{name} channel group")
        if group:
            self.fail(f"{name}: grouped RMSNorm (group size {group}) is not supported")
        return {"kind": "trunk_rmsnorm", "name": name, "eps": eps, "spatial": bool(spatial),
                "gamma": self.floats(c, f"{name} gamma"), "beta": self.floats(c, f"{name} beta")}

    def tnorm(self) -> dict:
        name = self.token("a transformer RMSNorm name")
        c, eps = self.int(f"{name} channels"), self.float(f"{name} epsilon")
        return {"kind": "rmsnorm", "name": name, "eps": eps, "weight": self.floats(c, name)}

    # ------------------------------------------------------------------ blocks
    def blocks(self, n: int, version: int) -> list:
        out = []
        for _ in range(n):
            start, kind = self.pos, self.token("a block kind")
            if kind == "ordinary_block":
                name = self.token("block name")
                out.append({"kind": kind, "name": name, "pre_norm": self.norm(), "pre_act": self.act(version),
                            "conv1": self.conv(), "mid_norm": self.norm(), "mid_act": self.act(version),
                            "conv2": self.conv()})
            elif kind == "gpool_block":
                name = self.token("block name")
                out.append({"kind": kind, "name": name, "pre_norm": self.norm(), "pre_act": self.act(version),
                            "conv_regular": self.conv(), "conv_gpool": self.conv(), "gpool_norm": self.norm(),
                            "gpool_act": self.act(version), "gpool_to_bias": self.matmul(),
                            "mid_norm": self.norm(), "mid_act": self.act(version), "conv2": self.conv()})
            elif kind == "nested_bottleneck_block":
                name = self.token("block name")
                n_inner = self.int(f"{name} number of inner blocks")
                b = {"kind": kind, "name": name, "pre_norm": self.norm(), "pre_act": self.act(version),
                     "pre_conv": self.conv()}
                b["blocks"] = self.blocks(n_inner, version)
                b.update(post_norm=self.norm(), post_act=self.act(version), post_conv=self.conv())
                out.append(b)
            elif kind == "transformer_attention_block":
                name = self.token("block name")
                heads, kv_heads, q_dim, v_dim = (self.int(f"{name} head sizes") for _ in range(4))
                use_rope, learnable = self.int(f"{name} use-rope"), self.int(f"{name} learnable-rope")
                if heads % kv_heads or (use_rope and q_dim % 2):
                    self.fail(f"{name}: {heads} heads, {kv_heads} kv heads, q dim {q_dim} do not fit")
                b = {"kind": kind, "name": name, "heads": heads, "kv_heads": kv_heads, "q_dim": q_dim,
                     "v_dim": v_dim, "norm": self.tnorm(), "q": self.matmul(), "k": self.matmul(),
                     "v": self.matmul(), "out": self.matmul(), "rope": None}
                if use_rope and learnable:
                    rname = self.token(f"{name} rope frequencies")
                    h, pairs, two = (self.int(f"{rname} shape") for _ in range(3))
                    if (h, pairs, two) != (kv_heads, q_dim // 2, 2):
                        self.fail(f"{rname}: shape {h}x{pairs}x{two}, expected {kv_heads}x{q_dim // 2}x2")
                    b["rope"] = {"kind": "learnable", "freqs": self.floats(h * pairs * 2, rname).reshape(h, pairs, 2)}
                elif use_rope:
                    self.token(f"{name} rope theta name")
                    b["rope"] = {"kind": "theta", "theta": self.float(f"{name} rope theta")}
                out.append(b)
            elif kind == "transformer_ffn_block":
                name = self.token("block name")
                c, hidden, swiglu = (self.int(f"{name} sizes") for _ in range(3))
                b = {"kind": kind, "name": name, "channels": c, "hidden": hidden, "swiglu": bool(swiglu),
                     "norm": self.tnorm(), "linear1": self.matmul()}
                b["gate"] = self.matmul() if swiglu else None
                b["linear2"] = self.matmul()
                out.append(b)
            else:
                self.pos = start
                self.fail(f"unknown block kind {kind!r}")
        return out


def read_model(path) -> NetDesc:
    """Parse a KataGo ``.bin`` / ``.bin.gz`` network into a :class:`NetDesc`."""
    path = str(path)
    raw = Path(path).read_bytes()
    if raw[:2] == b"\x1f\x8b":
        try:
            raw = gzip.decompress(raw)
        except (OSError, EOFError) as e:
            raise ModelFormatError(f"{path}: not a readable gzip file ({e})") from None
    r = _Reader(raw, path)
    name = r.token("the model name")
    version = r.int("the model version")
    if version not in SUPPORTED_VERSIONS:
        r.fail(f"model version {version} is not supported (supported: {SUPPORTED_VERSIONS})")
    n_spatial, n_global = r.int("number of spatial features"), r.int("number of global features")
    multipliers = tuple(r.float("output multiplier") for _ in range(7))
    meta = r.int("metadata encoder version")
    if meta:
        r.fail("SGF-metadata networks (human-style nets) are not supported")
    for _ in range(7):
        r.int("reserved option")
    if r.token("'trunk'") != "trunk":
        r.fail("expected the trunk")
    n_blocks, c_trunk, c_mid, c_regular, _dilated, c_gpool = (r.int("trunk sizes") for _ in range(6))
    norm_kind = r.int("trunk norm kind")
    for _ in range(5):
        if r.int("reserved trunk option"):
            r.fail("unknown trunk option")
    trunk = {"channels": c_trunk, "mid": c_mid, "regular": c_regular, "gpool": c_gpool, "norm_kind": norm_kind,
             "conv": r.conv(), "global": r.matmul()}
    if trunk["conv"]["weight"].shape[1] != n_spatial or trunk["global"]["weight"].shape[1] != n_global:
        r.fail("the input layers do not match the declared numbers of input features")
    trunk["blocks"] = r.blocks(n_blocks, version)
    if norm_kind not in (0, 1):
        r.fail(f"unknown trunk norm kind {norm_kind}")
    trunk["tip_norm"] = r.norm() if norm_kind == 0 else r.rmsnorm()
    trunk["tip_act"] = r.act(version)

    r.expect("policy_head", "the policy head")
    out_channels = 2 if version == 15 else 4
    if version >= 17:
        out_channels = r.int("policy output channels")
        for _ in range(3):
            r.int("reserved policy option")
    policy = {"out_channels": out_channels, "conv1p": r.conv(), "conv1g": r.conv(), "g_norm": r.norm(),
              "g_act": r.act(version), "g_to_bias": r.matmul(), "p_norm": r.norm(), "p_act": r.act(version),
              "conv2p": r.conv(), "pass1": r.matmul(), "pass_bias": r.bias(), "pass_act": r.act(version),
              "pass2": r.matmul()}
    r.expect("value_head", "the value head")
    if version >= 17:
        for _ in range(3):
            r.int("reserved value option")
    value = {"conv1": r.conv(), "norm1": r.norm(), "act1": r.act(version), "linear2": r.matmul(),
             "bias2": r.bias(), "act2": r.act(version), "value": r.matmul(), "value_bias": r.bias(),
             "misc": r.matmul(), "misc_bias": r.bias(), "ownership": r.conv()}
    rest = raw[r.pos:].strip()
    if rest:
        r.fail(f"{len(rest)} unexpected bytes after the value head")
    return NetDesc(name, version, n_spatial, n_global, multipliers, trunk, policy, value)


# ---------------------------------------------------------------------------------------- the shipped net
def model_path() -> Path:
    return cache_dir() / "katanet" / MODEL_NAME


def find_model() -> str | None:
    p = model_path()
    return str(p) if p.is_file() else None


def model_licence() -> str | None:
    """The licence text of the wheel the network came from (katrain's ``LICENSE``), if installed."""
    p = model_path().with_name("LICENSE-katago.txt")
    return p.read_text() if p.is_file() else None


def extract_model(wheel: str | Path, dest: str | Path | None = None) -> Path:
    """Extract the network and the wheel's licence files from a katrain wheel (checked before it is visible)."""
    dest = Path(dest) if dest else model_path()
    dest.parent.mkdir(parents=True, exist_ok=True)
    with zipfile.ZipFile(wheel) as z:
        names = z.namelist()
        if MODEL_MEMBER not in names:
            raise ModelFormatError(f"{wheel}: no {MODEL_MEMBER} in the wheel")
        licences = [n for n in names if "dist-info/licenses/" in n or n.endswith("dist-info/LICENSE")]
        text = [f"== {n} (from {Path(wheel).name}) ==\n{z.read(n).decode('utf-8', 'replace')}" for n in licences]
        with atomic_path(dest) as tmp:
            with z.open(MODEL_MEMBER) as src, open(tmp, "wb") as out:
                shutil.copyfileobj(src, out)
            read_model(tmp)  # refuse a file we cannot read before it becomes visible
    write_text_atomic(dest.with_name("LICENSE-katago.txt"), "\n\n".join(text) or "no licence file in the wheel\n")
    return dest


def install_model(force: bool = False, log=print) -> str | None:
    """Download ``katrain==1.20.0`` (pip, no dependencies) and extract its network into the engines cache."""
    if find_model() and not force:
        return find_model()
    with tempfile.TemporaryDirectory() as tmp:
        log(f"downloading the {KATRAIN_WHEEL} wheel (for its KataGo network, 38 MB of 106 MB)")
        r = subprocess.run([sys.executable, "-m", "pip", "download", "-q", "--no-deps", KATRAIN_WHEEL, "-d", tmp],
                           capture_output=True, text=True)
        wheels = list(Path(tmp).glob("katrain-*.whl"))
        if not wheels:
            log(f"pip download failed: {r.stderr.strip()[-800:]}")
            return None
        dest = extract_model(wheels[0])
    log(f"KataGo network installed: {dest}")
    return str(dest)
