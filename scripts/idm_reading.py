"""How well robot IDMs read what a transformer imagines: action error on imagined against true inputs.

On the episodes of an imagined-clips file (``videoworld robot imagine``; episodes the transformer and the IDMs
did not train on), each IDM reads every step twice: with the frame 10 steps later and the codes the transformer
imagined (what it reads at play), and with the true ones (what the usual IDM trains on). Printed per IDM: the
action MSE, the share of moving (step, axis) pairs whose predicted direction is right, and the amplitude on them
(the predicted displacement's size over the demonstration's: below 1, an IDM that hedges), both ways; and a third
way, "still": the true clip with its last frame replaced by its first (the future shows nothing happen), which says
how much of an IDM's reading comes from the future frame and codes rather than from the current frame.

    python scripts/idm_reading.py IMAGINED.npz DEMOS IDM [IDM ...] [--ldm LDM]
"""

import argparse
import json

import torch

from videoworld.models.checkpoint import load_model
from videoworld.train.recipes import ALL_TASKS, get_recipe


def reading(idm: str, imagined: str, demos: str, ldm: str | None) -> dict:
    model, _ = load_model(idm, kind="robot_idm")
    model.eval()
    out = {}
    for name, rate in (("imagined", 1.0), ("true", 0.0), ("still", 0.0)):  # "still" a task of its own: the LDM's
        # codes are kept by clip row, and a still clip's codes are not the true clip's
        recipe = get_recipe("robot_idm", "cpu", data={"imagined": imagined, "imagined_rate": rate})
        task = ALL_TASKS.require("robot_idm")(model.cfg, data=demos, dcfg=recipe.data,
                                              ldm=ldm if model.cfg.use_codes else None, val_data=demos)
        clips = task.datasets()[0]  # the imagined episodes, every action known
        loader = torch.utils.data.DataLoader(clips, batch_size=64)
        err = sign = n = moving = size = true_size = 0.0
        with torch.no_grad():
            for batch in loader:
                if name == "still":
                    batch["frames"][:, -1] = batch["frames"][:, 0]
                pred = task._predict(model, batch, "cpu").float()  # part "train": imagined at rate 1
                target, mask = batch["actions"], batch["action_mask"]
                err += float((((pred - target) ** 2).mean(-1) * mask).sum())
                m = (target[..., :3].abs() > 0.1).float() * mask[..., None]
                sign += float(((pred[..., :3].sign() == target[..., :3].sign()).float() * m).sum())
                size += float((pred[..., :3].abs() * m).sum())
                true_size += float((target[..., :3].abs() * m).sum())
                n, moving = n + float(mask.sum()), moving + float(m.sum())
        out[name] = {"mse": err / n, "direction": sign / moving, "amplitude": size / true_size, "steps": int(n)}
    return out


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("imagined")
    ap.add_argument("demos")
    ap.add_argument("idms", nargs="+")
    ap.add_argument("--ldm", default=None, help="the LDM whose codes the IDMs with codes read")
    args = ap.parse_args()
    print(json.dumps({idm: reading(idm, args.imagined, args.demos, args.ldm) for idm in args.idms}, indent=1))


if __name__ == "__main__":
    main()
