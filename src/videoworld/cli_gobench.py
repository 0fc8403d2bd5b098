"""``videoworld gobench ...``: the Video-GoBench data commands (import, render, stats, generate, annotate,
testset, build), and the small helpers every subcommand shares."""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

from .errors import BadValue


def _print_json(obj) -> None:
    print(json.dumps(obj, indent=1, sort_keys=True))


def _register_neural_players() -> None:
    try:
        from .agent.players import register
    except ImportError:
        return
    register()


def _report(args, obj, text: str) -> int:
    """A command's result: ``obj`` as JSON with ``--json``, else the one-line summary ``text``."""
    if args.json:
        _print_json(obj)
    else:
        print(text)
    return 0


def _shard(s: str) -> tuple[int, int]:
    try:
        i, n = (int(x) for x in s.split("/"))
    except ValueError:
        raise argparse.ArgumentTypeError(f"--shard wants i/n (e.g. 0/4), got {s!r}") from None
    if not 0 <= i < n:
        raise argparse.ArgumentTypeError(f"--shard {s}: need 0 <= i < n")
    return i, n


def _specs(s: str) -> tuple[str, ...]:
    return tuple(x.strip() for x in s.split(",") if x.strip())


def cmd_import(args) -> int:
    from .data.importer import import_records

    rep = import_records(args.sources, args.out, size=args.size, workers=args.workers, source_tag=args.source)
    if args.json:
        _print_json({"imported": rep.imported, "skipped": rep.skipped, "duplicates": rep.duplicates})
    else:
        for s in rep.skipped:
            print(f"skipped {s['file']}" + (f" (move {s['move']})" if "move" in s else "") + f": {s['reason']}",
                  file=sys.stderr)
        print(f"imported {rep.imported} games into {args.out} ({len(rep.skipped)} skipped, "
              f"{rep.duplicates} duplicates dropped)")
    return 0


def cmd_render(args) -> int:
    import imageio.v3 as iio
    import numpy as np

    from .go.render import render_boards
    from .go.sgf import read_sgf
    from .io import atomic_path

    if Path(args.game).is_dir():
        from .data.store import GameStore

        rec = GameStore(args.game)[args.index]
    else:
        rec = read_sgf(Path(args.game).read_bytes(), args.game)
    frames = render_boards(rec.replay(), args.size)
    out = Path(args.out)
    with atomic_path(out) as tmp:
        if out.suffix.lower() == ".gif":
            iio.imwrite(tmp, frames, extension=".gif", duration=int(1000 / args.fps), loop=0)
        elif out.suffix.lower() == ".mp4":
            try:
                import imageio_ffmpeg  # noqa: F401
            except ImportError:
                raise BadValue("writing .mp4 needs imageio-ffmpeg (pip install imageio-ffmpeg); use .gif")
            iio.imwrite(tmp, np.asarray(frames), extension=".mp4", fps=args.fps)
        else:
            raise BadValue(f"unsupported output {out.suffix!r}: use .gif or .mp4")
    print(f"wrote {out}: {len(frames)} frames of {args.size}x{args.size} px ({rec.black} vs {rec.white}, {rec.result})")
    return 0


def cmd_stats(args) -> int:
    from .data.stats import dataset_stats, plot_stats

    st = dataset_stats(args.dir, args.against)
    plot = Path(args.plot) if args.plot else Path(args.dir) / "stats.png"
    plot_stats(st, plot)
    st["plot"] = str(plot)
    if args.json:
        _print_json(st)
    else:
        print(f"{args.dir}: {st['games']} games, {st['positions']} positions, {st['unique_states']} unique states, "
              f"mean length {st['mean_length']:.1f} moves")
        top = sorted(st["sources"].items(), key=lambda kv: -kv[1])
        print("  sources: " + ", ".join(f"{k}={v}" for k, v in top[:8]) + (f" (+{len(top) - 8} more)" if len(top) > 8 else ""))
        dup = st["duplicate_pairs"]
        print(f"  repeated (state, next move) pairs: {dup['played']} of {st['pairs']} as played"
              + (f", {dup['oracle']} with the oracle's moves; played = oracle in "
                 f"{100 * st['played_equals_oracle']:.1f}%" if "oracle" in dup else ""))
        if "repetition_rate" in st:
            rep = st["repetition_by_move"]
            marks = [k for k in (1, 5, 10, 20, 30, 40) if k in rep]
            print(f"  repetition in {args.against}: {100 * st['repetition_rate']:.1f}% overall; by move "
                  + ", ".join(f"{k}: {100 * rep[k]:.0f}%" for k in marks))
        print(f"  plot: {plot}")
    return 0


def cmd_generate(args) -> int:
    from .data.selfplay import GenerateConfig, generate

    cfg = GenerateConfig(engine=args.engine, vs=args.vs, games=args.games, max_moves=args.max_moves,
                         opening_moves=args.opening_moves, scorer=None if args.scorer == "none" else args.scorer,
                         seed=args.seed, chunk=args.chunk, komi=args.komi)
    rep = generate(cfg, args.out, shard=args.shard, workers=args.workers, progress=not args.json)
    d = rep.as_dict()
    if args.json:
        _print_json(d)
    else:
        print(f"generated {rep.games_played} games in {rep.seconds:.1f} s ({d['games_per_s']:.2f} games/s); "
              f"{rep.chunks_skipped} chunks already done; {rep.store_games} games in {args.out}; "
              f"{rep.cross_chunk_duplicates + rep.duplicates_replaced} duplicates dropped")
    return 0


def cmd_playon(args) -> int:
    from .agent.playon import play_on_store

    rep = play_on_store(args.games, args.out, engine=args.engine, max_moves=args.max_moves, max_games=args.max_games,
                        shard=args.shard, workers=args.workers, progress=not args.json)
    return _report(args, rep, f"played on {rep['played_on']} resigned games of {rep['games']} (+{rep['moves_added']} "
                              f"moves) in {rep['seconds']:.1f} s; {rep['store_games']} games in {args.out}")


def cmd_annotate(args) -> int:
    from .data.annotate import annotate_store

    meta = annotate_store(args.games, args.out, args.oracle, workers=args.workers, chunk=args.chunk,
                          progress=not args.json)
    if args.json:
        _print_json(meta)
    else:
        print(f"labelled {meta['positions']} positions of {meta['games']} games in {args.out} with {meta['oracle']}: "
              f"{meta['unique_positions']} unique ({meta['labelled_now']} labelled now, {meta['cache_hits']} repeats "
              f"served from the cache), {meta['seconds_per_unique_position']:.3f} oracle s/position; "
              f"played move = oracle's best in {100 * meta['played_equals_oracle']:.1f}%")
    return 0


def cmd_testset(args) -> int:
    from .data.testset import TestsetConfig, build_testset

    cfg = TestsetConfig(oracle=args.oracle, skip_opening=args.skip_opening, positions=args.positions,
                        seed=args.seed, chunk=args.chunk)
    meta = build_testset(args.games, args.out, cfg, workers=args.workers, progress=not args.json,
                         exclude_games=args.exclude_games)
    removed = f"; {meta['removed_in_exclude_games']} left out (their state is in {args.exclude_games})" \
        if args.exclude_games else ""
    return _report(args, meta, f"test set {args.out}: {meta['positions']} positions labelled by {meta['oracle']} "
                               f"({meta['seconds_per_position']:.2f} s/position per worker){removed}")


def cmd_build(args) -> int:
    from .data.build import PRESETS, build

    if args.preset not in PRESETS:
        raise BadValue(f"unknown preset {args.preset!r} (known: {', '.join(PRESETS)})")
    summary = build(PRESETS[args.preset], args.out, shard=args.shard, workers=args.workers)
    if args.json:
        _print_json(summary)
    return 0


def add_parser(sub) -> None:
    """The ``gobench`` subcommand and its steps."""
    g = sub.add_parser("gobench", help="Video-GoBench data: import, render, stats, generate, testset, build")
    gs = g.add_subparsers(dest="gobench_command", required=True, metavar="STEP")

    x = gs.add_parser("import", help="import SGF/JSON files, folders or archives into a game store")
    x.add_argument("sources", nargs="+")
    x.add_argument("--out", required=True)
    x.add_argument("--size", type=int, default=9, help="board size to keep (others are skipped)")
    x.add_argument("--workers", type=int, default=None)
    x.add_argument("--source", default=None, help="source tag for every imported game (default sgf:<file>)")
    x.add_argument("--json", action="store_true")
    x.set_defaults(fn=cmd_import)

    x = gs.add_parser("render", help="render a game record as a GIF (or MP4) of board frames")
    x.add_argument("game", help="an SGF file, or a game-store folder (then --index picks the game)")
    x.add_argument("--index", type=int, default=0)
    x.add_argument("--out", required=True)
    x.add_argument("--size", type=int, default=256)
    x.add_argument("--fps", type=float, default=2.0)
    x.set_defaults(fn=cmd_render)

    x = gs.add_parser("stats", help="dataset statistics (and repetition against another set)")
    x.add_argument("dir")
    x.add_argument("--against", default=None)
    x.add_argument("--plot", default=None, help="PNG path (default DIR/stats.png)")
    x.add_argument("--json", action="store_true")
    x.set_defaults(fn=cmd_stats)
    _add_making_parsers(gs)


def _add_making_parsers(gs) -> None:
    """The data-making steps: generate, testset, annotate, build."""
    x = gs.add_parser("generate", help="engine games, parallel, sharded and resumable")
    x.add_argument("--engine", type=_specs, default=("pachi:1000",), help="comma-separated mix, e.g. pachi:1000,pachi:2000")
    x.add_argument("--vs", type=_specs, default=None, help="opponent mix (default: self-play with --engine)")
    x.add_argument("--games", type=int, required=True, help="total games wanted in --out (over all shards)")
    x.add_argument("--out", required=True)
    x.add_argument("--shard", type=_shard, default=(0, 1))
    x.add_argument("--workers", type=int, default=None)
    x.add_argument("--max-moves", type=int, default=160)
    x.add_argument("--opening-moves", type=int, default=0)
    x.add_argument("--scorer", default="auto", help="dead stones for area scoring: an engine (gnugo:10), katanet "
                   "(the ownership head), none, or auto (katanet for katanet self-play, else gnugo:10)")
    x.add_argument("--komi", type=float, default=7.5)
    x.add_argument("--seed", type=int, default=0)
    x.add_argument("--chunk", type=int, default=8, help="games per output shard")
    x.add_argument("--json", action="store_true")
    x.set_defaults(fn=cmd_generate)

    x = gs.add_parser("playon", help="a store's resigned games played on to their end by katanet (resumable)")
    x.add_argument("--games", required=True, help="the game store whose resigned games to play on")
    x.add_argument("--out", required=True)
    x.add_argument("--engine", default="katanet", help="katanet self-play spec (no resignation is applied)")
    x.add_argument("--max-moves", type=int, default=160)
    x.add_argument("--max-games", type=int, default=None, help="only the first shards covering this many games")
    x.add_argument("--shard", type=_shard, default=(0, 1))
    x.add_argument("--workers", type=int, default=None)
    x.add_argument("--json", action="store_true")
    x.set_defaults(fn=cmd_playon)

    x = gs.add_parser("testset", help="annotate unique mid-game positions with an oracle")
    x.add_argument("--games", required=True)
    x.add_argument("--out", required=True)
    x.add_argument("--oracle", default="pachi:5000")
    x.add_argument("--skip-opening", type=int, default=10)
    x.add_argument("--positions", type=int, default=1000)
    x.add_argument("--seed", type=int, default=0)
    x.add_argument("--chunk", type=int, default=4)
    x.add_argument("--workers", type=int, default=None)
    x.add_argument("--exclude-games", default=None,
                   help="a game store (the training games): no test position's state may occur in it")
    x.add_argument("--json", action="store_true")
    x.set_defaults(fn=cmd_testset)

    x = gs.add_parser("annotate", help="label every position of a game store with an oracle's best move")
    x.add_argument("--games", required=True)
    x.add_argument("--out", required=True, help="labelled store (may be --games: labels are written beside it)")
    x.add_argument("--oracle", default="gnugo:10", help="gnugo:LEVEL, pachi:PLAYOUTS or katago")
    x.add_argument("--chunk", type=int, default=16, help="unique positions per work unit")
    x.add_argument("--workers", type=int, default=None)
    x.add_argument("--json", action="store_true")
    x.set_defaults(fn=cmd_annotate)

    x = gs.add_parser("build", help="the whole recipe at a preset size: train games, test set, statistics")
    x.add_argument("--preset", default="tiny")
    x.add_argument("--out", required=True)
    x.add_argument("--shard", type=_shard, default=(0, 1))
    x.add_argument("--workers", type=int, default=None)
    x.add_argument("--json", action="store_true")
    x.set_defaults(fn=cmd_build)
