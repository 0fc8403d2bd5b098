"""Helpers shared by test modules (importable because pytest puts ``tests/`` on the path)."""

from pathlib import Path


def random_store(folder: Path, games: int = 4, seed: int = 7, max_moves: int = 30) -> Path:
    from videoworld.data.store import write_shard
    from videoworld.go.match import play_game
    from videoworld.go.players import RandomPlayer

    recs = [play_game(RandomPlayer(seed + 2 * k), RandomPlayer(seed + 2 * k + 1), max_moves=max_moves, seed=seed + k)
            for k in range(games)]
    write_shard(Path(folder) / "random", recs)
    return Path(folder)


class SerialExecutor:
    """A stand-in for ``ProcessPoolExecutor`` running tasks inline (so a failure can be injected deterministically)."""

    def __init__(self, *a, **kw):
        pass

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        return False

    def submit(self, fn, *args):
        from concurrent.futures import Future

        f = Future()
        f.set_result(fn(*args))
        return f


class KataGoNetWriter:
    """Writes a tiny random network in KataGo's ``.bin`` format (text sizes, ``@BIN@`` float32 blobs).

    The layers follow the shipped net's grammar: trunk (3x3 conv, global matmul, ``ordinary_block``,
    ``gpool_block``, ``nested_bottleneck_block`` around attention + SwiGLU blocks, spatial RMSNorm tip),
    policy head, value head. ``floats`` counts every stored value.
    """

    def __init__(self, seed: int = 0, c: int = 8, mid: int = 4, heads: int = 2, q_dim: int = 2):
        import numpy as np

        self.rng = np.random.default_rng(seed)
        self.c, self.mid, self.heads, self.q_dim = c, mid, heads, q_dim
        self.parts: list[bytes] = []
        self.floats = 0

    def line(self, *toks):
        self.parts.append((" ".join(str(t) for t in toks) + "\n").encode())

    def blob(self, n, scale=0.3, positive=False):
        import numpy as np

        a = self.rng.normal(0, scale, n).astype("<f4")
        if positive:
            a = (np.abs(a) + 0.5).astype("<f4")
        self.parts.append(b"@BIN@" + a.tobytes() + b"\n")
        self.floats += n

    def conv(self, name, k, ic, oc):
        self.line(name, k, k, ic, oc, 1, 1)
        self.blob(k * k * ic * oc)

    def matmul(self, name, ic, oc):
        self.line(name, ic, oc)
        self.blob(ic * oc)

    def bias(self, name, c):
        self.line(name, c)
        self.blob(c)

    def norm(self, name, c):
        self.line(name, c, "1e-20", 1, 1)
        self.blob(c, 0.1)
        self.blob(c, positive=True)
        self.blob(c, positive=True)
        self.blob(c, 0.1)

    def act(self, name):
        self.line(name, "ACTIVATION_SILU")

    def seq(self, *layers):
        """Write layers in order: each is (method name, its arguments...)."""
        for kind, *args in layers:
            getattr(self, kind)(*args)

    def tnorm(self, name, c):
        self.line(name, c, "1e-06")
        self.blob(c, positive=True)

    def build(self, block_kinds=("ordinary_block", "gpool_block", "nested_bottleneck_block")) -> bytes:
        c, mid, h, qd = self.c, self.mid, self.heads, self.q_dim
        self.parts, self.floats = [], 0
        self.line("tinynet", 15, 22, 19, *["20.0"] * 4, "40.0", "0.25", "150.0", *[0] * 8)
        self.line("trunk", len(block_kinds), c, mid, mid, mid, mid, 1, 0, 0, 0, 0, 0)
        self.conv("model.conv_spatial", 3, 22, c)
        self.matmul("model.linear_global", 19, c)
        for i, kind in enumerate(block_kinds):
            b = f"model.blocks.{i}"
            self.line(kind)
            if kind == "ordinary_block":
                self.line(b)
                self.seq(("norm", b + ".norm1", c), ("act", b + ".act1"), ("conv", b + ".conv1", 3, c, mid))
                self.seq(("norm", b + ".norm2", mid), ("act", b + ".act2"), ("conv", b + ".conv2", 3, mid, c))
            elif kind == "gpool_block":
                self.line(b)
                self.seq(("norm", b + ".norm1", c), ("act", b + ".act1"))
                self.seq(("conv", b + ".conv1r", 3, c, mid), ("conv", b + ".conv1g", 3, c, mid))
                self.seq(("norm", b + ".normg", mid), ("act", b + ".actg"), ("matmul", b + ".linear_g", 3 * mid, mid))
                self.seq(("norm", b + ".norm2", mid), ("act", b + ".act2"), ("conv", b + ".conv2", 3, mid, c))
            else:
                self.line(b, 2)
                self.seq(("norm", b + ".normactconvp.norm", c), ("act", b + ".normactconvp.act"))
                self.conv(b + ".normactconvp.conv", 1, c, mid)
                s = b + ".blockstack.0"
                self.line("transformer_attention_block")
                self.line(s, h, h, qd, qd, 1, 1)
                self.tnorm(s + ".norm1", mid)
                for proj in ("q_proj", "k_proj", "v_proj"):
                    self.matmul(f"{s}.{proj}", mid, h * qd)
                self.matmul(s + ".out_proj", h * qd, mid)
                self.line(s + ".rope_freqs", h, qd // 2, 2)
                self.blob(h * (qd // 2) * 2, 1.0)
                s = b + ".blockstack.1"
                self.line("transformer_ffn_block")
                self.line(s, mid, 2 * mid, 1)
                self.tnorm(s + ".norm", mid)
                self.matmul(s + ".ffn_linear1", mid, 2 * mid)
                self.matmul(s + ".ffn_linear_gate", mid, 2 * mid)
                self.matmul(s + ".ffn_linear2", 2 * mid, mid)
                self.seq(("norm", b + ".normactconvq.norm", mid), ("act", b + ".normactconvq.act"))
                self.conv(b + ".normactconvq.conv", 1, mid, c)
        self.line("model.norm_trunkfinal", c, "1e-06", 1, 0)
        self.blob(c, positive=True)
        self.blob(c, 0.1)
        self.act("model.act_trunkfinal")
        p = "model.policy_head"
        self.line(p)
        self.seq(("conv", p + ".conv1p", 1, c, 4), ("conv", p + ".conv1g", 1, c, 4))
        self.seq(("norm", p + ".biasg", 4), ("act", p + ".actg"), ("matmul", p + ".linear_g", 12, 4))
        self.seq(("norm", p + ".bias2", 4), ("act", p + ".act2"), ("conv", p + ".conv2p", 1, 4, 2))
        self.seq(("matmul", p + ".linear_pass", 12, 4), ("bias", p + ".linear_pass_bias", 4))
        self.seq(("act", p + ".act_pass"), ("matmul", p + ".linear_pass2", 4, 2))
        v = "model.value_head"
        self.line(v)
        self.seq(("conv", v + ".conv1", 1, c, 4), ("norm", v + ".bias1", 4), ("act", v + ".act1"))
        self.seq(("matmul", v + ".linear2", 12, 6), ("bias", v + ".bias2", 6), ("act", v + ".act2"))
        self.seq(("matmul", v + ".linear_valuehead", 6, 3), ("bias", v + ".bias_valuehead", 3))
        self.seq(("matmul", v + ".linear_miscvaluehead", 6, 6), ("bias", v + ".bias_miscvaluehead", 6))
        self.conv(v + ".conv_ownership", 1, 4, 1)
        return b"".join(self.parts)


def cached_forward(model, x, chunks: list[int]):
    """Logits of ``x (B, T)`` fed to ``model`` chunk by chunk through one KV cache (``sum(chunks) == T``)."""
    import torch

    cache = model.new_cache(x.shape[0])
    outs, pos = [], 0
    with torch.no_grad():
        for c in chunks:
            outs.append(model(x[:, pos : pos + c], cache=cache))
            pos += c
    assert cache.pos == x.shape[1]
    return torch.cat(outs, 1)



def state_window(n: int, seed: int, steps: int = 2):
    """A ``state`` window of random boards and moves on an ``n x n`` board (1D tokens):
    ``<im> cells </im> <act> move </act>`` ``steps`` times, then ``<im> cells </im>``."""
    import numpy as np
    import torch

    from videoworld.data.sequences import encode_window, state_vocab

    rng = np.random.default_rng(seed)
    frames, codes = rng.integers(0, 3, (steps + 1, n * n)), rng.integers(0, n * n + 1, (steps, 1))
    return torch.as_tensor(encode_window(state_vocab(n * n), "state", frames, codes)[0])


def act_targets(x, act: int):
    """``(targets, acts)`` for a window ``x (1, T)``: the token after each ``<act>`` (id ``act``) as the only targets
    (-100 elsewhere), and the ``<act>`` positions."""
    import torch

    targets = torch.full_like(x, -100)
    acts = (x[0] == act).nonzero()[:, 0]
    targets[0, acts] = x[0, acts + 1]
    return targets, acts


def point_head_model(cfg, seed: int):
    """A transformer of ``cfg`` in eval mode whose pointer's query map (``point_head`` or ``code_pointer``) is random
    (it starts at zero)."""
    import torch

    from videoworld.models.transformer import Transformer

    torch.manual_seed(seed)
    m = Transformer(cfg).eval()
    with torch.no_grad():
        m.pointer.q.weight.normal_(0, 0.5)
    return m


def empty_bundle(folder: Path) -> Path:
    """An empty pretrained bundle folder (``agent.pretrained``) at ``folder``."""
    import json

    Path(folder).mkdir(parents=True)
    (Path(folder) / "bundle.json").write_text(json.dumps({"format": "videoworld-pretrained", "version": 1,
                                                          "agents": {}, "files": {}, "bytes": 0}))
    return Path(folder)
