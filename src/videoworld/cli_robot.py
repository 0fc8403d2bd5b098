"""``videoworld robot ...``: the robot environments' scripted experts and their demonstrations."""

from __future__ import annotations

import os
import sys

from .cli_gobench import _print_json, _report, _shard, _specs
from .errors import BadValue
from .robot.experts import CALVIN_ENVS, ENVS


def _progress(total: int, desc: str, show: bool = True):
    """A bar of episodes on stderr (``show=False``: none, for logs: ``--no-progress``) and its tick."""
    from tqdm import tqdm

    bar = tqdm(total=total, desc=desc, unit="episode", dynamic_ncols=True, file=sys.stderr, disable=not show)
    return bar, (lambda task, k: (bar.set_postfix_str(task), bar.update(1)))


def cmd_experts(args) -> int:
    from .robot.experts import env_tasks, expert_success

    tasks = _specs(args.tasks) if args.tasks else env_tasks(args.env)
    bar, tick = _progress(len(tasks) * args.episodes, f"experts ({args.env})", not args.no_progress)
    try:
        rates = expert_success(args.episodes, args.env, tasks, seed=args.seed, progress=tick)
    finally:
        bar.close()
    if args.json:
        _print_json({"env": args.env, "episodes": args.episodes, "tasks": rates})
    else:
        for t, r in rates.items():
            print(f"{t:20s} {100 * r:5.1f}% of {args.episodes}")
    return 0


def cmd_demos(args) -> int:
    from .robot.demos import record_demos
    from .robot.experts import env_tasks

    envs = _specs(args.env)
    tasks = _specs(args.tasks) if args.tasks else [t for e in envs for t in env_tasks(e)]
    i, n = args.shard
    mine = len(range(i, args.episodes, n))
    bar, tick = _progress(len(tasks) * mine, f"demos ({args.env}, shard {i}/{n})", not args.no_progress)
    try:
        meta = record_demos(args.out, tasks, args.episodes, labelled=args.labelled, image_size=args.image_size,
                            seed=args.seed, progress=tick, shard=args.shard, workers=args.workers or None,
                            env=envs[0] if len(envs) == 1 and envs[0] in CALVIN_ENVS else None)
    finally:
        bar.close()
    if not meta["recorded_now"]:
        return _report(args, meta, f"{args.out}: already holds these {meta['episodes']} demonstrations; nothing to do")
    return _report(args, meta, f"wrote {meta['episodes']} demonstrations ({meta['steps']} steps, {meta['labelled']} "
                               f"with usable actions, {meta['failed_dropped']} failed and dropped) to {args.out} "
                               "in CALVIN's format")


def cmd_merge_demos(args) -> int:
    from .robot.demos import merge_demos

    meta = merge_demos(args.out, args.shards)
    return _report(args, meta, f"merged {len(args.shards)} shards: {meta['episodes']} demonstrations "
                               f"({meta['steps']} steps, {meta['labelled']} labelled) in {args.out}")


def cmd_eval(args) -> int:
    from .robot.evaluate import evaluate_all
    from .robot.experts import env_tasks

    tasks = _specs(args.tasks) if args.tasks else env_tasks(args.env)
    if args.chains and args.env == "metaworld":
        raise BadValue("--chains runs on the tabletop and in CALVIN (Meta-World's tasks are separate scenes)")
    workers = args.workers or os.cpu_count() or 1
    bar, tick = _progress(len(tasks) * args.episodes + args.chains, f"eval {args.policy} ({args.env})",
                           not args.no_progress)
    try:
        res = {"env": args.env, "policy": args.policy, "workers": workers,
               **evaluate_all(args.env, args.policy, args.episodes, tasks, chains=args.chains, seed=args.seed,
                              chain_seed=args.seed + 1000, workers=workers, videos=args.videos,
                              image_size=args.image_size, max_steps=args.max_steps, progress=tick)}
    finally:
        bar.close()
    if args.json:
        _print_json(res)
    else:
        for t, r in res["tasks"].items():
            print(f"{t:20s} {100 * r['success']:5.1f}%  [{100 * r['low']:.0f}, {100 * r['high']:.0f}]  "
                  f"({r['episodes']} episodes, {r['mean_steps']:.0f} steps)")
        if "chains" in res:
            c = res["chains"]
            print(f"chains: average length {c['average_length']:.2f} [{c['average_length_low']:.2f}, "
                  f"{c['average_length_high']:.2f}] of {c['length']} ({c['chains']} chains)")
    return 0


def cmd_curve(args) -> int:
    from .robot.curve import robot_curve, robot_curve_figure
    from .robot.experts import env_tasks

    tasks = _specs(args.tasks) if args.tasks else env_tasks(args.env)

    def tick(step, row):
        if not args.json:
            print(f"step {step:6d}  minutes {row['minutes']}  val_loss {row.get('val_loss')}  success "
                  f"{100 * row['success']:.1f}% [{100 * row['success_ci'][0]:.0f}, {100 * row['success_ci'][1]:.0f}]"
                  f" ({row['episodes']} episodes)", flush=True)

    rows = robot_curve(args.run, args.policy, args.env, tasks, args.episodes, seed=args.seed,
                       max_steps=args.max_steps, workers=args.workers or os.cpu_count() or 1, progress=tick)
    if args.figure:
        from .eval.curve import curves_beside

        name = args.name or os.path.basename(os.path.normpath(args.run))
        path = robot_curve_figure(curves_beside(name, args.run, args.beside, read=lambda run: run), args.figure)
        if not args.json:
            print(f"figure: {path}")
    if args.json:
        _print_json(rows)
    return 0


def cmd_tokenize(args) -> int:
    import torch

    from .data.robot_tokens import tokenize_split
    from .models.checkpoint import load_model, resolve_checkpoint

    dev = args.device or ("cuda" if torch.cuda.is_available() else "cpu")
    tok = load_model(args.tokenizer, kind="tokenizer", device=dev)[0]
    ldm = load_model(args.ldm, kind="ldm", device=dev)[0]
    sources = {"tokenizer": str(resolve_checkpoint(args.tokenizer)), "ldm": str(resolve_checkpoint(args.ldm))}
    meta = tokenize_split(tok, ldm, args.data, args.out, sources, batch=args.batch_size, device=dev,
                          progress=not args.no_progress)
    return _report(args, meta, f"tokenized {meta['episodes']} episodes ({meta['steps']} steps, "
                               f"{meta['tokenized_now']} episodes now) into {args.out}")


def cmd_imagine(args) -> int:
    from .data.calvin import CalvinSplit
    from .models.checkpoint import resolve_checkpoint
    from .robot.imagine import imagine_split, parse_episodes
    from .robot.policy import TransformerPolicy

    pol = TransformerPolicy(args.run, None, temperature=args.temperature, device=args.device or "cpu", seed=args.seed,
                            reader=False)
    if pol.layout not in ("videoworld", "video"):
        raise BadValue(f"{args.run}: a {pol.layout} transformer imagines no frame (videoworld or video)")
    episodes = parse_episodes(args.episodes, len(CalvinSplit(args.data)))
    bar, _ = _progress(len(episodes), "imagine", not args.no_progress)
    with bar:
        meta = imagine_split(pol, args.data, episodes, args.out, str(resolve_checkpoint(args.run)),
                             batch=args.batch_size, progress=bar.update)
    return _report(args, meta, f"imagined {meta['clips']} clips of {len(episodes)} episodes into {args.out}")


def cmd_pipeline(args) -> int:
    from .robot.pipeline import RobotPipelineConfig, run_pipeline

    cfg = RobotPipelineConfig(tasks=_specs(args.tasks), episodes=args.episodes, labelled=args.labelled,
                              image_size=args.image_size, preset=args.preset, steps=args.steps, bc_preset=args.bc_preset,
                              oracle_preset=args.oracle_preset, idm_preset=args.idm_preset,
                              eval_episodes=args.eval_episodes, seed=args.seed, temperature=args.temperature,
                              eval_max_steps=args.eval_max_steps, vocab=args.vocab, view=args.view,
                              chains=args.chains, workers=args.workers or None, env=args.env)
    report = run_pipeline(cfg, args.out, progress=not args.no_progress)
    if args.json:
        _print_json(report)
    else:
        from .robot.pipeline import results_markdown

        print(results_markdown(report))
        print(f"results: {args.out}/results.md")
    return 0


def add_parser(sub) -> None:
    r = sub.add_parser("robot", help="robot environments: scripted experts, demonstrations (CALVIN format)")
    rs = r.add_subparsers(dest="robot_command", required=True, metavar="WHAT")
    x = rs.add_parser("experts", help="success rate of the scripted experts on every task")
    x.add_argument("--env", default="tabletop", choices=ENVS)
    x.add_argument("--episodes", type=int, default=10)
    x.add_argument("--tasks", default="", help="comma list (default: all of the environment's tasks)")
    x.add_argument("--seed", type=int, default=0)
    x.add_argument("--json", action="store_true")
    x.add_argument("--no-progress", action="store_true", help="no progress bar (logs)")
    x.set_defaults(fn=cmd_experts)
    x = rs.add_parser("demos", help="record expert demonstrations as video, written in CALVIN's on-disk format")
    x.add_argument("--env", default="tabletop",
                   help="tabletop, metaworld, both (tabletop,metaworld: joint data), or calvin (CALVIN's simulator)")
    x.add_argument("--episodes", type=int, default=10, help="per task")
    x.add_argument("--tasks", default="")
    x.add_argument("--out", required=True)
    x.add_argument("--labelled", type=int, default=0, help="episodes whose actions may be used (IDM training)")
    x.add_argument("--image-size", type=int, default=64)
    x.add_argument("--seed", type=int, default=0)
    x.add_argument("--shard", type=_shard, default=(0, 1), help="i/n: record episodes k with k %% n == i")
    x.add_argument("--workers", type=int, default=0, help="processes (0: every core)")
    x.add_argument("--json", action="store_true")
    x.add_argument("--no-progress", action="store_true", help="no progress bar (logs)")
    x.set_defaults(fn=cmd_demos)
    x = rs.add_parser("merge-demos", help="merge the folders of `robot demos --shard i/n` (i = 0..n-1) into one split")
    x.add_argument("shards", nargs="+")
    x.add_argument("--out", required=True)
    x.add_argument("--json", action="store_true")
    x.set_defaults(fn=cmd_merge_demos)
    x = rs.add_parser("tokenize", help="run the frozen tokenizer and robot LDM once over a CALVIN-format split")
    x.add_argument("--tokenizer", required=True)
    x.add_argument("--ldm", required=True)
    x.add_argument("--data", required=True, help="a CALVIN-format split (`videoworld robot demos` or the real data)")
    x.add_argument("--out", required=True)
    x.add_argument("--batch-size", type=int, default=64)
    x.add_argument("--device", default=None)
    x.add_argument("--no-progress", action="store_true")
    x.add_argument("--json", action="store_true")
    x.set_defaults(fn=cmd_tokenize)
    x = rs.add_parser("imagine", help="what a video transformer imagines (frame, codes) at every step of recorded "
                                      "episodes: the inputs an IDM reads at play (`train robot_idm --imagined`)")
    x.add_argument("--run", required=True, help="a videoworld or video robot transformer (run or checkpoint)")
    x.add_argument("--data", required=True, help="the CALVIN-format split the episodes are in")
    x.add_argument("--episodes", default="val",
                   help="A-B, A,B,... or val (the last 10%%: the transformer's held-out episodes; the default)")
    x.add_argument("--out", required=True, help="the .npz to write")
    x.add_argument("--temperature", type=float, default=0.0, help="as the policy samples (0: greedy, its default)")
    x.add_argument("--seed", type=int, default=0)
    x.add_argument("--batch-size", type=int, default=64)
    x.add_argument("--device", default=None)
    x.add_argument("--no-progress", action="store_true")
    x.add_argument("--json", action="store_true")
    x.set_defaults(fn=cmd_imagine)
    _add_learning_parsers(rs)


def _add_learning_parsers(rs) -> None:
    """The learning steps: the pipeline and the closed-loop evaluation."""
    x = rs.add_parser("pipeline", help="demos -> tokenizer -> LDM -> transformers -> IDMs -> closed-loop success "
                                       "of VideoWorld and both baselines (resumable)")
    x.add_argument("--tasks", default="turn_on_light,turn_off_light",
                   help="tasks of either environment (both: joint training, evaluated in each)")
    x.add_argument("--episodes", type=int, default=40, help="demonstrations per task")
    x.add_argument("--labelled", type=int, default=16, help="episodes whose actions the IDMs train on")
    x.add_argument("--image-size", type=int, default=64)
    x.add_argument("--preset", default="tiny")
    x.add_argument("--bc-preset", default=None,
                   help="the behaviour-cloning reference's own recipe, steps included (default: --preset at --steps)")
    x.add_argument("--oracle-preset", default=None,
                   help="the action-oracle transformer's own recipe, steps included, e.g. cpu-oracle (the camera "
                        "frame at each <act>, the plan regressed; default: --preset at --steps)")
    x.add_argument("--idm-preset", default=None,
                   help="both IDMs' own recipe, steps included, e.g. cpu (the 64 px camera frame, frames shifted; "
                        "default: --preset at --steps)")
    x.add_argument("--steps", type=int, default=None, help="every training stage's steps (default: the recipes')")
    x.add_argument("--eval-episodes", type=int, default=20, help="closed-loop episodes per task and policy")
    x.add_argument("--temperature", type=float, default=0.0)
    x.add_argument("--vocab", choices=("compact", "digits", "full"), default="compact",
                   help="the transformers' frame tokens: those seen in training, or every code by its FSQ digits")
    x.add_argument("--view", choices=("pixels", "tokens"), default="pixels",
                   help="the video policies' IDM reads the camera frame, or its tokens decoded (the oracle's view)")
    x.add_argument("--eval-max-steps", type=int, default=None,
                   help="closed-loop episode limit (default: the environment's, tabletop 150, Meta-World 200)")
    x.add_argument("--chains", type=int, default=0, help="CALVIN-style 5-task chains per policy (tabletop or CALVIN tasks)")
    x.add_argument("--workers", type=int, default=0, help="evaluation processes (0: every core)")
    x.add_argument("--env", default=None, choices=ENVS,
                   help="every task's environment (default: by task name; calvin: CALVIN's own simulator, "
                        "calvin-tiny: the same rendered by TinyRenderer)")
    x.add_argument("--seed", type=int, default=0)
    x.add_argument("--out", required=True)
    x.add_argument("--no-progress", action="store_true")
    x.add_argument("--json", action="store_true")
    x.set_defaults(fn=cmd_pipeline)
    x = rs.add_parser("curve", help="closed-loop success of every checkpoint of a run, beside its validation loss")
    x.add_argument("--run", required=True, help="a training run folder (its checkpoints/step_*)")
    x.add_argument("--policy", required=True, help="the spec with {ckpt} for each checkpoint: bc:{ckpt}, "
                                                    "videoworld:{ckpt}@idm=IDM, ...")
    x.add_argument("--env", default="calvin-tiny", choices=ENVS)
    x.add_argument("--tasks", default="")
    x.add_argument("--episodes", type=int, default=3, help="held-out seeds per task at every checkpoint")
    x.add_argument("--seed", type=int, default=1000)
    x.add_argument("--max-steps", type=int, default=None)
    x.add_argument("--workers", type=int, default=0, help="simulator processes (0: one per core)")
    x.add_argument("--figure", default=None, help="PNG of the curve (and of --beside runs' curves)")
    x.add_argument("--name", default=None)
    x.add_argument("--beside", action="append", default=[], help="NAME=RUN: another run's curve on the figure")
    x.add_argument("--json", action="store_true")
    x.set_defaults(fn=cmd_curve)

    x = rs.add_parser("eval", help="closed-loop success rates (95%% intervals), CALVIN-style chains, episode videos")
    x.add_argument("--env", default="tabletop", choices=ENVS)
    x.add_argument("--policy", default="expert", help="expert | random | a registered learned policy")
    x.add_argument("--episodes", type=int, default=10, help="per task (0: chains only)")
    x.add_argument("--tasks", default="")
    x.add_argument("--chains", type=int, default=0, help="also run this many 5-task chains (tabletop, calvin)")
    x.add_argument("--videos", default=None, help="folder for GIFs of the first episode of each task")
    x.add_argument("--image-size", type=int, default=64)
    x.add_argument("--seed", type=int, default=1000, help="first evaluation seed (demos use 0, 1, ...)")
    x.add_argument("--max-steps", type=int, default=None,
                   help="control steps per episode and per chained task (default: the environment's)")
    x.add_argument("--workers", type=int, default=0,
                   help="simulator processes (0: one per core); the results do not depend on it")
    x.add_argument("--json", action="store_true")
    x.add_argument("--no-progress", action="store_true", help="no progress bar (logs)")
    x.set_defaults(fn=cmd_eval)
