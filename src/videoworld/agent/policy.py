"""The reference policy as a player: ``policy:RUN`` (or ``policy:pretrained``, the one shipped).

The network reads the true board (``models.policy``) and a move is drawn from its distribution over all
``N*N + 1`` moves at ``temperature`` (1 by default; 0 takes the argmax), legal or not: the first draw's
legality is what Video-GoBench's first-sample legal rate counts. An illegal draw is drawn again, up to
``retries`` times (drawing until legal is sampling from the policy renormalised over the legal moves);
if none is legal the player plays the most probable legal move, sets ``last_fallback`` and counts a
failure. A drawn pass is played (``passes=accept``, the default: the network learnt when games end)
or drawn again (``passes=resample``). Options: ``policy:runs/policy@temperature=0.5@retries=10``.
"""

from __future__ import annotations

import numpy as np
import torch

from ..errors import BadValue
from ..go.board import PASS, Board
from ..go.players import Player, register_player
from ..models.checkpoint import load_model
from ..models.policy import board_planes
from ..specs import parse_options
from .pretrained import named_player


class PolicyPlayer(Player):
    def __init__(self, checkpoint: str, temperature: float = 1.0, retries: int = 10, seed: int | None = None,
                 device: str = "cpu", passes: str = "accept"):
        if passes not in ("resample", "accept"):
            raise BadValue(f"passes must be resample or accept, got {passes!r}")
        self.net = load_model(checkpoint, kind="policy", device=device)[0].float()
        self.name = f"policy:{checkpoint}"
        self.temperature, self.retries, self.device, self.passes, self.seed = temperature, retries, device, passes, seed
        self.reset()

    def reset(self) -> None:
        self.rng = np.random.default_rng(self.seed if self.seed is not None else 0)
        self.stats = {"moves": 0, "first_legal": 0, "resamples": 0, "failures": 0}
        self.last_fallback = False

    @torch.no_grad()
    def probabilities(self, boards: list[Board], colours: list[int]) -> np.ndarray:
        """The network's move distribution ``(B, N*N + 1)`` for a batch of positions (one forward)."""
        b = torch.from_numpy(np.stack([x.array() for x in boards]).astype(np.int64)).to(self.device)
        c = torch.tensor(colours, dtype=torch.int64, device=self.device)
        return self.net(board_planes(b, c)).float().softmax(-1).cpu().numpy().astype(np.float64)

    def _draw(self, p: np.ndarray) -> int:
        if self.temperature <= 0:
            return int(p.argmax())
        q = p ** (1.0 / self.temperature)
        return int(self.rng.choice(len(q), p=q / q.sum()))

    def genmove(self, board: Board, colour: int) -> int:
        n2 = board.size * board.size
        p = self.probabilities([board], [colour])[0]
        self.stats["moves"] += 1
        self.last_fallback = False
        for attempt in range(self.retries + 1 if self.temperature > 0 else 1):
            k = self._draw(p)
            move = PASS if k == n2 else k
            legal = move == PASS or board.is_legal(move, colour)
            self.stats["first_legal"] += attempt == 0 and legal
            if legal and (move != PASS or self.passes == "accept"):
                self.stats["resamples"] += attempt
                return move
        self.stats["resamples"] += self.retries if self.temperature > 0 else 0
        legal = board.legal_moves(colour)
        if not legal:
            return PASS
        self.stats["failures"] += 1
        self.last_fallback = True  # no legal draw: the most probable legal move, not the policy's own draw
        return max(legal, key=lambda m: p[m])


def _make(arg: str | None, seed: int | None) -> PolicyPlayer:
    if not arg:
        raise BadValue("a policy player needs a checkpoint: policy:PATH[@key=value...] or policy:pretrained")
    path, kw = parse_options(arg, {"temperature": float, "retries": int, "device": str, "passes": str},
                             "policy player")
    return named_player("policy", path, kw, lambda path, kw: PolicyPlayer(path, seed=seed, **kw))


def register() -> None:
    register_player("policy", _make)
