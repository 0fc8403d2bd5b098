"""runs/*.sh: every recipe parses; the staged CALVIN video recipe names its stages, refuses others and keeps only
finished evaluations (the JSON of `robot eval`, printed after whatever else reached stdout)."""

import json
import os
import re
import stat
import subprocess
from pathlib import Path

import pytest

RUNS = Path(__file__).resolve().parents[2] / "runs"
VIDEOS = RUNS / "robot_calvin_videos.sh"


@pytest.mark.parametrize("script", sorted(RUNS.glob("*.sh")), ids=lambda p: p.name)
def test_recipe_parses(script):
    subprocess.run(["bash", "-n", str(script)], check=True)


def test_every_stage_is_run_by_default():
    text = VIDEOS.read_text()
    cases = set()
    for label in re.findall(r"^ {4}([a-z0-9|-]+)\)", text, re.M):
        cases |= set(label.split("|"))
    default = set(re.search(r"ALL=\((.*?)\)", text, re.S).group(1).split())
    assert cases == default and "eval-videoworld-imagined" in default


def test_unknown_stage_refused(tmp_path):
    r = subprocess.run(["bash", str(VIDEOS), str(tmp_path / "out"), "no-such-stage"], capture_output=True, text=True)
    assert r.returncode == 2 and "unknown stage: no-such-stage" in r.stderr
    assert list((tmp_path / "out").iterdir()) == []


def _fake_videoworld(bin_dir: Path, body: str) -> dict:
    """A `videoworld` first on PATH that runs ``body`` (bash), for the script's own bookkeeping."""
    bin_dir.mkdir()
    exe = bin_dir / "videoworld"
    exe.write_text("#!/usr/bin/env bash\n" + body + "\n")
    exe.chmod(exe.stat().st_mode | stat.S_IEXEC)
    return {**os.environ, "PATH": f"{bin_dir}{os.pathsep}{os.environ['PATH']}"}


def test_evaluation_kept_from_its_json_and_then_skipped(tmp_path):
    calls = tmp_path / "calls"
    env = _fake_videoworld(tmp_path / "bin", f'echo "$@" >> {calls}\necho "argv[0]=" \n'
                                             'printf \'{\\n "mean": 0.5,\\n "tasks": {}\\n}\\n\'')
    out = tmp_path / "out"
    for _ in range(2):
        subprocess.run(["bash", str(VIDEOS), str(out), "eval-video-imagined"], env=env, check=True,
                       capture_output=True)
    assert json.loads((out / "eval" / "video-imagined.json").read_text()) == {"mean": 0.5, "tasks": {}}
    assert sorted(p.name for p in (out / "eval").iterdir()) == ["video-imagined.json"]
    asked = calls.read_text().splitlines()
    assert len(asked) == 1 and f"video:{out}/transformer-video@idm={out}/idm-video-imagined" in asked[0]


def test_failed_evaluation_leaves_no_result(tmp_path):
    env = _fake_videoworld(tmp_path / "bin", 'echo "killed before its JSON"; exit 1')
    out = tmp_path / "out"
    r = subprocess.run(["bash", str(VIDEOS), str(out), "eval-videoworld-true"], env=env, capture_output=True)
    assert r.returncode != 0 and not (out / "eval" / "videoworld-true.json").exists()
