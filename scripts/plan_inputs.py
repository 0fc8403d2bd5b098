"""What a plan-regressing action-oracle reads: its held-out plan MSE at each ``<act>`` of a window, as recorded and
with one kind of input taken from another window of the batch.

The k-th ``<act>`` of a window sees k steps (frames, their camera frames with ``pixel_width``, and the executed
actions of the k - 1 steps before it). Swapping a window's executed-action tokens, or its frame tokens, for those of
the next window in the batch (a derangement: each window gets another's) and measuring the plan MSE again says how
much the plan depends on that input: a policy that copies its own past actions loses most when they are swapped.

    python scripts/plan_inputs.py RUN TOKENS [--batch 32]

RUN: a ``robot_transformer`` run trained with ``--plan-head``; TOKENS: its token folder (the held-out windows are
the run's own validation split).
"""

import argparse
import json
from pathlib import Path

import torch

from videoworld.models.checkpoint import load_model
from videoworld.train.recipes import ALL_TASKS, get_recipe

SWAPS = {"as recorded": None, "executed actions swapped": 1, "frame tokens swapped": 2}  # the input kind swapped


def swapped(tokens: torch.Tensor, kind: torch.Tensor, which: int | None) -> torch.Tensor:
    """``tokens (B, L)`` with the input tokens of kind ``which`` (1: codes / actions, 2: later frames) taken from the
    next window of the batch; ``kind (B, L)`` is the kind of each next token, so input ``p`` has kind ``kind[p-1]``."""
    if which is None:
        return tokens
    mask = torch.zeros_like(tokens, dtype=torch.bool)
    mask[:, 1:] = kind[:, :-1] == which
    return torch.where(mask, tokens.roll(1, dims=0), tokens)


@torch.no_grad()
def plan_mse(run: str, tokens: str, batch: int) -> dict:
    model, _ = load_model(run, kind="transformer")
    cfg = json.loads((Path(run) / "config.json").read_text())
    recipe = get_recipe("robot_transformer", cfg["preset"])
    task = ALL_TASKS.require("robot_transformer")(recipe.model, data=tokens, val_data=None, dcfg=recipe.data)
    _, val = task.datasets()
    se = {name: 0.0 for name in SWAPS}
    n = 0
    for s in range(0, len(val) - 1, batch):
        b = task.collate([val[i] for i in range(s, min(s + batch, len(val)))])
        if len(b["tokens"]) < 2:
            break
        for name, which in SWAPS.items():
            _, pred = model.plans(swapped(b["tokens"], b["kind"], which), b["plan_pos"], cond=b["cond"],
                                  pixels=b.get("pixels"))  # (B, K, 7H)
            pred = pred.float()
            se[name] = se[name] + ((pred - b["plan"].float()) ** 2).mean(-1).sum(0).numpy()  # (K,)
        n += len(b["tokens"])
    return {name: [round(float(x) / n, 5) for x in v] for name, v in se.items()} | {"windows": n}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("run")
    ap.add_argument("tokens")
    ap.add_argument("--batch", type=int, default=32)
    a = ap.parse_args()
    res = plan_mse(a.run, a.tokens, a.batch)
    for name in SWAPS:
        print(f"{name:>26}: plan MSE at <act> 1..K = {' / '.join(f'{x:.4f}' for x in res[name])}")
    print(f"({res['windows']} held-out windows)")


if __name__ == "__main__":
    main()
