"""Speed choices made from the hardware: bfloat16 only where the CPU has bfloat16 instructions."""

import json
import subprocess
import sys

import pytest

from videoworld.hardware import CPUInfo, choose_bf16, cpu_info, parse_cpuinfo, speed_choices, vector_isa

EPYC = "processor\t: 0\nmodel name\t: AMD EPYC\nflags\t\t: fpu sse4_2 avx avx2 fma\n\nprocessor\t: 1\n"
SPR = "model name\t: Intel(R) Xeon(R) Platinum 8481C\nflags\t\t: avx2 avx512f avx512_bf16 amx_bf16 amx_tile\n"


def _cpu(text: str) -> CPUInfo:
    model, flags = parse_cpuinfo(text)
    return CPUInfo(model, vector_isa(flags), any(f in flags for f in ("amx_bf16", "avx512_bf16")),
                   any(f.startswith("amx") for f in flags), 2)


def test_an_avx2_cpu_trains_in_float32_and_an_amx_cpu_in_bfloat16():
    epyc, spr = _cpu(EPYC), _cpu(SPR)
    assert (epyc.model, epyc.isa, epyc.bf16, epyc.kind) == ("AMD EPYC", "AVX2", False, "AMD EPYC (AVX2)")
    assert (spr.isa, spr.bf16, spr.amx) == ("AVX512", True, True) and spr.kind.endswith("(AVX512, AMX)")
    assert not speed_choices("cpu", epyc).bf16 and "float32" in speed_choices("cpu", epyc).reason
    assert speed_choices("cpu", spr).bf16
    assert speed_choices("cuda:1", epyc).bf16  # CUDA: bfloat16 whatever the host CPU


def test_an_explicit_choice_overrides_the_hardware():
    auto = speed_choices("cpu").bf16
    assert choose_bf16("cpu", None) == auto
    assert choose_bf16("cpu", True) is True and choose_bf16("cpu", False) is False


def test_self_play_settings_leave_the_choice_to_the_hardware_unless_given():
    from videoworld.agent.katanet_selfplay import SelfPlaySettings

    assert SelfPlaySettings.parse("katanet").bf16 is None
    assert SelfPlaySettings.parse("katanet:@bf16=1").bf16 is True
    assert SelfPlaySettings.parse("katanet:@bf16=0").bf16 is False


def test_engines_shows_the_cpu_and_the_choice():
    out = subprocess.run([sys.executable, "-m", "videoworld.cli", "engines", "--json"], capture_output=True,
                         text=True, timeout=120)
    machine = json.loads(out.stdout)["machine"]
    assert machine["cpu_kind"] == cpu_info().kind and machine["speed"]["bf16"] == speed_choices("cpu").bf16


@pytest.mark.parametrize("bf16", [True, False])
def test_the_trainer_runs_under_either_choice_and_records_it(tmp_path, bf16):
    """bfloat16 autocast on a CPU (emulated where the CPU lacks the instructions) trains, and the run's
    config records the choice."""
    from conftest import random_records
    from videoworld.data.store import write_shard
    from videoworld.train.recipes import get_recipe, run

    write_shard(tmp_path / "g" / "a", random_records(2, seed=5, max_moves=20))
    recipe = get_recipe("policy", "tiny", steps=6, eval_every=0, ckpt_every=3, batch_size=8, bf16=bf16)
    s = run("policy", recipe, str(tmp_path / "g"), str(tmp_path / "run"), progress=False)
    assert s["steps"] == 6 and s["val_loss"] > 0
    cfg = json.loads((tmp_path / "run" / "config.json").read_text())
    assert cfg["machine"]["bf16"] is bf16 and cfg["train"]["bf16"] is bf16
