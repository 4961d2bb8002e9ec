"""cosim.runs.study.Study: what a diagram file offers, from STUDY or from the older module attributes;
cosim.runs.scenarios.TomlScenarios; and the --plant flag the study names the block of."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pytest

from cosim.cli import main, parse_swaps
from cosim.runs.diagram_file import load_diagram_file, load_study
from cosim.errors import CosimError
from cosim.runs.runner import run_file
from cosim.runs.scenarios import Scenario, TomlScenarios
from cosim.runs.schema import Field, SchemaError, signature_schema
from cosim.runs.study import Study
from cosim.runs.sweep import sweep_file

ROOT = Path(__file__).resolve().parents[1]

NEW_STYLE = """
from pathlib import Path

from cosim import Diagram
from cosim.library import Constant, Gain, Integrator, Sum
from cosim.runs.scenarios import TomlScenarios
from cosim.runs.schema import Field
from cosim.runs.study import Study


def build(k=2.0):
    d = Diagram("loop")
    d.add(Constant("ref", value=1.0)); d.add(Sum("err", signs="+-"))
    d.add(Gain("k", gain=k)); d.add(Integrator("lag", x0=0.0))
    d.connect("ref.y", "err.u1"); d.connect("lag.y", "err.u2")
    d.connect("err.y", "k.u"); d.connect("k.y", "lag.u")
    return d


def metrics(result):
    return {"y_end": float(result["lag.y"][-1, 0])}


def report(result, out_dir, params, scenario):
    seen = f"{params}|{scenario and scenario.name}|{scenario and scenario.description}"
    (Path(out_dir) / "seen.txt").write_text(seen)
    return {"figures": [str(Path(out_dir) / "seen.txt")]}


def compare(results, out_dir, summaries):
    (Path(out_dir) / "compared.txt").write_text(",".join(sorted(results)))


STUDY = Study(build=build, simulation={"step": 0.01, "t_end": 0.5},
              scenarios=TomlScenarios(Path(__file__).parent / "cases", {"k": Field(float, "gain", low=0.0)}),
              metrics=metrics, report=report, compare=compare, plant="lag")
"""


@pytest.fixture
def new_style(tmp_path) -> Path:
    path = tmp_path / "loop.py"
    path.write_text(NEW_STYLE)
    (tmp_path / "cases").mkdir()
    (tmp_path / "cases" / "fast.toml").write_text('description = "a fast loop"\nk = 5.0\n')
    (tmp_path / "cases" / "slow.toml").write_text('description = "a slow loop"\nk = 0.5\n')
    return path


def test_a_new_style_file_runs_with_its_scenarios_metrics_and_report(new_style, tmp_path):
    out = tmp_path / "out"
    result, summary = run_file(new_style, scenario="fast", out=out)
    assert summary["status"] == "completed" and summary["params"] == {"k": 5.0}
    assert summary["y_end"] == float(result["lag.y"][-1, 0]) > 0.9  # metrics reach summary.json
    assert summary["description"] == "a fast loop"
    assert (out / "seen.txt").read_text() == "{'k': 5.0}|fast|a fast loop"  # the report is given both
    assert not (out / "signals.png").exists()  # the study reports: no default figure
    stored = json.loads((out / "summary.json").read_text())
    assert stored["figures"] == [str(out / "seen.txt")] and "seen.txt" in stored["files"]


def test_a_sweep_of_a_new_style_file_compares_the_runs(new_style, tmp_path):
    summaries = sweep_file(new_style, ["*"], out=tmp_path / "sweep", jobs=1)
    assert list(summaries) == ["fast", "slow"]
    assert (tmp_path / "sweep" / "compared.txt").read_text() == "fast,slow"
    assert "y_end" in (tmp_path / "sweep" / "metrics.csv").read_text()


SWEEP_REPORT = """

def sweep_report(result, out_dir, params, scenario):
    (Path(out_dir) / "light.txt").write_text(scenario.name)
    return {"figures": [str(Path(out_dir) / "light.txt")]}


STUDY = Study(**{**{f: getattr(STUDY, f) for f in ("build", "simulation", "scenarios", "metrics", "report",
                                                   "compare", "plant")}, "sweep_report": sweep_report})
"""


def test_a_sweep_draws_the_sweep_report_and_with_full_report_the_report(new_style, tmp_path):
    new_style.write_text(new_style.read_text() + SWEEP_REPORT)
    sweep_file(new_style, ["fast"], out=tmp_path / "light", jobs=1)
    assert (tmp_path / "light" / "fast" / "light.txt").read_text() == "fast"
    assert not (tmp_path / "light" / "fast" / "seen.txt").exists()
    stored = json.loads((tmp_path / "light" / "fast" / "summary.json").read_text())
    assert stored["figures"] == [str(tmp_path / "light" / "fast" / "light.txt")]
    sweep_file(new_style, ["fast"], out=tmp_path / "full", jobs=1, full_report=True)
    assert (tmp_path / "full" / "fast" / "seen.txt").is_file()
    assert not (tmp_path / "full" / "fast" / "light.txt").exists()
    _, summary = run_file(new_style, scenario="fast", out=tmp_path / "run")  # a single run: the report
    assert (tmp_path / "run" / "seen.txt").is_file() and not (tmp_path / "run" / "light.txt").exists()


NO_SWEEP_REPORT = """

STUDY = Study(**{**{f: getattr(STUDY, f) for f in ("build", "simulation", "scenarios", "metrics", "report",
                                                   "compare", "plant")}, "sweep_report": False})
"""


def test_a_sweep_of_a_study_with_sweep_report_false_draws_no_run_figure_but_compares(new_style, tmp_path):
    new_style.write_text(new_style.read_text() + NO_SWEEP_REPORT)
    sweep_file(new_style, ["*"], out=tmp_path / "sweep", jobs=1)
    stored = json.loads((tmp_path / "sweep" / "fast" / "summary.json").read_text())
    assert "y_end" in stored and "figures" not in stored  # the metrics, not the report's entries
    assert not (tmp_path / "sweep" / "fast" / "seen.txt").exists()
    assert not (tmp_path / "sweep" / "fast" / "signals.png").exists()  # nor the default figure
    assert (tmp_path / "sweep" / "compared.txt").read_text() == "fast,slow"
    sweep_file(new_style, ["fast"], out=tmp_path / "full", jobs=1, full_report=True)
    assert (tmp_path / "full" / "fast" / "seen.txt").is_file()


def test_a_sweep_of_a_study_without_a_sweep_report_draws_its_report(new_style, tmp_path):
    sweep_file(new_style, ["fast"], out=tmp_path / "sweep", jobs=1)
    assert (tmp_path / "sweep" / "fast" / "seen.txt").is_file()


def test_old_style_attributes_make_the_same_study():
    module = load_diagram_file(ROOT / "tests" / "data" / "faulty_loop.py")
    study = Study.from_module(module)
    assert study.build is module.build and study.simulation == module.SIMULATION
    assert study.scenario_names() == module.list_scenarios()
    name = module.list_scenarios()[0]
    assert study.scenario(name) == Scenario(name, module.load_scenario(name))
    assert study.swaps() == {"plant": ("mode",)} and study.plant == "plant"
    assert study.source == module.__file__


def test_an_old_report_gets_the_scenario_name(tmp_path):
    path = tmp_path / "old.py"
    path.write_text(
        "from cosim.runs.diagram_file import load_diagram_file\n"
        f"_base = load_diagram_file({str(ROOT / 'diagrams' / 'first_order.py')!r})\n"
        "build, SIMULATION = _base.build, _base.SIMULATION\n"
        "list_scenarios = lambda: ['a']\nload_scenario = lambda name: {'k': 3.0}\n"
        "def report(result, out_dir, params, scenario):\n"
        "    return {'seen': f'{params}|{scenario}'}\n"
    )
    _, summary = run_file(path, scenario="a", t_end=0.1, out=tmp_path / "out")
    assert summary["seen"] == "{'k': 3.0}|a" and "description" not in summary


def test_the_diagram_files_offer_a_study():
    study = load_study(ROOT / "diagrams" / "path_following.py")
    assert study.plant == "plant" and "6.2-linear" in study.scenario_names()
    assert study.scenarios.load(None) == study.scenario("6.2-linear")  # the default scenario
    assert study.scenario("6.2-linear").description.startswith("6.2")
    assert load_study(ROOT / "diagrams" / "first_order.py").simulation["step"] == 0.001


def test_a_study_that_is_not_a_study_or_has_no_build_is_refused(tmp_path):
    path = tmp_path / "bad.py"
    path.write_text("STUDY = {'build': None}\n")
    with pytest.raises(CosimError, match="STUDY of '.*bad.py' is a dict, not a cosim.runs.study.Study"):
        load_diagram_file(path)
    path.write_text("x = 1\n")
    with pytest.raises(CosimError, match="defines no build"):
        load_diagram_file(path)


def test_plant_swaps_the_block_the_study_names(new_style, tmp_path, capsys):
    study = load_study(new_style)
    assert parse_swaps([], Path("a.fmu"), study) == {"lag": Path("a.fmu")}
    with pytest.raises(CosimError, match="block 'lag' is swapped twice"):
        parse_swaps(["lag=b.fmu"], Path("a.fmu"), study)
    without = Study(build=study.build, source="x.py")
    with pytest.raises(CosimError, match="--plant: 'x.py' names no plant block"):
        parse_swaps([], Path("a.fmu"), without)
    # through the command line: the swap names the study's block (and the missing FMU file)
    assert (
        main(
            [
                "run",
                str(new_style),
                "--plant",
                str(tmp_path / "absent.fmu"),
                "--out",
                str(tmp_path / "o"),
                "--no-progress",
            ]
        )
        == 1
    )
    err = capsys.readouterr().err
    assert "absent.fmu" in err and "'lag'" in err


def test_toml_scenarios_check_names_files_and_descriptions(tmp_path):
    scenarios = TomlScenarios(tmp_path, {"k": Field(float, low=0.0)}, default="a")
    (tmp_path / "a.toml").write_text('description = "one line"\nk = 1\n')
    (tmp_path / "b.toml").write_text("k = -1\nq = 2\n")
    assert scenarios.names() == ["a", "b"] and set(scenarios.schema) == {"description", "k"}
    assert scenarios.load(None) == Scenario("a", {"k": 1.0}, "one line")
    with pytest.raises(SchemaError) as info:
        scenarios.load("b")
    assert len(info.value.problems) == 3  # k below 0, unknown q, no description
    with pytest.raises(CosimError, match="unknown scenario '../a'; known: a, b"):
        scenarios.load("../a")


def test_signature_schema_follows_the_defaults_and_refuses_stray_fields():
    def build(n: int = 3, gain: float = 1.0, name: str = "x", p0: tuple = (0.0, 0.0), **rest):
        pass

    schema = signature_schema(build, {"gain": Field(float, high=2.0)})
    assert schema["n"] == Field(int, "n", low=0.0) and schema["gain"].high == 2.0
    assert schema["name"].kind is str and schema["p0"].kind is list and set(schema) == {"n", "gain", "name", "p0"}
    with pytest.raises(CosimError, match=r"does not have: \['gian'\]"):
        signature_schema(build, {"gian": Field(float)})


def test_a_study_with_metrics_and_no_report_gets_the_default_figure(tmp_path):
    first_order = load_study(ROOT / "diagrams" / "first_order.py")
    study = Study(
        build=first_order.build,
        simulation=first_order.simulation,
        metrics=lambda result: {"y_end": float(result["plant.y"][-1, 0])},
        source="m.py",
    )
    _, summary = run_file(ROOT / "diagrams" / "first_order.py", study=study, t_end=0.5, out=tmp_path)
    assert summary["y_end"] > 0.6 and (tmp_path / "signals.png").is_file()


def test_a_resumed_run_reports_the_description_its_run_read(new_style, tmp_path):
    import os
    import signal

    from cosim.errors import Interrupted
    from cosim.runs.runner import resume_run

    out = tmp_path / "out"
    sent = []

    def interrupt(t, t_end):
        if not sent:
            sent.append(t)
            os.kill(os.getpid(), signal.SIGINT)

    with pytest.raises(Interrupted):
        run_file(new_style, scenario="fast", out=out, progress=interrupt, handle_signals=True)
    (new_style.parent / "cases" / "fast.toml").write_text('description = "edited since"\nk = 5.0\n')
    _, summary = resume_run(out)
    assert summary["status"] == "completed" and summary["description"] == "a fast loop"
    assert (out / "seen.txt").read_text() == "{'k': 5.0}|fast|a fast loop"


def test_a_study_of_the_wrong_parts_is_refused_when_made():
    with pytest.raises(CosimError, match="build, scenarios .* of the wrong kind"):
        Study(build=None, scenarios=lambda name: {})
    with pytest.raises(CosimError, match="sweep_report of the wrong kind"):
        Study(build=lambda: None, sweep_report="figures")
    for not_module_names in ("components.sweep_worker", ("a module!",), (3,)):
        with pytest.raises(CosimError, match=r"worker_preload \(a tuple of module names\) of the wrong kind"):
            Study(build=lambda: None, worker_preload=not_module_names)


def test_a_sweeps_fork_server_imports_the_studys_worker_preload_after_the_diagram_files_modules():
    from cosim.runs.diagram_file import load_study
    from cosim.runs.sweep import worker_modules

    modules = worker_modules(load_study(ROOT / "diagrams" / "path_following.py"))
    assert modules[-2:] == ("cosim.runs.worker_preload", "components.sweep_worker")
    assert {"cosim.runs.runner", "cosim.master.simulation", "components.snake_model", "numpy"} <= set(modules)


IMPORTED_BY_A_RUN = """
import importlib, json, sys, tempfile
from cosim.runs.diagram_file import load_study
from cosim.runs.runner import run_file
from cosim.runs.sweep import worker_modules
for name in worker_modules(load_study("diagrams/path_following.py")):
    importlib.import_module(name)
before = set(sys.modules)
with tempfile.TemporaryDirectory() as out:
    run_file("diagrams/path_following.py", scenario="6.2-linear", t_end=0.05, out=out, sweep_report=True)
ours = ("cosim", "components", "networkx")
print(json.dumps(sorted(m for m in set(sys.modules) - before if m.split(".")[0] in ours)))
print(json.dumps(sorted(m for m in sys.modules if m.split(".")[0] == "matplotlib")))
"""


def test_a_run_forked_from_a_sweeps_fork_server_imports_no_module_of_its_own():
    """Every module of cosim and components a run needs (and networkx, which the simulation
    imports) is among the fork server's: no run pays for importing one."""
    child = subprocess.run(
        [sys.executable, "-c", IMPORTED_BY_A_RUN], cwd=ROOT, check=True, timeout=600, capture_output=True, text=True
    )
    assert json.loads(child.stdout.splitlines()[-2]) == []
    assert json.loads(child.stdout.splitlines()[-1]) == []  # nor matplotlib, which a sweep's runs do not draw with
