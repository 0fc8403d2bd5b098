"""``videoworld``: one console script; every subcommand is a plain function of parsed arguments.

Each command imports what it uses inside its function, so that commands needing no torch (engines, elo,
match and gtp with an engine, --help) start without its import (tests/test_layers.py checks this).
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

from .cli_gobench import _print_json, _register_neural_players, _specs
from .cli_gobench import add_parser as add_gobench_parser
from .cli_robot import add_parser as add_robot_parser
from .cli_train import add_evaluation_parsers, add_training_parsers
from .errors import BadValue, UserError


# --------------------------------------------------------------------------- engines
def cmd_engines(args) -> int:
    from .go import engines

    from .hardware import machine_record

    infos = engines.install_engines() if args.install else engines.engine_infos()
    machine = machine_record("cpu")
    if args.json:
        _print_json({"cache": str(engines.cache_dir()), "engines": [i.as_dict() for i in infos], "machine": machine})
    else:
        print(f"cpu: {machine['cpu_kind']}, {machine['cpu']['cores']} cores; "
              f"{'bfloat16 autocast' if machine['speed']['bf16'] else 'float32'} for CPU training and self-play")
        print(f"engine cache: {engines.cache_dir()}")
        for i in infos:
            print(f"  {i.name:7s} {'found' if i.path else 'missing':8s} {i.path or '-':50s} {i.version or ''}")
    missing = [i.name for i in infos if i.path is None and i.name != "katago"]
    return 1 if (args.install and missing) else 0


# --------------------------------------------------------------------------- play
def _stem_run(arg: str) -> tuple[str, str]:
    stem, sep, src = arg.partition("=")
    if not sep or not stem or not src or "/" in stem:
        raise BadValue(f"--with wants STEM=RUN (e.g. tokenizer-points=runs/tok), got {arg!r}")
    return stem, src


def cmd_pretrained(args) -> int:
    from .agent.pretrained import BUNDLE, add_agent, export_bundle, manifest, store_int8

    if args.add:
        kind, sep, src = args.add.partition("=")
        if not sep or not src:
            raise BadValue(f"--add wants KIND=RUN (e.g. policy=runs/out/cpu/policy), got {args.add!r}")
        folder = args.out or BUNDLE  # a replaced agent keeps its options (its reader); a new one redraws 3 times
        options = manifest(folder)["agents"].get(kind, {}).get("options", {"retries": 3})
        if args.options is not None:  # the player's options, as a player spec writes them: @reader=board@retries=3
            from .agent.players import parse_options

            options = parse_options(f"{kind}{args.options}")[1]
        m = add_agent(kind, src, options, folder, files=dict(_stem_run(w) for w in args.with_files))
    elif args.export:
        r = Path(args.export)
        models = {"tokenizer": r / "tokenizer", "ldm": r / "ldm", "idm": r / args.idm,
                  "videoworld": r / args.videoworld, "video": r / "transformer-video", "state": r / "transformer-state"}
        read = {"reader": "idm", "idm": "idm", "retries": 3}
        agents = {"videoworld": {"model": "videoworld", "options": read}, "video": {"model": "video", "options": read},
                  "state": {"model": "state", "options": {"retries": 3}}}
        m = export_bundle(models, agents, args.out or BUNDLE)
    else:
        m = manifest(args.out or BUNDLE)
    if args.int8:  # after --add or --export: the named files re-stored
        m = store_int8([s for s in args.int8.split(",") if s], args.out or BUNDLE)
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
    md = write_report(args.out, r, games, metrics, rows)
    if args.json:
        _print_ratings(r, True)
    else:
        print(md)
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
    x.add_argument("--add", metavar="KIND=RUN", help="add or replace one agent whose model needs no other model or only the bundle's own "
                        "files (e.g. policy=RUN, or videoworld=RUN trained on the bundle's tokenizer and LDM); a "
                        "replaced agent keeps its options")
    x.add_argument("--with", dest="with_files", metavar="STEM=RUN", action="append", default=[],
                   help="with --add: a model the agent needs that the bundle lacks (e.g. tokenizer-points=RUN), "
                        "written as STEM.safetensors")
    x.add_argument("--options", metavar="@KEY=VALUE...", default=None,
                   help="with --add: the agent's options, replacing those kept (e.g. @reader=board@retries=3)")
    x.add_argument("--int8", metavar="STEM,...", help="store these bundle files' large weights as int8 rows with a scale "
                        "each (about half the bytes of float16; after --add, e.g. --int8 videoworld,video,idm)")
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


def build_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="videoworld", description="VideoWorld: knowledge from unlabeled videos.")
    p.add_argument("--debug", action="store_true", help="show the trace of an input error instead of one line")
    sub = p.add_subparsers(dest="command", required=True, metavar="COMMAND")
    _add_play_parsers(sub)
    _add_games_parsers(sub)
    add_training_parsers(sub)
    add_evaluation_parsers(sub)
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
