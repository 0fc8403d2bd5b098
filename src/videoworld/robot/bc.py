"""The behaviour-cloning reference as a closed-loop policy: ``bc:RUN[@execute=N][@device=D]``.

Every ``execute`` control steps (default H, the plan's length) the policy reads the current camera frame at the
model's training size and the instruction's sentence embedding, predicts the next H actions
(``models.robot_bc``) and runs the first ``execute`` of them one by one, like the other policies' plans. Not a
method of the paper: what the demonstrations' actions buy with the IDM's backbone.
"""

from __future__ import annotations

import json

import numpy as np
import torch

from ..data.robot_tokens import preprocess
from ..errors import BadValue
from ..models.checkpoint import load_model
from ..specs import parse_options as parse
from .evaluate import register_policy
from .language import embed


class BCPolicy:
    def __init__(self, run: str, device: str = "cpu", execute: int | None = None):
        self.model, meta = load_model(run, kind="robot_bc", device=device)
        self.size, self.device = int(json.loads(meta["image_size"])), device
        self.H = self.model.cfg.horizon
        self.execute = self.H if execute is None else int(execute)
        if not 1 <= self.execute <= self.H:
            raise BadValue(f"execute must be 1..{self.H} (the plan's length), got {execute}")
        self.reset()

    def reset(self) -> None:
        self.queue: list[np.ndarray] = []

    @torch.no_grad()
    def _plan(self, obs: dict, goal: str) -> list[np.ndarray]:
        frame = preprocess(np.asarray(obs["rgb_static"])[None], self.size).to(self.device)  # (1, 3, S, S)
        goal_emb = torch.from_numpy(embed([goal])[0]).to(self.device)[None]  # (1, D); embed caches by text
        acts = self.model(frame, goal_emb)[0].float().cpu().numpy()  # (H, 7)
        return list(np.clip(acts, -1.0, 1.0))

    def step(self, obs: dict, goal: str) -> np.ndarray:
        if not self.queue:
            self.queue = self._plan(obs, goal)[: self.execute]
        return np.asarray(self.queue.pop(0), np.float32)


def register() -> None:
    def make(arg, env, env_name, seed):
        if not arg:
            raise BadValue("the behaviour-cloning reference needs its run: bc:RUN[@execute=N][@device=D]")
        path, kw = parse(arg, {"execute": int, "device": str}, "bc policy")
        return BCPolicy(path, **kw)

    register_policy("bc", make)
