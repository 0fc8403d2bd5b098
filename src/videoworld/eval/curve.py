"""Learning curves: Video-GoBench metrics of a run's checkpoints against training minutes and tokens.

Each checkpoint ``RUN/checkpoints/step_*`` of a transformer run is played as ``LAYOUT:CHECKPOINT@OPTIONS``
(the options of the run's final player: reader, IDM, retries), of a reference policy run as
``policy:CHECKPOINT``, on the first ``limit`` test positions. Training tokens are ``step x batch x
window``, the window being the run's sequence length (every window but those at a game's first moves
has it; a policy sample is one board); training minutes come from the run's own ``train.csv``. The result, ``RUN/curve.json``, feeds the run report's figure.
"""

from __future__ import annotations

import csv
import json
from pathlib import Path

from ..errors import BadValue, NotFound
from ..go.players import make_player
from ..io import write_figure_atomic, write_json_atomic
from ..models.checkpoint import list_checkpoints
from .gobench import evaluate_player


def tokens_per_step(run: str | Path) -> int:
    """Training tokens an optimizer step consumes: batch x window (a policy run: batch, one board a sample)."""
    cfg = json.loads(Path(run, "config.json").read_text())
    return int(cfg["train"]["batch_size"]) * int(cfg["model"].get("block_size", 1))


def run_player_kind(run: str | Path) -> str:
    """The player kind that plays a run's checkpoints: its layout (transformers) or its task (``policy``)."""
    cfg = json.loads(Path(run, "config.json").read_text())
    return cfg["task"] if cfg["task"] == "policy" else cfg["data_config"]["layout"]


def training_minutes(run: str | Path) -> dict[int, float]:
    """Wall minutes of training up to each logged step, from ``train.csv``'s samples/s (each row covers the
    steps since the previous row; a resumed run's rows continue the sum, its restart time is not counted)."""
    path = Path(run, "train.csv")
    if not path.exists():
        return {}
    batch = int(json.loads(Path(run, "config.json").read_text())["train"]["batch_size"])
    with open(path, newline="") as f:
        rows = list(csv.DictReader(f))
    out, total, prev = {}, 0.0, 0
    for r in rows:
        step, rate = int(r["step"]), float(r.get("samples_per_s") or 0)
        total += (step - prev) * batch / rate / 60 if rate > 0 else 0.0
        out[step], prev = total, step
    return out


def minutes_at(minutes: dict[int, float], step: int) -> float | None:
    """Minutes at ``step`` (the last logged step at or before it)."""
    done = [s for s in minutes if s <= step]
    return round(minutes[max(done)], 3) if done else None


def earlier_curve(path: Path) -> dict:
    """The curve written by an earlier call (``{}`` when there is none); a file that is not one (a shell's
    ``> RUN/curve.json`` truncates it before the call reads it) is a clear error, never silently replaced."""
    if not path.exists():
        return {}
    try:
        old = json.loads(path.read_text())
    except (OSError, UnicodeDecodeError, json.JSONDecodeError) as e:
        raise BadValue(f"{path}: not a learning curve written by `videoworld eval curve` or `videoworld robot curve` ({e}); move it away "
                       f"to compute the curve again (the command writes it itself: do not redirect into it)") from e
    if not isinstance(old, dict):
        raise BadValue(f"{path}: not a learning curve written by `videoworld eval curve` (a JSON object expected)")
    return old


def resumed_rows(path: Path, settings: dict) -> dict[int, dict]:
    """The rows by step that an earlier call wrote to ``path`` with the same ``settings`` (``{}`` otherwise): what
    an interrupted curve keeps."""
    old = earlier_curve(path)
    return {r["step"]: r for r in old.get("rows", [])} if old.get("settings") == settings else {}


def read_curve(run: str | Path) -> list[dict]:
    """The rows an earlier ``learning_curve`` of ``run`` wrote to ``RUN/curve.json`` (a clear error when none)."""
    path = Path(run, "curve.json")
    if not path.exists():
        raise NotFound(f"{path}: no learning curve yet (run `videoworld eval curve --run {run} ...` first)")
    return list(earlier_curve(path).get("rows", []))


def curves_beside(name: str, rows, beside: list[str], read=read_curve) -> dict:
    """``{name: rows}`` and, for each ``NAME=RUN`` of ``beside``, ``read(RUN)`` (by default that run's curve; the
    figures' ``--beside``)."""
    curves = {name: rows}
    for spec in beside:
        other, sep, run = spec.partition("=")
        if not sep or not other or not run:
            raise BadValue(f"--beside {spec!r}: expected NAME=RUN")
        curves[other] = read(run)
    return curves


def learning_curve(run: str | Path, layout: str, testset: str | Path, options: str = "", limit: int = 200,
                   seed: int = 0, progress: bool = False, exclude_games: str | None = None) -> list[dict]:
    """One row per checkpoint: step, training tokens, first-sample legal rate, best-action accuracy,
    action-value (each with its 95% interval); written to ``RUN/curve.json`` (rows of earlier calls with
    the same settings are kept, so an interrupted curve resumes)."""
    path = Path(run, "curve.json")
    key = {"layout": layout, "testset": str(testset), "options": options, "limit": limit, "seed": seed}
    if exclude_games is not None:
        key["exclude_games"] = str(exclude_games)
    rows = resumed_rows(path, key)
    per_step, minutes = tokens_per_step(run), training_minutes(run)
    for step, ckpt in list_checkpoints(run):
        if step in rows:
            continue
        player = make_player(f"{layout}:{ckpt}{options}", seed=seed)
        try:
            m = evaluate_player(player, testset, limit=limit, progress=progress, exclude_games=exclude_games)
        finally:
            player.close()
        rows[step] = {"step": step, "tokens": step * per_step, "minutes": minutes_at(minutes, step), **{k: m.get(k) for k in (
            "positions", "legal_rate", "legal_rate_first_sample", "legal_rate_first_sample_ci", "action_accuracy",
            "action_accuracy_ci", "action_value", "action_value_ci")}}
        write_json_atomic(path, {"settings": key, "rows": [rows[s] for s in sorted(rows)]})
    return [rows[s] for s in sorted(rows)]


def curve_figure(curves: dict[str, list[dict]], path: str | Path) -> Path:
    """Best-action accuracy, action-value and first-sample legal rate (95% intervals shaded) against training
    minutes (training tokens when a run's rows carry no minutes), one line per run (``curves``: name -> rows of
    ``learning_curve``): the paper's Fig. 1 at the scale of the run."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    by_minutes = all(r.get("minutes") is not None for rows in curves.values() for r in rows)
    xkey = "minutes" if by_minutes else "tokens"
    fig, axes = plt.subplots(1, 3, figsize=(14, 3.6))
    for ax, key, title in ((axes[0], "action_accuracy", "best-action accuracy"),
                           (axes[1], "action_value", "action-value"),
                           (axes[2], "legal_rate_first_sample", "legal rate (first sample)")):
        for name, rows in curves.items():
            rows = [r for r in rows if r.get(key) is not None]
            if not rows:
                continue
            x = [r[xkey] for r in rows]
            ax.plot(x, [r[key] for r in rows], marker="o", label=name)
            ci = [r.get(key + "_ci") or (r[key], r[key]) for r in rows]
            ax.fill_between(x, [c[0] for c in ci], [c[1] for c in ci], alpha=0.2)
        ax.set_xlabel("training minutes" if by_minutes else "training tokens")
        ax.set_title(title)
        ax.set_ylim(0, 1)
        ax.grid(alpha=0.3)
    axes[0].legend(fontsize=8)
    fig.tight_layout()
    return write_figure_atomic(path, fig, dpi=110)
