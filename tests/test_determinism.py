"""Same bits on every machine: every diagram and scenario the project ships, and the README's
examples, give identical results under every choice of BLAS, numpy SIMD and C math library kernels
this machine can run (``cosim.runs.determinism``), and none of them calls BLAS or LAPACK while it builds
and runs (``tests/blas_trace``: what a machine with other kernels, e.g. AVX-512, would round
differently even where this CPU's kernels happen to agree)."""

from __future__ import annotations

import json
import os
import re
import subprocess
import sys
import textwrap
from pathlib import Path

import pytest

import blas_trace
from cosim.runs.determinism import Case, KernelSetting, check, kernel_settings
from cosim.runs.diagram_file import load_study

ROOT = Path(__file__).resolve().parents[1]
DIAGRAMS = ROOT / "diagrams"
README = ROOT / "README.md"

SLICE = 0.3
"""[s] of each path-following scenario: 300 steps, past the first samples of every sampled block."""


def shipped_cases() -> list[Case]:
    """A short slice of every diagram file in diagrams/ with its defaults, and of every scenario
    (allocation combinations, thruster dynamics, currents, curved paths, robot files, ...)."""
    cases = []
    for path in sorted(DIAGRAMS.glob("*.py")):
        cases.append(Case(str(path), None, SLICE if path.stem == "path_following" else 2.0))
        study = load_study(path)
        names = study.scenario_names() if study.scenarios is not None else []
        cases += [Case(str(path), name, SLICE) for name in names]
    return cases


def readme_example_files(folder: Path) -> list[Path]:
    """Diagram files made of the README's Python examples: the composed first-order loop (up to
    its run) and the user-written Pendulum block under a torque step."""
    blocks = re.findall(r"```python\n(.*?)```", README.read_text(), flags=re.S)
    composition = next(b for b in blocks if 'Diagram("first_order")' in b).split("\nres = ")[0]
    pendulum = next(b for b in blocks if "class Pendulum" in b)
    files = {
        "readme_composition.py": f"def build():\n{textwrap.indent(composition, '    ')}\n    return d\n",
        "readme_pendulum.py": pendulum
        + textwrap.dedent(
            """
            from cosim import Diagram
            from cosim.library import Step

            def build():
                d = Diagram("pendulum")
                d.add(Pendulum("p", length=0.7, theta0=1.0))
                d.add(Step("torque", t_step=0.5, before=0.0, after=0.3))
                d.connect("torque.y", "p.torque")
                return d
            """
        ),
    }
    for name, text in files.items():
        (folder / name).write_text(text + '\nSIMULATION = {"step": 0.01, "t_end": 5.0}\n')
    return [folder / name for name in files]


@pytest.mark.slow
def test_every_shipped_diagram_and_scenario_gives_the_same_bits_under_every_kernel_setting(tmp_path):
    settings = kernel_settings(libm=True)  # the C library's plain variants too: no libm call is left either
    assert len(settings) >= 3, f"only {[s.label for s in settings]}: nothing to compare on this machine"
    cases = shipped_cases() + [Case(str(path)) for path in readme_example_files(tmp_path)]
    differences = check(cases, settings)
    assert not differences, f"{len(differences)} differences:\n" + "\n".join(map(str, differences[:20]))


MIXER = textwrap.dedent(
    """
    import numpy as np
    from cosim import Block, Diagram

    class Mixer(Block):
        def __init__(self, name):
            super().__init__(name)
            rng = np.random.default_rng(1)
            self.A = rng.standard_normal((64, 64)) / 8.0
            self.x = rng.standard_normal(64)
            self.add_output("y", 64, depends_on=())
            self.declare_state("x")

        def compute_outputs(self, t, u):
            return {"y": self.x.copy()}

        def do_step(self, t, h, u):
            self.x = np.tanh(self.A @ self.x) + 0.1 * self.x

    def build():
        d = Diagram("mixer")
        d.add(Mixer("m"))
        return d

    SIMULATION = {"step": 0.01, "t_end": 1.0}
    """
)
"""A diagram file whose block multiplies by a 64x64 matrix with ``@`` (BLAS dgemv, whose kernels
sum in different orders): its results move with OpenBLAS's kernel."""


def openblas_cores() -> list[KernelSetting]:
    """The OpenBLAS kernel settings of this machine; skips the test unless there are two."""
    cores = [s for s in kernel_settings() if s.env.get("OPENBLAS_CORETYPE")]
    if len(cores) < 2:
        preset = os.environ.get("OPENBLAS_CORETYPE")
        pytest.skip(
            f"OPENBLAS_CORETYPE={preset} is set, so no other kernel is tried"
            if preset
            else "fewer than two OpenBLAS kernels to choose from on this machine"
        )
    return cores


def test_the_check_finds_a_block_whose_result_moves_with_the_blas_kernel(tmp_path):
    """The check can fail: ``MIXER`` is caught under one of OpenBLAS's other kernels."""
    cores = openblas_cores()
    diagram = tmp_path / "blas_block.py"
    diagram.write_text(MIXER)
    differences = check([Case(str(diagram), t_end=1.0)], [KernelSetting("default"), *cores])
    assert differences, "no OpenBLAS kernel moved the bits of a 64x64 matrix-vector product"
    assert "signal 'm.y" in differences[0].message and "differs first at index" in differences[0].message


def check_determinism(*arguments: str) -> subprocess.CompletedProcess:
    return subprocess.run(
        [sys.executable, "-m", "cosim.cli", "check-determinism", *arguments],
        capture_output=True,
        text=True,
        timeout=600,
    )


def test_check_determinism_command_exits_0_when_nothing_differs_and_1_on_a_bad_argument(tmp_path):
    diagram = tmp_path / "gain.py"
    diagram.write_text(
        textwrap.dedent(
            """
            from cosim import Diagram
            from cosim.library import Constant, Gain

            def build(k=2.0):
                d = Diagram("gain")
                d.add(Constant("c", value=[0.5, 1.5, 2.5]))
                d.add(Gain("g", gain=[[k, 1.0, 0.0], [0.0, 1.0, k]]))
                d.connect("c.y", "g.u")
                return d

            SIMULATION = {"step": 0.1, "t_end": 1.0}
            """
        )
    )
    done = check_determinism(str(diagram), "--set", "k=3", "--t-end", "0.5")
    assert done.returncode == 0, done.stdout + done.stderr
    assert "same bits under every setting" in done.stdout and "OPENBLAS_CORETYPE" in done.stdout
    missing = check_determinism(str(diagram), "--scenarios", "nothing*")
    assert missing.returncode == 1 and "defines no scenarios" in missing.stderr


def test_check_determinism_command_exits_1_naming_the_difference(tmp_path):
    openblas_cores()
    (tmp_path / "mixer.py").write_text(MIXER)
    moved = check_determinism(str(tmp_path / "mixer.py"), "--t-end", "0.5")
    assert moved.returncode == 1, moved.stdout + moved.stderr
    assert "DIFFERS: mixer.py under OPENBLAS_CORETYPE=" in moved.stdout and "signal 'm.y" in moved.stdout


# ----- no BLAS or LAPACK call at all ---------------------------------------------------------------
TRACED_RUN = """
import json, sys
sys.path.insert(0, {tests!r})
import blas_trace
import numpy  # before the counting: its import checks a float32 dot (numpy's _sanity_check), no run's
from cosim.runs.determinism import Case, run_cases
from pathlib import Path
cases = [Case(**c) for c in json.loads(Path(sys.argv[1]).read_text())]
report = {{}}
for i, case in enumerate(cases):
    before = blas_trace.calls()
    run_cases([case], Path(sys.argv[2]))
    after = blas_trace.calls()
    report[case.label()] = {{k: v - before.get(k, 0) for k, v in after.items() if v > before.get(k, 0)}}
print(json.dumps(report))
"""


def traced_calls(cases: list[Case], tmp_path: Path) -> dict[str, dict[str, int]]:
    """{case: {BLAS/LAPACK symbol: calls}} of each case's build and run, in one traced child process."""
    reason = blas_trace.available()
    if reason:
        pytest.skip(reason)
    library = blas_trace.build_tracer(tmp_path)
    spec = tmp_path / "cases.json"
    spec.write_text(json.dumps([case.__dict__ for case in cases]))
    script = TRACED_RUN.format(tests=str(Path(__file__).parent))
    done = subprocess.run(
        [sys.executable, "-c", script, str(spec), str(tmp_path)],
        env=blas_trace.traced_environment(library),
        capture_output=True,
        text=True,
        timeout=1200,
    )
    assert done.returncode == 0, done.stderr[-3000:]
    return json.loads(done.stdout.splitlines()[-1])


def test_the_blas_tracer_counts_a_small_matrix_product(tmp_path):
    """The tracer sees what it is for: a 3x3 ``@`` in numpy and a ``np.dot`` inside a numba kernel."""
    (tmp_path / "blas_probe.py").write_text(
        textwrap.dedent(
            """
            import numpy as np
            from numba import njit
            from cosim import Block, Diagram

            @njit
            def kernel_dot(A, x):
                return np.dot(A, x)

            class Probe(Block):
                def __init__(self, name):
                    super().__init__(name)
                    self.add_output("y", 3, depends_on=())

                def compute_outputs(self, t, u):
                    A = np.eye(3) * (1.0 + t)
                    return {"y": A @ np.ones(3) + kernel_dot(A, np.ones(3))}

            def build():
                d = Diagram("probe")
                d.add(Probe("p"))
                return d

            SIMULATION = {"step": 0.01}
            """
        )
    )
    calls = traced_calls([Case(str(tmp_path / "blas_probe.py"), t_end=0.05)], tmp_path)
    counted = calls["blas_probe.py"]
    assert counted.get("scipy_cblas_dgemv64_", 0) >= 6, counted  # numpy's, at every output call
    assert any(name.startswith("scipy_dgemv") for name in counted), counted  # numba's, through scipy


@pytest.mark.slow
def test_no_shipped_diagram_calls_blas_or_lapack_while_it_builds_and_runs(tmp_path):
    calls = traced_calls(shipped_cases(), tmp_path)
    offenders = {case: counted for case, counted in calls.items() if counted}
    assert not offenders, f"BLAS/LAPACK calls (their bits move with the CPU's kernels): {offenders}"
