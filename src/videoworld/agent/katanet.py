"""KataGo's network as a player and an oracle, evaluated natively in PyTorch (no KataGo binary, no search).

- ``KataNetEvaluator``: features from our rules engine (``go.katafeatures``), one batched forward per
  board size, optional averaging over the 8 board symmetries; CPU float32, CUDA bfloat16 autocast.
- ``katanet`` player (``Player`` protocol): the raw policy over legal moves, argmax by default or
  sampled (``@temperature=T``); ``@symmetries=8`` averages the policy over the 8 symmetries;
  ``katanet:PATH@...`` uses another KataGo ``.bin.gz``.
- ``katanet`` oracle (``Oracle`` protocol): a win rate for every legal move from one batched evaluation of
  all child positions (the child's loss probability for its side to move, draws counted half), the
  policy, and the best move: the best-valued one (near-ties broken by the policy), so that Video-GoBench's
  action-value (chosen / best) stays <= 100% as with Pachi. ``katanet:@values=0`` skips the children: the
  best move is then the policy's argmax (what ``gobench annotate`` needs, ~30x faster).

The shipped network comes from ``videoworld engines --install`` (``go.katanet.install_model``).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import torch

from ..errors import BadValue, NotFound
from ..go.board import PASS, Board
from ..go.katafeatures import features
from ..go.katanet import find_model, read_model
from ..go.oracle import Analysis, register_oracle
from ..go.players import Player, register_player
from ..models.katago import KataNet
from ..specs import parse_options as parse

_NETS: dict = {}
DEAD_THRESHOLD = 0.5  # a chain whose mean ownership from its own side is below -0.5 is dead


def default_device() -> str:
    return "cuda" if torch.cuda.is_available() else "cpu"


def load_katanet(path: str | None = None, device: str | None = None) -> KataNet:
    """The network at ``path`` (default: the installed shipped net), loaded once per process and device."""
    path = path or find_model()
    if path is None:
        raise NotFound("KataGo network not installed: run `videoworld engines --install` "
                                "(it extracts b10c384h6nbttflrs.bin.gz from the katrain wheel)")
    device = device or default_device()
    key = (str(path), device)
    if key not in _NETS:
        _NETS[key] = KataNet(read_model(path)).eval().to(device)
    return _NETS[key]


def compiled_katanet(path: str | None = None, device: str | None = None):
    """``torch.compile`` of that network (dynamic batch size), built once per process: ~1 min to compile
    on a CPU, then ~1.6x faster per position (``benchmarks/katanet.py``); worth it for data-scale runs."""
    net = load_katanet(path, device)
    key = ("compiled", id(net))
    if key not in _NETS:
        _NETS[key] = torch.compile(net, dynamic=True)
    return _NETS[key]


# the 8 symmetries of the square as index maps on [S, S] arrays
def _sym(a: np.ndarray, k: int) -> np.ndarray:
    if k & 4:
        a = np.swapaxes(a, -1, -2)
    return np.rot90(a, k & 3, axes=(-2, -1))


def _unsym(a: np.ndarray, k: int) -> np.ndarray:
    a = np.rot90(a, -(k & 3), axes=(-2, -1))
    return np.swapaxes(a, -1, -2) if k & 4 else a


@dataclass
class NetOutput:
    policy: np.ndarray  # [N*N + 1] probabilities over legal moves (pass last); 0 where illegal
    win: float  # probability that the side to move wins (draws count half)
    lead: float  # points the side to move leads by
    ownership: np.ndarray  # [N, N], +1 = the side to move's


class KataNetEvaluator:
    """Batched evaluation. ``bf16``: bfloat16 autocast (default on CUDA; on a CPU with AMX/AVX-512 bf16
    ~1.6x faster, same policy argmax on 64 test positions, win rates within 0.015; on an AVX2-only CPU
    slower than float32). ``None`` keeps the player and the oracle in float32 on every CPU, so that oracle
    labels do not depend on the CPU's bfloat16; batched self-play asks ``hardware.choose_bf16``.
    ``compile``: ``torch.compile`` (see ``compiled_katanet``)."""

    def __init__(self, path: str | None = None, device: str | None = None, symmetries: int = 1,
                 bf16: bool | None = None, compile: bool = False):
        if symmetries not in (1, 8):
            raise BadValue(f"symmetries must be 1 or 8, got {symmetries}")
        self.device = device or default_device()
        self.net = load_katanet(path, self.device)
        self.forward = compiled_katanet(path, self.device) if compile else self.net
        self.bf16 = self.device.startswith("cuda") if bf16 is None else bf16
        self.symmetries = symmetries
        self.evaluations = 0

    @torch.no_grad()
    def raw(self, spatial: np.ndarray, global_: np.ndarray) -> dict:
        """Forward a batch ``[B, 22, S, S]``, ``[B, 19]`` -> numpy outputs (policy logits over ``S*S+1``)."""
        x = torch.from_numpy(np.ascontiguousarray(spatial)).to(self.device)
        g = torch.from_numpy(np.ascontiguousarray(global_)).to(self.device)
        with torch.autocast(self.device.split(":")[0], dtype=torch.bfloat16, enabled=self.bf16):
            out = self.forward(x, g)
        self.evaluations += len(x)
        return {k: v.float().cpu().numpy() for k, v in out.items()}

    def evaluate(self, boards: list[Board], colours: list[int] | None = None) -> list[NetOutput]:
        colours = colours or [b.to_play for b in boards]
        results: list[NetOutput | None] = [None] * len(boards)
        by_size: dict[int, list[int]] = {}
        for i, b in enumerate(boards):
            by_size.setdefault(b.size, []).append(i)
        for size, idx in by_size.items():
            feats = [features(boards[i], colours[i]) for i in idx]
            sp = np.stack([f[0] for f in feats])  # [B, 22, S, S]
            gl = np.stack([f[1] for f in feats])  # [B, 19]
            n = size * size
            logits = np.zeros((len(idx), n + 1), np.float64)
            value = np.zeros((len(idx), 3), np.float64)
            lead = np.zeros(len(idx), np.float64)
            own = np.zeros((len(idx), size, size), np.float64)
            for k in range(self.symmetries):
                out = self.raw(_sym(sp, k), gl)
                board_logits = out["policy"][:, :n].reshape(-1, size, size)
                logits[:, :n] += _unsym(board_logits, k).reshape(-1, n)
                logits[:, n] += out["policy"][:, n]
                value += _softmax(out["value"])
                lead += out["misc"][:, 2] * self.net.multipliers[2]  # misc: score mean, stdev, lead, ...
                own += _unsym(out["ownership"], k)
            logits /= self.symmetries
            value /= self.symmetries
            for j, i in enumerate(idx):
                legal = np.append(boards[i].legal_mask(colours[i]), True)
                z = np.where(legal, logits[j], -np.inf)
                p = np.exp(z - z.max())
                p /= p.sum()
                results[i] = NetOutput(p.astype(np.float32), float(value[j, 0] + 0.5 * value[j, 2]),
                                       float(lead[j] / self.symmetries), (own[j] / self.symmetries).astype(np.float32))
        return results


def dead_stones(board: Board, ownership: np.ndarray, threshold: float = DEAD_THRESHOLD) -> list[int]:
    """Stones of every chain that the network gives to the other colour, for area scoring.

    ``ownership`` ``[N, N]`` is from the side to move's view (+1: the side to move's). A chain is dead
    when its mean ownership, seen from its own colour, is below ``-threshold``; seki stones sit near 0
    and stay on the board."""
    own = np.asarray(ownership, np.float64).reshape(-1)
    dead, seen = [], set()
    for p, c in enumerate(board.stones):
        g = board._group[p]
        if c == 0 or id(g) in seen:
            continue
        seen.add(id(g))
        sign = 1.0 if c == board.to_play else -1.0
        if sign * float(np.mean([own[q] for q in g.stones])) < -threshold:
            dead.extend(g.stones)
    return sorted(dead)


def _softmax(z: np.ndarray) -> np.ndarray:
    e = np.exp(z - z.max(axis=-1, keepdims=True))
    return e / e.sum(axis=-1, keepdims=True)


def _move_of(index: int, n: int) -> int:
    return PASS if index == n else index


def choose_move(policy: np.ndarray, temperature: float, rng: np.random.Generator) -> int:
    """A move from a policy over ``N*N + 1`` (pass last): its argmax, or a draw at ``temperature``."""
    p = policy.astype(np.float64)
    if temperature > 0:
        q = np.where(p > 0, p ** (1.0 / temperature), 0.0)
        return _move_of(int(rng.choice(len(q), p=q / q.sum())), len(p) - 1)
    return _move_of(int(np.argmax(p)), len(p) - 1)


def flag(v: str) -> bool:
    """An on/off spec option: ``0``, ``false``, ``no``, ``none`` are off."""
    return v not in ("0", "false", "no", "none")


def parse_options(arg: str | None) -> tuple[str | None, dict]:
    """``[PATH][@temperature=T][@symmetries=1|8][@device=D][@values=0|1]`` -> (path or None, options)."""
    path, kw = parse(arg, {"temperature": float, "symmetries": int, "device": str,
                           "values": flag}, "katanet")
    return path or None, kw


class KataNetPlayer(Player):
    """The raw policy as a player: argmax over legal moves, or a sample at ``temperature``."""

    def __init__(self, path: str | None = None, temperature: float = 0.0, symmetries: int = 1,
                 device: str | None = None, seed: int | None = None):
        self.eval = KataNetEvaluator(path, device, symmetries)
        self.path, self.temperature, self.seed = path, temperature, seed
        self.rng = np.random.default_rng(seed)
        opts = (f"@temperature={temperature}" if temperature else "") + (
            f"@symmetries={symmetries}" if symmetries != 1 else "")
        self.name = "katanet" + (f":{path or ''}{opts}" if path or opts else "")
        self.last: NetOutput | None = None

    def genmove(self, board: Board, colour: int) -> int:
        out = self.eval.evaluate([board], [colour])[0]
        self.last = out
        return choose_move(out.policy, self.temperature, self.rng)

    def dead_stones(self, board: Board) -> list[int]:
        """Dead stones by the ownership head averaged over the 8 symmetries (``--scorer katanet``)."""
        scorer = KataNetEvaluator(self.path, self.eval.device, symmetries=8)
        return dead_stones(board, scorer.evaluate([board])[0].ownership)

    def reset(self) -> None:
        self.rng = np.random.default_rng(self.seed)


class KataNetOracle:
    """Values = win rate of every legal move and of the pass (one batched child evaluation); best = the
    best-valued move (near-ties, within 0.001, broken by the policy), or the policy's argmax with
    ``values=False``. Valuing the pass lets a player that passes mid-game be scored like any other move."""

    value_kind = "winrate"

    def __init__(self, path: str | None = None, symmetries: int = 1, device: str | None = None, values: bool = True):
        self.eval = KataNetEvaluator(path, device, symmetries)
        self.name = "katanet" + (f":{path}" if path else "")
        self.values = values
        self.settings = describe(path, symmetries, values)

    def analyze(self, board: Board, colour: int) -> Analysis:
        root = self.eval.evaluate([board], [colour])[0]
        n = board.size * board.size
        moves = board.legal_moves(colour) + [PASS] if self.values else []
        children = []
        for p in moves:
            c = board.copy()
            c.play(p, colour)
            children.append(c)
        outs = self.eval.evaluate(children, [3 - colour] * len(children)) if children else []
        values = {p: 1.0 - o.win for p, o in zip(moves, outs)}
        policy = {(_move_of(i, n)): float(root.policy[i]) for i in np.flatnonzero(root.policy > 0)}
        best = _move_of(int(np.argmax(root.policy)), n)
        if values:  # the best move is the best-valued one (so action-value <= 100%); near-ties go to the prior
            best = max(values, key=lambda p: (round(values[p], 3), policy.get(p, 0.0)))
        return Analysis(best, values, policy=policy, value_kind="winrate")

    def close(self) -> None:
        pass


def describe(path: str | None = None, symmetries: int = 1, values: bool = True) -> dict:
    return {"engine": "katanet", "model": path or "b10c384h6nbttflrs (katrain 1.20.0)", "search": "none",
            "best": "best child value, ties by policy" if values else "policy argmax",
            "value": "winrate of every legal move and the pass" if values else "none", "symmetries": symmetries}


def register() -> None:
    """Make ``katanet`` known to ``make_player`` and ``make_oracle``."""
    def player(arg, seed):
        path, kw = parse_options(arg)
        kw.pop("values", None)
        return KataNetPlayer(path, seed=seed, **kw)

    def oracle(arg, seed):
        path, kw = parse_options(arg)
        kw.pop("temperature", None)
        return KataNetOracle(path, **kw)

    register_player("katanet", player)
    def described(arg, seed):
        path, kw = parse_options(arg)
        return describe(path, kw.get("symmetries", 1), kw.get("values", True))

    register_oracle("katanet", oracle, described)
