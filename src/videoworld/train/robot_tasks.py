"""Training tasks on robot video (CALVIN-format splits): tokenizer, LDM (H = 10), transformer, IDM.

The frame models read ``data.robot_clips.RobotClipDataset``; without ``--val-data`` the last episodes
(10%, at least one) are held out. The IDM trains on the labelled subset only (its actions are masked
elsewhere) with codes from a frozen robot LDM (``--ldm``), and is validated on every held-out action.
The transformer reads a robot token folder (``videoworld robot tokenize``), conditioned on the
instruction's sentence embedding (its prefix), in one of the layouts of ``data.robot_sequences``.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np
import torch
import torch.nn.functional as F
from torch.utils.data import DataLoader

from ..data.calvin import CalvinSplit
from ..data.imagined_clips import load_imagined
from ..data.robot_clips import RobotClipDataset
from ..data.robot_sequences import ROBOT_LAYOUTS, RobotSequenceDataset, collate_robot, robot_vocab
from ..data.robot_tokens import ActionBins, RobotTokens
from ..errors import BadValue
from ..eval.frames import spaced_subset, usage_stats
from ..io import write_json_atomic
from ..models.robot_bc import random_shift
from ..models.robot_idm import resize_to
from .tasks import Only, Task, TransformerTask, check_loss_balance, frozen_ldm, holdout, tokenizer_levels


def _clips(task, horizon: int, labelled_only: bool = False, all_actions: bool = False):
    """Training and held-out clips; ``all_actions``: training reads every demonstration's actions."""
    split = CalvinSplit(task.data)
    kw = {"horizon": horizon, "size": task.dcfg.image_size}
    if task.val_data is not None:
        train = RobotClipDataset(split, labelled_only=labelled_only, all_actions=all_actions, **kw)
        val = RobotClipDataset(task.val_data, all_actions=True, **kw)
    else:
        tr, va = (list(r) for r in holdout(len(split), task.dcfg.val_fraction, split.folder, "episodes"))
        train = RobotClipDataset(split, episodes=tr, labelled_only=labelled_only, all_actions=all_actions, **kw)
        val = RobotClipDataset(split, episodes=va, all_actions=True, **kw)
    return train, val


def resized(clip: torch.Tensor, size: int) -> torch.Tensor:
    """Clips ``(B, T, 3, S, S)`` at ``size`` (area-averaged, as ``data.robot_tokens.preprocess`` reads the camera)."""
    if clip.shape[-1] == size:
        return clip
    b, t = clip.shape[:2]
    return F.interpolate(clip.flatten(0, 1), size=(size, size), mode="area").view(b, t, 3, size, size)


def _finish(task, model, val, out: Path, device, name: str, batch_size: int) -> dict:
    """The periodic validation over the whole held-out split, written to ``out/name``."""
    r = task.validate(model, val, 10**9, batch_size, device)
    write_json_atomic(Path(out) / name, r)
    return r


def _batches(val, batches: int, batch_size: int):
    return DataLoader(spaced_subset(val, batches * batch_size), batch_size=batch_size)


def plan_losses(model, batch, device, shift: int = 0, frames: bool = True,
                report_frames: bool = True) -> tuple[torch.Tensor, dict, int]:
    """The action-oracle with a plan head (``RobotSequenceDataset(plan=True)``): the mean squared error of each
    step's H x 7 actions, read from the state at its ``<act>`` token (with ``pixel_width``, the step's camera frame
    added there, shifted by up to ``shift`` pixels in training), plus, with ``frames``, the next-token loss on the
    frames (without: the frames are context only, ``loss_balance`` ``codes``; ``report_frames`` still logs it).
    Returns (loss, logs, windows)."""
    toks, tgt, pos, plan = (batch[k].to(device, non_blocking=True) for k in ("tokens", "targets", "plan_pos", "plan"))
    if not (frames or report_frames):  # tokens after the last <act> change no loss (causal): not run
        end = int(pos.max()) + 1
        toks, tgt = toks[:, :end], tgt[:, :end]
    pixels = None
    if "pixels" in batch:
        px = batch["pixels"].to(device, non_blocking=True)  # (B, K, 3, S, S)
        pixels = random_shift(px.flatten(0, 1), shift).view_as(px)
    h, pred = model.plans(toks, pos, cond=batch["cond"].to(device, non_blocking=True), pixels=pixels)  # (B, K, 7H)
    pred = pred.float()
    mse = ((pred - plan.float()) ** 2).mean()
    loss, logs = mse, {"plan_mse": float(mse.detach())}
    if frames or report_frames:
        nll = model.target_nll(h, tgt)  # (B*T,)
        frame = nll.sum() / (tgt != -100).sum().clamp(min=1)
        logs["frame_loss"] = float(frame.detach())
        if frames:
            loss = loss + frame
    return loss, logs, len(toks)


@dataclass
class RobotTokenizerTask(Task):
    """The frame tokenizer on robot frames (16 tokens per frame); reports reconstruction error and code usage."""

    kind: str = "tokenizer"

    def datasets(self):
        train, val = _clips(self, 0)
        return Only(train, ("frames",)), Only(val, ("frames",))

    def loss(self, model, batch, device):
        _, _, loss = model(batch["frames"][:, 0].to(device, non_blocking=True))  # (B, 3, S, S)
        return loss, {}

    @torch.no_grad()
    def validate(self, model, val, batches, batch_size, device):
        se, n, toks = 0.0, 0, []
        for batch in _batches(val, batches, batch_size):
            x = batch["frames"][:, 0].to(device)
            recon, tokens, _ = model(x)
            se += float(((recon.float() - x) ** 2).mean(dim=(1, 2, 3)).sum())
            n += len(x)
            toks.append(tokens.cpu().numpy())
        usage = usage_stats(np.concatenate(toks), model.vocab_size) if toks else {}
        return {"val_loss": se / max(n, 1), **{k: usage[k] for k in ("code_usage", "perplexity") if k in usage}}

    def finish(self, model, val, out: Path, device):
        return _finish(self, model, val, out, device, "eval_robot_tokenizer.json", 32)


@dataclass
class RobotLDMTask(Task):
    kind: str = "ldm"

    def datasets(self):
        train, val = _clips(self, self.model_config.horizon)
        return Only(train, ("frames",)), Only(val, ("frames",))

    def loss(self, model, batch, device):
        _, _, loss = model(batch["frames"].to(device, non_blocking=True))  # clip (B, H+1, 3, S, S)
        return loss, {}

    @torch.no_grad()
    def validate(self, model, val, batches, batch_size, device):
        tot, n, used = 0.0, 0, set()
        for batch in _batches(val, batches, batch_size):
            clip = batch["frames"].to(device)
            _, idx, loss = model(clip)
            tot += float(loss) * len(clip)
            n += len(clip)
            used.update(idx.flatten().tolist())
        return {"val_loss": tot / max(n, 1), "codes_used": len(used)}

    def finish(self, model, val, out: Path, device):
        return _finish(self, model, val, out, device, "eval_robot_ldm.json", 16)


@dataclass
class RobotIDMTask(Task):
    """H actions from (x_t, x_{t+H}, the LDM's H codes), trained on the labelled subset."""

    kind: str = "robot_idm"
    ldm: str | None = None

    def __post_init__(self):
        self._ldm = frozen_ldm(self.ldm, self.model_config.horizon, self.model_config.use_codes,
                               "the robot IDM reads latent codes: pass --ldm RUN (a robot LDM), or use_codes=False")
        self._codes = {"train": {}, "val": {}}  # the frozen LDM's code indices (H,) of each clip seen, by its row
        self._imagined = None
        if not 0.0 <= self.dcfg.imagined_rate <= 1.0:
            raise BadValue(f"imagined_rate is a share of the training items (0..1), got {self.dcfg.imagined_rate}")
        if self.dcfg.imagined is not None:
            meta, index, frames, codes = load_imagined(self.dcfg.imagined, self.data, self.model_config.horizon)
            if (meta["layout"] == "videoworld") != self.model_config.use_codes:
                raise BadValue(f"{self.dcfg.imagined}: imagined by a {meta['layout']} transformer, for an IDM "
                               f"{'with' if self.model_config.use_codes else 'without'} codes")
            self._imagined = (meta["episodes"], index, torch.from_numpy(frames), torch.from_numpy(codes))

    def datasets(self):
        keys = ("frames", "actions", "action_mask", "row")
        if self._imagined is None:
            train, val = _clips(self, self.model_config.horizon, labelled_only=True)
        else:
            train, val = self._imagined_clips()
        return Only(train, keys), Only(val, keys)

    def _imagined_clips(self):
        """Training clips: the imagined episodes, with their actions (this IDM's labelled subset); held out: the
        validation data, or the split's held-out episodes that were not imagined."""
        split, kw = CalvinSplit(self.data), {"horizon": self.model_config.horizon, "size": self.dcfg.image_size}
        episodes = self._imagined[0]
        train = RobotClipDataset(split, episodes=episodes, all_actions=True, **kw)
        if self.val_data is not None:
            return train, RobotClipDataset(self.val_data, all_actions=True, **kw)
        rest = [k for k in holdout(len(split), self.dcfg.val_fraction, split.folder, "episodes")[1] if k not in episodes]
        if not rest:
            raise BadValue(f"{self.dcfg.imagined}: its episodes are the split's held-out ones; pass --val-data")
        return train, RobotClipDataset(split, episodes=rest, all_actions=True, **kw)

    def imagined_inputs(self, rows: torch.Tensor, future: torch.Tensor, codes: torch.Tensor | None):
        """A training batch's x_{t+H} ``(B, 3, s, s)`` and codes ``(B, H, d)``, each item's replaced with probability
        ``imagined_rate`` by what the transformer imagined at its step (the frame brought to ``s`` as the policy's
        IDM brings it, the codes through the LDM's FSQ as the policy reads them)."""
        _, index, frames, idx = self._imagined
        at = torch.tensor([index[int(r)] for r in rows])
        use = (torch.rand(len(at)) < self.dcfg.imagined_rate).to(future.device)
        imagined = resize_to(frames[at].to(future.device), future.shape[-1])
        future = torch.where(use[:, None, None, None], imagined, future)
        if codes is not None:
            z = self._ldm.on(future.device).fsq.indices_to_codes(idx[at].to(future.device)).float()
            codes = torch.where(use[:, None, None], z, codes)
        return future, codes

    def clip_codes(self, clip: torch.Tensor, rows: torch.Tensor, cache: dict) -> torch.Tensor:
        """The frozen LDM's codes ``(B, H, d)`` of clips ``(B, H+1, 3, S, S)`` (read at the LDM's size, unshifted),
        each clip's encoded once and kept by its ``rows`` (the LDM is frozen and in eval mode: a clip's codes
        never change, so the cache gives what encoding every batch gives)."""
        ldm = self._ldm.on(clip.device)
        keys = rows.tolist()
        todo = [i for i, r in enumerate(keys) if r not in cache]
        if todo:
            with torch.no_grad():
                idx = ldm.encode(resized(clip[todo], ldm.cfg.image_size)).cpu()  # (n, H)
            cache.update({keys[i]: ix for i, ix in zip(todo, idx)})
        return ldm.fsq.indices_to_codes(torch.stack([cache[r] for r in keys]).to(clip.device)).float()

    def _predict(self, model, batch, device, shift: int = 0, part: str = "train"):
        """The H actions of a batch of clips: x_t and x_{t+H} at the IDM's sizes (``future_size``: the real future
        frame as the tokenizer would imagine it), the LDM's codes of the clip at the LDM's size; with ``shift``,
        the two frames shifted together by up to that many pixels (training)."""
        clip = batch["frames"].to(device, non_blocking=True)  # (B, H+1, 3, S, S)
        codes = None if self._ldm is None else self.clip_codes(clip, batch["row"], self._codes[part])  # (B, H, d)
        future = clip[:, -1]
        if model.cfg.future_size:
            future = resized(future[:, None], model.cfg.future_size)[:, 0]  # (B, 3, s, s)
        if part == "train" and self._imagined is not None:
            future, codes = self.imagined_inputs(batch["row"], future, codes)
        return model.read(random_shift(model.stack(clip[:, 0], future), shift), codes)

    def loss(self, model, batch, device):
        pred = self._predict(model, batch, device, self.dcfg.shift)  # training frames shifted (``--shift``)
        return model.loss(pred.float(), batch["actions"].to(device), batch["action_mask"].to(device)), {}

    def checkpoint_extra(self, run: Path) -> dict:
        return {"image_size": self.dcfg.image_size, "shift": self.dcfg.shift}

    @torch.no_grad()
    def validate(self, model, val, batches, batch_size, device):
        err, sign, n, n_moving = 0.0, 0.0, 0.0, 0.0
        for batch in _batches(val, batches, batch_size):
            pred = self._predict(model, batch, device, part="val").float()
            target, mask = batch["actions"].to(device), batch["action_mask"].to(device)
            err += float((((pred - target) ** 2).mean(-1) * mask).sum())
            moving = (target[..., :3].abs() > 0.1).float() * mask[..., None]  # axes that really move
            sign += float(((pred[..., :3].sign() == target[..., :3].sign()).float() * moving).sum())
            n, n_moving = n + float(mask.sum()), n_moving + float(moving.sum())
        # direction accuracy: the share of moving (step, axis) pairs whose predicted sign is right
        return {"val_loss": err / max(n, 1.0), "xyz_direction_accuracy": sign / max(n_moving, 1.0)}

    def finish(self, model, val, out: Path, device):
        return _finish(self, model, val, out, device, "eval_robot_idm.json", 32)


@dataclass
class RobotBCTask(RobotIDMTask):
    """The reference learner (``models.robot_bc``): H actions from the current frame and the instruction, on the
    labelled subset's actions, or with ``all_actions`` on every demonstration's (the data's ceiling)."""

    kind: str = "robot_bc"

    def __post_init__(self):
        self._ldm = None

    def datasets(self):
        keys = ("frames", "actions", "action_mask", "instruction")
        train, val = _clips(self, self.model_config.horizon, labelled_only=not self.dcfg.all_actions,
                            all_actions=self.dcfg.all_actions)
        return Only(train, keys), Only(val, keys)

    def _predict(self, model, batch, device, shift: int = 0, part: str = "train"):
        frame = batch["frames"][:, 0].to(device, non_blocking=True)  # (B, 3, S, S): x_t only
        return model(random_shift(frame, shift), batch["instruction"].to(device, non_blocking=True))

    def loss(self, model, batch, device):
        pred = self._predict(model, batch, device, self.dcfg.shift)  # training frames shifted (``--shift``)
        return model.loss(pred.float(), batch["actions"].to(device), batch["action_mask"].to(device)), {}

    def checkpoint_extra(self, run: Path) -> dict:
        return {"image_size": self.dcfg.image_size, "all_actions": self.dcfg.all_actions, "shift": self.dcfg.shift}

    def finish(self, model, val, out: Path, device):
        return _finish(self, model, val, out, device, "eval_robot_bc.json", 32)


@dataclass
class RobotTransformerTask(TransformerTask):
    """The Llama over robot token windows, conditioned on the instruction (``dcfg.layout``: videoworld |
    video | actions; ``dcfg.context`` steps H apart). ``data`` is a robot token folder."""

    kind: str = "transformer"

    def __post_init__(self):
        from dataclasses import replace

        lay = self.dcfg.layout
        if lay not in ROBOT_LAYOUTS:
            raise BadValue(f"unknown robot layout {lay!r}; choose from {ROBOT_LAYOUTS}")
        check_loss_balance(self.dcfg.loss_balance)
        store = RobotTokens(self.data)
        if self.val_data is not None:
            val_store, train_eps, val_eps = RobotTokens(self.val_data), range(len(store)), None
        else:
            train_eps, val_eps = holdout(len(store), self.dcfg.val_fraction, self.data, "episodes")
            val_store = store
        self._store = store
        self.vocab = robot_vocab(store, lay, train_eps, self.bins, self.dcfg.vocab)
        if self.dcfg.vocab == "digits":  # every frame code, read and written by its FSQ digits
            self.model_config = replace(self.model_config, frame_levels=tokenizer_levels(store.meta))
        plan = self.dcfg.plan_head
        px = self.dcfg.image_size if self.model_config.pixel_width else 0  # the camera frames at <act>, at this size
        if px and not plan:
            raise BadValue("a transformer reading camera frames (pixel_width) regresses the plan: pass --plan-head")
        kw = {"bins": self.bins, "plan": plan, "pixels": px}
        self._train = RobotSequenceDataset(store, lay, self.vocab, self.dcfg.context, train_eps, **kw)
        self._val_ds = RobotSequenceDataset(val_store, lay, self.vocab, self.dcfg.context, val_eps, **kw)
        cond = self._train.cond_dim
        self.model_config = replace(self.model_config, vocab_size=self.vocab.size, cond_dim=cond,
                                    block_size=self._train.max_len + (self.model_config.cond_tokens if cond else 0),
                                    plan_dim=7 * self._train.H if plan else 0,
                                    act_id=self.vocab.special("<act>") if px else self.model_config.act_id,
                                    frame_ids=self.vocab.frame_range[1] if px else self.model_config.frame_ids)

    @property
    def bins(self):
        return ActionBins()

    def collate(self, items):
        return collate_robot(items, self.vocab.special("<pad>"))

    def checkpoint_extra(self, run: Path) -> dict:
        return {"vocab": self.vocab.to_dict(), "layout": self.dcfg.layout, "context": self.dcfg.context,
                "robot_tokens": self._store.meta, "action_bins": self.bins.n,
                "pixels": self._train.pixels}  # the camera frames' size at <act> (0: none)

    def loss(self, model, batch, device):
        if not self.dcfg.plan_head:
            return super().loss(model, batch, device)
        frames = self._plan_frames
        loss, logs, _ = plan_losses(model, batch, device, self.dcfg.shift, frames=frames, report_frames=frames)
        return loss, logs

    @property
    def _plan_frames(self) -> bool:
        """Whether the frame tokens' next-token loss joins the plan's (``loss_balance`` ``codes``: the plan alone,
        the frames context only)."""
        return self.dcfg.loss_balance != "codes"

    @torch.no_grad()
    def validate(self, model, val, batches, batch_size, device):
        if not self.dcfg.plan_head:
            return super().validate(model, val, batches, batch_size, device)
        tot, n, parts = 0.0, 0, {}
        for batch in DataLoader(spaced_subset(val, batches * batch_size), batch_size=batch_size, collate_fn=self.collate):
            loss, logs, k = plan_losses(model, batch, device, frames=self._plan_frames)
            tot, n = tot + float(loss) * k, n + k
            for key, v in logs.items():
                parts[key] = parts.get(key, 0.0) + v * k
        return {"val_loss": tot / max(n, 1), **{f"val_{key}": v / max(n, 1) for key, v in parts.items()}}

    def finish(self, model, val, out: Path, device):
        return _finish(self, model, val, out, device, "eval_robot_transformer.json", 32)


ROBOT_TASKS = {"robot_tokenizer": RobotTokenizerTask, "robot_ldm": RobotLDMTask, "robot_transformer": RobotTransformerTask,
               "robot_idm": RobotIDMTask, "robot_bc": RobotBCTask}
