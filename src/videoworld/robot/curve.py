"""Robot learning curves: closed-loop success of a run's checkpoints beside its validation loss, against minutes.

Each checkpoint ``RUN/checkpoints/step_*`` is played as the policy spec ``TEMPLATE`` with ``{ckpt}`` replaced
by the checkpoint's folder (``bc:{ckpt}``, ``videoworld:{ckpt}@idm=IDM``...) on ``episodes`` held-out seeds of
each task (``robot.evaluate.evaluate_all``: the same seeds at every checkpoint, so the curve compares like with
like). A row: the step, training minutes (``eval.curve.training_minutes``), the run's validation loss at that
step (its ``eval.csv``), success pooled over every episode with its Wilson 95% interval, and per task. Written to
``RUN/robot_curve.json`` after every checkpoint; a second call with the same settings resumes.
"""

from __future__ import annotations

from pathlib import Path

from ..errors import BadValue
from ..eval.curve import earlier_curve, minutes_at, resumed_rows, training_minutes
from ..io import write_figure_atomic, write_json_atomic
from ..models.checkpoint import list_checkpoints
from ..stats import wilson
from ..train.trainer import read_csv
from .evaluate import evaluate_all

CURVE_FILE = "robot_curve.json"


def validation_by_step(run: str | Path) -> dict[int, dict]:
    """The run's periodic validation rows (``eval.csv``) by step; ``{}`` when it has none."""
    path = Path(run, "eval.csv")
    if not path.exists():
        return {}
    return {int(r["step"]): {k: float(v) for k, v in r.items() if k != "step" and v not in ("", None)}
            for r in read_csv(path)}


def pooled_success(tasks: dict) -> dict:
    """Success over every episode of ``tasks`` (``evaluate_all``'s per-task rows) with its Wilson interval."""
    wins = sum(round(r["success"] * r["episodes"]) for r in tasks.values())
    n = sum(r["episodes"] for r in tasks.values())
    lo, hi = wilson(wins, n) if n else (0.0, 1.0)
    return {"success": wins / n if n else 0.0, "success_ci": [float(lo), float(hi)], "episodes": n}


def robot_curve(run: str | Path, template: str, env: str, tasks: list[str], episodes: int, seed: int = 1000,
                max_steps: int | None = None, workers: int = 1, progress=None) -> list[dict]:
    """One row per checkpoint of ``run`` (see the module's docstring)."""
    if "{ckpt}" not in template:
        raise BadValue(f"policy template {template!r} has no {{ckpt}} to put each checkpoint in (e.g. bc:{{ckpt}})")
    path = Path(run, CURVE_FILE)
    key = {"template": template, "env": env, "tasks": list(tasks), "episodes": episodes, "seed": seed,
           "max_steps": max_steps}
    rows = resumed_rows(path, key)
    minutes, val = training_minutes(run), validation_by_step(run)
    for step, ckpt in list_checkpoints(run):
        if step in rows:
            continue
        res = evaluate_all(env, template.replace("{ckpt}", str(ckpt)), episodes, tasks, seed=seed, workers=workers,
                           max_steps=max_steps)["tasks"]
        rows[step] = {"step": step, "minutes": minutes_at(minutes, step), **val.get(step, {}), **pooled_success(res),
                      "tasks": {t: r["success"] for t, r in res.items()}}
        write_json_atomic(path, {"settings": key, "rows": [rows[s] for s in sorted(rows)]})
        if progress:
            progress(step, rows[step])
    return [rows[s] for s in sorted(rows)]


def read_robot_curve(run: str | Path) -> list[dict]:
    return list(earlier_curve(Path(run, CURVE_FILE)).get("rows", []))


def validation_curve(run: str | Path) -> list[tuple[float, float]]:
    """``(training minutes, validation loss)`` at every periodic validation of ``run`` (``eval.csv``): the loss of
    the actions a policy executes, i.e. the plan MSE where the run regresses a plan (an action-oracle with
    ``--plan-head``, whose ``val_loss`` adds the frame tokens' loss), else ``val_loss``."""
    minutes, rows = training_minutes(run), sorted(validation_by_step(run).items())
    key = "val_plan_mse" if any("val_plan_mse" in r for _, r in rows) else "val_loss"
    return [(m, r[key]) for step, r in rows if key in r and (m := minutes_at(minutes, step)) is not None]


def robot_curve_figure(runs: dict[str, str | Path], path: str | Path) -> Path:
    """Closed-loop success (95% intervals shaded) of each run's checkpoints (``RUN/robot_curve.json``) and its
    validation loss at every periodic validation, against training minutes, a line per run (``runs``: name ->
    run folder)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, (ax_s, ax_l) = plt.subplots(1, 2, figsize=(10, 3.6))
    for name, run in runs.items():
        rows = [r for r in read_robot_curve(run) if r.get("minutes") is not None]
        x = [r["minutes"] for r in rows]
        line = ax_s.plot(x, [r["success"] for r in rows], marker="o", label=name)[0]
        ax_s.fill_between(x, [r["success_ci"][0] for r in rows], [r["success_ci"][1] for r in rows], alpha=0.2)
        val = validation_curve(run)
        if val:
            ax_l.plot(*zip(*val), marker=".", color=line.get_color(), label=name)
    for ax, title in ((ax_s, "closed-loop success (held-out seeds)"), (ax_l, "validation loss of the actions")):
        ax.set_xlabel("training minutes")
        ax.set_title(title)
        ax.grid(alpha=0.3)
    ax_s.set_ylim(0, 1)
    ax_l.set_yscale("log")
    ax_s.legend(fontsize=8)
    fig.tight_layout()
    return write_figure_atomic(path, fig, dpi=110)
