"""Generate the next step of a game with a trained transformer: codes, then the next frame's tokens,
decoded to a board (by the frame tokenizer, or directly for the state layout)."""

from __future__ import annotations

import json

import numpy as np
import torch

from ..data.sequences import Vocab, absolute_boards, encode_prompt
from ..data.tokens import swap_colours
from ..errors import BadValue
from ..eval.frames import boards_from_frames
from ..models.checkpoint import dependency, load_model, resolve_checkpoint, with_dependencies
from ..models.sampling import Slot, generate


class Generator:
    """A transformer checkpoint with what it needs to read and write its sequences."""

    def __init__(self, model, vocab: Vocab, layout: str, context: int, tokens_meta: dict, device="cpu",
                 tokenizer=None):
        self.model, self.vocab, self.layout, self.context = model, vocab, layout, context
        self.tokens_meta, self.device = tokens_meta, device
        self.tokenizer = None
        if layout != "state":
            path = tokenizer or tokens_meta.get("tokenizer")
            if path is None:
                raise BadValue("no tokenizer recorded with the tokens; pass one to decode frames")
            self.tokenizer = load_model(path, kind="tokenizer", device=device)[0]

    @classmethod
    def load(cls, checkpoint, device="cpu", tokenizer=None) -> Generator:
        """Load a transformer; the tokenizer and LDM its tokens name are found relative to its run folder."""
        file = resolve_checkpoint(checkpoint)
        model, meta = load_model(file, kind="transformer", device=device)
        tokens = with_dependencies(json.loads(meta["tokens"]), lambda path: dependency(path, file))
        return cls(model, Vocab.from_dict(json.loads(meta["vocab"])), json.loads(meta["layout"]),
                   json.loads(meta["context"]), tokens, device, tokenizer)

    @property
    def horizon(self) -> int:
        return 1 if self.layout == "state" else int(self.tokens_meta["horizon"])

    def frame_len(self, board_points: int) -> int:
        return board_points if self.layout == "state" else int(self.tokens_meta["grid_tokens"])

    def prompt(self, frames: np.ndarray, codes: np.ndarray, to_move=None) -> torch.Tensor:
        """Context: the last frames (values ``(k+1, G)``) and the codes between them ``(k, H)``, at most
        ``context`` frames, so that the prompt plus the generated step is one training window; ``to_move``
        the side to move at each frame (needed by a relative state vocabulary)."""
        return torch.from_numpy(encode_prompt(self.vocab, self.layout, self.context, frames, codes, to_move))

    def template(self, board_points: int, forced_codes: dict | None = None, drafts=None) -> list[Slot]:
        """Slots of one generated step; ``forced_codes`` {h: token} fixes code h (an intervention); ``drafts`` a
        proposed token for each frame slot (``copy_drafts``; checked by the sampler, ``models.sampling``)."""
        v = self.vocab
        ranges = list(map(v.frame_slot_range, range(self.frame_len(board_points))))
        drafts = [None] * len(ranges) if drafts is None else [int(d) if lo <= d < hi else None
                                                              for d, (lo, hi) in zip(drafts, ranges)]
        frame = [Slot(lo=lo, hi=hi, draft=d) for (lo, hi), d in zip(ranges, drafts)]
        end = [Slot(forced=v.special("</im>"))]
        if self.layout == "video":
            return frame + end
        codes = [Slot(lo=v.code_range[0], hi=v.code_range[1] - 1)] * self.horizon
        for h, tok in (forced_codes or {}).items():
            codes[h] = Slot(forced=int(tok))
        return codes + [Slot(forced=v.special("</act>")), Slot(forced=v.special("<im>"))] + frame + end

    @torch.no_grad()
    def move_probs(self, prompt: torch.Tensor, board_points: int) -> np.ndarray:
        """The state layout's move distribution after ``prompt`` ``(N*N+1,)`` (pass last), 0 for moves
        outside the vocabulary."""
        lo, hi = self.vocab.code_range
        logits = self.model(prompt[None].to(self.device))[0, -1, lo : hi - 1].float()  # (codes,)
        probs = np.zeros(board_points + 1)
        probs[self.vocab.tokens_to_codes(np.arange(lo, hi - 1)[None])[0]] = logits.softmax(-1).cpu().numpy()
        return probs

    def copy_drafts(self, prompt: torch.Tensor, board_points: int) -> np.ndarray | None:
        """The next frame proposed as a copy of the prompt's last frame (its tokens before the last ``</im>``): most
        of a move's next frame is the current one, so drafted slots check it in a few forwards (None: no frame)."""
        g, end = self.frame_len(board_points), self.vocab.special("</im>")
        at = (prompt == end).nonzero()
        if not len(at) or int(at[-1]) < g:
            return None
        i = int(at[-1])
        return prompt[i - g : i].numpy()

    @torch.no_grad()
    def sample(self, prompts: list[torch.Tensor], board_size: int = 9, temperature: float = 1.0, top_k: int = 0,
               top_p: float = 1.0, generator: torch.Generator | None = None, use_cache: bool = True,
               random_codes: tuple = (), codes_only: bool = False, next_to_move=None, perspective=1,
               draft_frames: bool = True, first_codes: int = 0) -> dict:
        """Returns ``boards (B, N, N)``, ``codes (B, H)`` (values; None for video), the raw tokens and ``pixels``, the
        generated frames decoded by the tokenizer ``(B, 3, S, S)`` (None for the state layout).

        ``random_codes``: code indices h (0-based) replaced by a uniformly random code before the frame
        is generated (the paper's intervention, Table 4c); one draw for the batch. ``codes_only``: stop
        after the codes (the state layout's move token): what comes later cannot change them, so a
        player that reads only the codes skips the frame (``boards`` None); ``first_codes = k > 0`` with it: stop
        after the first k codes (a reader of code 1 alone; the same k codes as a longer draw). ``next_to_move`` ``(B,)``: the side
        to move at the generated board, which a relative state vocabulary writes as that side sees it;
        ``perspective`` 2 (one for the batch or one per row): the prompt was drawn with the colours exchanged (a relative video model), so is the
        generated frame, and its board comes back exchanged again (black / white as played). ``draft_frames``: one
        prompt's next frame proposed as a copy of its last one and checked in a few forwards (the same
        distribution as one cell at a time, ``models.sampling``)."""
        n2 = board_size * board_size
        lo, hi = self.vocab.code_range
        dev = generator.device if generator is not None else "cpu"
        forced = {h: lo + int(torch.randint(hi - 1 - lo, (1,), generator=generator, device=dev)) for h in random_codes}
        drafts = self.copy_drafts(prompts[0], n2) if draft_frames and len(prompts) == 1 and use_cache else None
        template = self.template(n2, forced, drafts)
        if codes_only:
            if self.layout == "video":
                raise BadValue("the video layout has no codes to stop after")
            template = template[: first_codes or self.horizon]
        out = generate(self.model, prompts, template, self.vocab.special("<pad>"), temperature, top_k,
                       top_p, use_cache=use_cache, generator=generator).cpu().numpy()
        if codes_only:
            return {"boards": None, "codes": self.vocab.tokens_to_codes(out), "tokens": out, "pixels": None}
        g = self.frame_len(n2)
        frame_tok = out[:, -1 - g : -1]
        codes = None if self.layout == "video" else self.vocab.tokens_to_codes(out[:, : self.horizon])
        values = self.vocab.tokens_to_frames(frame_tok)
        if self.layout == "state":
            if self.vocab.relative:
                if next_to_move is None:
                    raise BadValue("a relative state vocabulary writes the next board as its side to move sees "
                                   "it: pass next_to_move to read it back")
                values = absolute_boards(values, next_to_move)
            boards = values.reshape(-1, board_size, board_size)
            pixels = None
        else:
            pixels = self.tokenizer.decode(torch.from_numpy(values).to(self.device)).float()  # (B, 3, S, S)
            boards = boards_from_frames(pixels.cpu(), board_size)
            flip = np.broadcast_to(np.asarray(perspective), (len(boards),)) == 2  # per row
            boards = np.where(flip[:, None, None], swap_colours(boards), boards)
        return {"boards": boards, "codes": codes, "tokens": out, "pixels": pixels}
