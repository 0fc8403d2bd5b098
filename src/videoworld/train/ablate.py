"""``videoworld ablate``: train and evaluate variants of one pipeline from one config, one table (Sec. 5.5).

A variant changes one setting of one stage: ``STAGE.FIELD=V1,V2,...`` where STAGE is ``tokenizer``,
``ldm`` or ``transformer`` and FIELD a field of that stage's model config (``ldm.horizon``,
``ldm.levels``, ``transformer.dim``...), train config (``transformer.steps``, ``ldm.lr``) or data config
(``transformer.layout`` for codes-only vs codes+frame, ``transformer.target`` for played vs oracle data);
``transformer.preset=tiny,50m`` changes the size, and ``data=DIR1,DIR2`` the training games (a data-source
ablation: e.g. engine games as played, the same re-annotated, another source). Values are parsed by the
field's type (``ldm.levels=8x8x8x5x5x5,8x5x5x5`` for tuples). A value may carry more settings after
``+``: ``data=DIR_ORACLE+transformer.target=oracle`` (the same games, re-annotated).

Stages that a variant does not change are shared: the tokenizer is trained once, an LDM once per LDM
setting, tokens once per (tokenizer, LDM, data, target). Every stage is resumable (a finished run
folder is reused; a killed one resumes from its checkpoint), so rerunning the command finishes the
table. Each variant is evaluated on the test set (Video-GoBench metrics) and by its validation loss.
"""

from __future__ import annotations

import dataclasses
import hashlib
import json
import typing
from pathlib import Path

from ..agent.players import NeuralPlayer
from ..data.tokens import tokenize
from ..errors import BadValue
from ..eval.gobench import evaluate_player
from ..io import write_json_atomic, write_text_atomic
from ..models.checkpoint import load_model
from .recipes import get_recipe, run

STAGES = ("tokenizer", "ldm", "transformer")
STAGE_PRESET = {("transformer", "small"): "50m", ("transformer", "paper"): "300m"}  # the pipeline size -> the stage's


@dataclasses.dataclass(frozen=True)
class AblationConfig:
    gobench: str  # a Video-GoBench folder: train/, test_games/, testset/
    preset: str = "tiny"
    steps: tuple = (("tokenizer", None), ("ldm", None), ("transformer", None))  # per-stage steps (None: recipe)
    retries: int = 3  # neural player resamples in the evaluation
    eval_positions: int | None = None  # test positions (None: all)
    tokenizer: str | None = None  # a trained tokenizer run to share (unless a variant changes the tokenizer)
    games: int | None = None  # training games tokenized for the transformer (a prefix of the store; None: all)


def parse_vary(text: str) -> tuple[str, list[str]]:
    """``ldm.horizon=1,3,5`` -> (``ldm.horizon``, [``1``, ``3``, ``5``])."""
    key, sep, vals = text.partition("=")
    if not sep or not vals:
        raise BadValue(f"--vary wants KEY=V1,V2,..., got {text!r}")
    key = key.strip()
    stage = key.split(".")[0]
    if key != "data" and (stage not in STAGES or "." not in key):
        raise BadValue(f"--vary {key}: the key is data or STAGE.FIELD with STAGE in {STAGES}")
    return key, [v.strip() for v in vals.split(",") if v.strip()]


def _typed(cls, field: str, value: str):
    hint = typing.get_type_hints(cls).get(field)
    if hint is None:
        raise BadValue(f"{cls.__name__} has no field {field!r}")
    if hint is bool:
        return value.lower() in ("1", "true", "yes")
    if hint is int:
        return int(value)
    if hint is float:
        return float(value)
    if hint is tuple or "tuple" in str(hint):
        return tuple(int(x) if x.lstrip("-").isdigit() else float(x) for x in value.split("x"))
    return value


def stage_recipe(stage: str, preset: str, settings: dict, steps: int | None):
    """The recipe of a stage with ``settings`` {field: str value} applied to model, train or data config."""
    preset = settings.get("preset") or STAGE_PRESET.get((stage, preset), preset)
    r = get_recipe(stage, preset, steps=steps)
    model, train, data = {}, {}, {}
    for field, value in settings.items():
        if field == "preset":
            continue
        for cfg, out in ((r.model, model), (r.train, train), (r.data, data)):
            if field in {f.name for f in dataclasses.fields(cfg)}:
                out[field] = _typed(type(cfg), field, value)
                break
        else:
            raise BadValue(f"{stage}.{field}: not a field of the {stage} model, train or data config")
    if stage == "ldm" and "horizon" in model:
        data.setdefault("horizon", model["horizon"])
    return dataclasses.replace(r, model=dataclasses.replace(r.model, **model), train=dataclasses.replace(r.train, **train),
                               data=dataclasses.replace(r.data, **data))


def _key(*parts) -> str:
    return hashlib.blake2b(json.dumps(parts, sort_keys=True, default=str).encode(), digest_size=5).hexdigest()


def _train(stage, recipe, data, out: Path, val_data=None, **kw) -> Path:
    if (out / "summary.json").exists():
        return out  # finished earlier
    run(stage, recipe, str(data), out, val_data=None if val_data is None else str(val_data),
        resume=(out / "checkpoints").exists(), progress=False, **kw)
    return out


def run_variant(cfg: AblationConfig, settings: dict, out: Path) -> dict:
    """Train (or reuse) every stage for one variant and evaluate it; ``settings``: {stage: {field: value}}."""
    gb = Path(cfg.gobench)
    data = settings.get("data", {}).get("", str(gb / "train"))
    steps = dict(cfg.steps)
    shared = out / "shared"
    tset = settings.get("tokenizer", {})
    if cfg.tokenizer and not tset:
        tok_dir = Path(cfg.tokenizer)
    else:
        tok_dir = _train("tokenizer", stage_recipe("tokenizer", cfg.preset, tset, steps["tokenizer"]), gb / "train",
                         shared / f"tokenizer-{_key(tset)}", val_data=gb / "test_games")
    lset = settings.get("ldm", {})
    ldm_dir = _train("ldm", stage_recipe("ldm", cfg.preset, lset, steps["ldm"]), data,
                     shared / f"ldm-{_key(tset, lset, data)}", val_data=gb / "test_games")
    xset = settings.get("transformer", {})
    target = xset.get("target", "played")
    xrec = stage_recipe("transformer", cfg.preset, xset, steps["transformer"])
    depth = xrec.data.context - 1  # the play-time codes its windows need
    tokens = shared / f"tokens-{_key(tset, lset, data, target, *([cfg.games, depth] if cfg.games else []))}"
    tok, ldm = load_model(tok_dir, kind="tokenizer")[0], load_model(ldm_dir, kind="ldm")[0]  # codes for every layout
    src = {"tokenizer": str(Path(tok_dir).resolve()), "ldm": str(Path(ldm_dir).resolve())}
    kw = {"max_games": cfg.games, "context_depth": depth} if cfg.games else {}
    tokenize(tok, ldm, data, tokens / "train", sources=src, progress=False, target=target, **kw)
    tokenize(tok, ldm, gb / "test_games", tokens / "test", sources=src, progress=False, **kw)
    name = _key(tset, lset, xset, data)
    tr_dir = _train("transformer", xrec, tokens / "train", out / "variants" / f"transformer-{name}",
                    val_data=tokens / "test" if target == "played" else None)
    summary = json.loads((tr_dir / "summary.json").read_text())
    player = NeuralPlayer(str(tr_dir), seed=0, retries=cfg.retries)
    metrics = evaluate_player(player, gb / "testset", limit=cfg.eval_positions, progress=False)
    return {"run": str(tr_dir), "val_loss": summary.get("val_loss"), "one_new_stone": summary.get("one_new_stone"),
            **{k: metrics.get(k) for k in ("legal_rate", "legal_rate_first_sample", "action_accuracy", "action_value",
                                           "positions")}}


def plan_variants(vary: list[str]) -> list[tuple[str, str, dict]]:
    """The baseline, then one variant per value of every ``--vary``: ``(key, value, {stage: {field: value}})``."""
    plans = [("baseline", "-", {})]
    for text in vary:
        key, values = parse_vary(text)
        for v in values:
            settings: dict = {}
            for k, val in [(key, v.split("+")[0])] + [(a, b[0]) for a, b in map(parse_vary, v.split("+")[1:])]:
                stage, _, field = k.partition(".")
                settings.setdefault(stage, {})[field] = val
            plans.append((key, v, settings))
    return plans


def ablate(cfg: AblationConfig, vary: list[str], out: str | Path, log=print) -> dict:
    """Every value of every ``--vary`` (one at a time, the others at their defaults); a table in ``out``."""
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    rows = []
    plans = plan_variants(vary)
    for key, value, settings in plans:
        log(f"[ablate] {key}={value}")
        row = {"vary": key, "value": value, **run_variant(cfg, settings, out)}
        rows.append(row)
        write_json_atomic(out / "ablation.json", {"config": dataclasses.asdict(cfg), "vary": vary, "rows": rows})
    md = ["| vary | value | val loss | one new stone | legal % | legal % (first sample) | best-action % | action-value % |",
          "|---|---|---|---|---|---|---|---|"]

    def pct(x):
        return "-" if x is None else f"{100 * x:.1f}"

    for r in rows:
        md.append(f"| {r['vary']} | {r['value']} | {r['val_loss']:.3f} | {pct(r['one_new_stone'])} | {pct(r['legal_rate'])} | "
                  f"{pct(r['legal_rate_first_sample'])} | {pct(r['action_accuracy'])} | {pct(r['action_value'])} |")
    text = "# Ablation\n\n" + "\n".join(md) + f"\n\n{len(rows)} variants; test set: {Path(cfg.gobench) / 'testset'}.\n"
    write_text_atomic(out / "ablation.md", text)
    return {"rows": rows, "markdown": text, "out": str(out)}
