"""``videoworld``: one console script; every subcommand is a plain function of parsed arguments.

Each command imports what it uses inside its function, so that commands needing no torch (engines, elo,
match and gtp with an engine, --help) start without its import (tests/test_layers.py checks this).
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

from .cli_gobench import _print_json, _specs
from .cli_gobench import add_parser as add_gobench_parser
from .cli_robot import add_parser as add_robot_parser
from .errors import BadValue, UserError


# --------------------------------------------------------------------------- engines
def cmd_engines(args) -> int:
    from .go import engines

    infos = engines.install_engines() if args.install else engines.engine_infos()
    if args.json:
        _print_json({"cache": str(engines.cache_dir()), "engines": [i.as_dict() for i in infos]})
    else:
        print(f"engine cache: {engines.cache_dir()}")
        for i in infos:
            print(f"  {i.name:7s} {'found' if i.path else 'missing':8s} {i.path or '-':50s} {i.version or ''}")
    missing = [i.name for i in infos if i.path is None and i.name != "katago"]
    return 1 if (args.install and missing) else 0



# --------------------------------------------------------------------------- play
def cmd_pretrained(args) -> int:
    from .agent.pretrained import BUNDLE, export_bundle, manifest

    if args.export:
        r = Path(args.export)
        models = {"tokenizer": r / "tokenizer", "ldm": r / "ldm", "idm": r / args.idm,
                  "videoworld": r / args.videoworld, "video": r / "transformer-video", "state": r / "transformer-state"}
        read = {"reader": "idm", "idm": "idm", "retries": 3}
        agents = {"videoworld": {"model": "videoworld", "options": read}, "video": {"model": "video", "options": read},
                  "state": {"model": "state", "options": {"retries": 3}}}
        m = export_bundle(models, agents, args.out or BUNDLE)
    else:
        m = manifest(args.out or BUNDLE)
    if args.json:
        _print_json(m)
    else:
        for kind, a in m["agents"].items():
            opts = "".join(f"@{k}={v}" for k, v in a["options"].items())
            print(f"{kind}:pretrained  {a['model']}{opts}")
        print(f"{len(m['files'])} files, {m['bytes'] / 2**20:.1f} MiB in {args.out or BUNDLE}")
    return 0


def cmd_gtp(args) -> int:
    from .go.gtp_engine import GTPEngine
    from .go.players import make_player

    _register_neural_players()
    player = make_player(args.player, seed=args.seed)
    engine = GTPEngine(player, name=f"videoworld ({args.player})", komi=args.komi, size=args.size,
                       superko=args.superko, log=sys.stderr)
    try:
        if args.port is not None:
            engine.serve_tcp(args.host, args.port, log=sys.stderr)
        else:
            engine.serve()
    except KeyboardInterrupt:
        pass
    finally:
        player.close()
    return 0


def cmd_play(args) -> int:
    import time

    from .go.board import BLACK, WHITE
    from .go.engines import find_gnugo
    from .go.play import TerminalGame, read_line_from
    from .go.players import make_player
    from .go.sgf import write_sgf
    from .io import write_bytes_atomic

    _register_neural_players()
    player = make_player(args.player, seed=args.seed)
    scorer_spec = args.scorer if args.scorer is not None else ("gnugo:10" if find_gnugo() else "none")
    scorer = make_player(scorer_spec) if scorer_spec != "none" else None
    hint = make_player(args.hint, seed=args.seed) if args.hint else None
    game = TerminalGame(player, human=BLACK if args.color.upper() == "B" else WHITE, size=args.size,
                        komi=args.komi, read_line=read_line_from(), scorer=scorer, hint=hint)
    try:
        rec = game.run()
    finally:
        for p in (player, scorer, hint):
            if p is not None:
                p.close()
    sgf = Path(args.sgf or time.strftime("videoworld-game-%Y%m%d-%H%M%S.sgf"))
    write_bytes_atomic(sgf, write_sgf(rec))
    print(f"saved {sgf} ({len(rec.moves)} moves, {rec.result})")
    return 0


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


def cmd_match(args) -> int:
    from .data.store import write_shard
    from .go.match import play_game
    from .go.players import make_player
    from .go.sgf import write_sgf
    from .io import write_bytes_atomic

    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    _register_neural_players()
    a, b = make_player(args.black, seed=args.seed), make_player(args.white, seed=args.seed + 1)
    scorer = make_player(args.scorer) if args.scorer != "none" else None
    games, wins = [], {args.black: 0, args.white: 0}
    try:
        for k in range(args.games):
            black, white = (a, b) if k % 2 == 0 else (b, a)
            rec = play_game(black, white, komi=args.komi, max_moves=args.max_moves, scorer=scorer)
            rec.name = f"match-{k:04d}"
            write_bytes_atomic(out / f"{rec.name}.sgf", write_sgf(rec))
            games.append(rec)
            win = {1: rec.black, 2: rec.white}.get(rec.winner)
            if win:
                wins[win] = wins.get(win, 0) + 1
            print(f"game {k + 1}/{args.games}: {rec.black} (B) vs {rec.white} (W): {rec.result}, {len(rec.moves)} moves",
                  flush=True)
    finally:
        for p in (a, b, scorer):
            if p is not None:
                p.close()
    write_shard(out / "match", games)
    print("wins: " + ", ".join(f"{k} {v}" for k, v in wins.items()))
    return 0


# --------------------------------------------------------------------------- parser
# --------------------------------------------------------------------------- tournament and ratings
def _anchor(s: str | None):
    if s is None:
        return None
    name, _, elo = s.rpartition("=")
    try:
        return name, float(elo)
    except ValueError:
        raise argparse.ArgumentTypeError(f"--anchor wants NAME=ELO, got {s!r}") from None


ORACLE_ELO = 2700.0  # the paper anchors its oracle (KataGo 9d) at 2700


def _default_anchor(names) -> tuple[str, float]:
    """The fixed anchor when none is named: the oracle (``katanet`` or ``katago``) at 2700, so that two
    tournaments with the oracle compare; without it the user must name one (``--anchor NAME=ELO``)."""
    oracles = sorted(n for n in names if n.split(":")[0].split("@")[0] in ("katanet", "katago"))
    if not oracles:
        raise BadValue("no oracle (katanet or katago) played, so there is no fixed default anchor: "
                         "name one with --anchor NAME=ELO (e.g. --anchor gnugo:1=2000)")
    return oracles[0], ORACLE_ELO


def _print_ratings(r, as_json: bool) -> None:
    if as_json:
        _print_json(r.as_dict())
        return
    for n in sorted(r.elo, key=r.elo.get, reverse=True):
        print(f"{n:24s} {r.elo[n]:7.0f}  [{r.low[n]:6.0f}, {r.high[n]:6.0f}]")
    print(f"({r.games} games; advantage {r.adv:.1f}, drawElo {r.draw_elo:.1f}, scale {r.scale:.3f})")
    from .eval.report import los_line

    print(los_line(r).strip())


def _fit(games, anchor, prior):
    from .go.elo import fit_ratings

    names = {g[0] for g in games} | {g[1] for g in games}
    return fit_ratings(games, anchor=anchor or _default_anchor(names), prior=prior)


def cmd_elo(args) -> int:
    from .go.tournament import read_results

    rows = read_results(args.results)
    if not rows:
        raise BadValue(f"{args.results}: no results")
    games = [(r["black"], r["white"], r["winner"]) for r in rows]
    _print_ratings(_fit(games, args.anchor, args.prior), args.json)
    return 0


def cmd_tournament(args) -> int:
    from .eval.report import write_report
    from .go.tournament import TournamentConfig, run_tournament

    _register_neural_players()
    cfg = TournamentConfig(players=_specs(args.players), games_per_pair=args.games_per_pair, komi=args.komi,
                           max_moves=args.max_moves, scorer=args.scorer, seed=args.seed, workers=args.workers,
                           versus=_specs(args.versus or ""))
    rows = run_tournament(cfg, args.out, progress=not args.no_progress)
    games = [(r["black"], r["white"], r["winner"]) for r in rows]
    r = _fit(games, args.anchor, args.prior)
    from .io import write_json_atomic

    write_json_atomic(Path(args.out) / "ratings.json", r.as_dict())
    metrics = {}
    for f in _specs(args.metrics or ""):
        m = json.loads(Path(f).read_text())
        metrics[m["player"]] = m
    md = write_report(args.out, r, games, metrics)
    if args.json:
        _print_ratings(r, True)
    else:
        print(md)
    return 0


def _register_neural_players() -> None:
    try:
        from .agent.players import register
    except ImportError:
        return
    register()


# --------------------------------------------------------------------------- training
def cmd_train(args) -> int:
    from .train.recipes import get_recipe, run

    data = {"layout": args.layout, "context": args.context, "vocab": args.vocab, "labelled": args.labelled,
            "target": args.target, "dedup": args.dedup or None, "context_codes": args.context_codes,
            "loss_balance": args.loss_balance}
    recipe = get_recipe(args.task, args.preset, data=data, steps=args.steps, batch_size=args.batch_size, lr=args.lr,
                        seed=args.seed, workers=args.workers, compile=args.compile or None,
                        ckpt_every=args.ckpt_every, eval_every=args.eval_every, log_every=args.log_every)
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
                   target=args.target, max_games=args.max_games, context_depth=args.context_depth)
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
        res = evaluate_player(player, args.testset, limit=args.limit, progress=not args.no_progress)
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
    from .eval.curve import learning_curve

    layout = json.loads((Path(args.run) / "config.json").read_text())["data_config"]["layout"]
    rows = learning_curve(args.run, layout, args.testset, args.options, args.limit, args.seed)
    if args.json:
        _print_json(rows)
    for r in [] if args.json else rows:
        print(f"step {r['step']:6d}  tokens {r['tokens']:>10d}  legal(first) {r['legal_rate_first_sample']}  "
              f"best-action {r['action_accuracy']:.3f}  action-value {r['action_value']}")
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
    ds = GoClipDataset(args.data, horizon=horizon, size=model.cfg.image_size)
    fn = evaluate_ldm if args.what == "ldm" else evaluate_tokenizer
    res = fn(model, ds, args.batch_size, args.device, limit=args.limit)
    if args.json:
        _print_json(res)
    else:
        for k, v in res.items():
            if k != "by_position":
                print(f"{k:16s} {v:.4f}" if isinstance(v, float) else f"{k:16s} {v}")
    return 0


def _add_play_parsers(sub) -> None:
    """The subcommands for engines, the shipped agents, GTP and terminal play (and the gobench and robot groups)."""
    e = sub.add_parser("engines", help="list (or --install) the Go engines")
    e.add_argument("--install", action="store_true", help="install what is missing (GNU Go, Pachi, KataGo's network)")
    e.add_argument("--json", action="store_true")
    e.set_defaults(fn=cmd_engines)

    add_gobench_parser(sub)
    add_robot_parser(sub)

    x = sub.add_parser("pretrained", help="the agents shipped with the package (or --export a cpu recipe's models)")
    x.add_argument("--export", metavar="RECIPE_OUT", help="write the bundle from a runs/cpu_recipe.sh output folder")
    x.add_argument("--out", help="the bundle folder (default: the package's own)")
    x.add_argument("--videoworld", default="transformer-videoworld", help="with --export: the videoworld run")
    x.add_argument("--idm", default="idm-frames", help="with --export: the IDM run both video agents read moves with")
    x.add_argument("--json", action="store_true")
    x.set_defaults(fn=cmd_pretrained)

    x = sub.add_parser("gtp", help="serve a player over GTP v2 on stdin/stdout (GoGui, Sabaki, matches)")
    x.add_argument("--player", default="random", help="random, gnugo:LEVEL, pachi:PLAYOUTS, katago, ...")
    x.add_argument("--komi", type=float, default=7.5)
    x.add_argument("--size", type=int, default=9)
    x.add_argument("--superko", action="store_true", help="forbid positional superko (default: simple ko)")
    x.add_argument("--seed", type=int, default=None)
    x.add_argument("--port", type=int, default=None, help="serve on this TCP port instead of stdin/stdout (0: any free one)")
    x.add_argument("--host", default="127.0.0.1", help="with --port: the address to bind (default loopback only)")
    x.set_defaults(fn=cmd_gtp)

    x = sub.add_parser("play", help="play a game against any player in the terminal (saved as SGF)")
    x.add_argument("--player", required=True, help="opponent: videoworld:CKPT, gnugo:LEVEL, pachi:N, random, ...")
    x.add_argument("--color", "--colour", dest="color", choices=["B", "W", "b", "w"], default="B", help="your colour")
    x.add_argument("--komi", type=float, default=7.5)
    x.add_argument("--size", type=int, default=9)
    x.add_argument("--scorer", default=None, help="engine listing dead stones at the end (default gnugo:10 if found; none)")
    x.add_argument("--hint", default=None, help="player that answers `hint` (default: the opponent)")
    x.add_argument("--sgf", default=None, help="where to save the game (default videoworld-game-DATE.sgf)")
    x.add_argument("--seed", type=int, default=None)
    x.set_defaults(fn=cmd_play)


def _add_games_parsers(sub) -> None:
    """The subcommands for matches, tournaments and ratings."""
    x = sub.add_parser("match", help="play games between two players, colours alternating, saved as SGF")
    x.add_argument("--black", required=True)
    x.add_argument("--white", required=True)
    x.add_argument("--games", type=int, default=2)
    x.add_argument("--out", required=True)
    x.add_argument("--komi", type=float, default=7.5)
    x.add_argument("--max-moves", type=int, default=160)
    x.add_argument("--scorer", default="gnugo:10")
    x.add_argument("--seed", type=int, default=0)
    x.set_defaults(fn=cmd_match)

    x = sub.add_parser("tournament", help="round robin between players (resumable, parallel), ratings, report")
    x.add_argument("--players", required=True, help="comma list of player specs")
    x.add_argument("--games-per-pair", type=int, default=4)
    x.add_argument("--versus", default=None,
                   help="comma list of reference players: only pairs with one of them play (default: round robin)")
    x.add_argument("--out", required=True)
    x.add_argument("--komi", type=float, default=7.5)
    x.add_argument("--max-moves", type=int, default=160)
    x.add_argument("--scorer", default="gnugo:10", help="engine that lists dead stones (or none)")
    x.add_argument("--seed", type=int, default=0)
    x.add_argument("--workers", type=int, default=None)
    x.add_argument("--anchor", type=_anchor, default=None, help="NAME=ELO (default: katanet/katago = 2700 when it plays, else required)")
    x.add_argument("--prior", type=float, default=2.0, help="virtual draws between every pair that met")
    x.add_argument("--metrics", default=None, help="comma list of `eval gobench` metrics.json files for the table")
    x.add_argument("--no-progress", action="store_true")
    x.add_argument("--json", action="store_true")
    x.set_defaults(fn=cmd_tournament)

    x = sub.add_parser("elo", help="BayesElo ratings of a results file (JSON lines: black, white, winner)")
    x.add_argument("results")
    x.add_argument("--anchor", type=_anchor, default=None)
    x.add_argument("--prior", type=float, default=2.0)
    x.add_argument("--json", action="store_true")
    x.set_defaults(fn=cmd_elo)


def _add_train_parser(sub) -> None:
    """``videoworld train TASK``: one trainer for every model."""
    x = sub.add_parser("train", help="train a model with the one trainer (resumable, torchrun-ready)")
    x.add_argument("task", choices=["tokenizer", "ldm", "transformer", "idm", "robot_tokenizer", "robot_ldm",
                                     "robot_transformer", "robot_idm"])
    x.add_argument("--preset", default="tiny")
    x.add_argument("--data", "--tokens", dest="data", required=True,
                   help="game store folder (tokenizer, ldm) or token folder (transformer: `videoworld tokenize`)")
    x.add_argument("--val-data", "--val-tokens", dest="val_data", default=None,
                   help="held-out games / tokens (default: the last 10%% of --data)")
    x.add_argument("--layout", choices=["videoworld", "video", "state", "codes-only", "actions"], default=None,
                   help="transformer sequence layout (default videoworld)")
    x.add_argument("--context", type=int, default=None, help="transformer: steps per window (Go: 6)")
    x.add_argument("--vocab", choices=["compact", "digits", "full"], default=None,
                   help="transformer: codes seen in training, every frame code by its FSQ digits, or both codebooks")
    x.add_argument("--ldm", default=None, help="idm: the frozen LDM whose codes it reads")
    x.add_argument("--labelled", type=int, default=None, help="idm: games with move labels to train on")
    x.add_argument("--target", choices=["played", "oracle"], default=None,
                   help="next frame: the move played, or the oracle's best (labelled store / oracle tokens)")
    x.add_argument("--dedup", action="store_true", help="transformer: one window per (board, side, target move)")
    x.add_argument("--loss-balance", choices=["tokens", "parts"], default=None,
                   help="transformer: every loss token alike (default), or the step's codes and frame alike")
    x.add_argument("--context-codes", choices=["play", "future"], default=None,
                   help="transformer: context codes as a player computes them (default), or from the true future "
                        "(the leaky ablation)")
    x.add_argument("--out", required=True, help="run folder")
    x.add_argument("--resume", action="store_true", help="continue the run in --out from its last checkpoint")
    x.add_argument("--steps", type=int)
    x.add_argument("--batch-size", type=int)
    x.add_argument("--lr", type=float)
    x.add_argument("--seed", type=int)
    x.add_argument("--workers", type=int)
    x.add_argument("--ckpt-every", type=int)
    x.add_argument("--eval-every", type=int)
    x.add_argument("--log-every", type=int)
    x.add_argument("--compile", action="store_true")
    x.add_argument("--device", default=None)
    x.add_argument("--no-progress", action="store_true")
    x.add_argument("--json", action="store_true")
    x.set_defaults(fn=cmd_train)


def _add_training_parsers(sub) -> None:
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
    x.add_argument("--batch-size", type=int, default=64)
    x.add_argument("--device", default=None)
    x.add_argument("--no-progress", action="store_true")
    x.add_argument("--json", action="store_true")
    x.set_defaults(fn=cmd_tokenize)

    x = sub.add_parser("presets", help="list the training presets with parameter counts")
    x.set_defaults(fn=cmd_presets)


def _add_evaluation_parsers(sub) -> None:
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
        x.set_defaults(fn=cmd_eval_frames)
    x = es.add_parser("gobench", help="legal rate, best-action accuracy, action-value of a player on a test set")
    x.add_argument("--player", required=True, help="any player spec: gnugo:10, videoworld:RUN, state:RUN, ...")
    x.add_argument("--testset", required=True)
    x.add_argument("--limit", type=int, default=None)
    x.add_argument("--seed", type=int, default=0)
    x.add_argument("--out", default=None, help="write metrics.json and metrics.md here")
    x.add_argument("--no-progress", action="store_true")
    x.add_argument("--json", action="store_true")
    x.set_defaults(fn=cmd_eval_gobench)
    x = es.add_parser("curve", help="learning curve: Video-GoBench metrics of every checkpoint of a transformer run")
    x.add_argument("--run", required=True, help="transformer run folder")
    x.add_argument("--testset", required=True)
    x.add_argument("--options", default="", help="player options for every checkpoint, e.g. @reader=idm@idm=RUN")
    x.add_argument("--limit", type=int, default=200, help="test positions per checkpoint")
    x.add_argument("--seed", type=int, default=0)
    x.add_argument("--json", action="store_true")
    x.set_defaults(fn=cmd_eval_curve)


def build_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="videoworld", description="VideoWorld: knowledge from unlabeled videos.")
    p.add_argument("--debug", action="store_true", help="show the trace of an input error instead of one line")
    sub = p.add_subparsers(dest="command", required=True, metavar="COMMAND")
    _add_play_parsers(sub)
    _add_games_parsers(sub)
    _add_training_parsers(sub)
    _add_evaluation_parsers(sub)
    return p

def main(argv: list[str] | None = None) -> int:
    """Run one command. A ``UserError`` (or a path the OS cannot find) prints one line and returns 2;
    ``--debug`` lets it raise with its trace. Every other exception is a bug and keeps its traceback."""
    args = build_parser().parse_args(argv)
    try:
        return int(args.fn(args) or 0)
    except (UserError, FileNotFoundError) as e:
        if args.debug:
            raise
        print(f"videoworld: error: {e}", file=sys.stderr)
        return 2

if __name__ == "__main__":
    sys.exit(main())
