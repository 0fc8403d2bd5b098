"""What this machine's hardware makes fast, decided in one place.

bfloat16 autocast pays on CUDA and on CPUs with bfloat16 matrix instructions (AMX or AVX-512 BF16: Intel
Sapphire Rapids and later); on a CPU without them (AVX2-only AMD EPYC, most laptops) torch emulates
bfloat16 and it runs slower than float32, so float32 is chosen there. ``speed_choices`` returns the
choice with its reason; every caller that has a ``bf16`` option takes ``None`` to mean "this choice", and
an explicit value overrides it. ``torch.compile`` is never chosen automatically: it costs about a minute
per process and pays only for data-scale jobs (``benchmarks/katanet.py`` measures it per CPU kind), so
it stays an option (``@compile=1``, ``--compile``) that those jobs set.
"""

from __future__ import annotations

import functools
import os
import platform
from dataclasses import asdict, dataclass
from pathlib import Path

BF16_FLAGS = ("amx_bf16", "avx512_bf16")  # /proc/cpuinfo flags of CPUs with bfloat16 matrix instructions


@dataclass(frozen=True)
class CPUInfo:
    model: str  # e.g. "AMD EPYC", "Intel(R) Xeon(R) Platinum 8481C"
    isa: str  # the widest vector instructions: AVX2, AVX512, ...
    bf16: bool  # bfloat16 matrix instructions (AMX / AVX-512 BF16)
    amx: bool
    cores: int

    @property
    def kind(self) -> str:
        """One line naming the CPU as figures cite it: "AMD EPYC (AVX2)", "Intel Xeon ... (AVX512, AMX)"."""
        extras = [self.isa] + (["AMX"] if self.amx else []) + (["BF16"] if self.bf16 and not self.amx else [])
        return f"{self.model} ({', '.join(extras)})"


def _cpuinfo_text() -> str:
    try:
        return Path("/proc/cpuinfo").read_text()
    except OSError:
        return ""


def parse_cpuinfo(text: str) -> tuple[str, set[str]]:
    """(model name, flags) from the text of ``/proc/cpuinfo`` (empty when it is not Linux's)."""
    model, flags = "", set()
    for line in text.splitlines():
        key, _, value = line.partition(":")
        key = key.strip()
        if key == "model name" and not model:
            model = value.strip()
        elif key == "flags" and not flags:
            flags = set(value.split())
    return model, flags


def vector_isa(flags: set[str]) -> str:
    """The widest x86 vector extension named by ``flags`` (AVX512, AVX2, AVX, SSE), else the machine name
    (an ARM laptop: "arm64"). Read from the flags, not from torch, so that ``videoworld engines`` needs no torch."""
    for flag, name in (("avx512f", "AVX512"), ("avx2", "AVX2"), ("avx", "AVX"), ("sse4_2", "SSE4.2")):
        if flag in flags:
            return name
    return platform.machine() or "unknown"


@functools.lru_cache(maxsize=1)
def cpu_info() -> CPUInfo:
    model, flags = parse_cpuinfo(_cpuinfo_text())
    return CPUInfo(model=model or platform.processor() or platform.machine(), isa=vector_isa(flags),
                   bf16=any(f in flags for f in BF16_FLAGS), amx=any(f.startswith("amx") for f in flags),
                   cores=os.cpu_count() or 1)


@dataclass(frozen=True)
class SpeedChoices:
    device: str
    bf16: bool
    reason: str

    def as_dict(self) -> dict:
        return asdict(self)


def speed_choices(device: str = "cpu", cpu: CPUInfo | None = None) -> SpeedChoices:
    """bfloat16 autocast or float32 for ``device`` ("cpu", "cuda", "cuda:1", ...) on this machine."""
    kind = str(device).split(":")[0]
    if kind == "cuda":
        return SpeedChoices(str(device), True, "CUDA: bfloat16 autocast")
    if kind != "cpu":
        return SpeedChoices(str(device), False, f"{kind}: float32")
    cpu = cpu or cpu_info()
    if cpu.bf16:
        return SpeedChoices(str(device), True, f"{cpu.kind}: bfloat16 instructions, bfloat16 autocast")
    return SpeedChoices(str(device), False, f"{cpu.kind}: no bfloat16 instructions, float32")


def choose_bf16(device: str, bf16: bool | None) -> bool:
    """An explicit ``bf16`` wins; ``None`` takes ``speed_choices(device)``."""
    return speed_choices(device).bf16 if bf16 is None else bool(bf16)


def machine_record(device: str = "cpu") -> dict:
    """What run metadata records of the machine: the CPU, its kind and the speed choices made."""
    cpu = cpu_info()
    return {"cpu": asdict(cpu), "cpu_kind": cpu.kind, "speed": speed_choices(device, cpu).as_dict()}
