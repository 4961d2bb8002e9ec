"""Exported FMUs in a plain fmpy environment: a fresh venv with fmpy and numpy only (the versions of
constraints.txt), none of the project's other dependencies, and the project not on its path.

The venv is built once (about 15 s, pip's wheel cache) under pytest's cache folder and reused while
constraints.txt and the Python version are the same. Its runs leave by ``os._exit`` after printing,
as tests/test_fmi_export.py explains (pythonfmu's heap corruption at interpreter exit)."""

from __future__ import annotations

import hashlib
import json
import os
import shutil
import subprocess
import sys
import zipfile
from pathlib import Path

import numpy as np
import pytest

from cosim.fmi.export import export_fmu
from cosim.testing import drive_block
from fmus.example_blocks import Counter, MassSpringDamper

PROJECT = Path(__file__).resolve().parents[1]
PLAIN = ["fmpy", "numpy"]
"""What the fresh venv gets (pip install -c constraints.txt)."""
UNNEEDED = ["networkx", "scipy", "numba", "matplotlib"]
"""What these blocks do not use: neither in the venv nor imported by the runs."""
ABSENT = ["cosim", "pythonfmu", *UNNEEDED]
"""What the venv must not have: the FMU brings cosim and pythonfmu (in its resources)."""
H = 0.01


@pytest.fixture(scope="module")
def plain_python(request) -> Path:
    """The interpreter of a venv with fmpy and numpy only."""
    constraints = PROJECT / "constraints.txt"
    key = hashlib.sha256(constraints.read_bytes() + sys.version.encode() + " ".join(PLAIN).encode()).hexdigest()[:16]
    folder = Path(request.config.cache.mkdir("plain-fmpy-venv")) / key
    python = folder / "bin" / "python"
    if not python.is_file():
        building = folder.with_name(f"{key}.building.{os.getpid()}")
        shutil.rmtree(building, ignore_errors=True)
        subprocess.run([sys.executable, "-m", "venv", str(building)], check=True, timeout=120)
        subprocess.run(
            [str(building / "bin" / "python"), "-m", "pip", "install", "--quiet", "-c", str(constraints), *PLAIN],
            check=True,
            timeout=600,
            capture_output=True,
        )
        try:
            building.rename(folder)  # whole or not at all: a session killed while building leaves no venv
        except OSError:  # another session finished it first
            shutil.rmtree(building, ignore_errors=True)
            if not python.is_file():
                raise
    return python


def run_plain(python: Path, script: str, cwd: Path) -> dict:
    """Run ``script`` in the plain venv, outside the project, and return what it printed as JSON
    on its last line (and its whole output under "printed")."""
    env = {k: v for k, v in os.environ.items() if k not in ("PYTHONPATH", "VIRTUAL_ENV")}
    body = (
        f"import json, os, sys\nresult = {{}}\n{script}\nprint(json.dumps(result))\nsys.stdout.flush()\nos._exit(0)\n"
    )
    done = subprocess.run([str(python), "-c", body], cwd=cwd, env=env, capture_output=True, text=True, timeout=300)
    assert done.returncode == 0, done.stderr
    return {**json.loads(done.stdout.splitlines()[-1]), "printed": done.stdout}


def test_the_plain_venv_has_fmpy_and_numpy_only(plain_python, tmp_path):
    found = run_plain(
        plain_python,
        "import importlib.util\n"
        f"result['found'] = {{m: importlib.util.find_spec(m) is not None for m in {PLAIN + ABSENT!r}}}",
        tmp_path,
    )["found"]
    assert found == {**dict.fromkeys(PLAIN, True), **dict.fromkeys(ABSENT, False)}


def test_fmpy_in_the_plain_venv_simulates_exported_fmus(plain_python, tmp_path):
    """A ContinuousBlock (Real ports) and a Counter (Integer and Boolean outputs) run there, equal to
    the native blocks; the run imports none of networkx, scipy, numba, matplotlib, nor cosim's master."""
    msd = export_fmu("fmus.example_blocks:MassSpringDamper", tmp_path / "MassSpringDamper.fmu")
    counter = export_fmu("fmus.example_blocks:Counter", tmp_path / "Counter.fmu", {"start": 7})
    result = run_plain(
        plain_python,
        "from fmpy import simulate_fmu\n"
        f"r = simulate_fmu({str(msd)!r}, stop_time=1.0, step_size={H}, output_interval={H})\n"
        "result['x1'] = [float(v) for v in r['x[1]']]\n"
        f"c = simulate_fmu({str(counter)!r}, stop_time=0.1, step_size={H}, output_interval={H})\n"
        "result['n'] = [int(v) for v in c['n']]\n"
        "result['odd'] = [bool(v) for v in c['odd']]\n"
        "result['modules'] = sorted({m.split('.')[0] for m in sys.modules})\n"
        "result['cosim'] = sorted(m for m in sys.modules if m.startswith('cosim'))\n",
        tmp_path,
    )
    native = [y["x"][0] for y in drive_block(MassSpringDamper("n"), lambda t: {"f": np.zeros(1)}, 100, H)]
    # fmpy steps by differences of communication points (t_{k+1} - t_k, not exactly h): equal to rounding
    assert np.allclose(result["x1"], native, rtol=1e-12, atol=1e-15)
    counts = [int(y["n"][0]) for y in drive_block(Counter("n", start=7), lambda t: {}, 10, H)]
    assert result["n"] == counts and result["odd"] == [n % 2 == 1 for n in counts]
    assert not set(UNNEEDED) & set(result["modules"])
    assert not [m for m in result["cosim"] if m.startswith(("cosim.master", "cosim.fmi.block", "cosim.runs"))]


def test_a_second_fmu_finds_the_modules_the_first_did_not_carry(plain_python, tmp_path):
    """Python imports ``cosim`` once per process: from the first FMU's resources, which fmpy removes
    after its run. The second FMU (a Gain: cosim.library, which the Counter's FMU does not carry)
    still imports its modules from its own copy (cosim.fmi.runtime.add_bundled_packages)."""
    counter = export_fmu("fmus.example_blocks:Counter", tmp_path / "Counter.fmu", {"start": 1})
    gain = export_fmu("cosim.library:Gain", tmp_path / "Gain.fmu", {"gain": 3.0})
    with zipfile.ZipFile(counter) as fmu:
        assert "resources/cosim/library.py" not in fmu.namelist()
    result = run_plain(
        plain_python,
        "from fmpy import simulate_fmu\n"
        "grid = dict(stop_time=0.1, step_size=0.1, output_interval=0.1)\n"
        f"result['n'] = int(simulate_fmu({str(counter)!r}, **grid)['n'][-1])\n"
        f"result['y'] = float(simulate_fmu({str(gain)!r}, **grid)['y'][-1])\n",
        tmp_path,
    )
    assert result["n"] == 2 and result["y"] == 0.0


def test_a_module_missing_in_the_plain_venv_is_named_by_fmpy(plain_python, tmp_path):
    """A matrix Gain needs numba (cosim.portable's kernels) when it computes, which the plain venv
    lacks: fmpy prints the FMU's error naming it, and the pip line to install it, without
    --debug-logging; a scalar Gain of the same module runs there."""
    import numba

    matrix = export_fmu("cosim.library:Gain", tmp_path / "MatrixGain.fmu", {"gain": [[1.0, 2.0], [3.0, 4.0]]})
    scalar = export_fmu("cosim.library:Gain", tmp_path / "ScalarGain.fmu", {"gain": 2.0})
    result = run_plain(
        plain_python,
        "from fmpy import simulate_fmu\n"
        f"result['scalar'] = float(simulate_fmu({str(scalar)!r}, stop_time=0.1)['y'][-1])\n"
        "try:\n"
        f"    simulate_fmu({str(matrix)!r}, stop_time=0.1)\n"
        "except Exception as exc:\n"
        "    result['error'] = str(exc)\n",
        tmp_path,
    )
    assert result["scalar"] == 0.0  # 2 * the default input 0
    assert result["error"].startswith("fmi2")  # the first call that computes fails
    assert "[ERROR] FMU 'Gain' needs the Python module(s) numba, which the Python running it" in result["printed"]
    assert f"pip install numba=={numba.__version__}" in result["printed"]


DYNAMIC_BLOCK = """
import importlib

import numpy as np

from cosim import Block


class Dynamic(Block):
    def __init__(self, name):
        super().__init__(name)
        self.add_output("y", depends_on=())

    def compute_outputs(self, t, u):
        return {"y": np.array([importlib.import_module("dynpkg.helper").VALUE])}
"""


def test_a_project_module_imported_by_name_is_named_as_not_bundled(plain_python, tmp_path, monkeypatch):
    """The bundle follows import statements: a module of the block's package that the block imports
    only by name (importlib) is not in the FMU, and the FMU says so instead of "pip install"."""
    package = tmp_path / "src" / "dynpkg"
    package.mkdir(parents=True)
    (package / "__init__.py").write_text("")
    (package / "block.py").write_text(DYNAMIC_BLOCK)
    (package / "helper.py").write_text("VALUE = 1.5\n")
    monkeypatch.syspath_prepend(str(tmp_path / "src"))
    path = export_fmu("dynpkg.block:Dynamic", tmp_path / "Dynamic.fmu")
    for name in ("dynpkg", "dynpkg.block", "dynpkg.helper"):
        monkeypatch.delitem(sys.modules, name, raising=False)
    result = run_plain(
        plain_python,
        "from fmpy import simulate_fmu\n"
        "try:\n"
        f"    simulate_fmu({str(path)!r}, stop_time=0.1)\n"
        "except Exception as exc:\n"
        "    result['error'] = str(exc)\n",
        tmp_path,
    )
    assert "error" in result
    assert "[ERROR] FMU 'Dynamic' cannot import dynpkg.helper: it carries only the modules" in result["printed"]
    assert "pip install" not in result["printed"]


def test_an_exported_fmu_is_compressed_and_carries_only_what_it_imports(tmp_path):
    path = export_fmu("cosim.library:Constant", tmp_path / "Constant.fmu", {"value": 1.0})
    with zipfile.ZipFile(path) as fmu:
        items = fmu.infolist()
    assert all(item.compress_type == zipfile.ZIP_DEFLATED for item in items)
    modules = {item.filename for item in items if item.filename.startswith("resources/cosim/")}
    assert "resources/cosim/library.py" in modules and "resources/cosim/fmi/slave.py" in modules
    assert not [m for m in modules if m.startswith(("resources/cosim/master", "resources/cosim/runs"))]
    assert "resources/cosim/fmi/block.py" not in modules and "resources/cosim/cli.py" not in modules
