"""Learned robot policies (VideoWorld Sec. 5): the transformer imagines the next H steps, then acts.

Every H control steps (H = 10) the policy tokenizes the current camera frame, prompts the transformer
with the last steps (frames H apart and, per layout, their codes) after the instruction's prefix, and
generates the next step:

- ``videoworld:RUN@idm=IDM``: H latent codes and the frame ``x_{t+H}``; the IDM maps (``x_t``, the
  decoded frame, the codes) to H actions. The codes of executed steps are re-encoded by the LDM from
  the frames actually seen, as in training;
- ``video:RUN@idm=IDM``: the frame ``x_{t+H}`` only; the codes-free IDM (``robot_idm`` preset
  ``*-video``) reads the two frames;
- ``actions:RUN``: the action-oracle baseline, H x 7 action tokens, executed directly (a run trained with
  ``--plan-head`` regresses them in one forward instead; one with ``pixel_width``, preset ``cpu-oracle``, also
  reads each prompt step's camera frame at its ``<act>``).

The plan's actions run one by one in closed loop (the scene's response is observed at every control step);
``@execute=N`` runs the first N of the H planned actions before planning again (default H; 1 is the
paper's "predict, execute one action, observe, predict again", at H times the policy compute). Whatever N,
the prompt is what training saw: the frames H control steps apart that end at the current frame, and per
layout the codes of each H-step interval between them (re-encoded by the LDM from the frames the policy
observed, or the actions it executed). ``@context=K`` keeps the last K of them (at most the trained context;
a prompt of K steps is what training gives the K-th step of every window). ``@view=tokens`` gives the IDM the current frame as the transformer
sees it (its 16 tokens, decoded) instead of the camera's pixels (``pixels``, the default), so that all three
policies see the scene alike. ``@codes=0`` (``videoworld`` only) gives the imagined frame to a codes-free IDM (preset
``*-video``): the transformer still writes the codes before the frame, the IDM does not read them (the ablation
of what the codes add to the reading). Options: ``@temperature=T`` (0: greedy, the default), ``@device=D``.
The policies implement CALVIN's ``reset()`` / ``step(obs, goal)`` (``robot.evaluate``).
"""

from __future__ import annotations

import json

import numpy as np
import torch

from ..data.robot_tokens import ActionBins, preprocess
from ..data.sequences import Vocab, encode_window
from ..errors import BadValue
from ..models.checkpoint import load_model
from ..models.robot_idm import resize_to
from ..models.sampling import Slot, generate
from ..specs import parse_options as parse
from .evaluate import register_policy
from .language import embed

KINDS = ("videoworld", "video", "actions")
VIEWS = ("pixels", "tokens")  # what the IDM reads of the current frame: the camera's, or its 16 tokens decoded


def parse_options(arg: str | None) -> tuple[str, dict]:
    """``PATH[@idm=IDM][@temperature=T][@execute=N][@context=K][@view=V][@codes=0|1][@device=D]`` -> (path,
    options)."""
    if not arg:
        raise BadValue("a learned robot policy needs a transformer run: KIND:RUN[@idm=IDM][@temperature=T]")
    return parse(arg, {"idm": str, "temperature": float, "execute": int, "context": int, "view": str, "codes": int,
                  "device": str},
                 "robot policy")


class TransformerPolicy:
    def __init__(self, transformer: str, layout: str | None, idm: str | None = None, temperature: float = 0.0,
                 device: str = "cpu", seed: int = 0, execute: int | None = None, view: str = "pixels",
                 context: int | None = None, codes: int = 1, reader: bool = True):
        """``reader=False``: the transformer alone, to imagine (``imagine``), never to act: no IDM."""
        self.model, meta = load_model(transformer, kind="transformer", device=device)
        got = json.loads(meta["layout"])
        if layout is None:
            layout = got
        if got != layout:
            raise BadValue(f"{transformer}: a transformer of layout {got!r}, not {layout!r}")
        self.layout, self.device, self.temperature = layout, device, temperature
        self.vocab = Vocab.from_dict(json.loads(meta["vocab"]))
        self.context = trained = int(json.loads(meta["context"]))
        if context is not None:
            if not 1 <= context <= trained:
                raise BadValue(f"context must be 1..{trained} (the steps a training window holds), got {context}")
            self.context = int(context)
        tmeta = json.loads(meta["robot_tokens"])
        self.H, self.G = int(tmeta["horizon"]), int(tmeta["grid_tokens"])
        self.bins = ActionBins(int(json.loads(meta["action_bins"])))
        self.execute = self.H if execute is None else int(execute)
        if not 1 <= self.execute <= self.H:
            raise BadValue(f"execute must be 1..{self.H} (the plan's length), got {execute}")
        if view not in VIEWS:
            raise BadValue(f"view must be one of {VIEWS}, got {view!r}")
        self.view = view
        self.tokenizer = load_model(tmeta["tokenizer"], kind="tokenizer", device=device)[0]
        self.size = self.tokenizer.cfg.image_size
        self.pixels = int(json.loads(meta.get("pixels", "0")))  # the camera frames' size at <act> (0: none)
        self.ldm = load_model(tmeta["ldm"], kind="ldm", device=device)[0] if layout == "videoworld" else None
        self.idm, self.idm_size = None, self.size
        if layout != "actions" and reader:
            if idm is None:
                raise BadValue(f"the {layout} policy turns imagined frames into actions: pass @idm=RUN (robot_idm)")
            self.idm, imeta = load_model(idm, kind="robot_idm", device=device)
            self.idm_size = int(json.loads(imeta.get("image_size", str(self.size))))  # the camera frame it reads
            if codes not in (0, 1) or (not codes and layout != "videoworld"):
                raise BadValue(f"codes=0|1 says whether a videoworld policy's IDM reads its codes, got codes={codes}")
            if self.idm.cfg.use_codes != (layout == "videoworld" and codes == 1):
                how = " with @codes=0" if not codes else ""
                if codes and layout == "videoworld":
                    how = " (@codes=0: its frame read without codes)"
                raise BadValue(f"{idm}: an IDM {'with' if self.idm.cfg.use_codes else 'without'} latent codes "
                               f"does not fit the {layout} policy{how}")
        self.idm_codes = self.idm is not None and self.idm.cfg.use_codes  # the IDM reads the generated codes
        self.cond = self.model.cfg.cond_dim > 0
        self.gen = torch.Generator(device=device).manual_seed(seed)
        self._goals: dict[str, torch.Tensor] = {}
        self.reset()

    def reset(self) -> None:
        self.frames: list[torch.Tensor] = []  # every frame observed this episode, (3, S, S)
        self.camera: list[torch.Tensor] = []  # the same at the size the transformer reads at <act> (``pixels``)
        self.idm_frames: list[torch.Tensor] = []  # the same at the size the IDM reads the current frame at
        self.actions: list[np.ndarray] = []  # every action executed this episode, (7,)
        self._tokens: dict[int, np.ndarray] = {}  # frame tokens by control step, made when first needed
        self._codes: dict[int, np.ndarray] = {}  # codes of the H steps from a control step, made once
        self.queue: list[np.ndarray] = []
        self.imagined: dict[int, torch.Tensor] = {}  # the imagined frame (3, S, S) by the control step it shows

    def imagined_vs_seen(self) -> list[tuple[int, np.ndarray, np.ndarray]]:
        """``(t, imagined x_t, observed x_t)`` for every imagined frame whose step the episode reached (frames
        ``(3, S, S)`` in [-1, 1] at the tokenizer's size); empty for the action-oracle, which imagines none."""
        return [(t, f.cpu().numpy(), self.frames[t].numpy()) for t, f in sorted(self.imagined.items())
                if t < len(self.frames)]

    def _goal(self, goal: str) -> torch.Tensor | None:
        if not self.cond:
            return None
        if goal not in self._goals:
            self._goals[goal] = torch.from_numpy(embed([goal])[0]).to(self.device)[None]  # (1, D)
        return self._goals[goal]

    @torch.no_grad()
    def _frame_tokens(self, i: int) -> np.ndarray:
        if i not in self._tokens:
            self._tokens[i] = self.tokenizer.encode(self.frames[i][None].to(self.device))[1][0].cpu().numpy().reshape(-1)
        return self._tokens[i]  # (G,)

    @torch.no_grad()
    def _interval_codes(self, a: int) -> np.ndarray:
        """The codes of the H control steps from ``a``: the LDM's codes of the frames seen, or the actions done."""
        if a not in self._codes:
            if self.layout == "videoworld":
                clip = torch.stack(self.frames[a : a + self.H + 1])  # (H+1, 3, S, S)
                self._codes[a] = self.ldm.encode(clip[None].to(self.device))[0].cpu().numpy()  # (H,)
            elif self.layout == "actions":
                self._codes[a] = self.bins.encode(np.stack(self.actions[a : a + self.H])).reshape(-1)  # (7H,)
            else:
                self._codes[a] = np.zeros(0, np.int64)
        return self._codes[a]

    def prompt_steps(self, t: int | None = None) -> list[int]:
        """The control steps ``t - (k-1)H, ..., t - H, t`` of the prompt (``t`` the current one unless given,
        ``k <= context``)."""
        t = len(self.frames) - 1 if t is None else t
        return [s for s in range(t - (self.context - 1) * self.H, t + 1, self.H) if s >= 0]

    def prompt_context(self, t: int | None = None) -> tuple[np.ndarray, np.ndarray]:
        """The prompt's steps at control step ``t`` (the current one unless given; only frames up to ``t`` are
        read): frame tokens ``(k, G)`` of the ``prompt_steps`` and the codes ``(k-1, ...)`` of each interval
        between them."""
        steps = self.prompt_steps(t)
        frames = np.stack([self._frame_tokens(s) for s in steps])
        codes = [self._interval_codes(s) for s in steps[:-1]]
        return frames, (np.stack(codes) if codes and self.layout != "video" else np.zeros((0, 1)))

    @torch.no_grad()
    def _decode(self, codes: np.ndarray) -> torch.Tensor:
        """Frame codes ``(n, G)`` -> frames ``(n, 3, S, S)`` in [-1, 1] (the tokenizer's decoder)."""
        return self.tokenizer.decode(torch.from_numpy(np.asarray(codes)).to(self.device)).clamp(-1, 1).float()

    def _template(self) -> list[Slot]:
        v = self.vocab
        c_lo, c_hi = v.code_range[0], v.code_range[1] - 1  # never the unknown token
        f_lo, f_hi = v.frame_range[0], v.frame_range[1] - 1
        frame = [Slot(v.special("<im>"))] + [Slot(None, f_lo, f_hi)] * self.G
        n_codes = 7 * self.H if self.layout == "actions" else self.H
        act = [Slot(v.special("<act>"))] + [Slot(None, c_lo, c_hi)] * n_codes + [Slot(v.special("</act>"))]
        return {"videoworld": act + frame, "video": frame, "actions": act[:-1]}[self.layout]

    def prompt(self, t: int | None = None) -> np.ndarray:
        """The transformer's prompt at control step ``t`` (the current one unless given): the training window's
        tokens up to the step's query."""
        frames, codes = self.prompt_context(t)
        return encode_window(self.vocab, "video" if self.layout == "video" else "videoworld", frames, codes)[0]

    @torch.no_grad()
    def imagine(self, prompts: list[np.ndarray], cond: torch.Tensor | None) -> tuple[torch.Tensor, np.ndarray]:
        """Prompts (one generation, batched) -> the imagined frames ``(B, 3, S, S)`` in [-1, 1] and the code
        indices written before them ``(B, H)`` (``(B, 0)`` for the video layout); ``cond (B, D)``: instructions."""
        out = generate(self.model, [torch.from_numpy(p) for p in prompts], self._template(),
                       self.vocab.special("<pad>"), self.temperature, generator=self.gen, cond=cond).cpu().numpy()
        frames = self._decode(self.vocab.tokens_to_frames(out[:, -self.G :]))  # (B, 3, S, S)
        n = self.H if self.layout == "videoworld" else 0
        return frames, self.vocab.tokens_to_codes(out[:, 1 : 1 + n]).reshape(len(out), n)

    @torch.no_grad()
    def _plan(self, goal: str) -> list[np.ndarray]:
        """The next H actions from the current frame and the context."""
        prompt = self.prompt()
        if self.model.cfg.plan_dim:  # the action-oracle's plan head: the H actions in one forward, at <act>
            return self._regressed_plan(prompt, goal)
        if self.layout == "actions":
            out = generate(self.model, [torch.from_numpy(prompt)], self._template(), self.vocab.special("<pad>"),
                           self.temperature, generator=self.gen, cond=self._goal(goal))[0].cpu().numpy()
            return list(self.bins.decode(self.vocab.tokens_to_codes(out[1:]).reshape(self.H, 7)))
        pred, idx = self.imagine([prompt], self._goal(goal))  # (1, 3, S, S), (1, H)
        self.imagined[len(self.frames) - 1 + self.H] = pred[0]
        z = None
        if self.idm_codes:
            z = self.ldm.fsq.indices_to_codes(torch.from_numpy(idx).to(self.device)).float()  # (1, H, d)
        now = len(self.frames) - 1
        x = (self.idm_frames[-1] if self.view == "pixels" else self._decode(self._frame_tokens(now)[None])[0])
        x = x[None].to(self.device)
        x = resize_to(x, self.idm_size)  # the tokens' view of the frame, at the IDM's size
        acts = self.idm(x, pred, z)[0].float().cpu().numpy()  # (H, 7); pred resized to x's size by the IDM
        return list(np.clip(acts, -1.0, 1.0))

    @torch.no_grad()
    def _regressed_plan(self, prompt: np.ndarray, goal: str) -> list[np.ndarray]:
        """The prompt and the step's ``<act>``, as at training (``RobotSequenceDataset(plan=True)``) -> H actions."""
        idx = torch.from_numpy(np.append(prompt, self.vocab.special("<act>")))[None].to(self.device)  # (1, L+1)
        pixels = None
        if self.pixels:  # the camera frame of each prompt step, one a <act>
            pixels = torch.stack([self.camera[s] for s in self.prompt_steps()])[None].to(self.device)  # (1, k, 3, S, S)
        at = (idx[0] == self.vocab.special("<act>")).nonzero()[:, 0][None]  # (1, k): every step's <act>
        _, plans = self.model.plans(idx, at, cond=self._goal(goal), pixels=pixels)  # (1, k, 7H)
        acts = plans[0, -1].float().view(self.H, 7).cpu().numpy()  # (H, 7): the current step's
        return list(np.clip(acts, -1.0, 1.0))

    def _at(self, rgb: np.ndarray, size: int) -> torch.Tensor:
        """The camera frame ``(1, h, w, 3)`` just observed at ``size`` -> ``(3, size, size)``."""
        return self.frames[-1] if size == self.size else preprocess(rgb, size)[0]

    def step(self, obs: dict, goal: str) -> np.ndarray:
        rgb = np.asarray(obs["rgb_static"])[None]
        self.frames.append(preprocess(rgb, self.size)[0])  # (3, S, S)
        if self.pixels:
            self.camera.append(self._at(rgb, self.pixels))
        if self.idm is not None:
            self.idm_frames.append(self._at(rgb, self.idm_size))
        if not self.queue:
            self.queue = self._plan(goal)[: self.execute]
        a = np.asarray(self.queue.pop(0), np.float32)
        self.actions.append(a)
        return a


def register() -> None:
    for kind in KINDS:
        def make(arg, env, env_name, seed, kind=kind):
            path, kw = parse_options(arg)
            return TransformerPolicy(path, kind, seed=seed, **kw)

        register_policy(kind, make)
