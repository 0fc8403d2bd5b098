"""``videoworld robot ...``: the robot environments' scripted experts and their demonstrations."""

from __future__ import annotations

import sys

from .cli_gobench import _print_json, _specs


def _progress(total: int, desc: str):
    from tqdm import tqdm

    bar = tqdm(total=total, desc=desc, unit="episode", dynamic_ncols=True, file=sys.stderr)
    return bar, (lambda task, k: (bar.set_postfix_str(task), bar.update(1)))


def cmd_experts(args) -> int:
    from .robot.experts import env_tasks, expert_success

    tasks = _specs(args.tasks) if args.tasks else env_tasks(args.env)
    bar, tick = _progress(len(tasks) * args.episodes, f"experts ({args.env})")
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
    from .robot.calvin import write_split
    from .robot.experts import env_tasks, instruction, make_env, rollout
    from .robot.language import embed

    tasks = _specs(args.tasks) if args.tasks else env_tasks(args.env)
    env = make_env(args.env, image_size=args.image_size)
    episodes, failed = [], 0
    bar, tick = _progress(len(tasks) * args.episodes, f"demos ({args.env})")
    try:
        for k in range(args.episodes):
            for t in tasks:
                ep = rollout(env, t, args.seed + k, record=True)
                tick(t, k)
                if not ep["success"]:
                    failed += 1
                    continue
                ep["instruction"] = instruction(args.env, t)
                episodes.append(ep)
    finally:
        bar.close()
        env.close()
    meta = write_split(args.out, episodes, scene=f"videoworld_{args.env}", labelled=args.labelled, embed=embed)
    meta.update(env=args.env, failed_dropped=failed, out=str(args.out))
    if args.json:
        _print_json(meta)
    else:
        print(f"wrote {meta['episodes']} demonstrations ({meta['steps']} steps, {meta['labelled']} with usable "
              f"actions, {failed} failed and dropped) to {args.out} in CALVIN's format")
    return 0


def cmd_eval(args) -> int:
    from .robot.evaluate import evaluate, evaluate_chains
    from .robot.experts import env_tasks

    tasks = _specs(args.tasks) if args.tasks else env_tasks(args.env)
    bar, tick = _progress(len(tasks) * args.episodes + args.chains, f"eval {args.policy} ({args.env})")
    try:
        res = {"env": args.env, "policy": args.policy,
               "tasks": evaluate(args.env, args.policy, args.episodes, tasks, seed=args.seed, videos=args.videos,
                                 image_size=args.image_size, progress=tick)}
        if args.chains:
            if args.env != "tabletop":
                raise ValueError("--chains runs on the tabletop only (CALVIN's chains need one persistent scene)")
            res["chains"] = evaluate_chains(args.policy, args.chains, seed=args.seed + 1000, videos=args.videos,
                                            image_size=args.image_size, progress=tick)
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
            print(f"chains: average length {c['average_length']:.2f} of {c['length']} ({c['chains']} chains)")
    return 0


def add_parser(sub) -> None:
    r = sub.add_parser("robot", help="robot environments: scripted experts, demonstrations (CALVIN format)")
    rs = r.add_subparsers(dest="robot_command", required=True, metavar="WHAT")
    x = rs.add_parser("experts", help="success rate of the scripted experts on every task")
    x.add_argument("--env", default="tabletop", choices=("tabletop", "metaworld"))
    x.add_argument("--episodes", type=int, default=10)
    x.add_argument("--tasks", default="", help="comma list (default: all of the environment's tasks)")
    x.add_argument("--seed", type=int, default=0)
    x.add_argument("--json", action="store_true")
    x.set_defaults(fn=cmd_experts)
    x = rs.add_parser("demos", help="record expert demonstrations as video, written in CALVIN's on-disk format")
    x.add_argument("--env", default="tabletop", choices=("tabletop", "metaworld"))
    x.add_argument("--episodes", type=int, default=10, help="per task")
    x.add_argument("--tasks", default="")
    x.add_argument("--out", required=True)
    x.add_argument("--labelled", type=int, default=0, help="episodes whose actions may be used (IDM training)")
    x.add_argument("--image-size", type=int, default=64)
    x.add_argument("--seed", type=int, default=0)
    x.add_argument("--json", action="store_true")
    x.set_defaults(fn=cmd_demos)
    x = rs.add_parser("eval", help="closed-loop success rates (95% intervals), CALVIN-style chains, episode videos")
    x.add_argument("--env", default="tabletop", choices=("tabletop", "metaworld"))
    x.add_argument("--policy", default="expert", help="expert | random | a registered learned policy")
    x.add_argument("--episodes", type=int, default=10, help="per task")
    x.add_argument("--tasks", default="")
    x.add_argument("--chains", type=int, default=0, help="also run this many 5-task chains (tabletop)")
    x.add_argument("--videos", default=None, help="folder for GIFs of the first episode of each task")
    x.add_argument("--image-size", type=int, default=64)
    x.add_argument("--seed", type=int, default=1000, help="first evaluation seed (demos use 0, 1, ...)")
    x.add_argument("--json", action="store_true")
    x.set_defaults(fn=cmd_eval)
