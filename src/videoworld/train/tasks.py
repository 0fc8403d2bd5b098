"""What the one trainer trains: each task names its model, data, loss and evaluation.

A task has ``kind``, ``model_config``, ``build_model()``, ``datasets() -> (train, val)``,
``loss(model, batch, device) -> (loss, logs)``, ``validate(model, val, batches, batch_size, device)``
(periodic, cheap) and ``finish(model, val, out, device)`` (once, at the end: full metrics, figures).
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace
from pathlib import Path

import numpy as np
import torch
from torch.utils.data import ConcatDataset, Dataset

from ..agent.generator import Generator
from ..data.clips import GoClipDataset, frames_to_tensor, ldm_clip_frames
from ..data.positions import PositionDataset
from ..data.sequences import SequenceDataset, Vocab, cells_vocab, collate_sequences, state_symmetry, state_vocab
from ..data.store import GameStore
from ..data.tokens import TokenStore
from ..errors import BadValue
from ..eval.figures import ldm_reconstruction_figure
from ..eval.frames import evaluate_ldm, evaluate_tokenizer, spaced_subset
from ..eval.generation import next_step_stats, spaced_positions
from ..go.render import render_boards
from ..io import write_json_atomic
from ..models.checkpoint import load_model, model_kinds, relative_dependency, with_dependencies
from ..models.code_pointer import code_slot_table
from ..models.policy import apply_symmetry, board_planes


@dataclass(frozen=True)
class DataConfig:
    image_size: int = 32
    horizon: int = 5
    val_fraction: float = 0.1  # held-out games when no separate validation set is given
    synthetic: int = 0  # tokenizer: extra random-board frames (a tokenizer must read any board)
    layout: str = "videoworld"  # transformer: videoworld | video | state | codes-only
    context: int = 6  # transformer: steps per window (Go: 6)
    vocab: str = "compact"  # transformer: compact (codes seen in training) | digits (frame codes by FSQ digit) | full
    # | cells (a token per frame slot and code: a tokenizer with a token on every intersection)
    labelled: int = 10**9  # idm: games with move labels (the paper's small labelled subset)
    target: str = "played"  # played | oracle: the next frame is the oracle's best move (gobench annotate)
    dedup: bool = False  # transformer: one window per (board, side, target move)
    context_codes: str = "play"  # transformer: play (what a player computes) | future (leaky ablation)
    loss_balance: str = "tokens"  # transformer: tokens (every loss token alike) | parts (codes and frame alike)
    # | codes (the codes alone: the frames are context; a plan head's plan alone)
    symmetries: bool = False  # transformer, state layout: one random board symmetry per batch
    relative: bool = False  # transformer: boards as the side to move sees them (state: empty / own / other; video
    # layouts: a window drawn with its first side to move as black, from the tokens' colour-swapped twin)
    all_actions: bool = False  # robot_bc: every demonstration's actions (the data's ceiling), not the labelled subset
    plan_head: bool = False  # robot_transformer, actions layout: each step's H x 7 actions regressed at its <act>
    shift: int = 0  # robot_bc: each training frame shifted by up to this many pixels (replicated edges; DrQ's augmentation)
    imagined: str | None = None  # robot_idm: imagined clips (`robot imagine`): x_{t+H} and codes as a transformer
    # imagines them, on the file's episodes (then the labelled subset), instead of the true clip's
    imagined_rate: float = 1.0  # robot_idm with imagined: the share of training items read from the imagined clips


def holdout(n: int, val_fraction: float, where, items: str = "games") -> tuple[range, range]:
    """Hold out the last of ``n`` items (at least one) as the validation split; ``where`` names the data."""
    if n < 2:
        raise BadValue(f"{where}: need at least 2 {items} to hold some out, found {n}")
    k = max(1, int(round(n * val_fraction)))
    return range(0, n - k), range(n - k, n)


def split_games(store: GameStore, val_fraction: float) -> tuple[range, range]:
    """Hold out the last games (at least one) as the validation split."""
    return holdout(len(store), val_fraction, store.folder)


class RandomBoards(Dataset):
    """Frames of random boards: item ``i`` is seeded by ``i`` (stone density uniform in [0, max_density])."""

    def __init__(self, n: int, size: int, board: int = 9, seed: int = 12345, max_density: float = 0.8):
        self.n, self.size, self.board, self.seed, self.max_density = n, size, board, seed, max_density

    def __len__(self) -> int:
        return self.n

    def __getitem__(self, i: int) -> dict:
        rng = np.random.default_rng((self.seed, i))
        density = rng.uniform(0, self.max_density)
        stones = rng.random((self.board, self.board)) < density
        colour = rng.integers(1, 3, (self.board, self.board))
        b = np.where(stones, colour, 0).astype(np.int8)[None]  # (1, N, N)
        return {"boards": torch.from_numpy(b.astype(np.int64)), "frames": frames_to_tensor(render_boards(b, self.size))}


def _clip_sets(data, val_data, dcfg: DataConfig, horizon: int, perspective: str = "played"):
    store = GameStore(data)
    kw = {"horizon": horizon, "size": dcfg.image_size, "target": dcfg.target, "perspective": perspective}
    if val_data is not None:
        train = GoClipDataset(store, **kw)
        val = GoClipDataset(GameStore(val_data), **kw)
    else:
        tr, va = split_games(store, dcfg.val_fraction)
        train = GoClipDataset(store, games=tr, **kw)
        val = GoClipDataset(store, games=va, **kw)
    return train, val


FRAME_KEYS = ("boards", "frames")  # what the frame tokenizer and the LDM read of a clip


class Only(Dataset):
    """Items of ``ds`` reduced to ``keys`` (what a model reads), e.g. so clips batch with RandomBoards."""

    def __init__(self, ds, keys: tuple[str, ...]):
        self.ds, self.keys = ds, keys

    def __len__(self):
        return len(self.ds)

    def __getitem__(self, i):
        it = self.ds[i]
        return {k: it[k] for k in self.keys}


@dataclass
class Task:
    """Fields every task shares; ``build_model`` makes the model kind's module from ``model_config``."""

    model_config: object
    data: str
    val_data: str | None = None
    dcfg: DataConfig = field(default_factory=DataConfig)
    kind: str = ""

    collate = None  # the DataLoader's collate_fn for this task's items (None: torch's default)

    def build_model(self):
        return model_kinds()[self.kind][1](self.model_config)

    def checkpoint_extra(self, run: Path) -> dict:
        """Metadata saved beside the weights of every checkpoint (what loading the model needs)."""
        return {}


@dataclass
class TokenizerTask(Task):
    kind: str = "tokenizer"

    def datasets(self):
        train, val = _clip_sets(self.data, self.val_data, self.dcfg, horizon=0)
        train = Only(train, FRAME_KEYS)
        if self.dcfg.synthetic:
            train = ConcatDataset([train, RandomBoards(self.dcfg.synthetic, self.dcfg.image_size)])
        return train, val

    def loss(self, model, batch, device):
        x = batch["frames"][:, 0].to(device, non_blocking=True)  # (B, 3, S, S)
        _, _, loss = model(x)
        return loss, {}

    def validate(self, model, val, batches, batch_size, device):
        r = evaluate_tokenizer(model, val, batch_size, device, limit=batches * batch_size)
        return {"val_loss": r["mse"], "board_recovery": r["board_recovery"], "code_usage": r["code_usage"]}

    def finish(self, model, val, out: Path, device):
        r = evaluate_tokenizer(model, val, 64, device, limit=4096)
        write_json_atomic(Path(out) / "eval_tokenizer.json", r)
        return {k: r[k] for k in ("board_recovery", "code_usage", "mse")}


@dataclass
class LDMTask(Task):
    kind: str = "ldm"

    def datasets(self):
        train, val = _clip_sets(self.data, self.val_data, self.dcfg, horizon=self.model_config.horizon,
                                perspective=self.model_config.perspective)
        return Only(train, FRAME_KEYS), val

    def loss(self, model, batch, device):
        _, _, loss = model(batch["frames"].to(device, non_blocking=True))  # clip (B, H+1, 3, S, S)
        return loss, {}

    def validate(self, model, val, batches, batch_size, device):
        r = evaluate_ldm(model, val, batch_size, device, limit=batches * batch_size)
        return {"val_loss": r["mse"], "board_recovery": r["board_recovery"], "move_from_code": r["move_from_code"],
                "move_black": r["move_from_code_by_colour"]["black"], "move_white": r["move_from_code_by_colour"]["white"],
                "recovery_h1": r["board_recovery_by_step"][0], "code_usage": r["code_usage"], "perplexity": r["perplexity"]}

    def finish(self, model, val, out: Path, device):
        r = evaluate_ldm(model, val, 16, device, limit=1024)
        write_json_atomic(Path(out) / "code_usage.json", r)
        ldm_reconstruction_figure(model, val, Path(out) / "ldm_samples.png", device)
        return {k: r[k] for k in ("board_recovery", "board_recovery_by_step", "move_from_code", "move_from_code_by_colour",
                                  "code_usage", "perplexity",
                                  "mse")}


LOSS_BALANCES = ("tokens", "parts", "codes")


def check_loss_balance(balance: str) -> None:
    if balance not in LOSS_BALANCES:
        raise BadValue(f"loss_balance must be one of {LOSS_BALANCES}, got {balance!r}")


def _sequence_losses(model, batch, device, balance: str = "tokens"):
    """Next-token loss over the loss positions: every token alike (``tokens``), the step's codes and its
    frame weighing the same (``parts``: the mean of each part's mean; the state layout's one move token
    would otherwise be 1 of ~84 loss tokens, 81 of them the next board), or the codes alone (``codes``: the
    decision carries the whole loss, the frames are context only)."""
    check_loss_balance(balance)
    toks, tgt, kind = (batch[k].to(device, non_blocking=True) for k in ("tokens", "targets", "kind"))
    if balance == "codes":
        tgt = tgt.masked_fill(kind != 1, -100)  # the head runs on the code blocks only
    # tokens after the last target cannot change a loss (causal; a frame read whole ends before them): not run
    # (the codes balance's trailing frame, a third of a state window)
    used = (tgt != -100).any(0)  # (T,) positions with a target in some row
    end = int(used.nonzero().max()) + 1 if bool(used.any()) else tgt.shape[1]
    toks, tgt, kind = toks[:, :end], tgt[:, :end], kind[:, :end]
    cond = batch["cond"].to(device, non_blocking=True) if "cond" in batch else None  # robots: the instruction
    ce = model(toks, cond=cond, targets=tgt) if cond is not None else model(toks, targets=tgt)  # (B*T,)
    on = tgt.flatten() != -100
    loss = ce.sum() / on.sum().clamp(min=1)
    logs, parts = {}, []
    for name, k in (("code_loss", 1), ("frame_loss", 2)):
        sel = on & (kind.flatten() == k)
        if sel.any():
            parts.append(ce[sel].mean())
            logs[name] = float(parts[-1].detach())
    if balance == "parts" and parts:
        loss = sum(parts) / len(parts)
    return loss, logs, int(on.sum())


def tokenizer_levels(meta: dict) -> tuple:
    """The FSQ levels of the frame tokenizer that made a token folder."""
    if not meta.get("tokenizer"):
        raise BadValue("vocab digits needs the tokens' frame tokenizer (recorded by videoworld tokenize)")
    levels = tuple(load_model(meta["tokenizer"], kind="tokenizer")[0].cfg.levels)
    if int(np.prod(levels)) != int(meta["frame_codebook"]):
        raise BadValue(f"tokenizer levels {levels} do not make the tokens' {meta['frame_codebook']} codes")
    return levels


@dataclass
class TransformerTask(Task):
    """The Llama over token sequences; ``data`` is a token folder (``videoworld tokenize``)."""

    kind: str = "transformer"

    def __post_init__(self):
        store = TokenStore(self.data)
        if self.val_data is not None:
            self._train_games, self._val = range(len(store)), TokenStore(self.val_data)
            val_games = None
        else:
            self._train_games, val_games = split_games(store, self.dcfg.val_fraction)
            self._val = store
        self._store = store
        lay = self.dcfg.layout
        points = store.parts[0]["boards"].shape[1]
        if self.dcfg.symmetries and lay != "state":
            raise BadValue(f"symmetries transform board cells: they need the state layout (layout {lay})")
        self.vocab = self._vocabulary(store, points)
        self._check_board_options(points)
        if self.dcfg.relative and lay != "state":  # frames drawn from the side to move (the tokens' swapped twin)
            self.vocab = replace(self.vocab, relative=True)
        kw = {"target": self.dcfg.target, "dedup": self.dcfg.dedup, "context_codes": self.dcfg.context_codes}
        self._train = SequenceDataset(store, lay, self.vocab, self.dcfg.context, self._train_games, **kw)
        self._val_ds = SequenceDataset(self._val, lay, self.vocab, self.dcfg.context, val_games, **kw)
        self.model_config = replace(self.model_config, vocab_size=self.vocab.size, block_size=self._train.max_len)
        if self.model_config.whole_frames:  # a frame token seeing its frame whole must never be a target
            if self.dcfg.loss_balance != "codes" and lay != "codes-only":
                raise BadValue("whole_frames reads frames as context only: train with loss_balance codes "
                               f"(or the codes-only layout), not {self.dcfg.loss_balance!r} on {lay}")
            self.model_config = replace(self.model_config, frame_ids=self.vocab.frame_range[1])
        if self.model_config.code_pointer:
            self._set_code_pointer(store)
        if self.model_config.slot_loss:  # each target scored among its slot's ids, as the sampler draws it
            self.model_config = replace(self.model_config, slot_starts=self.vocab.slot_starts())

    def _set_code_pointer(self, store: TokenStore) -> None:
        """The first code read at the frame (``models.code_pointer``): the vocabulary's ids, and the slot table
        counted from the training games' frames and codes (the windows' twin too when drawn from both sides)."""
        slots, lay = self.model_config.code_pointer, self.dcfg.layout
        if lay not in ("videoworld", "codes-only") or slots != store.meta["grid_tokens"]:
            raise BadValue(f"code_pointer {slots} reads the latent codes after frames of {slots} tokens: the "
                           f"videoworld or codes-only layout on such tokens (layout {lay}, "
                           f"{store.meta['grid_tokens']} tokens a frame)")
        games = getattr(self, "_vocab_games", None)  # the training games (and their twin) the vocabulary read
        if games is None:  # vocab full: none read yet
            stores = [store, store.swapped()] if self.vocab.draws_sides else [store]
            games = [s.game(g) for s in stores for g in self._train_games]
        self._code_table = code_slot_table(games, self.vocab, slots, self.model_config.code_min_rate)
        self.model_config = replace(self.model_config, code_ids=self.vocab.code_range, act_id=self.vocab.special("<act>"),
                                    frame_ids=self.vocab.frame_range[1])

    def build_model(self):
        model = super().build_model()
        if self.model_config.code_pointer:
            model.code_pointer.table.copy_(torch.from_numpy(self._code_table))
        return model

    def _vocabulary(self, store: TokenStore, points: int) -> Vocab:
        """The layout's vocabulary: the state layout's cells and moves, or the frame and LDM codes of the tokens
        (``full``, ``compact``: those seen in training, ``digits``: frames by FSQ digit, ``cells``: a token per
        frame slot and code, for a tokenizer with a token on every intersection)."""
        lay, kind = self.dcfg.layout, self.dcfg.vocab
        if lay == "state":
            return state_vocab(points, self.dcfg.relative)
        meta = store.meta
        if kind == "full":
            return Vocab.build(meta["frame_codebook"], meta["code_codebook"])
        if kind not in ("compact", "digits", "cells"):
            raise BadValue(f"unknown vocab {kind!r} (compact, digits, cells or full)")
        games = [store.game(g) for g in self._train_games]
        if self.dcfg.relative:  # the windows drawn from white's side read the swapped twin's codes
            if kind == "cells":
                raise BadValue("vocab cells reads frames as played: it does not combine with --relative")
            twin = store.swapped()
            games += [twin.game(g) for g in self._train_games]
        self._vocab_games = games
        pre = ("", "oracle_") if self.dcfg.target == "oracle" else ("",)
        codes = np.concatenate([g[p + "codes"].ravel() for g in games for p in pre]
                               + [g["context_codes"][g["context_codes"] >= 0] for g in games])
        if kind == "cells":
            return cells_vocab(meta, points, codes)
        digits = kind == "digits"  # every frame code, read and written by its FSQ digits
        if digits:
            self.model_config = replace(self.model_config, frame_levels=tokenizer_levels(meta))
        frames = None if digits else np.concatenate([g[p + "frame_tokens"].ravel() for g in games for p in pre])
        return Vocab.build(meta["frame_codebook"], meta["code_codebook"], frames, codes)

    def _check_board_options(self, points: int) -> None:
        """The options that name board points need cell tokens on a board of ``points``: the state layout's, or a
        ``cells`` frame vocabulary (whose next tokens are latent codes, not moves: no point head there)."""
        lay, cells = self.dcfg.layout, bool(self.vocab.cell_values)
        for name in ("board_bias", "point_head", "cell_embed"):
            n = getattr(self.model_config, name)
            if n and (not cells or n ** 2 != points or (name == "point_head" and lay != "state")):
                raise BadValue(f"{name} {n} needs the cell tokens of a {n}x{n} board: the state layout"
                               f"{'' if name == 'point_head' else ' or --vocab cells'} (layout {lay}, {points} points)")
        if cells and lay != "state":  # the tokens after a frame's cells are latent codes, not moves
            self.model_config = replace(self.model_config, board_moves=False, cell_values=self.vocab.cell_values)

    def datasets(self):
        return self._train, self._val_ds

    def collate(self, items):
        return collate_sequences(items, self.vocab.special("<pad>"))

    def checkpoint_extra(self, run: Path) -> dict:
        """What play needs beside the weights; the tokenizer and LDM recorded relative to the run folder."""
        tokens = with_dependencies(self._store.meta, lambda path: relative_dependency(path, run))
        return {"vocab": self.vocab.to_dict(), "layout": self.dcfg.layout, "context": self.dcfg.context,
                "tokens": tokens}

    def loss(self, model, batch, device):
        if self.dcfg.symmetries:  # drawn from torch's generator, so a resumed run draws the same ones
            batch = state_symmetry(self.vocab, batch, int(torch.randint(8, ())))
        loss, logs, _ = _sequence_losses(model, batch, device, self.dcfg.loss_balance)
        return loss, logs

    def validate(self, model, val, batches, batch_size, device):
        sub = spaced_subset(val, batches * batch_size)
        tot, n, parts = 0.0, 0, {}
        for i in range(0, len(sub), batch_size):
            batch = self.collate([sub[j] for j in range(i, min(i + batch_size, len(sub)))])
            loss, logs, k = _sequence_losses(model, batch, device, self.dcfg.loss_balance)
            tot, n = tot + float(loss) * k, n + k
            for key, v in logs.items():
                parts.setdefault(key, []).append(v)
        return {"val_loss": tot / max(n, 1), **{f"val_{k}": float(np.mean(v)) for k, v in parts.items()}}

    def unknown_frame_tokens(self) -> float | None:
        """Share of the validation games' frame tokens outside the vocabulary (blind inputs, never targets)."""
        if self.dcfg.layout == "state":
            return None
        games = sorted(set(self._val_ds.index[:, 0].tolist()))
        vals = np.concatenate([self._val.game(g)["frame_tokens"].ravel() for g in games]) if games else np.zeros(0)
        unk = self.vocab.frame_range[1] - 1
        return float((self.vocab.frames_to_tokens(vals) == unk).mean()) if len(vals) else None

    def finish(self, model, val, out: Path, device):
        r = self.validate(model, val, 10**9, 64, device)
        r["val_unknown_frame_tokens"] = self.unknown_frame_tokens()
        if self.dcfg.layout == "state" or self._store.meta.get("tokenizer"):
            gen = Generator(model, self.vocab, self.dcfg.layout, self.dcfg.context, self._store.meta, device)
            games = self._val_ds.index[:, 0]
            r.update(next_step_stats(gen, self._val, spaced_positions(self._val, sorted(set(games.tolist())), 64)))
        write_json_atomic(Path(out) / "eval_transformer.json", r)
        return r


class FrozenLDM:
    """A trained LDM whose codes another model reads: eval mode, no gradients, moved to the batch's device once."""

    def __init__(self, path: str, horizon: int):
        self.model = load_model(path, kind="ldm")[0]
        for p in self.model.parameters():
            p.requires_grad_(False)
        if self.model.cfg.horizon != horizon:
            raise BadValue(f"IDM horizon {horizon} != LDM horizon {self.model.cfg.horizon} ({path})")
        self.device = "cpu"

    def on(self, device):
        if self.device != device:
            self.model.to(device)
            self.device = device
        return self.model

    @torch.no_grad()
    def go_codes(self, batch: dict, device) -> torch.Tensor:
        """Codes ``(B, H)`` of a batch of Go clips (``GoClipDataset`` items drawn as played), each clip drawn as this
        LDM draws its own (its frame size, its ``perspective``) from the clip's boards and first mover."""
        ldm = self.on(device)
        clip = batch["frames"]
        if ldm.cfg.perspective != "played" or clip.shape[-1] != ldm.cfg.image_size:
            b = batch["boards"].numpy()  # (B, H+1, N, N)
            steps = np.arange(b.shape[0] * b.shape[1]).reshape(b.shape[:2])
            frames, steps = ldm_clip_frames(b.reshape(-1, *b.shape[2:]), steps, batch["colour"].numpy(),
                                            ldm.cfg.perspective, ldm.cfg.image_size, device)
            clip = frames[steps]
        return ldm.encode(clip.to(device, non_blocking=True))


def frozen_ldm(path: str | None, horizon: int, reads_codes: bool, missing: str) -> FrozenLDM | None:
    """The frozen LDM an IDM reads codes from (None when it reads none); ``missing`` is the error without one."""
    if not reads_codes:
        return None
    if path is None:
        raise BadValue(missing)
    return FrozenLDM(path, horizon)


@dataclass
class IDMTask(Task):
    """Moves from (frame, next frame, LDM codes) on the first ``dcfg.labelled`` games of ``data``."""

    kind: str = "idm"
    ldm: str | None = None

    def __post_init__(self):
        self._ldm = frozen_ldm(self.ldm, self.model_config.horizon, bool(self.model_config.horizon),
                               "the IDM reads latent codes: pass --ldm (or use a config with horizon 0)")

    def datasets(self):
        store = GameStore(self.data)
        h = max(1, self.model_config.horizon)
        if self.val_data is not None:
            tr, val = range(min(len(store), self.dcfg.labelled)), None
            vds = GoClipDataset(GameStore(self.val_data), horizon=h, size=self.dcfg.image_size)
        else:
            tr, val = split_games(store, self.dcfg.val_fraction)
            tr = range(0, min(len(tr), self.dcfg.labelled))
            vds = GoClipDataset(store, horizon=h, size=self.dcfg.image_size, games=val)
        return GoClipDataset(store, horizon=h, size=self.dcfg.image_size, games=tr), vds

    def _logits(self, model, batch, device):
        clip = batch["frames"].to(device, non_blocking=True)  # (B, H+1, 3, S, S)
        codes = None
        if self._ldm is not None:
            codes = self._ldm.go_codes(batch, device)
        return model(clip[:, 0], clip[:, 1], codes), batch["moves"][:, 0].to(device)

    def loss(self, model, batch, device):
        import torch.nn.functional as F

        logits, target = self._logits(model, batch, device)
        return F.cross_entropy(logits.float(), target, ignore_index=-1), {}

    def validate(self, model, val, batches, batch_size, device):
        import torch.nn.functional as F
        from torch.utils.data import DataLoader

        ok = n = 0
        tot = 0.0
        for batch in DataLoader(spaced_subset(val, batches * batch_size), batch_size=batch_size):
            logits, target = self._logits(model, batch, device)
            keep = target >= 0
            tot += float(F.cross_entropy(logits.float()[keep], target[keep], reduction="sum"))
            ok += int((logits.argmax(-1)[keep] == target[keep]).sum())
            n += int(keep.sum())
        return {"val_loss": tot / max(n, 1), "move_accuracy": ok / max(n, 1)}

    def finish(self, model, val, out: Path, device):
        r = self.validate(model, val, 10**9, 64, device)
        write_json_atomic(Path(out) / "eval_idm.json", r)
        return r


@dataclass
class PolicyTask(Task):
    """The reference learner: the move played from the true board (``models.policy``), on every position
    of ``data``'s games, one random board symmetry per batch (drawn from torch's generator, so a resumed
    run draws the same ones)."""

    kind: str = "policy"

    def datasets(self):
        store = GameStore(self.data)
        if self.val_data is not None:
            return PositionDataset(store), PositionDataset(GameStore(self.val_data))
        tr, va = split_games(store, self.dcfg.val_fraction)
        return PositionDataset(store, tr), PositionDataset(store, va)

    def loss(self, model, batch, device):
        import torch.nn.functional as F

        k = int(torch.randint(8, ()))
        boards, moves = apply_symmetry(batch["boards"], batch["moves"], k)
        logits = model(board_planes(boards.to(device), batch["to_play"].to(device)))  # (B, N*N+1)
        moves = moves.to(device)
        return F.cross_entropy(logits.float(), moves), {"move_accuracy": float((logits.argmax(-1) == moves).float().mean())}

    def validate(self, model, val, batches, batch_size, device):
        import torch.nn.functional as F

        sub = spaced_subset(val, batches * batch_size)
        tot, ok, n = 0.0, 0, 0
        for i in range(0, len(sub), 256):
            items = [sub[j] for j in range(i, min(i + 256, len(sub)))]
            boards = torch.stack([it["boards"] for it in items]).to(device)
            to_play = torch.stack([it["to_play"] for it in items]).to(device)
            moves = torch.stack([it["moves"] for it in items]).to(device)
            logits = model(board_planes(boards, to_play)).float()
            tot += float(F.cross_entropy(logits, moves, reduction="sum"))
            ok += int((logits.argmax(-1) == moves).sum())
            n += len(items)
        return {"val_loss": tot / max(n, 1), "val_move_accuracy": ok / max(n, 1)}

    def finish(self, model, val, out: Path, device):
        r = self.validate(model, val, 10**9, 256, device)
        write_json_atomic(Path(out) / "eval_policy.json", r)
        return r


TASKS = {"tokenizer": TokenizerTask, "ldm": LDMTask, "transformer": TransformerTask, "idm": IDMTask,
         "policy": PolicyTask}
