"""Robot video clips from a CALVIN-format split: what the tokenizer, the LDM (H = 10) and the IDM train on.

Item ``i`` is a step ``t`` of a continuous episode: ``frames [H+1, 3, S, S]`` (float in [-1, 1], the
static camera at t..t+H, replicate padding past the episode's end), ``actions [H, 7]`` (the relative
actions between them), ``action_mask [H]`` (1 where the action is real *and* the episode is in the
labelled subset: the unlabeled video never shows its actions to training), ``instruction [D]`` (the
sentence embedding of the language window holding ``t``; zeros where none) and ``task`` (its index in
``tasks``, -1 where none). ``episodes`` keeps a subset (a held-out split); ``all_actions`` unmasks
the actions of every episode (for evaluation only). Works on our demos and on the real CALVIN release (long episodes with
64-step annotated windows).
"""

from __future__ import annotations

import functools

import numpy as np
import torch
import torch.nn.functional as F
from torch.utils.data import Dataset

from .calvin import CalvinSplit
from .clips import frames_to_tensor


CACHE_BYTES = 512 * 2**20  # decoded episodes kept per dataset (and DataLoader worker)


def episodes_in_budget(split: CalvinSplit, budget: int, least: int = 64) -> int:
    """How many decoded episodes fit in ``budget`` bytes (at least ``least``): every episode of a small split
    stays decoded (a clip is drawn from a random episode, so a smaller cache reloads nearly every item), a long
    release keeps ``least``. Sized from the split's first step file and its mean episode length."""
    if not len(split):
        return least
    step = sum(v.nbytes for v in split.step(int(split.ep_ids[0, 0])).values())
    mean_steps = float((split.ep_ids[:, 1] - split.ep_ids[:, 0] + 1).mean())
    return max(least, int(budget // max(1.0, step * mean_steps)))


class RobotClipDataset(Dataset):
    def __init__(self, split, horizon: int = 10, size: int = 64, labelled_only: bool = False,
                 cache_episodes: int | None = None, episodes=None, all_actions: bool = False):
        self.split = split if isinstance(split, CalvinSplit) else CalvinSplit(split)
        self.horizon, self.size = horizon, size
        anns = self.split.annotations()
        self.tasks = sorted({a["task"] for a in anns})
        dim = next((len(a["emb"]) for a in anns if a["emb"] is not None), 0)
        self.dim = dim
        n_steps = int(self.split.ep_ids[:, 1].max()) + 1 if len(self.split) else 0
        self.step_task = np.full(n_steps, -1, np.int64)
        self.step_emb = np.full(n_steps, -1, np.int64)
        self.embs = np.stack([a["emb"] for a in anns]) if dim else np.zeros((0, 0), np.float32)
        for j, a in enumerate(anns):
            self.step_task[a["start"]:a["end"] + 1] = self.tasks.index(a["task"])
            if dim:
                self.step_emb[a["start"]:a["end"] + 1] = j
        self.all_actions = all_actions  # evaluation: every recorded action counts, labelled or not
        keep = set(range(len(self.split)) if episodes is None else episodes)
        index = []
        for k, (s, e) in enumerate(self.split.ep_ids):
            if k not in keep or (labelled_only and k not in self.split.labelled):
                continue
            index += [(k, t) for t in range(int(s), int(e) + 1)]
        self.index = np.array(index, dtype=np.int64).reshape(-1, 2)
        if cache_episodes is None:
            cache_episodes = episodes_in_budget(self.split, CACHE_BYTES)
        self._episode = functools.lru_cache(maxsize=cache_episodes)(self.split.episode)

    def __len__(self) -> int:
        return len(self.index)

    def __getitem__(self, i: int) -> dict:
        k, t = (int(x) for x in self.index[i])
        start, end = (int(x) for x in self.split.ep_ids[k])
        ep = self._episode(k)
        H = self.horizon
        rows = np.minimum(np.arange(t, t + H + 1), end) - start  # replicate the last frame past the end
        frames = frames_to_tensor(ep["rgb_static"][rows])  # (H+1, 3, s, s)
        if frames.shape[-1] != self.size:
            frames = F.interpolate(frames, size=(self.size, self.size), mode="area")
        real = np.arange(t, t + H) <= end - 1  # action j is in the clip if frame j + 1 is
        acts = np.zeros((H, 7), np.float32)
        n = int(real.sum())
        acts[:n] = ep["rel_actions"][t - start:t - start + n]
        mask = real.astype(np.float32) * float(self.all_actions or k in self.split.labelled)
        emb_row = self.step_emb[t]
        emb = self.embs[emb_row] if emb_row >= 0 else np.zeros(self.dim, np.float32)
        return {"frames": frames, "actions": torch.from_numpy(acts), "action_mask": torch.from_numpy(mask),
                "instruction": torch.from_numpy(np.asarray(emb, np.float32)),
                "task": torch.tensor(int(self.step_task[t])), "row": torch.tensor(t)}
