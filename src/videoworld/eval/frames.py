"""Go-specific quality of the frame models: does a decoded frame show the right board?

``board_recovery``: share of frames whose whole board (every intersection: empty, black, white), read
back from the decoded pixels, equals the true board. ``code_usage``: share of the codebook that occurs;
``perplexity``: exp of the code entropy (how many codes are used, weighted by use).
"""

from __future__ import annotations

import math

import numpy as np
import torch
from torch.utils.data import DataLoader, Subset

from ..data.clips import tensor_to_frames
from ..go.render import intersection_colours


def spaced_subset(ds, n: int | None):
    """``n`` evenly spaced items of ``ds`` (all of them when ``n`` is None or too large)."""
    if n is None or n >= len(ds):
        return ds
    return Subset(ds, np.linspace(0, len(ds) - 1, n).round().astype(int).tolist())


def boards_from_frames(x: torch.Tensor, n: int = 9) -> np.ndarray:
    """Frames ``(..., 3, S, S)`` in [-1, 1] -> boards ``(..., n, n)`` read at the intersections."""
    lead = x.shape[:-3]
    b = intersection_colours(tensor_to_frames(x.reshape(-1, *x.shape[-3:])), n)
    return b.reshape(*lead, n, n)


def usage_stats(indices: np.ndarray, codebook_size: int) -> dict:
    """Code usage of integer codes (any shape)."""
    idx = np.asarray(indices).ravel()
    counts = np.bincount(idx, minlength=codebook_size)
    p = counts[counts > 0] / max(1, idx.size)
    return {"code_usage": float((counts > 0).sum() / codebook_size), "codes_used": int((counts > 0).sum()),
            "perplexity": float(math.exp(-(p * np.log(p)).sum())) if idx.size else 0.0}


def _loader(ds, batch_size: int):
    return DataLoader(ds, batch_size=batch_size, shuffle=False, num_workers=0)


@torch.no_grad()
def evaluate_tokenizer(model, ds, batch_size: int = 64, device="cpu", limit: int | None = None) -> dict:
    """Reconstruction MSE, board recovery and code usage of a frame tokenizer over clip items' frame 0."""
    model.eval()
    ok, n, se, toks = 0, 0, 0.0, []
    for batch in _loader(spaced_subset(ds, limit), batch_size):
        x = batch["frames"][:, 0].to(device)  # (B, 3, S, S)
        recon, tokens, _ = model(x)
        se += float(((recon.float() - x) ** 2).mean(dim=(1, 2, 3)).sum())
        boards = batch["boards"][:, 0].numpy()
        ok += int((boards_from_frames(recon.float().cpu(), boards.shape[-1]) == boards).all(axis=(1, 2)).sum())
        n += len(x)
        toks.append(tokens.cpu().numpy())
    res = {"board_recovery": ok / max(n, 1), "mse": se / max(n, 1), "frames": n}
    res.update(usage_stats(np.concatenate(toks) if toks else np.zeros(0, int), model.vocab_size))
    return res


def new_stone(before: np.ndarray, after: np.ndarray) -> np.ndarray:
    """The move between two boards ``(..., n, n)`` as the stone it added: its point ``r * n + c``, ``n * n`` for
    no new stone (a pass, or a clip past the end of its game), ``-1`` where more than one point was filled
    (no single move explains it). Captures only empty points, so they do not hide the move."""
    n = before.shape[-1]
    added = ((before == 0) & (after != 0)).reshape(*before.shape[:-2], n * n)
    count = added.sum(-1)
    return np.where(count == 0, n * n, np.where(count == 1, added.argmax(-1), -1))


def stone_colour(after: np.ndarray, moves: np.ndarray) -> np.ndarray:
    """The colour of each move's new stone on the board after it (``after (B, n, n)``, ``moves (B,)`` as
    ``new_stone`` gives them): 1 black, 2 white, 0 for no single new stone."""
    n2 = after.shape[-1] ** 2
    flat = after.reshape(len(after), n2)
    ok = (moves >= 0) & (moves < n2)
    return np.where(ok, flat[np.arange(len(flat)), np.clip(moves, 0, n2 - 1)], 0)


COLOURS = ((1, "black"), (2, "white"))  # stone_colour's values and their names


def mean_by_colour(values: np.ndarray, colours: np.ndarray) -> dict:
    """The mean of ``values`` over black's and white's clips apart (NaNs skipped; 0 for a colour with no clip)."""
    return {name: float(np.nanmean(values[colours == c])) if (colours == c).any() else 0.0 for c, name in COLOURS}


def change_energy(feats: torch.Tensor, moves: np.ndarray) -> np.ndarray:
    """Does the encoder see the move? Features ``(B, C, T, n, n)`` on the board's grid and each clip's move
    (``new_stone``) -> ``(B, 2)``: the squared change ``|f_1 - f_0|^2`` of the features at the move's point, and
    its share of the whole frame's change (NaN where the move is no single point)."""
    d = (feats[:, :, 1] - feats[:, :, 0]).float().pow(2).sum(1).flatten(1).cpu().numpy()  # (B, n*n)
    ok = (moves >= 0) & (moves < d.shape[1])
    at = np.where(ok, d[np.arange(len(d)), np.clip(moves, 0, d.shape[1] - 1)], np.nan)
    return np.stack([at, at / np.maximum(d.sum(1), 1e-12)], 1)


@torch.no_grad()
def evaluate_ldm(model, ds, batch_size: int = 16, device="cpu", limit: int | None = None, table=None) -> dict:
    """LDM reconstruction MSE, board recovery of the reconstructed frames (all H, and per step ``h``), code
    usage by position, and ``move_from_code``: the share of clips whose move is read right from frame ``t`` and
    the first code alone (the decoded ``x_{t+1}`` read as a board; its one new stone, or none for a pass), and
    ``move_from_code_by_colour`` the same over black's and white's moves apart.
    ``table``: training clips' ``(first codes, moves)`` (``first_codes_and_moves``): also ``move_from_code_table``,
    the same clips' first codes read by that table (``code_table_accuracy``). Where the encoder's feature grid is
    the board's, ``change_energy_by_colour``: ``change_energy`` averaged over black's and white's moves apart.
    Colours are the moves' as played, whatever the LDM's ``perspective`` drew."""
    model.eval()
    n, se, codes, right, moves, played, by_colour = 0, 0.0, [], np.zeros(model.cfg.horizon), 0, [], []
    energy = []
    for batch in _loader(spaced_subset(ds, limit), batch_size):
        clip = batch["frames"].to(device)  # (B, H+1, 3, S, S)
        feats = model.features(clip)  # (B, C, H+1, g, g): once, for the codes and the change energy
        recon, idx, _ = model.from_features(clip, feats)
        se += float(((recon.float() - clip[:, 1:]) ** 2).mean(dim=(1, 2, 3, 4)).sum())
        boards = batch["boards"].numpy()  # (B, H+1, N, N)
        read = boards_from_frames(recon.float().cpu(), boards.shape[-1])  # (B, H, N, N)
        right += (read == boards[:, 1:]).all(axis=(-2, -1)).sum(0)
        played.append(new_stone(boards[:, 0], boards[:, 1]))
        hit = new_stone(boards[:, 0], read[:, 0]) == played[-1]
        moves += int(hit.sum())
        # the move's colour as played (the mover), whatever the frames show; 0 where no single stone was added
        as_played = np.where(stone_colour(boards[:, 1], played[-1]) > 0, batch["colour"].numpy(), 0)
        by_colour.append(np.stack([as_played, hit], 1))
        if model.cfg.feature_grid == boards.shape[-1]:
            energy.append(change_energy(feats, played[-1]))
        n += len(clip)
        codes.append(idx.cpu().numpy())
    codes = np.concatenate(codes) if codes else np.zeros((0, model.cfg.horizon), int)
    res = {"mse": se / max(n, 1), "board_recovery": float(right.sum()) / max(n * model.cfg.horizon, 1),
           "board_recovery_by_step": [float(r) / max(n, 1) for r in right], "move_from_code": moves / max(n, 1),
           "clips": n}
    res.update(usage_stats(codes, model.codebook_size))
    col = np.concatenate(by_colour) if by_colour else np.zeros((0, 2), int)
    res["move_from_code_by_colour"] = mean_by_colour(col[:, 1], col[:, 0])
    if energy:
        e = np.concatenate(energy)
        at, share = mean_by_colour(e[:, 0], col[:, 0]), mean_by_colour(e[:, 1], col[:, 0])
        res["change_energy_by_colour"] = {name: {"at_move": at[name], "share": share[name]}
                                          for c, name in COLOURS if (col[:, 0] == c).any()}
    res["by_position"] = [usage_stats(codes[:, h], model.codebook_size) for h in range(codes.shape[1])]
    if table is not None:
        res["move_from_code_table"] = code_table_accuracy(table, (codes[:, 0], np.concatenate(played) if played else
                                                                  np.zeros(0, int)), colours=col[:, 0])
    return res


@torch.no_grad()
def first_codes_and_moves(model, ds, batch_size: int = 64, device="cpu", limit: int | None = None):
    """Each clip's first LDM code and the move it spans (``new_stone`` of frames 0 and 1): two ``[n]`` arrays."""
    model.eval()
    codes, moves = [], []
    for batch in _loader(spaced_subset(ds, limit), batch_size):
        codes.append(model.encode(batch["frames"].to(device))[:, 0].cpu().numpy())
        boards = batch["boards"].numpy()
        moves.append(new_stone(boards[:, 0], boards[:, 1]))
    return np.concatenate(codes), np.concatenate(moves)


def code_table_accuracy(train: tuple, held_out: tuple, colours: np.ndarray | None = None) -> dict:
    """Does the first code name the move, whatever the decoder draws? A table learnt on ``train`` (codes, moves)
    maps each code to the move most often played under it; ``accuracy``: the share of ``held_out`` clips whose
    move it names (a code never seen in training names none: wrong), ``unseen``: the share of such codes.
    ``colours`` (each held-out clip's ``stone_colour``): also ``by_colour``, the accuracy over black's and white's
    moves apart, and ``codes_by_colour``, how many distinct codes their clips get (an encoder that cannot tell
    one colour's moves apart gives them a handful)."""
    table: dict[int, dict[int, int]] = {}
    for c, m in zip(*train):
        row = table.setdefault(int(c), {})
        row[int(m)] = row.get(int(m), 0) + 1
    best = {c: max(row, key=row.get) for c, row in table.items()}
    codes, moves = held_out
    named = np.array([best.get(int(c), -2) for c in codes])
    res = {"accuracy": float((named == moves).mean()) if len(moves) else 0.0,
           "unseen": float(np.mean([int(c) not in best for c in codes])) if len(codes) else 0.0,
           "codes": len(best), "train_clips": int(len(train[0]))}
    if colours is not None:
        colours, hit = np.asarray(colours), named == np.asarray(moves)
        res["by_colour"] = mean_by_colour(hit.astype(float), colours)
        res["codes_by_colour"] = {name: len(set(np.asarray(codes)[colours == c].tolist())) for c, name in COLOURS}
    return res
