"""``videoworld train | tokenize | presets | ablate | report | eval ...``: training, tokenizing, ablations,
the run report and the evaluations (each command imports what it uses: see ``cli.py``)."""

from __future__ import annotations

import sys
from pathlib import Path

from .cli_gobench import _print_json, _register_neural_players, _shard


EXCLUDE_HELP = ("a game store (a model's training games): leave out the test positions whose state occurs in it, "
                "as the test set was built disjoint from its own training games")


def cmd_ablate(args) -> int:
    from .train.ablate import AblationConfig, ablate

    _register_neural_players()
    steps = (("tokenizer", args.tokenizer_steps), ("ldm", args.ldm_steps), ("transformer", args.transformer_steps))
    cfg = AblationConfig(gobench=args.gobench, preset=args.preset, steps=steps, eval_positions=args.positions,
                         tokenizer=args.tokenizer, games=args.games)
    import contextlib

    with contextlib.redirect_stdout(sys.stderr) if args.json else contextlib.nullcontext():  # stdout: the JSON only
        res = ablate(cfg, args.vary, args.out)
    if args.json:
        _print_json(res["rows"])
    else:
        print(res["markdown"])
    return 0


def cmd_report(args) -> int:
    from .train.run_report import write_run_report

    _register_neural_players()
    res = write_run_report(args.run_dir, probes=not args.no_probes, oracle=None if args.oracle == "none" else args.oracle,
                           positions=args.positions, progress=False)
    if args.json:
        _print_json(res)
    else:
        im = res.get("imagination")
        if im:
            print(f"imagination: {im['positions']} positions, imagined move readable {100 * im['first_readable_rate']:.0f}%, "
                  f"reply readable {100 * im['reply_readable_rate']:.0f}%")
        for label, m in res.get("intervention", {}).items():
            print(f"intervention ({label}): legal {100 * m['legal_rate']:.0f}%, best-action {100 * m['action_accuracy']:.0f}%")
        print(f"markdown: {res['markdown']}")
        print(f"report: {res['html']}")
    return 0


def cmd_train(args) -> int:
    from .train.recipes import get_recipe, run

    data = {"layout": args.layout, "context": args.context, "vocab": args.vocab, "labelled": args.labelled,
            "target": args.target, "dedup": args.dedup or None, "context_codes": args.context_codes,
            "loss_balance": args.loss_balance, "symmetries": args.symmetries or None,
            "relative": args.relative or None, "shift": args.shift,
            "plan_head": args.plan_head or None, "imagined": args.imagined, "imagined_rate": args.imagined_rate}
    recipe = get_recipe(args.task, args.preset, data=data, steps=args.steps, batch_size=args.batch_size, lr=args.lr,
                        seed=args.seed, workers=args.workers, compile=args.compile or None,
                        ckpt_every=args.ckpt_every, eval_every=args.eval_every, log_every=args.log_every,
                        keep_checkpoints=args.keep_checkpoints, **({} if args.bf16 == "auto" else {"bf16": args.bf16 == "1"}))
    summary = run(args.task, recipe, args.data, args.out, val_data=args.val_data, resume=args.resume,
                  device=args.device, progress=not args.no_progress, preset=args.preset, ldm=args.ldm)
    if args.json:
        _print_json(summary)
    return 0


def cmd_tokenize(args) -> int:
    from .data.tokens import tokenize
    from .models.checkpoint import load_model, resolve_checkpoint

    dev = args.device or ("cuda" if _cuda() else "cpu")
    tok, _ = load_model(args.tokenizer, kind="tokenizer", device=dev)
    ldm = load_model(args.ldm, kind="ldm", device=dev)[0] if args.ldm else None
    sources = {"tokenizer": str(resolve_checkpoint(args.tokenizer).resolve()),
               "ldm": str(resolve_checkpoint(args.ldm).resolve()) if args.ldm else None}
    res = tokenize(tok, ldm, args.data, args.out, args.batch_size, dev, sources, progress=not args.no_progress,
                   target=args.target, max_games=args.max_games, context_depth=args.context_depth,
                   colours=args.colours, shard=args.shard, codes_from=args.codes_from)
    if args.json:
        _print_json(res)
    else:
        print(f"tokenized {res['games']} games ({res['tokenized_now']} now) into {args.out}")
    return 0


def _cuda() -> bool:
    import torch

    return torch.cuda.is_available()


def cmd_eval_gobench(args) -> int:
    from .eval.gobench import evaluate_player, metrics_markdown
    from .go.players import make_player
    from .io import write_json_atomic, write_text_atomic

    _register_neural_players()
    player = make_player(args.player, seed=args.seed)
    try:
        res = evaluate_player(player, args.testset, limit=args.limit, progress=not args.no_progress,
                              exclude_games=args.exclude_games)
    finally:
        player.close()
    if args.out:
        write_json_atomic(Path(args.out) / "metrics.json", res)
        write_text_atomic(Path(args.out) / "metrics.md", metrics_markdown(res))
    if args.json:
        _print_json(res)
    else:
        print(metrics_markdown(res))
    return 0


def cmd_eval_curve(args) -> int:
    from .eval.curve import learning_curve, run_player_kind

    layout = run_player_kind(args.run)
    rows = learning_curve(args.run, layout, args.testset, args.options, args.limit, args.seed,
                          exclude_games=args.exclude_games)
    if args.json:
        _print_json(rows)
    for r in [] if args.json else rows:
        print(f"step {r['step']:6d}  minutes {r['minutes']}  tokens {r['tokens']:>10d}  legal(first) {r['legal_rate_first_sample']}  "
              f"best-action {r['action_accuracy']:.3f}  action-value {r['action_value']}")
    if args.figure:
        from .eval.curve import curve_figure, curves_beside

        path = curve_figure(curves_beside(args.name or Path(args.run).name, rows, args.beside), args.figure)
        if not args.json:
            print(f"figure: {path}")
    return 0


def cmd_presets(args) -> int:
    from .train.recipes import describe_presets

    print("\n".join(describe_presets()))
    return 0


def cmd_eval_frames(args) -> int:
    from .data.clips import GoClipDataset
    from .eval.frames import evaluate_ldm, evaluate_tokenizer
    from .models.checkpoint import load_model

    model, _ = load_model(args.checkpoint, kind=args.what, device=args.device)
    horizon = model.cfg.horizon if args.what == "ldm" else 0
    drawn = {"perspective": model.cfg.perspective} if args.what == "ldm" else {}
    ds = GoClipDataset(args.data, horizon=horizon, size=model.cfg.image_size, **drawn)
    if args.what == "ldm":
        table = None
        if args.table_data:  # the first code as a move name, read by a table of training clips
            from .eval.frames import first_codes_and_moves

            train = GoClipDataset(args.table_data, horizon=horizon, size=model.cfg.image_size, **drawn)
            table = first_codes_and_moves(model, train, args.batch_size, args.device, limit=args.table_limit)
        res = evaluate_ldm(model, ds, args.batch_size, args.device, limit=args.limit, table=table)
    else:
        res = evaluate_tokenizer(model, ds, args.batch_size, args.device, limit=args.limit)
    if args.json:
        _print_json(res)
    else:
        for k, v in res.items():
            if k != "by_position":
                print(f"{k:22s} {v:.4f}" if isinstance(v, float) else f"{k:22s} {v}")
    return 0


def _add_train_parser(sub) -> None:
    """``videoworld train TASK``: one trainer for every model."""
    x = sub.add_parser("train", help="train a model with the one trainer (resumable, torchrun-ready)")
    x.add_argument("task", choices=["tokenizer", "ldm", "transformer", "idm", "policy", "robot_tokenizer",
                                     "robot_ldm", "robot_transformer", "robot_idm", "robot_bc"])
    x.add_argument("--preset", default="tiny")
    x.add_argument("--data", "--tokens", dest="data", required=True,
                   help="game store folder (tokenizer, ldm) or token folder (transformer: `videoworld tokenize`)")
    x.add_argument("--val-data", "--val-tokens", dest="val_data", default=None,
                   help="held-out games / tokens (default: the last 10%% of --data)")
    x.add_argument("--layout", choices=["videoworld", "video", "state", "codes-only", "actions"], default=None,
                   help="transformer sequence layout (default videoworld)")
    x.add_argument("--context", type=int, default=None, help="transformer: steps per window (Go: 6)")
    x.add_argument("--vocab", choices=["compact", "digits", "cells", "full"], default=None,
                   help="transformer: codes seen in training, every frame code by its FSQ digits, a token per frame "
                        "slot and code (a tokenizer with a token on every intersection), or both codebooks")
    x.add_argument("--ldm", default=None, help="idm: the frozen LDM whose codes it reads")
    x.add_argument("--labelled", type=int, default=None, help="idm: games with move labels to train on")
    x.add_argument("--target", choices=["played", "oracle"], default=None,
                   help="next frame: the move played, or the oracle's best (labelled store / oracle tokens)")
    x.add_argument("--dedup", action="store_true", help="transformer: one window per (board, side, target move)")
    x.add_argument("--loss-balance", choices=["tokens", "parts", "codes"], default=None,
                   help="transformer: every loss token alike (default), the step's codes and frame alike, or "
                        "the codes alone (the frames are context; with --plan-head: the plan alone)")
    x.add_argument("--symmetries", action="store_true",
                   help="transformer, state layout: one random board symmetry (of 8) per batch")
    x.add_argument("--relative", action="store_true",
                   help="transformer: boards as the side to move sees them (state: empty / own / other; video "
                        "layouts: each window drawn with its first side to move as black, from the tokens' "
                        "colour-swapped twin)")
    x.add_argument("--context-codes", choices=["play", "future"], default=None,
                   help="transformer: context codes as a player computes them (default), or from the true future "
                        "(the leaky ablation)")
    x.add_argument("--plan-head", action="store_true",
                   help="robot_transformer, actions layout: each step's H x 7 actions regressed at its <act> token "
                        "(one forward a plan) instead of written as action tokens")
    x.add_argument("--shift", type=int, default=None,
                   help="robot_bc, robot_transformer with camera frames (preset cpu-oracle): each training frame "
                        "shifted by up to N pixels (edges replicated)")
    x.add_argument("--imagined", default=None,
                   help="robot_idm: imagined clips (`videoworld robot imagine`): train on their episodes with the "
                        "frame and codes the transformer imagined, as a policy's IDM reads them at play")
    x.add_argument("--imagined-rate", type=float, default=None,
                   help="robot_idm with --imagined: the share of training items read from them (default 1)")
    x.add_argument("--out", required=True, help="run folder")
    x.add_argument("--resume", action="store_true", help="continue the run in --out from its last checkpoint")
    x.add_argument("--steps", type=int)
    x.add_argument("--batch-size", type=int)
    x.add_argument("--lr", type=float)
    x.add_argument("--seed", type=int)
    x.add_argument("--workers", type=int)
    x.add_argument("--ckpt-every", type=int)
    x.add_argument("--eval-every", type=int)
    x.add_argument("--keep-checkpoints", type=int,
                   help="how many of the latest checkpoints are kept (older ones removed; keep those that token "
                        "folders or players name, e.g. an LDM's)")
    x.add_argument("--log-every", type=int)
    x.add_argument("--compile", action="store_true")
    x.add_argument("--bf16", choices=["auto", "0", "1"], default="auto",
                   help="bfloat16 autocast: auto (where the hardware has bfloat16 instructions), 0 or 1")
    x.add_argument("--device", default=None)
    x.add_argument("--no-progress", action="store_true")
    x.add_argument("--json", action="store_true")
    x.set_defaults(fn=cmd_train)


def add_training_parsers(sub) -> None:
    """The subcommands for training, tokenizing, presets and ablations."""
    x = sub.add_parser("ablate", help="train and evaluate variants of the pipeline, one table (resumable)")
    x.add_argument("--gobench", required=True, help="a Video-GoBench folder (train/, test_games/, testset/)")
    x.add_argument("--vary", action="append", required=True,
                   help="STAGE.FIELD=V1,V2 (e.g. ldm.horizon=1,3,5, transformer.layout=videoworld,codes-only) or data=DIR1,DIR2")
    x.add_argument("--out", required=True)
    x.add_argument("--preset", default="tiny")
    x.add_argument("--tokenizer", default=None, help="a trained tokenizer run to share (else one is trained)")
    x.add_argument("--tokenizer-steps", type=int, default=None)
    x.add_argument("--ldm-steps", type=int, default=None)
    x.add_argument("--transformer-steps", type=int, default=None)
    x.add_argument("--positions", type=int, default=None, help="test positions to evaluate (default all)")
    x.add_argument("--games", type=int, default=None, help="training games tokenized (a prefix of the store; default all)")
    x.add_argument("--json", action="store_true")
    x.set_defaults(fn=cmd_ablate)

    _add_train_parser(sub)

    x = sub.add_parser("tokenize", help="run the frozen tokenizer (and LDM) over a game store once")
    x.add_argument("--tokenizer", required=True, help="tokenizer checkpoint (file, checkpoint or run folder)")
    x.add_argument("--ldm", default=None, help="LDM checkpoint (needed for the videoworld and codes-only layouts)")
    x.add_argument("--data", required=True, help="game store folder")
    x.add_argument("--out", required=True, help="token folder (resumable)")
    x.add_argument("--target", choices=["played", "oracle"], default="played",
                   help="oracle: also tokenize each position's oracle step (store labelled by gobench annotate)")
    x.add_argument("--max-games", type=int, default=None, help="only the first shards holding >= this many games")
    x.add_argument("--context-depth", type=int, default=None,
                   help="steps back whose play-time codes are kept (default H-1; windows of K steps need K-1)")
    x.add_argument("--colours", choices=["played", "swapped", "both"], default="played",
                   help="frames as played, drawn with black and white exchanged, or both (the swapped twin in "
                        "OUT/swapped: what --relative video layouts read)")
    x.add_argument("--shard", type=_shard, default=(0, 1),
                   help="i/n: only the store shards k with k %% n == i (n jobs into one --out, side by side)")
    x.add_argument("--codes-from", default=None,
                   help="with --colours swapped and no --ldm: take the LDM codes from this played token folder of the "
                        "same games (made by an LDM of perspective mover, whose codes both colourings share)")
    x.add_argument("--batch-size", type=int, default=64)
    x.add_argument("--device", default=None)
    x.add_argument("--no-progress", action="store_true")
    x.add_argument("--json", action="store_true")
    x.set_defaults(fn=cmd_tokenize)

    x = sub.add_parser("presets", help="list the training presets with parameter counts")
    x.set_defaults(fn=cmd_presets)


def add_evaluation_parsers(sub) -> None:
    """The subcommands for the run report and the evaluations."""
    x = sub.add_parser("report", help="one self-contained HTML page (and Markdown) for a run folder")
    x.add_argument("run_dir", help="a folder as `make demo` writes it (demo_out)")
    x.add_argument("--no-probes", action="store_true", help="only collect what is there (no generation, no probes)")
    x.add_argument("--oracle", default="auto", help="oracle for the imagined replies (default gnugo:10 if found; none)")
    x.add_argument("--positions", type=int, default=12, help="test positions for the imagination probe")
    x.add_argument("--json", action="store_true")
    x.set_defaults(fn=cmd_report)

    ev = sub.add_parser("eval", help="evaluate a model")
    es = ev.add_subparsers(dest="what", required=True)
    for what in ("tokenizer", "ldm"):
        x = es.add_parser(what, help=f"{what}: reconstruction, board recovery, code usage on held-out games")
        x.add_argument("--checkpoint", required=True, help="model.safetensors, a checkpoint or a run folder")
        x.add_argument("--data", required=True, help="game store folder")
        x.add_argument("--limit", type=int, default=None, help="evaluate this many evenly spaced items")
        x.add_argument("--batch-size", type=int, default=32)
        x.add_argument("--device", default="cpu")
        x.add_argument("--json", action="store_true")
        if what == "ldm":
            x.add_argument("--table-data", default=None,
                           help="training games: also read each held-out clip's move from its first code alone, by "
                                "a table of the moves played under each code in these games")
            x.add_argument("--table-limit", type=int, default=4000, help="training clips for that table")
        x.set_defaults(fn=cmd_eval_frames)
    x = es.add_parser("gobench", help="legal rate, best-action accuracy, action-value of a player on a test set")
    x.add_argument("--player", required=True, help="any player spec: gnugo:10, videoworld:RUN, state:RUN, ...")
    x.add_argument("--testset", required=True)
    x.add_argument("--limit", type=int, default=None)
    x.add_argument("--exclude-games", default=None, help=EXCLUDE_HELP)
    x.add_argument("--seed", type=int, default=0)
    x.add_argument("--out", default=None, help="write metrics.json and metrics.md here")
    x.add_argument("--no-progress", action="store_true")
    x.add_argument("--json", action="store_true")
    x.set_defaults(fn=cmd_eval_gobench)
    x = es.add_parser("curve", help="learning curve: Video-GoBench metrics of every checkpoint of a transformer or policy run")
    x.add_argument("--run", required=True, help="transformer or policy run folder")
    x.add_argument("--testset", required=True)
    x.add_argument("--options", default="", help="player options for every checkpoint, e.g. @reader=idm@idm=RUN")
    x.add_argument("--limit", type=int, default=200, help="test positions per checkpoint")
    x.add_argument("--exclude-games", default=None, help=EXCLUDE_HELP)
    x.add_argument("--seed", type=int, default=0)
    x.add_argument("--figure", default=None, help="also plot the curve (PNG) against training minutes ...")
    x.add_argument("--name", default=None, help="the run's label on the figure (default: its folder's name)")
    x.add_argument("--beside", action="append", default=[], metavar="NAME=RUN",
                   help="... beside another run's curve (its curve.json from an earlier `eval curve`); repeatable")
    x.add_argument("--json", action="store_true")
    x.set_defaults(fn=cmd_eval_curve)
