"""The cosim command line on small diagram files: run, graph, sweep, and its error messages."""

import json
import subprocess
import sys
import textwrap
from pathlib import Path

import numpy as np
import pytest

from cosim.cli import main
from cosim.master.result import Result
from cosim.testing import assert_results_equal

ROOT = Path(__file__).resolve().parents[1]
FIRST_ORDER = ROOT / "diagrams" / "first_order.py"

SCENARIO_FILE = textwrap.dedent("""
    from cosim import Diagram
    from cosim.library import Constant, Gain, Integrator, Sum

    SIMULATION = {"step": 0.01, "t_end": 1.0}
    SCENARIOS = {"slow": {"k": 1.0}, "fast": {"k": 4.0}, "blowup": {"k": 1e150}}

    def list_scenarios():
        return list(SCENARIOS)

    def load_scenario(name):
        return SCENARIOS[name]

    def build(k=2.0):
        d = Diagram("loop")
        d.add(Constant("ref", value=1.0)); d.add(Sum("err", signs="+-"))
        d.add(Gain("k", gain=k)); d.add(Integrator("plant", x0=0.0))
        d.connect("ref.y", "err.u1"); d.connect("plant.y", "err.u2")
        d.connect("err.y", "k.u"); d.connect("k.y", "plant.u")
        return d
""")


@pytest.fixture
def scenario_file(tmp_path):
    path = tmp_path / "loop.py"
    path.write_text(SCENARIO_FILE)
    return path


def test_run_writes_results_and_summary(tmp_path, capsys):
    out = tmp_path / "run"
    assert main(["run", str(FIRST_ORDER), "--set", "k=3", "--t-end", "2", "--out", str(out)]) == 0
    res = Result.load(out / "result.npz")
    assert res.t[-1] == pytest.approx(2.0)
    assert res["plant.y"][-1, 0] == pytest.approx(1 - np.exp(-6.0), abs=5e-3)
    assert_results_equal(Result.load(out / "result.csv"), res)
    summary = json.loads((out / "summary.json").read_text())
    assert summary["params"] == {"k": 3} and summary["t_end"] == 2.0 and summary["real_time_factor"] > 0
    assert (
        summary["setup_s"] > 0
        and summary["wall_time_s"] > 0
        and 0 < summary["cpu_time_s"] < 2 * summary["wall_time_s"] + 0.1
    )
    assert (out / "signals.png").stat().st_size > 1000
    assert "results in" in capsys.readouterr().out


def test_unknown_parameter_is_one_clear_line(tmp_path, capsys):
    assert main(["run", str(FIRST_ORDER), "--set", "gain=3", "--out", str(tmp_path)]) == 1
    err = capsys.readouterr().err.strip()
    assert err.startswith("cosim: error: unknown parameter(s) gain") and "accepts: k, ref, x0" in err
    assert "Traceback" not in err


def test_missing_file_and_bad_set(tmp_path, capsys):
    assert main(["run", str(tmp_path / "nope.py")]) == 1
    assert "does not exist" in capsys.readouterr().err
    assert main(["run", str(FIRST_ORDER), "--set", "k"]) == 1
    assert "expects name=value" in capsys.readouterr().err


@pytest.mark.filterwarnings("ignore:overflow encountered")
def test_failed_run_keeps_partial_result(scenario_file, tmp_path, capsys):
    out = tmp_path / "blowup"
    assert main(["run", str(scenario_file), "--scenario", "blowup", "--out", str(out)]) == 1
    assert "not finite" in capsys.readouterr().err
    summary = json.loads((out / "summary.json").read_text())
    assert "not finite" in summary["error"]
    partial = Result.load(out / "result.npz")
    assert partial.t.size >= 2 and np.isfinite(partial["plant.y"]).all()


def test_graph_draws_a_picture(tmp_path):
    path = tmp_path / "d.png"
    assert main(["graph", str(FIRST_ORDER), "--out", str(path)]) == 0
    assert path.stat().st_size > 5000


def test_sweep_parallel_equals_serial(scenario_file, tmp_path):
    assert (
        main(
            [
                "sweep",
                str(scenario_file),
                "--scenarios",
                "slow",
                "fast",
                "--jobs",
                "1",
                "--out",
                str(tmp_path / "serial"),
                "--no-progress",
            ]
        )
        == 0
    )
    assert (
        main(
            [
                "sweep",
                str(scenario_file),
                "--scenarios",
                "*s*",
                "--jobs",
                "2",
                "--out",
                str(tmp_path / "parallel"),
                "--no-progress",
            ]
        )
        == 0
    )
    for name in ("slow", "fast"):
        assert_results_equal(
            Result.load(tmp_path / "parallel" / name / "result.npz"),
            Result.load(tmp_path / "serial" / name / "result.npz"),
        )
    table = (tmp_path / "parallel" / "metrics.md").read_text().splitlines()
    assert table[0].startswith("| scenario | status | step | t_end | t_reached | setup_s | wall_time_s")
    assert [row.split("|")[1].strip() for row in table[2:]] == ["fast", "slow"]
    assert all(row.split("|")[2].strip() == "completed" for row in table[2:])


def test_sweep_without_match_names_the_scenarios(scenario_file, tmp_path, capsys):
    assert main(["sweep", str(scenario_file), "--scenarios", "zzz", "--out", str(tmp_path)]) == 1
    assert "no scenario matches zzz; the file has: slow, fast, blowup" in capsys.readouterr().err


def test_console_script_help():
    exe = Path(sys.executable).with_name("cosim")
    out = subprocess.run([str(exe), "run", "--help"], capture_output=True, text=True, check=True).stdout
    assert "--t-end" in out and "--scenario" in out


def test_progress_bar_draws_on_a_terminal_and_ends_at_the_last_report():
    import io

    from cosim.runs.progress import ProgressBar

    class Terminal(io.StringIO):
        def isatty(self):
            return True

    screen = Terminal()
    bar = ProgressBar(screen, delay=0.0)
    bar(1.0, 10.0)
    for t in range(2, 11):
        bar(float(t), 10.0)  # within 0.1 s of the first draw: throttled
    bar.close()
    lines = screen.getvalue().split("\r")
    assert "10.0%" in lines[1] and lines[-1].startswith("[" + "#" * 30 + "] 100.0%") and lines[-1].endswith("\n")
    quiet = io.StringIO()  # not a terminal: nothing drawn
    ProgressBar(quiet, delay=0.0)(5.0, 10.0)
    assert quiet.getvalue() == ""


@pytest.mark.filterwarnings("ignore:overflow encountered")
def test_a_failing_scenario_does_not_stop_the_sweep(scenario_file, tmp_path, capsys):
    out = tmp_path / "sweep"
    assert (
        main(["sweep", str(scenario_file), "--scenarios", "*", "--jobs", "1", "--out", str(out), "--no-progress"]) == 1
    )
    err = capsys.readouterr().err
    assert "1 of 3 scenario(s) failed" in err and "- blowup: " in err and "not finite" in err
    rows = [
        [cell.strip() for cell in row.split("|")[1:-1]] for row in (out / "metrics.md").read_text().splitlines()[2:]
    ]
    assert [(row[0], row[1]) for row in rows] == [("blowup", "failed"), ("fast", "completed"), ("slow", "completed")]
    assert "not finite" in rows[0][-1] and rows[1][-1] == ""
    assert (out / "fast" / "result.npz").exists() and (out / "blowup" / "summary.json").exists()


def test_the_module_docstring_lists_every_command_and_flag():
    """The synopsis users read (``cosim/cli.py``'s docstring) names every command and every long
    option of each, so no flag is added without its line."""
    import argparse
    import re

    import cosim.cli as cli

    def listed(option: str) -> bool:
        return re.search(re.escape(option) + r"(?![\w-])", cli.__doc__) is not None

    parser = cli.make_parser()
    [commands] = [a for a in parser._actions if isinstance(a, argparse._SubParsersAction)]
    missing = [
        f"{name} {option}"
        for name, command in commands.choices.items()
        for action in command._actions
        for option in action.option_strings
        if option.startswith("--") and option != "--help" and not listed(option)
    ]
    missing += [f"cosim {name}" for name in commands.choices if f"cosim {name} " not in cli.__doc__]
    assert not missing, f"not in cosim/cli.py's docstring: {', '.join(missing)}"
