"""Tables and figures of a tournament: ratings in the paper's Table 1 shape and a win-rate heat map."""

from __future__ import annotations

import math
from pathlib import Path

from ..go.board import BLACK, WHITE, own_eye_fills
from ..go.elo import Ratings, win_matrix
from ..go.sgf import read_sgf
from ..io import write_figure_atomic, write_text_atomic
from ..stats import wilson


def agent_kind(name: str) -> tuple[str, str, str]:
    """(train, search?, input) for a player spec, for the table's descriptive columns."""
    kind = name.split(":")[0]
    return {"random": ("-", "no", "state"), "gnugo": ("hand-made", "yes", "state"), "pachi": ("-", "MCTS", "state"),
            "katago": ("self-play", "MCTS", "state"), "katanet": ("self-play", "no", "state"), "videoworld": ("video", "no", "video"),
            "video": ("video", "no", "video"), "state": ("states", "no", "state")}.get(kind, ("?", "?", "?"))


def table1(ratings: Ratings, metrics: dict | None = None) -> str:
    """Markdown: agent, train, search?, input, legal %, action-value %, best-action acc %, Elo +- 95%."""
    metrics = metrics or {}
    head = ("| agent | train | search? | input | legal % | action-value % | best-action acc % | Elo |\n"
            "|---|---|---|---|---|---|---|---|\n")
    rows = []
    for name in sorted(ratings.elo, key=ratings.elo.get, reverse=True):
        m = metrics.get(name) or metrics.get(name.split("@")[0], {})  # a spec with options, its player without
        pct = [f"{100 * m[k]:.1f}" if k in m else "-" for k in ("legal_rate", "action_value", "action_accuracy")]
        half = (ratings.high[name] - ratings.low[name]) / 2
        rows.append(f"| {name} | {' | '.join(agent_kind(name))} | {' | '.join(pct)} | "
                    f"{ratings.elo[name]:.0f} +- {half:.0f} |")
    return head + "\n".join(rows) + "\n"


def axis_label(name: str, width: int = 32) -> str:
    """A player spec short enough for a figure's axis: its start and its end (the tables keep the whole spec)."""
    return name if len(name) <= width else f"{name[: width - 13]}...{name[-10:]}"


def winrate_heatmap(games: list[tuple[str, str, str | None]], path: str | Path) -> Path:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    names, m = win_matrix(games)
    fig, ax = plt.subplots(figsize=(1.2 + 0.9 * len(names), 1 + 0.8 * len(names)))
    im = ax.imshow([[v if not math.isnan(v) else float("nan") for v in row] for row in m], vmin=0, vmax=1, cmap="RdBu")
    labels = [axis_label(n) for n in names]
    ax.set_xticks(range(len(names)), labels, rotation=45, ha="right")
    ax.set_yticks(range(len(names)), labels)
    for i, row in enumerate(m):
        for j, v in enumerate(row):
            if not math.isnan(v):
                ax.text(j, i, f"{v:.2f}", ha="center", va="center", fontsize=8)
    ax.set_title("win rate of row vs column")
    fig.colorbar(im, ax=ax, fraction=0.046)
    fig.tight_layout()
    return write_figure_atomic(path, fig, dpi=110)


def los_line(ratings: Ratings) -> str:
    """Likelihood of superiority of each player over the next one down the table (bayeselo's ``los``)."""
    if not ratings.los:
        return ""
    order = sorted(ratings.elo, key=ratings.elo.get, reverse=True)
    parts = [f"{a} > {b}: {100 * ratings.los[a][b]:.0f}%" for a, b in zip(order, order[1:])]
    return "\nLikelihood of superiority (next down the table): " + "; ".join(parts) + ".\n"


def _anchor_words(ratings: Ratings) -> str:
    if ratings.anchor is None:
        return "no anchor (ratings centred on their mean)"
    return f"anchor {ratings.anchor[0]} fixed at {ratings.anchor[1]:.0f}"


def eye_fill_table(out: str | Path, rows) -> str:
    """Per player, the share of its moves played into one of its own one-point eyes (``own_eye_fills``) over the
    tournament's games (``rows``: result lines naming ``black``, ``white`` and their ``sgf`` under ``out``)."""
    counts: dict[str, list[int]] = {}
    for r in rows:
        path = Path(out, r["sgf"])
        rec = read_sgf(path.read_bytes(), name=str(path))
        fills = own_eye_fills(rec.initial_board(), rec.moves)
        for colour, name in ((BLACK, r["black"]), (WHITE, r["white"])):
            c = counts.setdefault(name, [0, 0])
            c[0], c[1] = c[0] + fills[colour][0], c[1] + fills[colour][1]
    lines = ["| player | moves | own-eye fills |", "|---|---|---|"]
    for name in sorted(counts):
        n, k = counts[name]
        lo, hi = wilson(k, n)
        lines.append(f"| {name} | {n} | {100 * k / max(n, 1):.1f}% [{100 * lo:.1f}, {100 * hi:.1f}] |")
    return "\n".join(lines) + "\n"


def write_report(out: str | Path, ratings: Ratings, games, metrics: dict | None = None, rows=None) -> str:
    """``report.md`` and ``winrate.png`` in ``out``; with the result lines ``rows``, also each player's own-eye fills."""
    md = "# Tournament\n\n" + table1(ratings, metrics) + (
        f"\n{ratings.games} games; BayesElo fit: advantage {ratings.adv:.1f}, drawElo {ratings.draw_elo:.1f}, "
        f"scale {ratings.scale:.3f}; {_anchor_words(ratings)}. Win rates: `winrate.png`; games: `games/*.sgf`.\n"
    ) + los_line(ratings)
    if rows:
        md += "\nMoves into the player's own one-point eyes (95% intervals; passes not counted):\n\n" + eye_fill_table(out, rows)
    write_text_atomic(Path(out) / "report.md", md)
    winrate_heatmap(games, Path(out) / "winrate.png")
    return md
