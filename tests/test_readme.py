"""The README's Python examples and shell commands run as written and do what the README says."""

import re
from pathlib import Path

import numpy as np
import pytest

from cosim.cli import main
from doc_commands import LONG, relocated

README = Path(__file__).resolve().parents[1] / "README.md"


def python_blocks() -> list[str]:
    return re.findall(r"```python\n(.*?)```", README.read_text(), flags=re.S)


def test_composition_example_gives_the_analytic_first_order_response(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)  # the example saves a file
    example = next(b for b in python_blocks() if 'Diagram("first_order")' in b)
    scope: dict = {}
    exec(compile(example, "README.md", "exec"), scope)
    res, y = scope["res"], scope["y"]
    assert y.shape == (len(res.t), 1)
    # first-order master with h = 1 ms: the error against 1 - exp(-2 t) is O(h)
    np.testing.assert_allclose(y[:, 0], 1.0 - np.exp(-2.0 * res.t), atol=2e-3)
    assert (tmp_path / "first_order.npz").exists()


def test_block_example_defines_a_working_block():
    example = next(b for b in python_blocks() if "class Pendulum" in b)
    scope: dict = {}
    exec(compile(example, "README.md", "exec"), scope)
    pendulum = scope["Pendulum"]("p", length=1.0, theta0=0.1)
    pendulum.initialize(0.0)
    for k in range(1000):  # 1 s of small oscillation: theta(t) = 0.1 cos(sqrt(g/l) t)
        pendulum.do_step(k * 1e-3, 1e-3, {"torque": np.zeros(1)})
    theta = pendulum.compute_outputs(1.0, {"torque": np.zeros(1)})["theta"][0]
    assert abs(theta - 0.1 * np.cos(np.sqrt(9.81))) < 2e-4


def test_fmu_example_bounces_at_the_analytic_time():
    example = next(b for b in python_blocks() if 'build_fmu("ball"' in b)
    scope: dict = {}
    exec(compile(example, "README.md", "exec"), scope)
    res, gains = scope["res"], scope["gains"]
    v = res["ball.v"][:, 0]
    first_bounce = res.t[np.flatnonzero(np.diff(np.sign(v)) > 0)[0] + 1]
    assert abs(first_bounce - np.sqrt(2 / 9.81)) < 0.01  # 0.4515 s, within one step
    assert gains.parameter("k") == 3.0
    gains.terminate()


def test_run_file_example_runs_the_file_with_its_options(tmp_path, monkeypatch):
    example = next(b for b in python_blocks() if "RunOptions(" in b)
    monkeypatch.chdir(README.parent)  # the example names the diagram file from the project's root
    example = example.replace('out="results/fast"', f'out="{tmp_path / "fast"}"')  # not into the checkout
    scope: dict = {}
    exec(compile(example, "README.md", "exec"), scope)
    result, summary = scope["result"], scope["summary"]
    assert summary["status"] == "completed" and summary["t_end"] == 2.0 and summary["params"]["k"] == 5
    assert result.t[-1] == 2.0 and (tmp_path / "fast" / "result.npz").is_file()


# ----- the shell commands ------------------------------------------------------------------------
def sh_blocks() -> list[list[str]]:
    """The ``cosim`` lines of each ```sh block, in the README's order (a block's lines may use
    what the lines before them wrote)."""
    blocks = re.findall(r"```sh\n(.*?)```", README.read_text(), flags=re.S)
    found = [[line for line in block.splitlines() if line.startswith("cosim ")] for block in blocks]
    return [lines for lines in found if lines]


@pytest.mark.parametrize(
    "lines",
    [
        pytest.param(
            lines, id=lines[0][:60], marks=[pytest.mark.slow] if any(k in " ".join(lines) for k in LONG) else []
        )
        for lines in sh_blocks()
    ],
)
def test_the_shell_commands_run_as_written(lines, tmp_path, monkeypatch):
    monkeypatch.chdir(README.parent)  # they name the project's files from its root
    written: list[str] = []
    for line in lines:
        args = relocated(line, tmp_path, written)
        assert main(args) == 0, line


def test_the_commands_write_where_the_test_says(tmp_path):
    """The relocation itself: outputs and what later lines read of them go to ``tmp``; sources stay."""
    written: list[str] = []
    export = relocated("cosim export-ssp diagrams/first_order.py --out build/f.ssp --osp", tmp_path, written)
    assert export == ["export-ssp", "diagrams/first_order.py", "--out", str(tmp_path / "build/f.ssp"), "--osp"]
    run = relocated("cosim run build/f/OspSystemStructure.xml --t-end 60  # a comment", tmp_path, written)
    assert run[:4] == ["run", str(tmp_path / "build/f/OspSystemStructure.xml"), "--t-end", "60"]
    assert run[4] == "--out" and Path(run[5]).parent == tmp_path
    long = relocated("cosim run diagrams/path_following.py --t-end 400", tmp_path, written)
    assert long[:2] == ["run", "diagrams/path_following.py"] and long[-2:] == ["--t-end", "1"]
    assert long.count("--t-end") == 1
