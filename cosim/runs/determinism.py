"""Check that a diagram gives the same bits whatever numerical kernels this machine's CPU selects.

numpy, scipy and the C library choose their kernels when a process starts, by what the CPU can do:
OpenBLAS its BLAS kernels (``OPENBLAS_CORETYPE`` overrides it), numpy the SIMD loops of its ufuncs
(``NPY_DISABLE_CPU_FEATURES`` narrows them), glibc the FMA or plain variants of its math functions
(``GLIBC_TUNABLES=glibc.cpu.hwcaps=...``). A block whose arithmetic goes through one of them (a
small ``@``, ``np.linalg``, ``np.sin`` on an AVX-512 machine, a Python ``x ** 2``) gives results
that move in their last bits from one machine to the next. Running the same diagram in child
processes under each setting this CPU can run imitates other machines, here:

    cosim check-determinism FILE.py [--scenario NAME ...] [--t-end T]

``kernel_settings()`` lists the settings; ``check(cases)`` runs each case once per setting and
returns the differences from the default setting, each naming the setting, the case and the first
signal, sample and time that differ. docs/determinism.md says what is and is not bit-identical.
"""

from __future__ import annotations

import json
import os
import platform
import subprocess
import sys
import tempfile
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Iterable, Sequence

from cosim.errors import CosimError


@dataclass(frozen=True)
class KernelSetting:
    """One choice of kernels, made by the environment variables ``env`` of a child process."""

    label: str
    env: dict[str, str] = field(default_factory=dict)


@dataclass(frozen=True)
class Case:
    """A short slice of one run: diagram file, scenario (None: the file's defaults), end time [s]
    (None: the file's ``SIMULATION['t_end']``) and ``--set``-style parameter overrides."""

    file: str
    scenario: str | None = None
    t_end: float | None = None
    params: dict[str, Any] = field(default_factory=dict)

    def label(self) -> str:
        return Path(self.file).name + (f" --scenario {self.scenario}" if self.scenario else "")


@dataclass(frozen=True)
class Difference:
    """A case whose result under ``setting`` differs from the default setting's."""

    setting: str
    case: str
    message: str

    def __str__(self) -> str:
        return f"{self.case} under {self.setting}: {self.message}"


def _cpu_flags() -> set[str]:
    try:
        text = Path("/proc/cpuinfo").read_text()
    except OSError:
        return set()
    for line in text.splitlines():
        if line.startswith(("flags", "Features")):
            return set(line.split(":", 1)[1].split())
    return set()


def _glibc_hwcaps_tunable() -> str | None:
    """The tunable that turns off glibc's AVX2/FMA math variants (glibc 2.33's names), or None."""
    library, version = platform.libc_ver()
    if library != "glibc" or tuple(int(v) for v in version.split(".")[:2]) < (2, 33):
        return None
    return "glibc.cpu.hwcaps=-AVX2,-FMA,-AVX"


def _numpy_dispatch_targets() -> list[str]:
    """The SIMD targets numpy dispatches to beyond its baseline on this CPU (names of this numpy)."""
    try:
        from numpy._core._multiarray_umath import __cpu_dispatch__, __cpu_features__
    except ImportError:  # numpy 1.x
        from numpy.core._multiarray_umath import __cpu_dispatch__, __cpu_features__
    return [target for target in __cpu_dispatch__ if __cpu_features__.get(target)]


def kernel_settings(*, libm: bool = False) -> list[KernelSetting]:
    """The kernel choices this machine can run, the default first: OpenBLAS's x86_64 kernels from
    the oldest (Prescott: SSE3) to the newest the CPU has (Nehalem, Sandybridge: AVX, Haswell: AVX2
    and FMA, SkylakeX: AVX-512), or the generic ARMv8 one on arm64; numpy narrowed to its baseline
    SIMD; with ``libm``, glibc's math functions without their FMA variants too (glibc >= 2.33:
    what a CPU without FMA computes; sin, cos, exp, atan2, pow differ there in about 1 in 1000
    arguments: the project's diagrams pass it, a block that calls ``math.sin`` may not; see
    docs/determinism.md).
    The default setting is
    the environment as it is; an ``OPENBLAS_CORETYPE`` already set there (as on CPUs where newer
    kernels misbehave) is kept as the newest kernel tried."""
    settings = [KernelSetting("default")]
    machine, flags = platform.machine().lower(), _cpu_flags()
    if machine in ("x86_64", "amd64"):
        cores = ["Prescott", "Nehalem"]
        cores += ["Sandybridge"] if "avx" in flags else []
        cores += ["Haswell"] if {"avx2", "fma"} <= flags else []
        cores += ["SkylakeX"] if {"avx512f", "avx512dq", "avx512bw", "avx512vl"} <= flags else []
        preset = os.environ.get("OPENBLAS_CORETYPE")
        if preset:  # set where newer kernels misbehave on this CPU: try none newer than it
            cores = cores[: cores.index(preset) + 1] if preset in cores else [*cores[:2], preset]
        settings += [KernelSetting(f"OPENBLAS_CORETYPE={core}", {"OPENBLAS_CORETYPE": core}) for core in cores]
    elif machine in ("aarch64", "arm64"):
        settings.append(KernelSetting("OPENBLAS_CORETYPE=ARMV8", {"OPENBLAS_CORETYPE": "ARMV8"}))
    targets = _numpy_dispatch_targets()
    if targets:
        narrowed = " ".join(targets)
        settings.append(KernelSetting(f"NPY_DISABLE_CPU_FEATURES={narrowed}", {"NPY_DISABLE_CPU_FEATURES": narrowed}))
    tunable = _glibc_hwcaps_tunable()
    if libm and tunable and machine in ("x86_64", "amd64"):
        settings.append(KernelSetting(f"GLIBC_TUNABLES={tunable}", {"GLIBC_TUNABLES": tunable}))
    return settings


def run_cases(cases: Sequence[Case], out_dir: Path) -> None:
    """Run every case in this process and save its result to ``out_dir/<index>.npz`` (the child's job)."""
    from cosim.runs.diagram_file import build_diagram, load_diagram_file, scenario_parameters, simulation_defaults
    from cosim.master.simulation import Simulation

    modules: dict[str, Any] = {}
    for index, case in enumerate(cases):
        if case.file not in modules:
            modules[case.file] = load_diagram_file(case.file)
        module = modules[case.file]
        options = simulation_defaults(module)
        t_end = case.t_end if case.t_end is not None else options.get("t_end")
        if t_end is None:
            raise CosimError(f"{case.label()}: no end time (give --t-end; the file's SIMULATION has no t_end)")
        if "step" not in options:
            raise CosimError(f"{case.label()}: no master step (the file's SIMULATION has no 'step')")
        options.pop("t_end", None)
        options.pop("record", None)  # every signal
        params = {**scenario_parameters(module, case.scenario), **case.params}
        simulation = Simulation(build_diagram(module, params), **options)
        try:
            simulation.run(float(t_end)).save(out_dir / f"{index}.npz")
        finally:
            simulation.terminate()


def _run_child(setting: KernelSetting, cases: Sequence[Case], out_dir: Path, timeout: float) -> None:
    spec = out_dir / "cases.json"
    spec.write_text(json.dumps([case.__dict__ for case in cases]))
    env = {**os.environ, **setting.env}
    command = [sys.executable, "-m", "cosim.runs.determinism", str(spec), str(out_dir)]
    done = subprocess.run(command, env=env, capture_output=True, text=True, timeout=timeout)
    if done.returncode != 0:
        raise CosimError(f"the run under {setting.label} failed (exit {done.returncode}):\n{done.stderr[-3000:]}")


def check(
    cases: Iterable[Case], settings: Sequence[KernelSetting] | None = None, *, timeout: float = 1800.0
) -> list[Difference]:
    """Run ``cases`` in one child process per kernel setting (``kernel_settings()`` by default, the
    first being the reference) and return every case whose result differs in any bit from the
    reference's, naming the first signal, sample and time that differ."""
    from cosim.master.result import Result
    from cosim.testing import first_difference

    cases, settings = list(cases), list(settings or kernel_settings())
    differences = []
    with tempfile.TemporaryDirectory(prefix="cosim-determinism-") as tmp:
        folders = [Path(tmp) / str(k) for k in range(len(settings))]
        for folder in folders:
            folder.mkdir()
        with ThreadPoolExecutor(max_workers=os.cpu_count() or 1) as pool:  # one child per core at a time
            runs = [pool.submit(_run_child, s, cases, f, timeout) for s, f in zip(settings, folders)]
            for run in runs:
                run.result()
        references = [Result.load(folders[0] / f"{index}.npz") for index in range(len(cases))]
        for setting, folder in zip(settings[1:], folders[1:]):
            for index, (case, reference) in enumerate(zip(cases, references)):
                message = first_difference(Result.load(folder / f"{index}.npz"), reference)
                if message:
                    differences.append(Difference(setting.label, case.label(), message))
    return differences


def main(argv: Sequence[str] | None = None) -> None:
    """The child process: ``python -m cosim.runs.determinism CASES.json OUT_DIR``."""
    spec, out_dir = (argv if argv is not None else sys.argv[1:])[:2]
    run_cases([Case(**case) for case in json.loads(Path(spec).read_text())], Path(out_dir))


if __name__ == "__main__":
    main()
