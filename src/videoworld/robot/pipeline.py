"""``videoworld robot pipeline``: demos -> tokenizer -> LDM -> tokens -> transformers -> IDMs -> closed loop.

One folder holds every stage (each is skipped when finished, and a killed training run resumes from its
checkpoint)::

    out/demos/                       expert demonstrations (CALVIN format; the first ``labelled`` episodes keep actions)
    out/tokenizer/ out/ldm/          the frame tokenizer and the LDM (H = 10) on the demos' video
    out/tokens/                      the frozen models' tokens of every step
    out/transformer-videoworld/      the transformer on frames + latent codes (VideoWorld)
    out/transformer-video/           ... on frames only (video-only baseline)
    out/transformer-actions/         ... on frames + ground-truth actions (action-oracle baseline)
    out/idm/ out/idm-video/          IDMs with and without codes, trained on the labelled subset
    out/eval/                        episode GIFs
    out/results.json, out/results.md success rates per policy and task (95% intervals), stage times

Several environments (``envs`` holding tabletop and metaworld) give joint training: one data set, one
set of models, evaluated in each environment on its own tasks.
"""

from __future__ import annotations

import contextlib
import json
import time
from dataclasses import asdict, dataclass
from pathlib import Path

from ..data.robot_tokens import tokenize_split
from ..io import write_json_atomic, write_text_atomic
from ..models.checkpoint import load_model, resolve_checkpoint
from ..train.recipes import get_recipe, run
from .demos import record_demos
from .evaluate import evaluate
from .experts import env_of

POLICIES = ("videoworld", "video", "actions")
LABELS = {"expert": "scripted expert (upper bound)", "random": "random actions (floor)",
          "videoworld": "VideoWorld (LDM codes + IDM)", "video": "video-only transformer + IDM",
          "actions": "action-oracle transformer (ground-truth actions)"}


@dataclass(frozen=True)
class RobotPipelineConfig:
    tasks: tuple = ("turn_on_light", "turn_off_light")  # one task family; tasks of either environment
    episodes: int = 40  # demonstrations per task
    labelled: int = 16  # episodes whose actions the IDM may read (the rest is unlabeled video)
    image_size: int = 64  # camera resolution (models read it at their own size)
    preset: str = "tiny"
    steps: int | None = None  # every training stage's steps (None: the recipe's)
    eval_episodes: int = 20  # closed-loop episodes per task and policy
    eval_max_steps: int | None = None  # episode limit in evaluation (None: the environment's, tabletop 150)
    seed: int = 0
    temperature: float = 0.0


def _train(task: str, preset: str, data: Path, out: Path, steps, ldm=None, layout=None, progress=True) -> dict:
    recipe = get_recipe(task, preset, data={"layout": layout}, steps=steps,
                        ckpt_every=steps, eval_every=steps)
    return run(task, recipe, str(data), str(out), resume=out.exists(), preset=preset, ldm=ldm, progress=progress)


class _Stages:
    """Wall time per named stage, announced through ``log``."""

    def __init__(self, log):
        self.log, self.seconds = log, {}

    @contextlib.contextmanager
    def __call__(self, name: str):
        self.log(f"[robot] {name}")
        t0 = time.time()
        yield
        self.seconds[name] = round(time.time() - t0, 1)


def _train_models(cfg: RobotPipelineConfig, out: Path, demos: Path, stage, progress: bool) -> dict:
    """Tokenizer and LDM on every demo, tokens, the three transformers, the two IDMs (labelled episodes)."""
    summaries = {}
    for name, task in (("tokenizer", "robot_tokenizer"), ("ldm", "robot_ldm")):
        with stage(name):
            summaries[name] = _train(task, cfg.preset, demos, out / name, cfg.steps, progress=progress)
    with stage("tokens"):
        tok, ldm = (load_model(out / n, kind=k)[0] for n, k in (("tokenizer", "tokenizer"), ("ldm", "ldm")))
        sources = {"tokenizer": str(resolve_checkpoint(out / "tokenizer")), "ldm": str(resolve_checkpoint(out / "ldm"))}
        tokenize_split(tok, ldm, demos, out / "tokens", sources, progress=progress)
    for lay in POLICIES:
        with stage(f"transformer-{lay}"):
            summaries[f"transformer-{lay}"] = _train("robot_transformer", cfg.preset, out / "tokens",
                                                     out / f"transformer-{lay}", cfg.steps, layout=lay, progress=progress)
    with stage("idm"):
        summaries["idm"] = _train("robot_idm", cfg.preset, demos, out / "idm", cfg.steps, ldm=str(out / "ldm"),
                                  progress=progress)
    with stage("idm-video"):
        summaries["idm-video"] = _train("robot_idm", f"{cfg.preset}-video", demos, out / "idm-video", cfg.steps,
                                        progress=progress)
    return summaries


def _evaluate_policies(cfg: RobotPipelineConfig, out: Path, log) -> dict:
    """Closed-loop success of expert, random and the three learned policies, per environment."""
    specs = {"expert": "expert", "random": "random",
             "videoworld": f"videoworld:{out / 'transformer-videoworld'}@idm={out / 'idm'}",
             "video": f"video:{out / 'transformer-video'}@idm={out / 'idm-video'}",
             "actions": f"actions:{out / 'transformer-actions'}"}
    if cfg.temperature:
        specs = {k: (v + f"@temperature={cfg.temperature}" if k in POLICIES else v) for k, v in specs.items()}
    by_env: dict[str, list] = {}
    for t in cfg.tasks:
        by_env.setdefault(env_of(t), []).append(t)
    results: dict = {}
    for env_name, tasks in by_env.items():
        for pol, spec in specs.items():
            log(f"[robot] eval {pol} on {env_name}: {', '.join(tasks)} x {cfg.eval_episodes}")
            results.setdefault(env_name, {})[pol] = evaluate(env_name, spec, cfg.eval_episodes, tasks,
                                                             videos=str(out / "eval" / env_name / pol),
                                                             image_size=cfg.image_size, max_steps=cfg.eval_max_steps)
    return results


def run_pipeline(cfg: RobotPipelineConfig, out, progress: bool = True, log=print) -> dict:
    """Demos -> tokenizer, LDM, tokens, transformers, IDMs -> closed-loop evaluation; every stage resumes."""
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    stage = _Stages(log)
    demos = out / "demos"
    with stage("demos"):
        record_demos(demos, cfg.tasks, cfg.episodes, labelled=cfg.labelled, image_size=cfg.image_size, seed=cfg.seed,
                     workers=None)  # a no-op when done; written under a temporary name, renamed when complete
        demo_meta = json.loads((demos / "demos.json").read_text())
    log(f"[robot] {demo_meta['episodes']} demonstrations, {demo_meta['steps']} steps, {demo_meta['labelled']} labelled")
    summaries = _train_models(cfg, out, demos, stage, progress)
    with stage("eval"):
        results = _evaluate_policies(cfg, out, log)
    report = {"config": asdict(cfg), "demos": demo_meta, "results": results, "seconds": stage.seconds,
              "training": {k: {m: v for m, v in s.items() if not isinstance(v, (dict, list))}
                           for k, s in summaries.items()}}
    write_json_atomic(out / "results.json", report)
    write_text_atomic(out / "results.md", results_markdown(report))
    return report


def results_markdown(report: dict) -> str:
    lines = ["# Robot pipeline: closed-loop success rates", "",
             f"Tasks {', '.join(report['config']['tasks'])}; {report['demos']['episodes']} demonstrations "
             f"({report['demos']['labelled']} with actions), preset `{report['config']['preset']}`, "
             f"{report['config']['eval_episodes']} episodes per task and policy (95% Wilson intervals).", ""]
    for env_name, pols in report["results"].items():
        tasks = list(next(iter(pols.values())))
        lines += [f"## {env_name}", "", "| policy | " + " | ".join(tasks) + " | mean |",
                  "|---" * (len(tasks) + 2) + "|"]
        for pol, res in pols.items():
            cells = [f"{100 * res[t]['success']:.0f}% [{max(0.0, 100 * res[t]['low']):.0f}, "
                     f"{min(100.0, 100 * res[t]['high']):.0f}]" for t in tasks]
            mean = sum(res[t]["success"] for t in tasks) / len(tasks)
            lines.append(f"| {LABELS.get(pol, pol)} | " + " | ".join(cells) + f" | {100 * mean:.0f}% |")
        lines.append("")
    lines += ["Stage times (s): " + ", ".join(f"{k} {v}" for k, v in report["seconds"].items()), ""]
    return "\n".join(lines)
