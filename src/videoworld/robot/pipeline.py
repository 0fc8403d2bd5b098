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
    out/eval/                        episode GIFs; results/ per (environment, policy, task), kept for resuming
    out/eval/strips/                 per environment and learned policy: imagined vs observed frames (PNG)
    out/results.json, out/results.md success rates per environment, policy and task (95% intervals), the
                                     chains' lengths per policy (``results["chains"]``), stage times

Several environments (``envs`` holding tabletop and metaworld) give joint training: one data set, one
set of models, evaluated in each environment on its own tasks.
"""

from __future__ import annotations

import contextlib
import json
import os
import time
from dataclasses import asdict, dataclass
from pathlib import Path

from ..data.robot_tokens import tokenize_split
from ..io import write_json_atomic, write_text_atomic
from ..models.checkpoint import load_model, resolve_checkpoint
from ..train.recipes import get_recipe, run
from .demos import record_demos
from .evaluate import evaluate, evaluate_chains, evaluation_pool
from .experts import CALVIN_ENVS, env_of
from .strip import frame_strip

POLICIES = ("videoworld", "video", "actions")
REFERENCES = {"bc": "", "bc-all": "-all"}  # the behaviour-cloning reference: labelled subset, every demonstration
CHAINS = "chains"  # the results' key of the CALVIN-style chains
LABELS = {"expert": "scripted expert (upper bound)", "random": "random actions (floor)",
          "videoworld": "VideoWorld (LDM codes + IDM)", "video": "video-only transformer + IDM",
          "actions": "action-oracle transformer (ground-truth actions)",
          "bc": "reference: behaviour cloning, labelled subset (not a method of the paper)",
          "bc-all": "reference: behaviour cloning, every demonstration (not a method of the paper)"}


@dataclass(frozen=True)
class RobotPipelineConfig:
    tasks: tuple = ("turn_on_light", "turn_off_light")  # one task family; tasks of either environment
    episodes: int = 40  # demonstrations per task
    labelled: int = 16  # episodes whose actions the IDM may read (the rest is unlabeled video)
    image_size: int = 64  # camera resolution (models read it at their own size)
    preset: str = "tiny"
    steps: int | None = None  # every training stage's steps (None: the recipe's)
    bc_preset: str | None = None  # the reference's own recipe, its steps included (None: ``preset`` at ``steps``)
    oracle_preset: str | None = None  # the action-oracle's own recipe, steps included (e.g. ``cpu-oracle``; None: as above)
    idm_preset: str | None = None  # both IDMs' own recipe, steps included (``cpu``: the 64 px camera; None: as above)
    eval_episodes: int = 20  # closed-loop episodes per task and policy
    eval_max_steps: int | None = None  # episode limit in evaluation and chains (None: the environment's: tabletop 150)
    seed: int = 0
    temperature: float = 0.0
    vocab: str = "compact"  # the transformers' frame vocabulary: compact (codes seen in training) or digits (all)
    view: str = "pixels"  # what the video policies' IDM reads of the current frame: pixels or tokens (decoded)
    chains: int = 0  # CALVIN-style chains of 5 tasks per policy (tabletop: all 6 trained; calvin: CALVIN's own draw)
    env: str | None = None  # every task's environment (None: by task name; "calvin" / "calvin-tiny": CALVIN's own simulator)
    workers: int | None = None  # evaluation processes (None: every core)


def _recipe(cfg: RobotPipelineConfig, own: str | None) -> tuple[str, int | None]:
    """A stage's preset and steps: its ``own`` recipe with that recipe's steps, else the pipeline's at ``cfg.steps``."""
    return (own, None) if own else (cfg.preset, cfg.steps)


def _train(task: str, preset: str, data: Path, out: Path, steps, ldm=None, layout=None, vocab=None,
           progress=True) -> dict:
    recipe = get_recipe(task, preset, data={"layout": layout, "vocab": vocab}, steps=steps,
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
    """Tokenizer and LDM on every demo, tokens, the three transformers, the two IDMs (labelled episodes), the
    behaviour-cloning reference (labelled episodes, and every demonstration)."""
    summaries = {}
    for name, task in (("tokenizer", "robot_tokenizer"), ("ldm", "robot_ldm")):
        with stage(name):
            summaries[name] = _train(task, cfg.preset, demos, out / name, cfg.steps, progress=progress)
    with stage("tokens"):
        tok, ldm = (load_model(out / n, kind=k)[0] for n, k in (("tokenizer", "tokenizer"), ("ldm", "ldm")))
        sources = {"tokenizer": str(resolve_checkpoint(out / "tokenizer")), "ldm": str(resolve_checkpoint(out / "ldm"))}
        tokenize_split(tok, ldm, demos, out / "tokens", sources, progress=progress)
    for lay in POLICIES:
        preset, steps = _recipe(cfg, cfg.oracle_preset if lay == "actions" else None)
        with stage(f"transformer-{lay}"):
            summaries[f"transformer-{lay}"] = _train("robot_transformer", preset, out / "tokens",
                                                     out / f"transformer-{lay}", steps, layout=lay, vocab=cfg.vocab,
                                                     progress=progress)
    idm_preset, idm_steps = _recipe(cfg, cfg.idm_preset)
    with stage("idm"):
        summaries["idm"] = _train("robot_idm", idm_preset, demos, out / "idm", idm_steps, ldm=str(out / "ldm"),
                                  progress=progress)
    with stage("idm-video"):
        summaries["idm-video"] = _train("robot_idm", f"{idm_preset}-video", demos, out / "idm-video", idm_steps,
                                        progress=progress)
    bc_preset, bc_steps = _recipe(cfg, cfg.bc_preset)
    for name, suffix in REFERENCES.items():
        with stage(name):
            summaries[name] = _train("robot_bc", bc_preset + suffix, demos, out / name, bc_steps, progress=progress)
    return summaries


def policy_specs(cfg: RobotPipelineConfig, out: Path) -> dict:
    """The evaluated policies' specs (``robot.evaluate.make_policy``) by name."""
    specs = {"expert": "expert", "random": "random",
             "videoworld": f"videoworld:{out / 'transformer-videoworld'}@idm={out / 'idm'}",
             "video": f"video:{out / 'transformer-video'}@idm={out / 'idm-video'}",
             "actions": f"actions:{out / 'transformer-actions'}",
             **{name: f"bc:{out / name}" for name in REFERENCES}}
    for name in POLICIES:
        if cfg.temperature:
            specs[name] += f"@temperature={cfg.temperature}"
        if cfg.view != "pixels" and name != "actions":
            specs[name] += f"@view={cfg.view}"
    return specs


def _workers(cfg: RobotPipelineConfig, jobs: list) -> int:
    return min(len(jobs), cfg.workers or os.cpu_count() or 1)


def _map_jobs(fn, jobs: list, cfg: RobotPipelineConfig) -> list:
    """``fn`` over ``jobs`` in ``cfg.workers`` processes (one thread each), results in job order."""
    workers = _workers(cfg, jobs)
    if workers > 1:
        with evaluation_pool(workers, [j[0] for j in jobs], [j[2] for j in jobs]) as pool:
            return list(pool.map(fn, jobs))
    return [fn(j) for j in jobs]


def _eval_job(job: tuple) -> tuple:
    """One (environment, policy, task) evaluation, or a policy's chains (task ``CHAINS``), in a worker process.

    Its result is kept in ``out/eval/results/`` with what it was asked (spec, episodes, limits): a killed
    evaluation resumes at the jobs it had not finished, a changed question is asked again."""
    env_name, pol, spec, task, cfg, out = job
    videos = str(out / "eval" / env_name / pol)
    asked = {"spec": spec, "episodes": cfg.chains if task == CHAINS else cfg.eval_episodes,
             "image_size": cfg.image_size, "max_steps": cfg.eval_max_steps}

    def ask() -> dict:
        if task == CHAINS:
            return evaluate_chains(spec, cfg.chains, image_size=cfg.image_size, videos=videos, env_name=env_name,
                                   max_steps=cfg.eval_max_steps)
        return evaluate(env_name, spec, cfg.eval_episodes, [task], videos=videos, image_size=cfg.image_size,
                        max_steps=cfg.eval_max_steps)[task]

    return env_name, pol, task, _kept(out / "eval" / "results" / f"{env_name}-{pol}-{task}.json", asked, ask)


def _kept(path: Path, asked: dict, ask) -> dict:
    """The result kept at ``path`` if it answers the same question ``asked``, else ``ask()``, kept there."""
    if path.exists():
        kept = json.loads(path.read_text())
        if kept.get("asked") == asked:  # an older or other question is asked again
            return kept["result"]
    res = ask()
    write_json_atomic(path, {"asked": asked, "result": res})
    return res


def _evaluate_policies(cfg: RobotPipelineConfig, out: Path, log) -> dict:
    """Closed-loop success of expert, random and the three learned policies, per environment and task; the
    (environment, policy, task) evaluations run in ``cfg.workers`` processes (greedy policies give the same
    results for any number)."""
    specs = policy_specs(cfg, out)
    jobs = [(cfg.env or env_of(t), pol, spec, t, cfg, out) for pol, spec in specs.items() for t in cfg.tasks]
    if cfg.chains:
        chains_env = cfg.env if cfg.env in CALVIN_ENVS else "tabletop"
        jobs += [(chains_env, pol, spec, CHAINS, cfg, out) for pol, spec in specs.items()]
    log(f"[robot] eval {', '.join(specs)} on {', '.join(cfg.tasks)} x {cfg.eval_episodes} episodes "
        f"({_workers(cfg, jobs)} processes)")
    results: dict = {}
    for env_name, pol, task, res in _map_jobs(_eval_job, jobs, cfg):  # in job order: environments, then policies, then tasks
        if task == CHAINS:
            results.setdefault("chains", {})[pol] = res
        else:
            results.setdefault(env_name, {}).setdefault(pol, {})[task] = res
    return results


def _strip_job(job: tuple) -> tuple:
    """One learned policy's strip of imagined vs observed frames on an environment's first task (kept)."""
    env_name, pol, spec, task, cfg, out = job
    path = out / "eval" / "strips" / f"{env_name}-{pol}.png"
    if not path.exists():  # a result whose picture is gone is asked again
        path.with_suffix(".json").unlink(missing_ok=True)

    def ask() -> dict:
        res = frame_strip(env_name, spec, task, path, image_size=cfg.image_size, max_steps=cfg.eval_max_steps)
        return {**res, "path": str(path.relative_to(out))}

    asked = {"spec": spec, "task": task, "image_size": cfg.image_size, "max_steps": cfg.eval_max_steps}
    return env_name, pol, _kept(path.with_suffix(".json"), asked, ask)


def _strips(cfg: RobotPipelineConfig, out: Path) -> dict:
    """Per environment (its first task) and learned policy: the strip's file, its error, the episode."""
    specs, first = policy_specs(cfg, out), {}
    for t in cfg.tasks:
        first.setdefault(cfg.env or env_of(t), t)
    jobs = [(e, pol, specs[pol], t, cfg, out) for e, t in first.items() for pol in POLICIES]
    strips: dict = {}
    for env_name, pol, res in _map_jobs(_strip_job, jobs, cfg):
        strips.setdefault(env_name, {})[pol] = res
    return strips


def run_pipeline(cfg: RobotPipelineConfig, out, progress: bool = True, log=print) -> dict:
    """Demos -> tokenizer, LDM, tokens, transformers, IDMs -> closed-loop evaluation; every stage resumes."""
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    stage = _Stages(log)
    demos = out / "demos"
    with stage("demos"):
        record_demos(demos, cfg.tasks, cfg.episodes, labelled=cfg.labelled, image_size=cfg.image_size, seed=cfg.seed,
                     workers=None, env=cfg.env)  # a no-op when done; written under a temporary name, renamed when complete
        demo_meta = json.loads((demos / "demos.json").read_text())
    log(f"[robot] {demo_meta['episodes']} demonstrations, {demo_meta['steps']} steps, {demo_meta['labelled']} labelled")
    summaries = _train_models(cfg, out, demos, stage, progress)
    with stage("eval"):
        results = _evaluate_policies(cfg, out, log)
    with stage("strips"):
        strips = _strips(cfg, out)
    report = {"config": asdict(cfg), "demos": demo_meta, "results": results, "strips": strips,
              "seconds": stage.seconds,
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
        if env_name == CHAINS:
            continue
        tasks = list(next(iter(pols.values())))
        lines += [f"## {env_name}", "", "| policy | " + " | ".join(tasks) + " | mean |",
                  "|---" * (len(tasks) + 2) + "|"]
        for pol, res in pols.items():
            cells = [f"{100 * res[t]['success']:.0f}% [{max(0.0, 100 * res[t]['low']):.0f}, "
                     f"{min(100.0, 100 * res[t]['high']):.0f}]" for t in tasks]
            mean = sum(res[t]["success"] for t in tasks) / len(tasks)
            lines.append(f"| {LABELS.get(pol, pol)} | " + " | ".join(cells) + f" | {100 * mean:.0f}% |")
        lines.append("")
    lines += _chains_markdown(report["results"].get(CHAINS, {}), report["config"].get("env") or "tabletop")
    lines += _strips_markdown(report.get("strips", {}))
    lines += ["Stage times (s): " + ", ".join(f"{k} {v}" for k, v in report["seconds"].items()), ""]
    return "\n".join(lines)


def _strips_markdown(strips: dict) -> list[str]:
    """Per environment and learned policy: the strip (imagined above, observed below) and its error."""
    lines = []
    for env_name, pols in strips.items():
        lines += [f"## Imagined (top) vs observed (bottom) frames: {env_name}", ""]
        for pol, r in pols.items():
            err = "no imagined frames" if r["mean_mse"] is None else f"imagined vs observed MSE {r['mean_mse']:.4f}"
            lines += [f"**{LABELS.get(pol, pol)}**: `{r['task']}`, seed {r['seed']}, "
                      f"{'success' if r['success'] else 'failure'} in {r['steps']} steps; steps {r['frames']}; {err}",
                      "", f"![{pol} on {r['task']}]({r['path']})", ""]
    return lines


def _chains_markdown(chains: dict, env_name: str = "tabletop") -> list[str]:
    """CALVIN's table: tasks completed in a row out of 5, the share of chains reaching each length."""
    if not chains:
        return []
    length = next(iter(chains.values()))["length"]
    lines = [f"## CALVIN-style chains ({env_name})", "",
             "| policy | chains | " + " | ".join(f">= {k}" for k in range(1, length + 1)) + " | average length |",
             "|---" * (length + 3) + "|"]
    for pol, c in chains.items():
        at = " | ".join(f"{100 * c['success_at'][str(k)]:.0f}%" for k in range(1, length + 1))
        lines.append(f"| {LABELS.get(pol, pol)} | {c['chains']} | {at} | {c['average_length']:.2f} "
                     f"[{c['average_length_low']:.2f}, {c['average_length_high']:.2f}] |")
    return lines + [""]
