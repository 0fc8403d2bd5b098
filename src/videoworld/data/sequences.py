"""Token sequences for the transformer: one vocabulary, four layouts (VideoWorld Sec. 3.2, Table 1).

Vocabulary = frame codes, then LDM codes, then special tokens, in disjoint ranges (the paper's union).
``full`` keeps every code of both codebooks (64,000 + 64,000 at paper settings); ``compact`` keeps the
codes that occur in the training tokens (a few thousand on Go), with one "unknown" token per range.

Layouts, per step ``j`` of a window of ``K`` steps (Go: K = 6):

- ``videoworld``: ``<im> [frame tokens of x_j] </im> <act> [H LDM codes of step j] </act>``, then
  ``<im> [x_K] </im>``; loss on everything after the first frame (codes and next frames);
- ``video``: the same without the ``<act>`` blocks (the video-only baseline);
- ``state``: the board as N*N cell tokens (one per point and value: empty / black / white) for the
  frame and the move as one token for the codes (the state-sequence baseline);
- ``codes-only``: the ``videoworld`` sequence with loss on the codes only (ablation).

Train as you play: a window's context holds only what a player at its last observed frame can compute.
With latent codes (``videoworld``, ``codes-only``), ``played`` windows therefore *end* at every move ``t``:
the last ``K`` frames, the codes between them as a player computes them (a step whose clip reaches past
``x_t`` is encoded with ``x_t`` repeated: ``play_codes``), then step ``t`` (its codes from the true
future and ``x_{t+1}``) with the loss on that step only (``context_codes="future"`` restores the
earlier windows, whose context codes saw frames not yet played: an ablation only). Without codes (``video``, ``state``) nothing in a
window looks ahead, so ``played`` windows start at every move and run ``K`` steps, loss on every step.
``oracle`` (tokens made with ``--target oracle``, the paper's re-annotated data) windows *end* at
every move ``t``: the last ``K`` played frames (with their codes) as context, then the oracle's step
(its codes and the board after its best move) with the loss on that step only, so the played moves
are never targets. ``dedup`` keeps one window per (board, side to move, target move) of its predicted
step (the authors' ``filterdup`` sets); the count dropped is ``duplicates``.

Boards as the side to move sees them (``Vocab.relative``): a ``state`` cell holds empty / own / other for the
side to move at that board (``relative_boards``). Frames cannot be relabelled that way, so a relative window of
the video layouts is drawn whole from one side: the side to move at the window's first frame (its
``perspective``, ``window_perspective``) is drawn black, its frames and codes taken from the tokens'
colour-swapped twin when that side is white (``TokenStore.swapped``). A play prompt is the prefix of the training
window that starts at its first frame, so the player draws the frames it has seen the same way.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import torch
from torch.utils.data import Dataset

from ..errors import BadValue
from ..models.policy import symmetry_index, symmetry_inverse
from .tokens import TokenStore

LAYOUTS = ("videoworld", "video", "state", "codes-only")
SPECIALS = ("<pad>", "<im>", "</im>", "<act>", "</act>")


@dataclass(frozen=True)
class Vocab:
    """Token ids: frames ``[0, F)`` (+1 unknown), codes ``[F+1, F+1+C)`` (+1 unknown), then specials."""

    frame_codes: tuple  # the code value of each frame token (compact), or () with frame_size for full
    code_codes: tuple
    frame_size: int = 0
    code_size: int = 0
    cell_values: int = 0  # > 0: frame token = slot * cell_values + value (the state layout's cell tokens)
    relative: bool = False  # state layout: cell values as the side to move sees them (``relative_boards``)

    @classmethod
    def build(cls, frame_codebook: int, code_codebook: int, frames=None, codes=None) -> Vocab:
        """``frames``/``codes``: arrays of codes seen in training (compact), or None (full range)."""
        fc = tuple(int(x) for x in np.unique(frames)) if frames is not None else ()
        cc = tuple(int(x) for x in np.unique(codes)) if codes is not None else ()
        return cls(fc, cc, len(fc) if fc else frame_codebook, len(cc) if cc else code_codebook)

    @property
    def draws_sides(self) -> bool:
        """Relative frames (the video layouts): each window drawn with its first side to move as black, the
        windows of white read from the tokens' colour-swapped twin (a relative state vocabulary relabels cells)."""
        return self.relative and not self.cell_values

    @property
    def frame_range(self) -> tuple[int, int]:
        return 0, self.frame_size + 1  # including unknown

    @property
    def code_range(self) -> tuple[int, int]:
        lo = self.frame_size + 1
        return lo, lo + self.code_size + 1

    def special(self, name: str) -> int:
        return self.code_range[1] + SPECIALS.index(name)

    @property
    def size(self) -> int:
        return self.code_range[1] + len(SPECIALS)

    def _to_tokens(self, values: np.ndarray, table: tuple, size: int, base: int) -> np.ndarray:
        values = np.asarray(values, np.int64)
        if not table:
            return np.where((values >= 0) & (values < size), values, size) + base
        t = np.asarray(table, np.int64)
        pos = np.clip(np.searchsorted(t, values), 0, len(t) - 1)
        return np.where(t[pos] == values, pos, size) + base  # unseen -> unknown

    def _from_tokens(self, tokens, table: tuple, size: int, base: int) -> np.ndarray:
        k = np.asarray(tokens, np.int64) - base
        if np.any((k < 0) | (k >= size)):
            raise ValueError("token outside the range (or the unknown token)")
        return np.asarray(table, np.int64)[k] if table else k

    def frames_to_tokens(self, codes) -> np.ndarray:
        if self.cell_values:  # (..., G) values -> one token per (slot, value)
            codes = np.asarray(codes, np.int64)
            slots = np.arange(codes.shape[-1])
            return np.where((codes >= 0) & (codes < self.cell_values), slots * self.cell_values + codes, self.frame_size)
        return self._to_tokens(codes, self.frame_codes, self.frame_size, 0)

    def codes_to_tokens(self, codes) -> np.ndarray:
        return self._to_tokens(codes, self.code_codes, self.code_size, self.code_range[0])

    def tokens_to_frames(self, tokens) -> np.ndarray:
        k = self._from_tokens(tokens, self.frame_codes, self.frame_size, 0)
        if self.cell_values:
            if np.any(k // self.cell_values != np.arange(k.shape[-1])):
                raise ValueError("a cell token in another cell's slot")
            return k % self.cell_values
        return k

    def frame_slot_range(self, slot: int) -> tuple[int, int]:
        """Tokens a frame's ``slot`` may take (without the unknown token)."""
        if self.cell_values:
            return slot * self.cell_values, (slot + 1) * self.cell_values
        return self.frame_range[0], self.frame_range[1] - 1

    def slot_starts(self) -> tuple:
        """The first id of each range a generated slot draws from (``frame_slot_range``, the codes) and of each id
        drawn from no range (the unknown tokens, each special: forced or never drawn), ascending: the ranges
        partition the vocabulary (``TransformerConfig.slot_starts``)."""
        frames = ([self.frame_slot_range(s)[0] for s in range(self.frame_size // self.cell_values)]
                  if self.cell_values else [self.frame_range[0]])
        code_lo, code_hi = self.code_range
        return tuple(frames + [self.frame_range[1] - 1, code_lo, code_hi - 1] + list(range(code_hi, self.size)))

    def tokens_to_codes(self, tokens) -> np.ndarray:
        return self._from_tokens(tokens, self.code_codes, self.code_size, self.code_range[0])

    def to_dict(self) -> dict:
        """The vocabulary as JSON values; the compact tables as steps between sorted codes (the first from 0),
        a third of the text of the codes themselves (a checkpoint's header holds thousands of them)."""
        steps = {f"{k}_steps": np.diff(np.asarray(getattr(self, k), np.int64), prepend=0).tolist()
                 for k in ("frame_codes", "code_codes")}
        return {**steps, "frame_size": self.frame_size, "code_size": self.code_size, "cell_values": self.cell_values,
                "relative": self.relative}

    @classmethod
    def from_dict(cls, d: dict) -> Vocab:
        """Reads ``to_dict``'s steps, or the codes themselves (earlier checkpoints)."""
        def table(k: str) -> tuple:
            return tuple(int(x) for x in np.cumsum(d[f"{k}_steps"])) if f"{k}_steps" in d else tuple(d[k])

        return cls(table("frame_codes"), table("code_codes"), d["frame_size"], d["code_size"],
                   d.get("cell_values", 0), d.get("relative", False))


def step_values(layout: str, game: dict, prefix: str = "") -> tuple[np.ndarray, np.ndarray]:
    """Per-state frame values ``(n+1, G)`` and per-move code values ``(n, H)`` of a game for a layout;
    ``prefix="oracle_"``: the oracle's next frame ``(n, G)`` and codes ``(n, H)`` at every move."""
    if layout == "state":
        return game[prefix + "boards"].astype(np.int64), game[prefix + "moves"].astype(np.int64)[:, None]
    return game[prefix + "frame_tokens"].astype(np.int64), game[prefix + "codes"].astype(np.int64)


def state_vocab(board_points: int, relative: bool = False) -> Vocab:
    """The state layout's vocabulary: a token per (point, value) with 3 values (empty / black / white, or
    with ``relative`` empty / own / other as the side to move sees the board), so a cell token says where it
    is as well as what it holds; N*N + 1 moves (pass last)."""
    return Vocab((), (), 3 * board_points, board_points + 1, cell_values=3, relative=relative)


CELL_CODES = 16  # the most frame codes a cells vocabulary writes per slot


def cells_vocab(meta: dict, board_points: int, codes: np.ndarray | None = None) -> Vocab:
    """Frames of a tokenizer with a token on every intersection (``grid_tokens == board_points``) and a small
    codebook, written as the state layout writes its cells: a token per (slot, code), so a frame token says where
    it is as well as what it holds; the LDM codes as ``Vocab.build`` keeps them (those in ``codes``, or all)."""
    g, k = int(meta["grid_tokens"]), int(meta["frame_codebook"])
    if g != board_points or k > CELL_CODES:
        raise BadValue(f"vocab cells needs a token on every intersection from at most {CELL_CODES} codes (a points "
                       f"tokenizer): these tokens have {g} tokens per frame for {board_points} points, {k} codes")
    base = Vocab.build(k, int(meta["code_codebook"]), None, codes)
    return Vocab((), base.code_codes, g * k, base.code_size, cell_values=k)


def relative_boards(boards: np.ndarray, to_move) -> np.ndarray:
    """Boards ``(k, G)`` of 0 empty / 1 black / 2 white as the side to move at each (``to_move (k,)``, 1 or 2)
    sees them: 0 empty, 1 its own stones, 2 the other side's (the reference policy's planes). A player knows
    its colour, so this is observed, not inferred: the colour to move need not be read off the boards."""
    b, c = np.asarray(boards, np.int64), np.asarray(to_move, np.int64).reshape(-1, 1)
    return np.where(b == 0, 0, np.where(b == c, 1, 2))


def absolute_boards(boards: np.ndarray, to_move) -> np.ndarray:
    """The inverse of ``relative_boards``: own / other back to black / white for the side to move ``(k,)``."""
    b, c = np.asarray(boards, np.int64), np.asarray(to_move, np.int64).reshape(-1, 1)
    return np.where(b == 0, 0, np.where(b == 1, c, 3 - c))


def board_colours(game: dict) -> np.ndarray:
    """The side to move at each of a game's ``n + 1`` boards: the colour of each move, then the other one."""
    c = np.asarray(game["colours"], np.int64)
    return np.append(c, 3 - c[-1] if len(c) else 1)


def window_perspective(to_move, first: int) -> int:
    """The side (1 black, 2 white) whose stones a relative video window draws black: the side to move at its first
    frame ``first`` (``to_move``: the side to move at every board of the game)."""
    return int(np.asarray(to_move)[first])


def encode_window(vocab: Vocab, layout: str, frames: np.ndarray, codes: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """``frames (k+1, G)`` values, ``codes (k, H)`` values -> (tokens ``(L,)``, kind ``(L,)``).

    ``kind``: 0 structure of the first frame / prompt, 1 code (or act marker), 2 later frame.
    """
    im, im_end, act, act_end = (vocab.special(s) for s in ("<im>", "</im>", "<act>", "</act>"))
    ft, ct = vocab.frames_to_tokens(frames), vocab.codes_to_tokens(codes)
    toks, kind = [], []
    with_codes = layout != "video"
    for j in range(len(frames)):
        blk = [im, *ft[j].tolist(), im_end]
        toks += blk
        kind += [0 if j == 0 else 2] * len(blk)
        if j < len(codes) and with_codes:
            blk = [act, *ct[j].tolist(), act_end]
            toks += blk
            kind += [1] * len(blk)
    return np.asarray(toks, np.int64), np.asarray(kind, np.int8)


def play_codes(game: dict, s: int, t: int) -> np.ndarray:
    """Codes ``(t - s, H)`` of steps ``s .. t-1`` as a player at move ``t`` computes them from the frames it
    has seen: a step whose clip reaches past ``x_t`` is encoded with ``x_t`` repeated (``context_codes``);
    older steps have fully observed clips (the stored ``codes``)."""
    codes = np.array(game["codes"][s:t], np.int64)
    h = codes.shape[1] if codes.ndim == 2 else 0
    for j in range(max(s, t - h + 1), t):
        codes[j - s] = game["context_codes"][t, t - j - 1]
    return codes


def encode_prompt(vocab: Vocab, layout: str, context: int, frames: np.ndarray, codes: np.ndarray,
                  to_move=None) -> np.ndarray:
    """The prompt of a window of ``context`` steps ending at the last of ``frames`` ``(k+1, G)`` (values),
    with the codes between them ``(k, H)``: the last ``context`` frames, then the opening of the next step.
    A relative ``state`` vocabulary also needs ``to_move``, the side to move at each of ``frames`` (relative video
    frames come drawn from the window's perspective already: ``agent.players.play_context``)."""
    k = min(context - 1, len(frames) - 1)
    frames, codes = frames[len(frames) - 1 - k :], codes[len(codes) - k :] if k else codes[:0]
    if vocab.relative and not vocab.draws_sides:  # relative cells
        if to_move is None or len(to_move) < len(frames):
            raise BadValue("a relative state vocabulary reads each board as its side to move sees it: "
                           f"pass the colour to move at each of the {len(frames)} boards")
        frames = relative_boards(frames, np.asarray(to_move)[len(to_move) - len(frames) :])
    toks, _ = encode_window(vocab, layout, frames, codes)
    return np.append(toks, vocab.special("<im>" if layout == "video" else "<act>"))


def loss_kinds(layout: str) -> tuple[int, ...]:
    return (1,) if layout == "codes-only" else (1, 2)


class SequenceDataset(Dataset):
    """Windows of up to ``context`` steps at every move of every game; targets -100 off-loss."""

    def __init__(self, tokens: TokenStore | str, layout: str, vocab: Vocab, context: int = 6, games=None,
                 target: str = "played", dedup: bool = False, context_codes: str = "play",
                 swapped: TokenStore | None = None):
        if layout not in LAYOUTS:
            raise BadValue(f"unknown layout {layout!r}; choose from {LAYOUTS}")
        self.store = tokens if isinstance(tokens, TokenStore) else TokenStore(tokens)
        # relative video windows: the colour-swapped twin draws the windows whose first side to move is white
        self.swapped = None
        if vocab.draws_sides:
            self.swapped = swapped if swapped is not None else self.store.swapped()
        if layout in ("videoworld", "codes-only") and self.store.horizon == 0:
            raise BadValue(f"{self.store.folder}: tokens have no LDM codes (tokenize with --ldm) for layout {layout}")
        if target not in ("played", "oracle"):
            raise BadValue(f"unknown target {target!r} (played or oracle)")
        if target == "oracle" and self.store.target != "oracle":
            raise BadValue(f"{self.store.folder}: tokens have no oracle steps (tokenize with --target oracle)")
        if context_codes not in ("play", "future"):
            raise BadValue(f"context_codes must be play or future (the leaky ablation), got {context_codes!r}")
        self.layout, self.vocab, self.context, self.target = layout, vocab, context, target
        self.play_codes = context_codes == "play" and layout in ("videoworld", "codes-only")
        if self.play_codes:
            depth, need = self.store.parts[0]["context_codes"].shape[1], min(context - 1, self.store.horizon - 1)
            if depth < need:
                raise BadValue(f"{self.store.folder}: play-time codes kept {depth} steps back, windows of {context} "
                                 f"steps need {need} (tokenize with --context-depth {need})")
        games = range(len(self.store)) if games is None else games
        index, seen, self.duplicates = [], set(), 0
        for g in games:
            n = self.store.num_moves(g)
            if dedup:
                a = self.store.game(g)
                best = a["oracle_moves"] if target == "oracle" else a["moves"]
            for t in range(n):
                if dedup:
                    key = (a["boards"][t].tobytes(), int(a["colours"][t]), int(best[t]))
                    if key in seen:
                        self.duplicates += 1
                        continue
                    seen.add(key)
                index.append((g, t))
        self.index = np.array(index, np.int64).reshape(-1, 2)
        self.frame_len = 2 + (self.store.parts[0]["boards"].shape[1] if layout == "state" else self.store.meta["grid_tokens"])
        self.code_len = 0 if layout == "video" else 2 + (1 if layout == "state" else self.store.horizon)
        self.max_len = (context + 1) * self.frame_len + context * self.code_len

    def __len__(self) -> int:
        return len(self.index)

    def __getitem__(self, i: int) -> dict:
        g, s = (int(x) for x in self.index[i])
        game = self.store.game(g)
        ends = self.target == "oracle" or self.play_codes  # the window ends at move s (else starts there)
        if self.swapped is not None and window_perspective(board_colours(game), max(0, s - self.context + 1) if ends else s) == 2:
            game = self.swapped.game(g)  # the same game drawn with black and white exchanged
        frames, codes = step_values(self.layout, game)
        colours = board_colours(game) if self.vocab.relative and self.vocab.cell_values else None
        if colours is not None:
            frames = relative_boards(frames, colours)
        if ends:
            # a play prompt: the context ending at move t = s (codes as a player computes them), then the
            # step at t (the oracle's, or the played one with its true codes), the loss on that step only
            t, s = s, max(0, s - self.context + 1)
            nf, nc = step_values(self.layout, game, "oracle_") if self.target == "oracle" else (frames[1:], codes)
            if colours is not None and self.target == "oracle":  # the board after the oracle's move: the other side's
                nf = relative_boards(nf, colours[1:])
            past = play_codes(game, s, t) if self.play_codes else codes[s:t]
            toks, kind = encode_window(self.vocab, self.layout, np.concatenate([frames[s : t + 1], nf[t : t + 1]]),
                                       np.concatenate([past, nc[t : t + 1]]))
            kind[: len(kind) - self.frame_len - self.code_len] = 0
        else:  # no latent codes (or the "future" ablation): the game from move s on, loss on every step
            e = min(s + self.context, len(codes))
            toks, kind = encode_window(self.vocab, self.layout, frames[s : e + 1], codes[s:e])
        targets = np.where(np.isin(kind[1:], loss_kinds(self.layout)), toks[1:], -100)
        return {"tokens": torch.from_numpy(toks[:-1]), "targets": torch.from_numpy(targets),
                "kind": torch.from_numpy(kind[1:].astype(np.int64))}


def state_symmetry(vocab: Vocab, batch: dict, k: int) -> dict:
    """Board symmetry ``k`` (``models.policy.symmetry_index``) of a batch of ``state`` windows: every board
    transformed (its cells stay in raster order, each taking the value of the point the symmetry brings there),
    every move mapped to its image (the pass stays); targets follow their tokens. A transformed window is the
    window of the transformed game, what a player of that game sees."""
    if not vocab.cell_values:
        raise BadValue("board symmetries need the state layout's cell tokens")
    toks, tgt = batch["tokens"], batch["targets"]  # (B, T)
    n2 = vocab.frame_size // vocab.cell_values
    index = symmetry_index(int(round(n2 ** 0.5)), k)  # after[j] = before[index[j]]
    inverse = symmetry_inverse(index)
    full = torch.cat([toks, torch.full_like(toks[:, :1], vocab.special("<pad>"))], 1)  # (B, T+1)
    full[:, 1:] = torch.where(tgt != -100, tgt, full[:, 1:])  # every token of the window (a target ends a row)
    cell = full < vocab.frame_size
    point = torch.where(cell, full // vocab.cell_values, 0)
    src = (torch.arange(full.shape[1]) - point + index[point]).clamp(0, full.shape[1] - 1)  # same frame, raster
    source = full.gather(1, src)  # (B, T+1) the token the symmetry brings to each cell
    if not bool((source[cell] // vocab.cell_values == index[point][cell]).all()):
        raise BadValue("state windows must hold whole boards in raster order")
    out = torch.where(cell, point * vocab.cell_values + source % vocab.cell_values, full)
    lo = vocab.code_range[0]
    move = (full >= lo) & (full <= lo + n2)
    out = torch.where(move, lo + inverse[(full - lo).clamp(0, n2)], out)
    padding = full[:, :-1] != toks  # a padded row's last target sits past its tokens
    return {**batch, "tokens": torch.where(padding, toks, out[:, :-1]),
            "targets": torch.where(tgt != -100, out[:, 1:], -100)}


def collate_sequences(items: list[dict], pad: int) -> dict:
    """Right-pad to the longest item (pad token, target -100)."""
    n = max(len(it["tokens"]) for it in items)
    out = {"tokens": torch.full((len(items), n), pad, dtype=torch.long),
           "targets": torch.full((len(items), n), -100, dtype=torch.long),
           "kind": torch.zeros((len(items), n), dtype=torch.long)}
    for i, it in enumerate(items):
        k = len(it["tokens"])
        for key in out:
            out[key][i, :k] = it[key]
    return out
