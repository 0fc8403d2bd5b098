"""``videoworld report RUN_DIR``: one self-contained HTML page (and a Markdown twin) for a run folder.

A run folder is what ``make demo`` writes (any part may be missing; its section is then left out):
``gobench/`` (build.json, testset/), ``models/<run>/`` (config.json, summary.json, loss.png, figures),
``eval/<player>/metrics.json``, ``tournament/`` (report.md, winrate.png, games/*.sgf), any
``ablation.md`` (``videoworld ablate``) and top-level
figures (``stats.png``, ``train_game0.gif``). With ``probes=True`` the report also computes, from the
models it finds: generated next frames next to the truth, the decoded latent codes (imagination) with
their measured match to an oracle, code maps (UMAP or PCA) of the LDM's and of the predicted codes, and
the intervention on the predicted codes (paper Table 4c). Images are embedded (base64), SGFs linked.
"""

from __future__ import annotations

import base64
import html
import json
import time
from pathlib import Path

import numpy as np

from ..agent.players import NeuralPlayer
from ..data.clips import GoClipDataset
from ..data.testset import Testset
from ..errors import NotFound
from ..eval import probes
from ..eval.curve import curve_figure
from ..eval.figures import image_grid, save_png
from ..eval.gobench import evaluate_player
from ..go.engines import find_gnugo
from ..go.oracle import make_oracle
from ..go.render import render_boards
from ..io import write_text_atomic


class Page:
    """Sections of HTML and Markdown written side by side."""

    def __init__(self, root: Path, files: Path):
        self.root, self.files = root, files
        self.html: list[str] = []
        self.md: list[str] = []

    def h(self, text: str, level: int = 2):
        self.html.append(f"<h{level}>{html.escape(text)}</h{level}>")
        self.md.append("\n" + "#" * level + " " + text + "\n")

    def p(self, text: str):
        self.html.append(f"<p>{html.escape(text)}</p>")
        self.md.append(text + "\n")

    def img(self, path: Path, caption: str = ""):
        path = Path(path)
        if not path.exists():
            return
        mime = "image/gif" if path.suffix.lower() == ".gif" else "image/png"
        data = base64.b64encode(path.read_bytes()).decode()
        self.html.append(f'<figure><img src="data:{mime};base64,{data}" alt="{html.escape(caption)}">'
                         f"<figcaption>{html.escape(caption)}</figcaption></figure>")
        self.md.append(f"![{caption}]({_rel(path, self.root)})\n")

    def table(self, head: list[str], rows: list[list]):
        cells = "".join(f"<th>{html.escape(str(c))}</th>" for c in head)
        body = "".join("<tr>" + "".join(f"<td>{html.escape(_fmt(c))}</td>" for c in r) + "</tr>" for r in rows)
        self.html.append(f"<table><thead><tr>{cells}</tr></thead><tbody>{body}</tbody></table>")
        self.md.append("| " + " | ".join(head) + " |\n|" + "---|" * len(head) + "\n"
                       + "".join("| " + " | ".join(_fmt(c) for c in r) + " |\n" for r in rows))

    def pre(self, text: str, summary: str):
        self.html.append(f"<details><summary>{html.escape(summary)}</summary><pre>{html.escape(text)}</pre></details>")
        self.md.append(f"<details><summary>{summary}</summary>\n\n```\n{text}\n```\n</details>\n")

    def links(self, paths: list[Path], limit: int = 40):
        shown = paths[:limit]
        more = f" (+{len(paths) - limit} more)" if len(paths) > limit else ""
        self.html.append("<p>" + ", ".join(f'<a href="{html.escape(_rel(p, self.root))}">{html.escape(p.name)}</a>'
                                           for p in shown) + html.escape(more) + "</p>")
        self.md.append(", ".join(f"[{p.name}]({_rel(p, self.root)})" for p in shown) + more + "\n")


def _rel(p: Path, root: Path) -> str:
    try:
        return Path(p).resolve().relative_to(root.resolve()).as_posix()
    except ValueError:
        return Path(p).resolve().as_uri()


def _fmt(x) -> str:
    if isinstance(x, float):
        return f"{x:.4g}"
    return "-" if x is None else str(x)


def _md_table(text: str) -> tuple[list[str], list[list[str]]] | None:
    lines = [ln for ln in text.splitlines() if ln.startswith("|")]
    if len(lines) < 3:
        return None
    split = [[c.strip() for c in ln.strip("|").split("|")] for ln in lines]
    return split[0], split[2:]


def _runs(root: Path) -> list[Path]:
    return sorted(p.parent for p in root.rglob("summary.json") if (p.parent / "config.json").exists())


CSS = """body{font-family:system-ui,sans-serif;max-width:1100px;margin:2em auto;padding:0 1em;color:#222}
table{border-collapse:collapse;margin:.5em 0}td,th{border:1px solid #ccc;padding:3px 8px;font-size:14px}
th{background:#f3f3f3}img{max-width:100%;image-rendering:pixelated}figure{margin:.5em 0}
figcaption{font-size:13px;color:#555}pre{background:#f7f7f7;padding:.5em;overflow:auto;font-size:12px}
h1{border-bottom:2px solid #e8a33d}"""


def _data_section(page: Page, root: Path) -> None:
    gb = root / "gobench"
    if (gb / "build.json").exists():
        page.h("Video-GoBench data")
        page.pre(json.dumps(json.loads((gb / "build.json").read_text()), indent=1), "build.json")
    page.img(root / "train_game0.gif", "the first training game as board video")
    page.img(root / "stats.png", "dataset statistics: positions and unique states by move number; repetition")


def _models_section(page: Page, root: Path, runs: list[Path]) -> None:
    if not runs:
        return
    page.h("Models")
    rows = []
    for r in runs:
        s = json.loads((r / "summary.json").read_text())
        c = json.loads((r / "config.json").read_text())
        keys = [k for k in s if k not in ("task", "steps", "parameters")]
        rows.append([_rel(r, root), s.get("task"), c.get("preset"), s.get("parameters"), s.get("steps"),
                     ", ".join(f"{k} {_fmt(s[k])}" for k in keys[:6])])
    page.table(["run", "task", "preset", "parameters", "steps", "final metrics"], rows)
    for r in runs:
        page.h(_rel(r, root), 3)
        page.img(r / "loss.png", f"{r.name}: loss curves")
        for fig in sorted(r.glob("*.png")):
            if fig.name != "loss.png":
                page.img(fig, f"{r.name}: {fig.stem}")
        page.pre((r / "config.json").read_text(), "config.json")


def _curves_section(page: Page, root: Path, runs: list[Path], files: Path) -> None:
    curves = {_rel(r, root): json.loads((r / "curve.json").read_text())["rows"] for r in runs
              if (r / "curve.json").exists()}
    if not curves:
        return
    page.h("Learning curves")
    page.img(curve_figure(curves, files / "learning-curves.png"),
             "best-action accuracy, action-value and first-sample legal rate on the first test positions "
             "against training minutes, per run (95% intervals shaded)")
    page.table(["run", "step", "minutes", "tokens", "legal (first sample)", "best-action acc", "action-value"],
               [[n, r["step"], r.get("minutes"), r["tokens"], r.get("legal_rate_first_sample"), r.get("action_accuracy"),
                 r.get("action_value")] for n, rows in curves.items() for r in rows])


def _tables_sections(page: Page, root: Path) -> None:
    """The metrics of ``eval/*/metrics.json``, every ``ablation.md`` and the tournament's report."""
    evals = sorted((root / "eval").glob("*/metrics.json")) if (root / "eval").is_dir() else []
    if evals:
        page.h("Video-GoBench metrics (test set)")
        rows = []
        for m in evals:
            d = json.loads(m.read_text())
            rows.append([d.get("player"), d.get("positions"), d.get("legal_rate"), d.get("legal_rate_first_sample"),
                         d.get("action_accuracy"), d.get("action_value"), d.get("oracle")])
        page.table(["player", "positions", "legal", "legal (first sample)", "best-action acc", "action-value", "oracle"],
                   rows)
    for abl in sorted(root.rglob("ablation.md")):
        page.h(f"Ablation: {_rel(abl.parent, root)}")
        t = _md_table(abl.read_text())
        if t:
            page.table(*t)
    tour = root / "tournament"
    if (tour / "report.md").exists():
        page.h("Tournament: Table 1 rows")
        text = (tour / "report.md").read_text()
        t = _md_table(text)
        if t:
            page.table(*t)
        for line in text.splitlines():
            if line and not line.startswith(("|", "#")):
                page.p(line)
        page.img(tour / "winrate.png", "win rate of row against column")
        page.links(sorted((tour / "games").glob("*.sgf")))


def write_run_report(root: str | Path, probes: bool = True, oracle: str | None = "auto", positions: int = 12,
                     progress: bool = True, maps: str = "auto") -> dict:
    """Write ``root/report.html`` and ``root/report.md``; returns their paths and what was measured."""
    root = Path(root)
    if not root.is_dir():
        raise NotFound(f"run folder not found: {root}")
    files = root / "report_files"
    files.mkdir(exist_ok=True)
    page = Page(root, files)
    measured: dict = {}
    page.h(f"videoworld run: {root.name}", 1)
    page.p(f"{root.resolve()} - report written {time.strftime('%Y-%m-%d %H:%M')}")
    _data_section(page, root)
    runs = _runs(root)
    _models_section(page, root, runs)
    _curves_section(page, root, runs, files)
    testset = root / "gobench" / "testset"
    if probes and (testset / "testset.json").exists():
        measured.update(_probe_sections(page, root, runs, testset, oracle, positions, files, maps))
    _tables_sections(page, root)
    out_html, out_md = root / "report.html", root / "report.md"
    write_text_atomic(out_html, "<!doctype html><html><head><meta charset='utf-8'><title>videoworld report</title>"
                      f"<style>{CSS}</style></head><body>" + "\n".join(page.html) + "</body></html>\n")
    write_text_atomic(out_md, "\n".join(page.md))
    return {"html": str(out_html), "markdown": str(out_md), **measured}


def _players(page: Page, runs: list[Path]) -> dict:
    """The transformer runs that load as players (the others are named on the page)."""
    players = {}
    for r in runs:
        c = json.loads((r / "config.json").read_text())
        if c.get("task") == "transformer":
            try:
                players[r] = NeuralPlayer(str(r), seed=0, retries=3)
            except (ValueError, FileNotFoundError) as e:
                page.p(f"{r.name}: not loadable as a player ({e})")
    return players


def _generated_section(page: Page, players: dict, ts: Testset, files: Path) -> None:
    page.h("Generated next frames next to the truth")
    page.p("Per test position: the current frame, the game's next frame, then three sampled next frames.")
    games = ts.games()
    idx = np.linspace(0, len(ts) - 1, min(4, len(ts))).round().astype(int)
    for r, pl in players.items():
        rows = []
        for i in idx:
            rec = games[int(ts.arrays["game"][i])]
            t = int(ts.arrays["t"][i])
            states = rec.replay()
            size = pl.gen.tokenizer.cfg.image_size if pl.gen.tokenizer else 64
            samples = [pl.imagination(rec.board_at(t), int(ts.arrays["to_play"][i]))["generated"] for _ in range(3)]
            rows.append(render_boards(np.stack([states[t], states[t + 1], *samples]), size))
        fig = save_png(files / f"generated-{r.name}.png", image_grid(rows), max(1, 96 // rows[0].shape[1]))
        page.img(fig, f"{r.name}: current | truth | 3 samples")


def _imagination_section(page: Page, pl, ts: Testset, oracle_spec, n: int, files: Path) -> dict:
    oracle = None
    if oracle_spec:
        spec = ("gnugo:10" if find_gnugo() else None) if oracle_spec == "auto" else oracle_spec
        oracle = make_oracle(spec) if spec else None
    try:
        im = probes.imagination(pl, ts, oracle, n=n, strip=files / "imagination.png")
    finally:
        if oracle is not None:
            oracle.close()
    page.h("Decoded latent codes: the model's imagination")
    page.img(files / "imagination.png", "per row: the current frame, then the H predicted codes decoded by the LDM "
             "(new stones ringed)")
    page.table(["positions", "imagined move readable", "imagined reply readable", "reply = oracle's best",
                "reply action-value", "oracle"],
               [[im["positions"], im["first_readable_rate"], im["reply_readable_rate"], im["reply_accuracy"],
                 im["reply_action_value"], im["oracle"]]])
    return im


def _code_maps_section(page: Page, root: Path, pl, ts: Testset, files: Path, maps: str) -> None:
    ldm = pl.ldm
    train = root / "gobench" / "train"
    if train.is_dir():
        ds = GoClipDataset(train, horizon=ldm.cfg.horizon, size=ldm.cfg.image_size, perspective=ldm.cfg.perspective)
        z, lab = probes.ldm_code_points(ldm, ds, n=400)
        page.h("Latent code maps")
        page.img(probes.code_map_figure(z, lab, files / "codes-ldm.png", "LDM codes of training clips", maps),
                 "continuous LDM codes per index h, coloured by the distance of the move from the one before")
    zp, lp = probes.predicted_code_points(pl, ts, n=min(64, len(ts)))
    page.img(probes.code_map_figure(zp, lp, files / "codes-predicted.png", "codes predicted by the transformer", maps),
             "FSQ vectors of the codes the transformer samples at test positions")


def _intervention_section(page: Page, pl, ts: Testset) -> dict:
    """Paper Table 4c: the player's ``intervene`` option, none, code 1 and all codes random."""
    page.h("Intervention on the predicted codes (paper Table 4c)")
    rows, measured = [], {}
    for label, opt in (("as predicted", None), ("code 1 random", "1"), ("all codes random", "all")):
        pl.set_intervention(opt)
        pl.reset()
        m = evaluate_player(pl, ts, progress=False)
        rows.append([label, m["positions"], m["legal_rate"], m.get("legal_rate_first_sample"), m["action_accuracy"],
                     m["action_value"]])
        measured[label] = m
    pl.set_intervention(None)
    page.table(["codes", "positions", "legal", "legal (first sample)", "best-action acc", "action-value"], rows)
    return measured


def _probe_sections(page: Page, root: Path, runs: list[Path], testset: Path, oracle_spec, n: int, files: Path,
                    maps: str) -> dict:
    """What the report computes from the models it finds: samples, imagination, code maps, intervention."""
    ts = Testset(testset)
    players = _players(page, runs)
    if not players:
        return {}
    _generated_section(page, players, ts, files)
    vw = {r: p for r, p in players.items() if p.ldm is not None}
    if not vw:
        return {}
    pl = next(iter(vw.values()))
    measured = {"imagination": _imagination_section(page, pl, ts, oracle_spec, n, files)}
    _code_maps_section(page, root, pl, ts, files, maps)
    measured["intervention"] = _intervention_section(page, pl, ts)
    return measured
