"""Neural players for the ``Player`` protocol: ``videoworld:CKPT``, ``video:CKPT``, ``state:CKPT``.

The player renders the game so far as board frames, tokenizes the last frames (and, for the
``videoworld`` layout, encodes the past steps with the LDM; a step whose future is not yet played is
replicate-padded with the current frame, as at a game's end), samples the next step and reads the move
off the generated board: ``reader=pixels`` (the default, the authors' frame difference),
``reader=board`` (the legal move that turns the current board into the decoded one exactly),
``reader=stone`` (the one point where the decoded board shows a new stone of the mover, whatever else differs;
none or several: unreadable; an unchanged board: a pass) or ``reader=idm@idm=RUN`` (the paper's inverse dynamics model on the current frame, the generated frame and
the generated codes). An unreadable or illegal move is resampled up to ``retries`` times (authors: 10),
and so is a pass (``passes=resample``, the default: the player passes only when every sample reads a
pass, as the authors' frame difference finds no move in an unchanged frame; ``passes=accept`` plays the
first pass read). ``votes=N`` draws N samples at once (one batch) and plays the legal move most of them read
(ties: the larger summed reader score), the mode of the model's move distribution rather than one draw of it;
a batch with no legal reading is resampled like one sample. When no sample gives a legal move the player falls back to its reader's best legal
move over the samples (the IDM's probabilities, the state layout's move distribution, the points where
a generated board gained a stone), sets ``last_fallback`` (the GTP engine and the terminal game say so)
and counts a failure; it passes only when no legal move exists. ``intervene=K`` (1-based) or ``intervene=all`` replaces that predicted latent code by a
random one before the frame is generated (paper Table 4c). Options follow ``@``:
``videoworld:runs/vw@temperature=0.5@reader=pixels@retries=10``; ``KIND:pretrained`` plays the model
shipped with the package (``agent.pretrained``). A model trained on relative windows (``--relative``) sees the
game from a side: a ``state`` model reads its cells as empty / own / other, a video model draws its prompt with
the first side to move of its window as black (``perspective``), reads its generated frame against the current
one drawn the same way and gives the board back in the colours as played.
"""

from __future__ import annotations

from collections import Counter

import numpy as np
import torch

from ..data.clips import clip_drawing, frames_to_tensor, ldm_clip_frames, swap_colours, tensor_to_frames
from ..data.sequences import window_perspective
from ..errors import BadValue
from ..eval.frames import boards_from_frames, new_stone
from ..go.board import PASS, Board, replay
from ..go.players import Player, register_player
from ..go.reader import move_from_boards, move_from_new_stone, move_from_pixels
from ..go.render import render_boards
from ..models.checkpoint import load_model
from ..specs import parse_options as parse
from .generator import Generator
from .pretrained import named_player


def history_states(board: Board) -> np.ndarray:
    """Board states ``(n+1, N, N)`` from the setup position through every move of ``board.history``."""
    b = Board(board.size, komi=board.komi, superko=board.superko)
    black = [p for c, p in board.setup_stones if c == 1]
    white = [p for c, p in board.setup_stones if c == 2]
    if black or white:
        b.setup(black=black, white=white)
    return np.stack([s.array() for s in replay(b, board.history)])


def to_move(board: Board, colour: int) -> list[int]:
    """The side to move at each state of ``history_states(board)``: each move's colour, then ``colour``."""
    return [c for c, _ in board.history] + [colour]


@torch.no_grad()
def play_context(layout: str, context: int, tokenizer, ldm, states: np.ndarray, moves: list[int], n2: int,
                 device="cpu", perspective: int = 1, sides=None) -> tuple[np.ndarray, np.ndarray]:
    """What a player has observed, as the model reads it: the frame values of the last ``context`` states
    ``(k, G)`` and the codes of the steps between them ``(k-1, H)``, each encoded by the LDM from the frames
    seen so far (a clip that reaches past the current frame repeats it). Training windows are built the
    same way (``data.sequences.play_codes``); a test checks that the two agree token for token.
    ``perspective`` 2: the frames drawn with black and white exchanged (a relative video model's window whose
    first side to move is white, ``window_perspective``). ``sides``: the side to move at each state (``to_move``),
    needed by an LDM that draws each clip from its mover's side (``LDMConfig.perspective``)."""
    k = min(context, len(states))
    played = states[len(states) - k :]  # (k, N, N)
    recent = swap_colours(played) if layout != "state" and perspective == 2 else played
    if layout == "state":
        mv = np.array([n2 if p == PASS else p for p in moves[len(moves) - (k - 1) :]] if k > 1 else [], np.int64)
        return recent.reshape(k, -1).astype(np.int64), mv.reshape(-1, 1)
    x = frames_to_tensor(render_boards(recent, tokenizer.cfg.image_size)).to(device)
    frames = tokenizer.encode(x)[1].cpu().numpy()  # (k, G)
    if ldm is None:
        return frames, np.zeros((k - 1, 0), np.int64)
    h = ldm.cfg.horizon
    if k == 1:
        return frames, np.zeros((0, h), np.int64)
    steps = np.minimum(np.arange(k - 1)[:, None] + np.arange(h + 1)[None], k - 1)  # the future: the current frame
    if ldm.cfg.perspective == "played":  # the clips as the window draws them
        fr, steps = ldm_clip_frames(recent, steps, np.zeros(k - 1, np.int8), "played", ldm.cfg.image_size, device)
    else:  # drawn by the LDM from the boards as played and each clip's first mover
        if sides is None or len(sides) < len(states):
            raise BadValue(f"an LDM of perspective {ldm.cfg.perspective!r} draws each clip from its mover's side: "
                           "pass the side to move at each state")
        movers = np.asarray(sides)[len(states) - k : len(states) - 1]
        fr, steps = ldm_clip_frames(played, steps, movers, ldm.cfg.perspective, ldm.cfg.image_size, device)
    return frames, ldm.encode(fr[steps]).cpu().numpy()


# how a video model's step becomes a move: the generated board's change (board), its mover's one new stone (stone),
# the generated frame's pixels (pixels), an inverse dynamics model (idm), or the first latent code decoded by the LDM
# from the current frame (ldm: the codes alone are sampled)
READERS = ("board", "stone", "pixels", "idm", "ldm")


class NeuralPlayer(Player):
    def __init__(self, checkpoint: str, temperature: float = 1.0, reader: str = "pixels", retries: int = 10,
                 seed: int | None = None, device: str = "cpu", ldm: str | None = None, idm: str | None = None,
                 intervene: str | None = None, passes: str = "resample", votes: int = 1):
        if votes < 1:
            raise BadValue(f"votes must be at least 1, got {votes}")
        self.votes = votes
        if reader not in READERS:
            raise BadValue(f"reader must be one of {', '.join(READERS)}, got {reader!r}")
        if passes not in ("resample", "accept"):
            raise BadValue(f"passes must be resample or accept, got {passes!r}")
        self.passes = passes
        if reader == "idm" and idm is None:
            raise BadValue("reader=idm needs idm=CHECKPOINT")
        self.idm = load_model(idm, kind="idm", device=device)[0] if idm else None
        self.gen = Generator.load(checkpoint, device=device)
        self.name = f"{self.gen.layout}:{checkpoint}"
        self.temperature, self.reader, self.retries, self.device = temperature, reader, retries, device
        self.seed = seed
        self.set_intervention(intervene)
        self.ldm = None
        if reader == "ldm" and self.gen.layout not in ("videoworld", "codes-only"):
            raise BadValue(f"reader=ldm decodes the model's first latent code; {self.name} has none")
        if self.gen.layout in ("videoworld", "codes-only"):
            path = ldm or self.gen.tokens_meta.get("ldm")
            if path is None:
                raise BadValue(f"{checkpoint}: no LDM recorded with its tokens; pass ldm=")
            self.ldm = load_model(path, kind="ldm", device=device)[0]
        self.reset()

    def set_intervention(self, intervene: str | None) -> None:
        """The ``intervene`` option (paper Table 4c): ``None`` keeps the predicted codes, ``"K"`` replaces
        code K (1..H) by a random one, ``"all"`` replaces every code."""
        h = self.gen.horizon
        if intervene is None:
            self.random_codes = ()
        elif self.gen.layout not in ("videoworld", "codes-only"):
            raise BadValue(f"intervene needs latent codes; {self.name} is a {self.gen.layout} model")
        elif intervene == "all":
            self.random_codes = tuple(range(h))
        elif intervene.isdigit() and 1 <= int(intervene) <= h:
            self.random_codes = (int(intervene) - 1,)
        else:
            raise BadValue(f"intervene must be 1..{h} or all, got {intervene!r}")

    def reset(self) -> None:
        self.rng = torch.Generator(device=self.device).manual_seed(self.seed if self.seed is not None else 0)
        self.stats = {"moves": 0, "first_legal": 0, "resamples": 0, "failures": 0}
        self.last_fallback = False

    def perspective(self, board: Board, colour: int) -> int:
        """The side drawn black in the prompt: 1, or for a relative video model the side to move at the first
        frame of its window (``data.sequences.window_perspective``)."""
        if not self.gen.vocab.draws_sides:
            return 1
        sides = to_move(board, colour)
        return window_perspective(sides, len(sides) - min(self.gen.context, len(sides)))

    def _context(self, board: Board, colour: int, perspective: int = 1):
        return play_context(self.gen.layout, self.gen.context, self.gen.tokenizer, self.ldm, history_states(board),
                            [p for _, p in board.history], board.size * board.size, self.device, perspective,
                            to_move(board, colour))

    def _prompt(self, board: Board, colour: int):
        """The play prompt at ``board`` and the side it is drawn from (``perspective``)."""
        side = self.perspective(board, colour)
        frames, codes = self._context(board, colour, side)
        return self.gen.prompt(frames, codes, to_move(board, colour)), side

    @torch.no_grad()
    def genmove(self, board: Board, colour: int) -> int:
        n2 = board.size * board.size
        prompt, side = self._prompt(board, colour)
        self.stats["moves"] += 1
        self.last_fallback = False
        best = np.zeros(n2 + 1)  # the reader's best score of each move over the samples
        read_pass = False
        for attempt in range(self.retries + 1):
            readings = self._draw(board, colour, prompt, side, self.votes)
            legal = [(m, sc) for m, sc in readings if m is not None and (m == PASS or board.is_legal(m, colour))]
            move = vote(legal, accept_pass=self.passes == "accept")
            self.stats["first_legal"] += attempt == 0 and move is not None
            best = np.maximum(best, np.max([sc for _, sc in readings], axis=0))
            if move is not None and (move != PASS or self.passes == "accept"):
                self.stats["resamples"] += attempt
                return move
            read_pass |= move is not None
        self.stats["resamples"] += self.retries
        if read_pass:  # every legal reading was a pass: the model's own pass
            return PASS
        self.stats["failures"] += 1
        self.last_fallback = True  # nothing readable and legal: the reader's best legal move, not the model's
        if self.gen.layout == "state":
            best = np.maximum(best, self.gen.move_probs(prompt, n2))
        return self._fallback(board, colour, best)

    def _draw(self, board: Board, colour: int, prompt, side: int, n: int) -> list[tuple[int | None, np.ndarray]]:
        """``n`` next steps drawn in one batch with the player's generator, each read as (move or None, scores)."""
        out = self.gen.sample([prompt] * n, board.size, temperature=self.temperature, generator=self.rng,
                              random_codes=self.random_codes, codes_only=self.gen.layout == "state" or self.reader == "ldm",
                              first_codes=int(self.reader == "ldm"), perspective=side)  # ldm: code 1 is all it reads
        return self._read(board, colour, out, board.size * board.size, side)

    @torch.no_grad()
    def read_samples(self, board: Board, colour: int, n: int) -> list[int | None]:
        """The moves read off ``n`` steps drawn at ``board`` as ``genmove`` draws them (None: unreadable; legality
        not checked): the distribution a vote or a pass rule works on (``scripts/pass_share.py``)."""
        prompt, side = self._prompt(board, colour)
        return [m for m, _ in self._draw(board, colour, prompt, side, n)]

    def _fallback(self, board: Board, colour: int, scores: np.ndarray) -> int:
        legal = board.legal_moves(colour)
        if not legal:
            return PASS
        return max(legal, key=lambda p: scores[p])

    def imagine(self, board: Board, colour: int) -> list[np.ndarray]:
        """The boards the model imagines next from ``board``: one sampled step's H latent codes decoded by the
        LDM from the current frame (``videoworld`` layout), else the one generated next board."""
        return self.imagination(board, colour)["boards"]

    @torch.no_grad()
    def imagination(self, board: Board, colour: int) -> dict:
        """One sampled step: ``generated``, the board of the transformer's next frame; ``codes`` (H,) (None
        without an LDM), ``frames`` uint8 ``(H+1, S, S, 3)`` (the current frame, then the codes decoded by
        the LDM from it) and their ``boards`` ``H x (N, N)`` (without an LDM: the generated board)."""
        prompt, side = self._prompt(board, colour)
        out = self.gen.sample([prompt], board.size,
                              temperature=self.temperature, generator=self.rng, random_codes=self.random_codes,
                              next_to_move=[3 - colour], perspective=side)
        if self.ldm is None or out["codes"] is None:
            size = self.gen.tokenizer.cfg.image_size if self.gen.tokenizer else 64
            return {"codes": None, "boards": [out["boards"][0]], "generated": out["boards"][0],
                    "frames": render_boards(np.stack([board.array(), out["boards"][0]]), size)}
        codes = np.asarray(out["codes"], np.int64)  # (1, H)
        side, seen, x = self._decode_codes(board, colour, codes, side)
        x = x[0]  # (H, 3, S, S)
        boards = [self._drawn(b, side) for b in boards_from_frames(x, board.size)]  # back to black / white
        return {"codes": codes[0], "boards": boards, "generated": out["boards"][0],
                "frames": np.concatenate([render_boards(seen[None], self.ldm.cfg.image_size), tensor_to_frames(x)])}

    def _decode_codes(self, board: Board, colour: int, codes: np.ndarray, side: int):
        """Latent codes ``(B, h)`` decoded by the LDM from the current frame, drawn as the LDM draws its clips (the
        prompt's ``side``, or for an LDM of the mover's perspective that drawing) -> (the side drawn black, the
        board so drawn ``(N, N)``, the decoded frames ``(B, h, 3, S, S)`` float on the CPU)."""
        if self.ldm.cfg.perspective != "played":
            side = 2 if clip_drawing(colour, self.ldm.cfg.perspective) else 1
        seen = self._drawn(board.array(), side)
        cur = frames_to_tensor(render_boards(seen[None], self.ldm.cfg.image_size)).to(self.device)  # (1, 3, S, S)
        c = torch.from_numpy(np.asarray(codes, np.int64)).to(self.device)  # (B, h)
        return side, seen, self.ldm.decode(cur.expand(len(c), -1, -1, -1), c).float().cpu()

    @staticmethod
    def _drawn(board: np.ndarray, perspective: int) -> np.ndarray:
        """A board as a prompt drawn from ``perspective`` shows it (and back: the swap is its own inverse)."""
        return swap_colours(board) if perspective == 2 else board

    def _read(self, board: Board, colour: int, out: dict, n2: int, side: int = 1) -> list[tuple[int | None, np.ndarray]]:
        """The move read off each sample of ``out`` (None: unreadable) with a score for every move ``(N*N+1,)``; a
        generated frame is compared with the current one drawn the same way (``side``)."""
        if self.gen.layout == "state":
            moves = [int(c[0]) for c in out["codes"]]
            return [(PASS if m == n2 else m, one) for m, one in zip(moves, np.eye(n2 + 1)[moves])]
        if self.reader == "idm":
            return self._read_idm(board, out, n2, side)
        if self.reader == "ldm":
            return self._read_ldm(board, colour, out["codes"], side)
        now = board.array()
        if self.reader == "pixels":  # the current frame, drawn as the prompt was, once for every sample
            cur = render_boards(self._drawn(now, side)[None], self.gen.tokenizer.cfg.image_size)[0]
        readings = []
        for i in range(len(out["tokens"])):
            scores = np.zeros(n2 + 1)  # points where the generated board has a new stone of the mover
            scores[:n2] = ((out["boards"][i] == colour) & (now != colour)).reshape(-1)
            if self.reader == "board":
                move = move_from_boards(board, out["boards"][i], colour)
            elif self.reader == "stone":
                move = move_from_new_stone(now, out["boards"][i], colour)
            else:
                move = move_from_pixels(cur, tensor_to_frames(out["pixels"][i : i + 1].cpu())[0], board.size)
            readings.append((move, scores))
        return readings

    @torch.no_grad()
    def _read_ldm(self, board: Board, colour: int, codes: np.ndarray, side: int) -> list[tuple[int | None, np.ndarray]]:
        """Each sample's first latent code ``codes (B, H)`` decoded by the LDM from the current frame, drawn as the
        LDM draws its clips (``_decode_codes``), and read as the one stone it adds (a pass where it adds none,
        None where it adds several): the move the code names, no frame generated."""
        n2 = board.size * board.size
        _, seen, x = self._decode_codes(board, colour, np.asarray(codes)[:, :1], side)  # x (B, 1, 3, S, S)
        read = boards_from_frames(x, board.size)[:, 0]  # (B, N, N)
        moves = new_stone(np.broadcast_to(seen, read.shape), read)  # (B,): n2 no new stone, -1 several
        return [(None, np.zeros(n2 + 1)) if m < 0 else (PASS if m == n2 else int(m), np.eye(n2 + 1)[m])
                for m in moves.tolist()]

    @torch.no_grad()
    def _read_idm(self, board: Board, out: dict, n2: int, side: int) -> list[tuple[int, np.ndarray]]:
        """The IDM's move of each sample, read from the current frame, the generated one and its codes, in one batch."""
        size = self.gen.tokenizer.cfg.image_size
        cur = frames_to_tensor(render_boards(self._drawn(board.array(), side)[None], size)).to(self.device)
        nxt = out["pixels"]  # (B, 3, S, S): the generated frames as the tokenizer decodes them
        codes = torch.from_numpy(out["codes"]).to(self.device) if out["codes"] is not None and self.idm.cfg.horizon else None
        probs = self.idm(cur.expand(len(nxt), -1, -1, -1), nxt, codes).float().softmax(-1).cpu().numpy()  # (B, N*N+1)
        return [(PASS if m == n2 else m, p) for m, p in zip(probs.argmax(-1).tolist(), probs)]


def vote(readings: list[tuple[int, np.ndarray]], accept_pass: bool = False) -> int | None:
    """The move most samples read (``readings``: legal (move, scores) pairs); ties go to the larger summed
    score, then to the first drawn. A pass counts only when ``accept_pass`` or when every reading is a pass
    (the player then resamples). None: no reading."""
    moves = [m for m, _ in readings if accept_pass or m != PASS] or [m for m, _ in readings]
    if not moves:
        return None
    counts, total = Counter(moves), Counter()
    for m, sc in readings:
        total[m] += float(sc[m])
    return max(counts, key=lambda m: (counts[m], total[m]))  # Counter keeps the first-drawn order


def parse_options(arg: str | None) -> tuple[str, dict]:
    if not arg:
        raise BadValue("a neural player needs a checkpoint: KIND:PATH[@key=value...]")
    return parse(arg, {"temperature": float, "retries": int, "reader": str, "device": str, "ldm": str, "idm": str,
                       "intervene": str, "passes": str, "votes": int}, "neural player")

def _factory(kind: str):
    def make(arg, seed):
        path, kw = parse_options(arg)
        p = named_player(kind, path, kw, lambda path, kw: NeuralPlayer(path, seed=seed, **kw))
        if p.gen.layout != kind and not (kind == "videoworld" and p.gen.layout == "codes-only"):
            raise BadValue(f"{path} is a {p.gen.layout} model, asked for {kind}")
        return p

    return make

def register() -> None:
    for kind in ("videoworld", "video", "state"):
        register_player(kind, _factory(kind))
