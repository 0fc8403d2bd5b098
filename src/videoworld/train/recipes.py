"""Named training recipes: for each task, presets of (model config, train config, data config).

``tiny`` runs in minutes on a laptop CPU (tests, ``make demo``); ``small`` is a single-GPU model;
``paper`` follows the paper's supplementary table (SPEC.md): LDM AdamW lr 5.4e-5, wd 0.01, betas
(0.5, 0.9), batch 16, warmup 3e4, 1e5 iterations.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass, replace

from ..errors import BadValue
from ..models import idm, ldm, policy, robot_bc, robot_idm, tokenizer, transformer
from ..models.checkpoint import model_kinds
from ..registry import Registry
from .robot_tasks import ROBOT_TASKS
from .tasks import TASKS, DataConfig
from .trainer import TrainConfig, fit


@dataclass(frozen=True)
class Recipe:
    model: object
    train: TrainConfig
    data: DataConfig


RECIPES = {
    "tokenizer": {
        "tiny": Recipe(tokenizer.PRESETS["tiny"],
                       TrainConfig(steps=3000, batch_size=32, lr=2e-3, warmup=50, ckpt_every=500, eval_every=500),
                       DataConfig(image_size=32, synthetic=50_000)),
        "small": Recipe(tokenizer.PRESETS["small"],
                        TrainConfig(steps=20_000, batch_size=64, lr=1e-3, warmup=500, ckpt_every=2000, eval_every=1000),
                        DataConfig(image_size=64, synthetic=200_000)),
        "paper": Recipe(tokenizer.PRESETS["paper"],
                        TrainConfig(steps=100_000, batch_size=64, lr=1e-4, warmup=5000, betas=(0.5, 0.9),
                                    weight_decay=0.01, ckpt_every=5000, eval_every=5000),
                        DataConfig(image_size=256)),
    },
    "ldm": {
        "tiny": Recipe(ldm.PRESETS["tiny"],
                       TrainConfig(steps=1000, batch_size=16, lr=2e-3, warmup=50, ckpt_every=250, eval_every=250),
                       DataConfig(image_size=32, horizon=5)),
        "small": Recipe(ldm.PRESETS["small"],
                        TrainConfig(steps=20_000, batch_size=32, lr=5e-4, warmup=1000, ckpt_every=2000, eval_every=1000),
                        DataConfig(image_size=64, horizon=5)),
        "paper": Recipe(ldm.PRESETS["paper"],
                        TrainConfig(steps=100_000, batch_size=16, lr=5.4e-5, warmup=30_000, betas=(0.5, 0.9),
                                    weight_decay=0.01, ckpt_every=5000, eval_every=5000),
                        DataConfig(image_size=256, horizon=5)),
    },
    # transformer: the paper's Go settings (AdamW lr 3e-4, betas (0.9, 0.98), no weight decay, batch 256,
    # warmup 3e4, 1e6 iterations); vocab_size and block_size come from the token data
    "transformer": {
        "tiny": Recipe(transformer.PRESETS["tiny"],
                       TrainConfig(steps=400, batch_size=16, lr=1e-3, warmup=40, betas=(0.9, 0.98), ckpt_every=200,
                                   eval_every=200),
                       DataConfig(context=6)),
        **{name: Recipe(transformer.PRESETS[name],
                        TrainConfig(steps=1_000_000, batch_size=256, lr=3e-4, warmup=30_000, betas=(0.9, 0.98),
                                    ckpt_every=10_000, eval_every=10_000),
                        DataConfig(context=6, vocab="full")) for name in ("50m", "150m", "300m")},
    },
    "idm": {
        "tiny": Recipe(idm.PRESETS["tiny"],
                       TrainConfig(steps=500, batch_size=32, lr=1e-3, warmup=20, ckpt_every=250, eval_every=250),
                       DataConfig(image_size=32, horizon=5, labelled=20)),
        "paper": Recipe(idm.PRESETS["paper"],
                        TrainConfig(steps=50_000, batch_size=256, lr=1e-4, warmup=1000, ckpt_every=5000, eval_every=5000),
                        DataConfig(image_size=256, horizon=5, labelled=10_000)),
    },
    # the reference learner (models.policy): the true board -> the move played; `cpu` trains in ~8-10 min on
    # 2 AVX2 cores (AdamW 2e-3, cosine, batch 256: ~1.3 epochs of the cpu benchmark's 199k positions)
    "policy": {
        "tiny": Recipe(policy.PRESETS["tiny"],
                       TrainConfig(steps=200, batch_size=64, lr=2e-3, warmup=20, weight_decay=1e-4, ckpt_every=100,
                                   eval_every=100),
                       DataConfig()),
        "cpu": Recipe(policy.PRESETS["cpu"],
                      TrainConfig(steps=1000, batch_size=256, lr=2e-3, warmup=50, weight_decay=1e-4, ckpt_every=125,
                                  eval_every=250, eval_batches=4, keep_checkpoints=8),
                      DataConfig()),
    },
    # robots (paper Sec. 5): tokenizer and LDM (H = 10) on the static camera, the transformer conditioned on
    # the instruction (steps H apart, context 3 steps), the IDM on the labelled subset
    "robot_tokenizer": {
        "tiny": Recipe(tokenizer.PRESETS["tiny"],
                       TrainConfig(steps=1500, batch_size=32, lr=2e-3, warmup=50, ckpt_every=500, eval_every=500),
                       DataConfig(image_size=32, horizon=0)),
        "paper": Recipe(tokenizer.PRESETS["paper"],
                        TrainConfig(steps=100_000, batch_size=64, lr=1e-4, warmup=5000, betas=(0.5, 0.9),
                                    weight_decay=0.01, ckpt_every=5000, eval_every=5000),
                        DataConfig(image_size=256, horizon=0)),
    },
    "robot_transformer": {
        "tiny": Recipe(transformer.PRESETS["tiny"],
                       TrainConfig(steps=1500, batch_size=16, lr=1e-3, warmup=50, betas=(0.9, 0.98), ckpt_every=500,
                                   eval_every=500),
                       DataConfig(context=3, layout="videoworld")),
        **{name: Recipe(transformer.PRESETS[name],
                        TrainConfig(steps=200_000, batch_size=128, lr=3e-4, warmup=5000, betas=(0.9, 0.98),
                                    ckpt_every=10_000, eval_every=5000),
                        DataConfig(context=3, layout="videoworld", vocab="full")) for name in ("50m", "300m")},
    },
    "robot_ldm": {
        "tiny": Recipe(replace(ldm.PRESETS["tiny"], horizon=10),
                       TrainConfig(steps=600, batch_size=8, lr=2e-3, warmup=30, ckpt_every=200, eval_every=200),
                       DataConfig(image_size=32, horizon=10)),
        "paper": Recipe(replace(ldm.PRESETS["paper"], horizon=10),
                        TrainConfig(steps=100_000, batch_size=16, lr=5.4e-5, warmup=30_000, betas=(0.5, 0.9),
                                    weight_decay=0.01, ckpt_every=5000, eval_every=5000),
                        DataConfig(image_size=256, horizon=10)),
    },
    "robot_idm": {
        "tiny": Recipe(robot_idm.PRESETS["tiny"],
                       TrainConfig(steps=600, batch_size=16, lr=1e-3, warmup=30, ckpt_every=200, eval_every=200),
                       DataConfig(image_size=32, horizon=10)),
        "paper": Recipe(robot_idm.PRESETS["paper"],
                        TrainConfig(steps=50_000, batch_size=128, lr=1e-4, warmup=1000, ckpt_every=5000,
                                    eval_every=5000),
                        DataConfig(image_size=256, horizon=10)),
    },
}
# the `cpu` recipe (runs/cpu_recipe.sh, 2 cores): the tiny models, trained longer on the cpu Video-GoBench;
# windows of 2 steps (the authors' release uses one step of context; a second frame shows who moved last)
RECIPES["tokenizer"]["cpu"] = RECIPES["tokenizer"]["tiny"]
# ... with a token on each intersection (36 px, 9 x 9 tokens of 3 codes): frames that read as cells
RECIPES["tokenizer"]["cpu-points"] = replace(RECIPES["tokenizer"]["tiny"], model=tokenizer.PRESETS["points"],
                                             data=replace(RECIPES["tokenizer"]["tiny"].data, image_size=36))
RECIPES["tokenizer"]["cpu-points9"] = replace(RECIPES["tokenizer"]["cpu-points"], model=tokenizer.PRESETS["points9"])
RECIPES["ldm"]["cpu"] = replace(RECIPES["ldm"]["tiny"], train=replace(RECIPES["ldm"]["tiny"].train, steps=1200,
                                                                      ckpt_every=400, eval_every=400))
# ... with the pixels that change (the move's stone, captures) weighing 31x in the loss: codes that name the move
RECIPES["ldm"]["cpu-moves"] = replace(RECIPES["ldm"]["cpu"], model=replace(RECIPES["ldm"]["cpu"].model, change_weight=30.0))
# ... on 36 px frames: the 9 x 9 feature grid falls on the 9 x 9 intersections (32 px gives 8 x 8 features that
# straddle them), so a query can find the new stone at its own key
RECIPES["ldm"]["cpu-points"] = replace(RECIPES["ldm"]["cpu"], model=replace(RECIPES["ldm"]["cpu"].model, image_size=36),
                                       data=replace(RECIPES["ldm"]["cpu"].data, image_size=36))
# ... and the key's position in the queries' values: a code can name the point where the stone went
RECIPES["ldm"]["cpu-points-pos"] = replace(RECIPES["ldm"]["cpu-points"],
                                           model=replace(RECIPES["ldm"]["cpu-points"].model, value_position=True))
# ... with FSQ levels (9, 9, 5, 5) in place of (8, 8, 8, 5, 5, 5): two digits of nine values each, as many as the
# board's rows and columns (2,025 codes: a code can be a point and little else)
RECIPES["ldm"]["cpu-points-grid"] = replace(RECIPES["ldm"]["cpu-points-pos"],
                                            model=replace(RECIPES["ldm"]["cpu-points-pos"].model, levels=(9, 9, 5, 5)))
# ... with the changed pixels weighing 1 + w, those the target changes and those the reconstruction draws alike
# (a missed stone and a stone drawn where none came cost the same: "either"); at 36 px a black move changes 4
# pixels, so plain MSE barely sees it
for w in (10, 30):
    RECIPES["ldm"][f"cpu-points-either{w}"] = replace(
        RECIPES["ldm"]["cpu-points-pos"],
        model=replace(RECIPES["ldm"]["cpu-points-pos"].model, change_weight=float(w), change_mask="either"))
# ... with the encoder reading where a frame changed whatever the colour (``change_input``): the LDMs above give
# black's moves the codes of frames where nothing changed
for name, base in (("cpu-points-where", "cpu-points-pos"), ("cpu-points-where30", "cpu-points-either30")):
    RECIPES["ldm"][name] = replace(RECIPES["ldm"][base], model=replace(RECIPES["ldm"][base].model, change_input=True))
# ... with each move weighing the same whatever its colour (``change_mask="move"``; at w = 0.3 a missed stone costs
# ~17x a copied frame's MSE, at 0.1 ~6x)
for name, w in (("cpu-points-move", 0.3), ("cpu-points-move-light", 0.1)):
    RECIPES["ldm"][name] = replace(RECIPES["ldm"]["cpu-points-pos"],
                                   model=replace(RECIPES["ldm"]["cpu-points-pos"].model, change_weight=w, change_mask="move"))
# ... on 72 px frames (a third downsampling keeps the 9 x 9 feature grid): a black stone changes ~7x the pixels
# it changes at 36 px
RECIPES["ldm"]["cpu-points72-move"] = replace(
    RECIPES["ldm"]["cpu-points-move"],
    model=replace(RECIPES["ldm"]["cpu-points-move"].model, image_size=72, channel_mult=(1, 1, 2, 4)),
    data=replace(RECIPES["ldm"]["cpu-points-move"].data, image_size=72))
# ... with each query starting from where its frame changed, pooled by the change's share (``change_pool``)
RECIPES["ldm"]["cpu-points-move-pool"] = replace(
    RECIPES["ldm"]["cpu-points-move"], model=replace(RECIPES["ldm"]["cpu-points-move"].model, change_pool=True))
# ... with the encoder reading where a frame changed and each code scaled to unit RMS per clip (``code_scale``)
RECIPES["ldm"]["cpu-points-move-clip"] = replace(
    RECIPES["ldm"]["cpu-points-move"],
    model=replace(RECIPES["ldm"]["cpu-points-move"].model, change_input=True, code_scale="batch+clip"))
# ... with each clip drawn from its mover's side, that side white (``perspective="mover"``): every first move is a
# white stone, the colour the LDMs above learn (90% of white's moves, 0% of black's)
for name, base in (("cpu-points-mover", "cpu-points-pos"), ("cpu-points-move-pool-mover", "cpu-points-move-pool")):
    RECIPES["ldm"][name] = replace(RECIPES["ldm"][base], model=replace(RECIPES["ldm"][base].model, perspective="mover"))
# ... with FSQ levels (10, 10): 100 codes, as few as the moves (81 points and the pass) leave room for, the lead that a
# code would then say where the stone went and little else; measured, it does not: code 1 alone names 22% of the
# moves against 54-70% with 64,000 codes, a code reused across points that the frame tells apart (RESULTS.md)
RECIPES["ldm"]["cpu-points-mover-100"] = replace(
    RECIPES["ldm"]["cpu-points-mover"], model=replace(RECIPES["ldm"]["cpu-points-mover"].model, levels=(10, 10)))
RECIPES["transformer"]["cpu"] = Recipe(transformer.PRESETS["tiny"],
                                       TrainConfig(steps=3000, batch_size=32, lr=1e-3, warmup=100, betas=(0.9, 0.98),
                                                   ckpt_every=750, eval_every=750, keep_checkpoints=8),
                                       DataConfig(context=2))
# the same with positions that know the board (a learned attention bias per board offset; state layout only)
RECIPES["transformer"]["cpu-board"] = replace(RECIPES["transformer"]["cpu"],
                                              model=replace(transformer.PRESETS["tiny"], board_bias=9))
# ... and the move read at the cells (a per-point head over the board's last-layer states; state layout only)
RECIPES["transformer"]["cpu-point"] = replace(RECIPES["transformer"]["cpu"],
                                              model=replace(transformer.PRESETS["tiny"], board_bias=9, point_head=9))
# ... and each board read whole (its cells see each other; with --loss-balance codes, the boards are context)
RECIPES["transformer"]["cpu-point-whole"] = replace(
    RECIPES["transformer"]["cpu"], model=replace(transformer.PRESETS["tiny"], board_bias=9, point_head=9, whole_frames=True))
# ... and the cells' embeddings shared by value and by point (what a cell holds, learned once for the board)
RECIPES["transformer"]["cpu-cells"] = replace(
    RECIPES["transformer"]["cpu"], model=replace(transformer.PRESETS["tiny"], board_bias=9, point_head=9, whole_frames=True,
                                                 cell_embed=9))
# ... and the board-offset bias starting local (-distance / 2^h per head, ALiBi's slopes over the board)
RECIPES["transformer"]["cpu-local"] = replace(
    RECIPES["transformer"]["cpu-cells"], model=replace(RECIPES["transformer"]["cpu-cells"].model, local_bias=1.0))
# the same positions for the frames of the points tokenizer (--vocab cells: a token per intersection and code): the
# board-offset bias starting local and the shared cell embeddings; the frames are targets there (no whole frames),
# and what follows them are latent codes (no point head)
RECIPES["transformer"]["cpu-local-frames"] = replace(
    RECIPES["transformer"]["cpu"], model=replace(transformer.PRESETS["tiny"], board_bias=9, cell_embed=9, local_bias=1.0))
# the first latent code read at the frame (models.code_pointer): the 4 x 4 frames' slots, or the points tokenizer's cells
RECIPES["transformer"]["cpu-pointer"] = replace(RECIPES["transformer"]["cpu"],
                                                model=replace(transformer.PRESETS["tiny"], code_pointer=16))
RECIPES["transformer"]["cpu-local-frames-pointer"] = replace(
    RECIPES["transformer"]["cpu-local-frames"],
    model=replace(RECIPES["transformer"]["cpu-local-frames"].model, code_pointer=81))
# ... each code pointing at the slots that change in >= 90% of its steps (on held-out cells steps 81% of the table's
# mass on the move's own point, against 30% for the shares; RESULTS.md)
for _name in ("cpu-pointer", "cpu-local-frames-pointer"):
    _r = RECIPES["transformer"][_name]
    RECIPES["transformer"][f"{_name}-sharp"] = replace(_r, model=replace(_r.model, code_min_rate=0.9))
# ... each target's loss over the ids its slot samples from at play (``slot_loss``: a cell's values, the codes), the
# head run on that range alone
for _name in ("cpu", "cpu-pointer", "cpu-local-frames", "cpu-local-frames-pointer", "cpu-pointer-sharp",
              "cpu-local-frames-pointer-sharp"):
    _r = RECIPES["transformer"][_name]
    RECIPES["transformer"][f"{_name}-slots"] = replace(_r, model=replace(_r.model, slot_loss=True))
# ... the cell frames read whole and the loss on the codes alone, as the `state` layout's decision left its plateau:
# the frames are context, the move is what code 1 decodes to (players with reader=ldm, which sample the codes alone)
RECIPES["transformer"]["cpu-local-frames-pointer-whole-slots"] = replace(
    RECIPES["transformer"]["cpu-local-frames-pointer-slots"],
    model=replace(RECIPES["transformer"]["cpu-local-frames-pointer-slots"].model, whole_frames=True),
    data=replace(RECIPES["transformer"]["cpu-local-frames-pointer-slots"].data, loss_balance="codes"))
RECIPES["policy"]["cpu-linear"] = replace(RECIPES["policy"]["cpu"], model=policy.PRESETS["cpu-linear"])
RECIPES["idm"]["cpu"] = replace(RECIPES["idm"]["tiny"], train=replace(RECIPES["idm"]["tiny"].train, steps=1000),
                                data=replace(RECIPES["idm"]["tiny"].data, labelled=400))
RECIPES["idm"]["cpu-frames"] = replace(RECIPES["idm"]["cpu"], model=replace(RECIPES["idm"]["cpu"].model, horizon=0))
RECIPES["robot_transformer"]["paper"] = RECIPES["robot_transformer"]["300m"]  # the pipeline's "paper" preset
# the robots' reference learner (behaviour cloning with the IDM's backbone): the IDM's schedule, on the labelled
# subset's actions, and ``*-all`` on every demonstration's
RECIPES["robot_bc"] = {name: replace(RECIPES["robot_idm"][name], model=robot_bc.PRESETS[name]) for name in ("tiny", "paper")}
# ... and the CPU reference: the demos' own 64 px frames, a 4x wider network, 5x the steps of twice the batch, each
# training frame shifted by up to 4 pixels (closed loop in CALVIN 94% against 64% without, RESULTS.md)
RECIPES["robot_bc"]["cpu"] = Recipe(robot_bc.PRESETS["cpu"],
                                    TrainConfig(steps=3000, batch_size=32, lr=1e-3, warmup=100, ckpt_every=500,
                                                eval_every=250, keep_checkpoints=8),  # every one: the curve's
                                    DataConfig(image_size=64, horizon=10, shift=4))
for _name in ("tiny", "cpu", "paper"):
    _r = RECIPES["robot_bc"][_name]
    RECIPES["robot_bc"][f"{_name}-all"] = replace(_r, data=replace(_r.data, all_actions=True))
# the action-oracle at the reference's schedule: each step's H x 7 actions regressed at its <act> (plan head), the
# camera frame at 64 px read there by a ResNet-18 of the reference's width, shifted by up to 4 pixels in training
# (``cpu-oracle``); ``cpu-oracle-tokens``: the same without the camera frames (the scene as frame tokens only)
_oracle = Recipe(replace(transformer.PRESETS["tiny"], pixel_width=32),
                 TrainConfig(steps=2000, batch_size=16, lr=1e-3, warmup=100, betas=(0.9, 0.98), ckpt_every=500,
                             eval_every=500, keep_checkpoints=8),
                 DataConfig(context=3, layout="actions", plan_head=True, image_size=64, shift=4))
RECIPES["robot_transformer"]["cpu-oracle"] = _oracle
RECIPES["robot_transformer"]["cpu-oracle-tokens"] = replace(_oracle, model=transformer.PRESETS["tiny"],
                                                            data=replace(_oracle.data, shift=0))
# ... and ``cpu-oracle-pixels``: the scene read through the camera frames alone (every frame token read as one id;
# the frame tokens keep their next-token loss), as the reference reads it
RECIPES["robot_transformer"]["cpu-oracle-pixels"] = replace(_oracle, model=replace(_oracle.model, hide_frames=True))
# ... and ``cpu-oracle-camera``: the plan read from the state at <act> beside the camera frame's ResNet feature by
# the reference's MLP head (``plan_camera``), the frame's feature reaching the plan as it reaches the reference's
RECIPES["robot_transformer"]["cpu-oracle-camera"] = replace(_oracle, model=replace(_oracle.model, plan_camera=256))
# VideoWorld's IDM at the reference's recipe: the 64 px camera frame, a ResNet-18 of width 32, the two frames
# shifted together by up to 4 pixels, 3,000 steps x 32; x_{t+H} seen at the tiny tokenizer's 32 px, as imagined
RECIPES["robot_idm"]["cpu"] = Recipe(robot_idm.PRESETS["cpu"], RECIPES["robot_bc"]["cpu"].train,
                                     DataConfig(image_size=64, horizon=10, shift=4))
# the video-only baseline's IDM: the same recipes without latent codes
for _name in ("tiny", "cpu", "paper"):
    _r = RECIPES["robot_idm"][_name]
    RECIPES["robot_idm"][f"{_name}-video"] = replace(_r, model=replace(_r.model, use_codes=False))


def get_recipe(task: str, preset: str, data: dict | None = None, **overrides) -> Recipe:
    """The recipe ``task/preset`` with train-config overrides (``steps=``, ``batch_size=``, ``lr=``...)
    and data-config overrides in ``data`` (``layout``, ``context``, ``vocab``)."""
    if task not in RECIPES:
        raise BadValue(f"unknown task {task!r}; choose from {sorted(RECIPES)}")
    if preset not in RECIPES[task]:
        raise BadValue(f"unknown {task} preset {preset!r}; choose from {sorted(RECIPES[task])}")
    r = RECIPES[task][preset]
    over = {k: v for k, v in overrides.items() if v is not None}
    dover = {k: v for k, v in (data or {}).items() if v is not None}
    return replace(r, train=replace(r.train, **over), data=replace(r.data, **dover))


def describe_presets() -> list[str]:
    """One line per recipe with the model's parameter count."""
    lines = []
    width = max(len(name) for presets in RECIPES.values() for name in presets)
    for task, presets in RECIPES.items():
        for name, r in presets.items():
            if task in ("transformer", "robot_transformer"):
                n, what = transformer.non_embedding_params(r.model), "non-embedding"
            else:  # the model kind a task trains (robot_tokenizer trains a tokenizer)
                module = model_kinds()[ALL_TASKS.require(task).kind][1](r.model)
                n = sum(p.numel() for p in module.parameters())
                what = "board planes" if task == "policy" else f"{r.data.image_size} px"
            lines.append(f"{task:17s} {name:{width}s} {n / 1e6:6.2f}M params ({what})  "
                         f"{r.train.steps} steps x batch {r.train.batch_size}")
    return lines


# every trainable task: the Go ones (``train.tasks``) and the robot ones (``train.robot_tasks``)
ALL_TASKS: Registry[type] = Registry("task", entries={**TASKS, **ROBOT_TASKS})


def run(task: str, recipe: Recipe, data: str, out: str, val_data: str | None = None, resume: bool = False,
        device: str | None = None, progress: bool = True, preset: str = "custom", callback=None,
        ldm: str | None = None) -> dict:
    """Train one task under a recipe: the plain function behind ``videoworld train TASK``."""
    kw = {"ldm": str(ldm) if ldm else None} if task in ("idm", "robot_idm") else {}
    t = ALL_TASKS.require(task)(recipe.model, data=str(data), val_data=None if val_data is None else str(val_data),
                    dcfg=recipe.data, **kw)
    meta = {"preset": preset, "data": str(data), "val_data": val_data, "data_config": asdict(recipe.data)}
    return fit(t, recipe.train, out, resume=resume, device=device, meta=meta, progress=progress, callback=callback)
