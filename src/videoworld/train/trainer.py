"""The one training loop: every model in the project (tokenizer, LDM, transformer, IDM) trains here.

AdamW, linear warmup then cosine (or linear / constant) decay, gradient clipping, bf16 autocast where the
hardware has it (CUDA, AMX / AVX-512 BF16 CPUs; ``hardware.speed_choices``, ``bf16=`` overrides), optional
``torch.compile``, DDP (or FSDP2 for big models) when launched by ``torchrun`` with the
same command line. The data order is a pure function of (seed, step), so a run resumed from a
checkpoint sees exactly the batches it would have seen: on CPU the resumed loss curve equals the
uninterrupted one. Logs: ``train.csv``, ``eval.csv``, TensorBoard (when installed), a progress bar
and ``loss.png``.

A *task* (``videoworld.train.tasks``) supplies the model, the datasets, the loss and the evaluation.
"""

from __future__ import annotations

import contextlib
import csv
import io
import json
import math
import os
import time
from dataclasses import asdict, dataclass
from pathlib import Path

import torch
import torch.distributed as dist
from safetensors.torch import load_file
from torch.utils.data import DataLoader, Sampler
from tqdm.auto import tqdm

from ..errors import AlreadyExists, BadValue
from ..hardware import choose_bf16, machine_record
from ..io import write_figure_atomic, write_json_atomic, write_text_atomic
from ..models.checkpoint import latest_checkpoint
from .checkpoint import load_train_state, remove_partial_checkpoints, save_checkpoint


@dataclass(frozen=True)
class TrainConfig:
    steps: int = 1000
    batch_size: int = 32  # global batch (split across DDP ranks)
    lr: float = 1e-3
    min_lr_ratio: float = 0.1
    warmup: int = 50
    decay: str = "cosine"  # cosine | linear | constant
    weight_decay: float = 0.0
    betas: tuple = (0.9, 0.99)
    grad_clip: float = 1.0
    seed: int = 0
    ckpt_every: int = 500
    keep_checkpoints: int = 3
    eval_every: int = 250
    eval_batches: int = 8
    log_every: int = 10
    workers: int = -1  # DataLoader workers; -1: 0 on CPU, 4 per GPU
    compile: bool = False
    fsdp: bool = False
    bf16: bool | None = None  # bfloat16 autocast; None: where the hardware has it (``hardware.speed_choices``)


def lr_at(cfg: TrainConfig, step: int) -> float:
    """Learning rate for optimizer step ``step`` (0-based): a pure function, so resuming needs no state."""
    if cfg.warmup > 0 and step < cfg.warmup:
        return cfg.lr * (step + 1) / cfg.warmup
    if cfg.decay == "constant":
        return cfg.lr
    frac = min(1.0, (step - cfg.warmup) / max(1, cfg.steps - cfg.warmup))
    shape = 0.5 * (1 + math.cos(math.pi * frac)) if cfg.decay == "cosine" else 1 - frac
    return cfg.lr * (cfg.min_lr_ratio + (1 - cfg.min_lr_ratio) * shape)


class StepSampler(Sampler):
    """Batches of dataset indices for steps ``start..steps-1``: epoch ``e`` is a permutation seeded by
    ``(seed, e)`` and step ``s`` takes global positions ``s*B .. (s+1)*B`` of the concatenated epochs;
    DDP rank ``r`` keeps every ``world``-th index of its global batch."""

    def __init__(self, n: int, batch_size: int, seed: int, start: int, steps: int, rank: int = 0, world: int = 1):
        if n <= 0:
            raise BadValue("the training set is empty")
        self.n, self.bs, self.seed, self.start, self.steps = n, batch_size, seed, start, steps
        self.rank, self.world = rank, world
        self._perm_epoch, self._perm = -1, None

    def _epoch_perm(self, e: int) -> torch.Tensor:
        if e != self._perm_epoch:
            g = torch.Generator().manual_seed(self.seed * 1_000_003 + e)
            self._perm, self._perm_epoch = torch.randperm(self.n, generator=g), e
        return self._perm

    def batch(self, step: int) -> list[int]:
        out = []
        for pos in range(step * self.bs, (step + 1) * self.bs):
            out.append(int(self._epoch_perm(pos // self.n)[pos % self.n]))
        return out[self.rank :: self.world]

    def __iter__(self):
        for s in range(self.start, self.steps):
            yield self.batch(s)

    def __len__(self) -> int:
        return max(0, self.steps - self.start)


# ---------------------------------------------------------------------------------------------------


class CSVLog:
    """Append rows to a CSV; on resume, rows past the resumed step are dropped first."""

    def __init__(self, path: Path, resume_step: int | None):
        self.path, self.fields, self.rows = path, None, []
        if resume_step is not None and path.exists():
            with open(path, newline="") as f:
                r = csv.DictReader(f)
                self.fields = r.fieldnames
                # a torn last row (a killed run) has missing fields: dropped with the rows past the resumed step
                self.rows = [row for row in r if None not in row.values() and row.get("step", "").isdigit()
                             and int(row["step"]) <= resume_step]
            self._rewrite()
        elif path.exists():
            path.unlink()

    def _rewrite(self):
        buf = io.StringIO()
        w = csv.DictWriter(buf, fieldnames=self.fields or ["step"])
        w.writeheader()
        w.writerows(self.rows)
        write_text_atomic(self.path, buf.getvalue())

    def write(self, row: dict):
        if self.fields is None:
            self.fields = list(row)
            with open(self.path, "w", newline="") as f:
                csv.DictWriter(f, fieldnames=self.fields).writeheader()
        row = {k: row.get(k, "") for k in self.fields}
        self.rows.append(row)
        with open(self.path, "a", newline="") as f:
            csv.DictWriter(f, fieldnames=self.fields).writerow(row)


def _tensorboard(out: Path, start: int):
    try:
        from torch.utils.tensorboard import SummaryWriter
    except ImportError:
        return None
    return SummaryWriter(str(out / "tb"), purge_step=start)


def read_csv(path: str | Path) -> list[dict]:
    with open(path, newline="") as f:
        return list(csv.DictReader(f))


def plot_losses(out: Path) -> Path | None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    if not (out / "train.csv").exists():
        return None
    tr = read_csv(out / "train.csv")
    fig, ax = plt.subplots(figsize=(6, 3.5))
    ax.plot([int(r["step"]) for r in tr], [float(r["loss"]) for r in tr], label="train", lw=1)
    if (out / "eval.csv").exists():
        ev = [r for r in read_csv(out / "eval.csv") if r.get("val_loss")]
        ax.plot([int(r["step"]) for r in ev], [float(r["val_loss"]) for r in ev], "o-", label="validation")
    ax.set_xlabel("step")
    ax.set_ylabel("loss")
    ax.set_yscale("log")
    ax.legend()
    ax.grid(alpha=0.3)
    fig.tight_layout()
    return write_figure_atomic(out / "loss.png", fig, dpi=120)


# ---------------------------------------------------------------------------------------------------


@dataclass
class Dist:
    rank: int = 0
    world: int = 1
    local_rank: int = 0

    @property
    def main(self) -> bool:
        return self.rank == 0


def init_distributed(device: str | None) -> tuple[Dist, torch.device]:
    """Under ``torchrun`` (``WORLD_SIZE`` > 1) join the process group; pick the device."""
    world = int(os.environ.get("WORLD_SIZE", "1"))
    d = Dist()
    if world > 1:
        d = Dist(int(os.environ["RANK"]), world, int(os.environ.get("LOCAL_RANK", "0")))
        backend = "nccl" if torch.cuda.is_available() and device != "cpu" else "gloo"
        if not dist.is_initialized():
            dist.init_process_group(backend)
    if device is None:
        device = f"cuda:{d.local_rank}" if torch.cuda.is_available() else "cpu"
    dev = torch.device(device)
    if dev.type == "cuda":
        torch.cuda.set_device(dev)
        torch.backends.cuda.matmul.allow_tf32 = True
        torch.backends.cudnn.allow_tf32 = True
    return d, dev


def _wrap(model: torch.nn.Module, cfg: TrainConfig, d: Dist, dev: torch.device) -> torch.nn.Module:
    if d.world > 1 and cfg.fsdp:
        from torch.distributed.fsdp import fully_shard

        for m in model.modules():
            if getattr(m, "fsdp_unit", False):
                fully_shard(m)
        fully_shard(model)
        return model
    if d.world > 1:
        from torch.nn.parallel import DistributedDataParallel as DDP

        return DDP(model, device_ids=[dev.index] if dev.type == "cuda" else None)
    return model


def _state_dicts(model, opt):
    from torch.distributed.checkpoint.state_dict import StateDictOptions, get_state_dict

    return get_state_dict(model, opt, options=StateDictOptions(full_state_dict=True, cpu_offload=True))


def _load_state_dicts(model, opt, msd, osd):
    from torch.distributed.checkpoint.state_dict import StateDictOptions, set_state_dict

    set_state_dict(model, opt, model_state_dict=msd, optim_state_dict=osd,
                   options=StateDictOptions(full_state_dict=True, broadcast_from_rank0=False))


class StopTraining(Exception):
    """Raised by a callback to stop a run (tests use it to simulate a crash)."""


def _open_run(task, cfg: TrainConfig, out: Path, resume: bool, d: Dist, dev: torch.device,
              meta: dict | None) -> tuple[Path | None, dict]:
    """The run folder: refuse to overwrite a run without ``resume``; clear what a killed run was writing.
    The metadata records the machine and the speed choices made on it (``hardware.machine_record``)."""
    machine = {**machine_record(str(dev)), "bf16": choose_bf16(str(dev), cfg.bf16)}
    run_meta = {"task": task.kind, "train": asdict(cfg), "model": asdict(task.model_config), "machine": machine,
                **(meta or {})}
    last = latest_checkpoint(out)
    if last is not None and not resume:
        raise AlreadyExists(f"{out} already holds a run (latest {last.name}); pass --resume to continue it "
                            "or choose another --out")
    if d.main:
        out.mkdir(parents=True, exist_ok=True)
        remove_partial_checkpoints(out)  # what a killed run was writing: never read, now removed
        if last is None:
            write_json_atomic(out / "config.json", run_meta)
    return last, run_meta


def _optimizer(raw: torch.nn.Module, cfg: TrainConfig, dev: torch.device) -> torch.optim.Optimizer:
    """AdamW with weight decay on matrices only (not on norms and biases)."""
    decay = [p for p in raw.parameters() if p.ndim >= 2]
    no_decay = [p for p in raw.parameters() if p.ndim < 2]
    return torch.optim.AdamW([{"params": decay, "weight_decay": cfg.weight_decay},
                              {"params": no_decay, "weight_decay": 0.0}], lr=cfg.lr, betas=tuple(cfg.betas),
                             fused=dev.type == "cuda" or None)


def _resume(model, opt, last: Path, dev: torch.device, d: Dist) -> int:
    """Weights, optimizer and RNG state of checkpoint ``last``; returns its step."""
    st = load_train_state(last)
    _load_state_dicts(model, opt, load_file(str(last / "model.safetensors")), st["optimizer"])
    torch.set_rng_state(st["rng_cpu"])
    if dev.type == "cuda" and "rng_cuda" in st:
        torch.cuda.set_rng_state(st["rng_cuda"], dev)
    if d.main:
        print(f"[train] resumed from {last} at step {int(st['step'])}")
    return int(st["step"])


def _loader(task, train_ds, cfg: TrainConfig, d: Dist, dev: torch.device, start: int) -> DataLoader:
    """Batches for steps ``start .. cfg.steps``, this rank's share of each (a resumed run continues the order)."""
    if cfg.batch_size % d.world:
        raise BadValue(f"batch size {cfg.batch_size} does not split over {d.world} ranks")
    workers = cfg.workers if cfg.workers >= 0 else (0 if dev.type == "cpu" else 4)
    sampler = StepSampler(len(train_ds), cfg.batch_size, cfg.seed, start, cfg.steps, d.rank, d.world)
    return DataLoader(train_ds, batch_sampler=sampler, num_workers=workers, collate_fn=task.collate,
                      pin_memory=dev.type == "cuda", persistent_workers=False)


class _Logs:
    """train.csv, eval.csv and TensorBoard, written by rank 0 only."""

    def __init__(self, out: Path, start: int, resumed: bool, main: bool):
        self.main = main
        self.train = CSVLog(out / "train.csv", start if resumed else None) if main else None
        self.eval = CSVLog(out / "eval.csv", start if resumed else None) if main else None
        self.tb = _tensorboard(out, start) if main else None

    def write(self, kind: str, step: int, row: dict) -> None:
        if not self.main:
            return
        (self.train if kind == "train" else self.eval).write({"step": step, **row})
        if self.tb is not None:
            for k, v in row.items():
                self.tb.add_scalar(f"{kind}/{k}", v, step)

    def close(self) -> None:
        if self.tb is not None:
            self.tb.close()


def _global_loss(loss: torch.Tensor, d: Dist) -> float:
    """The loss of the global batch (the mean over ranks), not this rank's share."""
    if d.world == 1:
        return loss.item()
    total = loss.detach().clone()
    dist.all_reduce(total)
    return total.item() / d.world


def _shown(summary: dict) -> str:
    return ", ".join(f"{k} {v:.4g}" if isinstance(v, float) else f"{k} {v}" for k, v in summary.items()
                     if not isinstance(v, (dict, list)))


@dataclass
class _Run:
    """One training run's parts, so that each step of ``fit`` is a named method."""

    task: object
    cfg: TrainConfig
    out: Path
    d: Dist
    dev: torch.device
    raw: torch.nn.Module  # the model itself (``model`` may wrap it for DDP/FSDP)
    model: torch.nn.Module
    opt: torch.optim.Optimizer
    val_ds: object
    run_meta: dict
    logs: _Logs

    def __post_init__(self):
        self.bf16 = choose_bf16(str(self.dev), self.cfg.bf16)
        self.amp = torch.autocast(self.dev.type, dtype=torch.bfloat16) if self.bf16 else contextlib.nullcontext()
        self.fwd = torch.compile(self.model) if self.cfg.compile else self.model

    def evaluate(self, step: int) -> dict:
        if self.val_ds is None or len(self.val_ds) == 0:
            return {}
        self.raw.eval()
        with torch.no_grad(), self.amp:
            res = self.task.validate(self.raw, self.val_ds, self.cfg.eval_batches, self.cfg.batch_size, self.dev)
        self.raw.train()
        self.logs.write("val", step, res)
        return res

    def checkpoint(self, step: int) -> None:
        msd, osd = _state_dicts(self.model, self.opt)  # every rank takes part (FSDP gathers the shards)
        if not self.d.main:
            return
        state = {"step": step, "optimizer": osd, "rng_cpu": torch.get_rng_state()}
        if self.dev.type == "cuda":
            state["rng_cuda"] = torch.cuda.get_rng_state(self.dev)
        save_checkpoint(self.out, step, self.task.kind, self.task.model_config, msd, state, self.run_meta,
                        self.cfg.keep_checkpoints, extra=self.task.checkpoint_extra(self.out))

    def step(self, batch, step: int) -> tuple[float, float, dict]:
        """One optimizer step at learning rate ``lr_at(step)``: (global loss, gradient norm, task logs)."""
        for g in self.opt.param_groups:
            g["lr"] = lr_at(self.cfg, step)
        with self.amp:
            loss, extra = self.task.loss(self.fwd, batch, self.dev)
        self.opt.zero_grad(set_to_none=True)
        loss.backward()
        clip = self.cfg.grad_clip if self.cfg.grad_clip > 0 else float("inf")
        gnorm = torch.nn.utils.clip_grad_norm_(self.model.parameters(), clip)
        self.opt.step()
        return _global_loss(loss, self.d), float(gnorm), extra

    def train(self, loader, start: int, callback, progress: bool) -> int:
        """Steps ``start .. cfg.steps``: log, validate and checkpoint on their schedules; returns the last step."""
        cfg, main = self.cfg, self.d.main
        bar = tqdm(total=cfg.steps, initial=start, desc=f"train {self.task.kind}", disable=not (main and progress),
                   dynamic_ncols=True, mininterval=1.0)
        self.model.train()
        t_last, n_last, ema, step = time.time(), 0, None, start
        for batch in loader:
            lv, gnorm, extra = self.step(batch, step)
            step += 1
            ema = lv if ema is None else 0.9 * ema + 0.1 * lv
            n_last += cfg.batch_size
            if main:
                bar.update(1)
                bar.set_postfix(loss=f"{ema:.4g}", lr=f"{self.opt.param_groups[0]['lr']:.2e}", refresh=False)
            if main and (step % cfg.log_every == 0 or step == cfg.steps):
                now = time.time()
                self.logs.write("train", step, {"loss": lv, "lr": self.opt.param_groups[0]["lr"], "grad_norm": gnorm,
                                                "samples_per_s": n_last / max(now - t_last, 1e-9), **extra})
                t_last, n_last = now, 0
            if cfg.eval_every and step % cfg.eval_every == 0 and step != cfg.steps:
                self.evaluate(step)
            if step % cfg.ckpt_every == 0 or step == cfg.steps:
                self.checkpoint(step)
            if callback is not None and main:
                callback(step, lv)
        bar.close()
        return step

    def finish(self, step: int, nparams: int) -> dict:
        """Final validation, the task's end-of-training measures, summary.json and the loss plot."""
        summary = {"task": self.task.kind, "steps": step, "parameters": nparams, **self.evaluate(step)}
        if self.d.main:
            self.raw.eval()
            with torch.no_grad(), self.amp:
                summary.update(self.task.finish(self.raw, self.val_ds, self.out, self.dev))
            write_json_atomic(self.out / "summary.json", summary)
            plot_losses(self.out)
            self.logs.close()
            print(f"[train] done: {_shown(summary)}; run folder {self.out}")
        return summary


def fit(task, cfg: TrainConfig, out: str | Path, resume: bool = False, device: str | None = None,
        meta: dict | None = None, callback=None, progress: bool = True) -> dict:
    """Train ``task`` under ``cfg`` into the run folder ``out``; returns the summary dict.

    ``callback(step, loss)`` runs after every optimizer step (rank 0) and may raise ``StopTraining``.
    """
    out = Path(out)
    d, dev = init_distributed(device)
    last, run_meta = _open_run(task, cfg, out, resume, d, dev, meta)
    torch.manual_seed(cfg.seed)
    raw = task.build_model().to(dev)
    train_ds, val_ds = task.datasets()
    nparams = sum(p.numel() for p in raw.parameters())
    model = _wrap(raw, cfg, d, dev)
    opt = _optimizer(raw, cfg, dev)  # after the wrap: FSDP replaces the parameters by their shards
    start = _resume(model, opt, last, dev, d) if last is not None else 0
    loader = _loader(task, train_ds, cfg, d, dev, start)
    run = _Run(task, cfg, out, d, dev, raw, model, opt, val_ds, run_meta, _Logs(out, start, last is not None, d.main))
    if d.main:
        print(f"[train] {task.kind}: {nparams / 1e6:.2f}M parameters, {len(train_ds)} training items, "
              f"{len(val_ds) if val_ds is not None else 0} validation; steps {start}->{cfg.steps}, "
              f"batch {cfg.batch_size}, device {dev}, world {d.world}, "
              f"{'bfloat16 autocast' if run.bf16 else 'float32'} ({run_meta['machine']['cpu_kind']})")
    step = run.train(loader, start, callback, progress)
    if step == start and last is not None:  # resumed a finished run: nothing to do
        if d.main:
            print(f"[train] {out} is already complete at step {start}")
        prev = out / "summary.json"
        return json.loads(prev.read_text()) if prev.exists() else {"task": task.kind, "steps": step}
    summary = run.finish(step, nparams)
    if d.world > 1:
        dist.barrier()
    return summary
