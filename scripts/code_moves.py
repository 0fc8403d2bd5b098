"""What a ``videoworld`` transformer's first latent code says about the move, read through the training tokens.

Each code 1 of the training tokens is mapped to the move most often played under it; the model's distribution of
code 1 after a validation window's prompt is then summed per move. Printed: the move's loss (nats), how often the
move with the most mass is the move played, the share of the mass on empty points (against the share of points
that are empty: a model that does not read the board's occupancy puts the same share there), and the mass on codes
that training never showed as a first code (no move to map them to).

    python scripts/code_moves.py RUN TRAIN_TOKENS VAL_TOKENS [--windows 400]
"""

import argparse
import json
from collections import Counter, defaultdict

import numpy as np
import torch

from videoworld.data.sequences import SequenceDataset, Vocab
from videoworld.data.tokens import TokenStore
from videoworld.models.checkpoint import load_model, resolve_checkpoint, run_folder


def code_table(store: TokenStore) -> dict:
    """code 1 -> the move most often played under it."""
    count = defaultdict(Counter)
    for g in range(len(store)):
        a = store.game(g)
        for c, m in zip(a["codes"][:, 0], a["moves"]):
            count[int(c)][int(m)] += 1
    return {c: k.most_common(1)[0][0] for c, k in count.items()}


@torch.no_grad()
def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("run")
    ap.add_argument("train_tokens")
    ap.add_argument("val_tokens")
    ap.add_argument("--windows", type=int, default=400)
    args = ap.parse_args()
    model, meta = load_model(args.run, kind="transformer")
    vocab = Vocab.from_dict(json.loads(meta["vocab"]))
    table = code_table(TokenStore(args.train_tokens))
    lo, hi = vocab.code_range
    move_of = np.array([table.get(int(c), -1) for c in vocab.tokens_to_codes(np.arange(lo, hi - 1)[None])[0]])
    val = TokenStore(args.val_tokens)
    run = run_folder(resolve_checkpoint(args.run))  # a run folder or one of its checkpoints
    context = json.loads((run / "config.json").read_text())["data_config"]["context"]
    ds = SequenceDataset(val, "videoworld", vocab, context)
    rows = []
    for j in np.random.default_rng(0).choice(len(ds), min(args.windows, len(ds)), replace=False):
        item, (g, t) = ds[int(j)], (int(x) for x in ds.index[int(j)])
        tgt = item["targets"]
        on = (tgt != -100).nonzero().view(-1)
        first = int(on[((tgt[on] >= lo) & (tgt[on] < hi)).nonzero().view(-1)[0]])  # where code 1 is predicted
        p = model(item["tokens"][None, : first + 1])[0, -1, lo : hi - 1].float().softmax(-1).numpy()
        a = val.game(g)
        n2 = a["boards"].shape[1]
        pm = np.zeros(n2 + 2)  # points, the pass, unmapped codes
        np.add.at(pm, np.where(move_of >= 0, move_of, n2 + 1), p)
        m, empty = int(a["moves"][t]), np.append(a["boards"][t] == 0, True)  # the pass is always playable
        rows.append((-np.log(max(pm[m], 1e-12)), pm[: n2 + 1].argmax() == m,
                     pm[: n2 + 1][empty].sum() / max(pm[: n2 + 1].sum(), 1e-12), empty[:n2].mean(), pm[n2 + 1]))
    r = np.array(rows, float).mean(0)
    print(json.dumps({"run": args.run, "windows": len(rows), "move_nll": round(r[0], 3), "argmax_played": round(r[1], 4),
                      "mass_on_empty": round(r[2], 4), "empty_share": round(r[3], 4), "unmapped_mass": round(r[4], 4),
                      "table_codes": len(table)}))


if __name__ == "__main__":
    main()
