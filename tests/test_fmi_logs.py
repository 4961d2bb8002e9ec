"""cosim.fmi.logs: every FMU message captured with its status and category, filtered by level, in a
run's fmu.log and on stderr; FmuBlock(debug_logging=...) per FMU (the C test models chatty, faulty)."""

import json

import numpy as np
import pytest

from cosim.cli import main
from cosim.fmi import FmuBlock, FmuCallError, FmuError
from cosim.fmi.logs import capture

VERSIONS = [("1.0", "cs"), ("2.0", "both"), ("3.0", "both")]


def chatty_lines(path, tmp_path, level, debug_logging):
    """The log lines of two chatty steps, u = 0.5 then 2 (above its limit 1: a warning)."""
    log = tmp_path / f"{level}-{debug_logging}.log"
    with capture(log, level, terminal=False):
        block = FmuBlock("c", path, debug_logging=debug_logging)
        try:
            block.initialize(0.0)
            block.do_step(0.0, 0.1, {"u": np.array([0.5])})
            block.do_step(0.1, 0.1, {"u": np.array([2.0])})
        finally:
            block.terminate()
    return log.read_text().splitlines() if log.exists() else []


STEP_0 = "OK [c] logStep: chatty: doStep from t=0"
DONE_1 = "OK [c] logEvents: chatty: step done at t=0.10000000000000001"
STEP_1 = "OK [c] logStep: chatty: doStep from t=0.10000000000000001"
WARNING = "Warning [c] logStatusWarning: chatty: |u| = 2 is above the limit 1"
DONE_2 = "OK [c] logEvents: chatty: step done at t=0.20000000000000001"


@pytest.mark.parametrize("version, kind", VERSIONS)
def test_every_message_with_status_and_category_at_each_level(c_fmu, tmp_path, version, kind):
    path = c_fmu("chatty", version, kind)
    assert chatty_lines(path, tmp_path, "info", True) == [STEP_0, DONE_1, STEP_1, WARNING, DONE_2]
    assert chatty_lines(path, tmp_path, "warning", True) == [WARNING]
    assert chatty_lines(path, tmp_path, "error", True) == []
    # debug logging off (fmpy's default): the FMU passes its warnings only
    assert chatty_lines(path, tmp_path, "info", False) == [WARNING]
    # the default: loggingOn at instantiation, the categories the FMU's own (chatty: every one)
    assert chatty_lines(path, tmp_path, "info", None) == [STEP_0, DONE_1, STEP_1, WARNING, DONE_2]


@pytest.mark.parametrize("version", ["2.0", "3.0"])
def test_debug_logging_of_some_categories(c_fmu, tmp_path, version):
    path = c_fmu("chatty", version)
    assert chatty_lines(path, tmp_path, "info", ["logEvents"]) == [DONE_1, WARNING, DONE_2]
    with pytest.raises(FmuError, match=r"no log category logAll \(it declares: logEvents, logStep, logStatusWarning"):
        FmuBlock("c", path, debug_logging=["logAll"])


def test_fmi1_has_no_log_categories(c_fmu):
    with pytest.raises(FmuError, match="FMI 1.0 has none: use True"):
        FmuBlock("c", c_fmu("chatty", "1.0", "cs"), debug_logging=["logEvents"])


@pytest.mark.parametrize("version, kind", VERSIONS)
def test_an_error_message_is_logged_and_named_in_the_error(c_fmu, tmp_path, version, kind):
    log = tmp_path / "error.log"
    with capture(log, "error", terminal=False):
        block = FmuBlock("bad", c_fmu("faulty", version, kind), {"mode": 2})
        try:
            block.initialize(0.0)
            block.do_step(0.0, 0.5, {})
            with pytest.raises(FmuCallError, match=r"the FMU logged: \[status 3\] faulty: failing on purpose at t=0.5"):
                block.do_step(0.5, 0.5, {})
        finally:
            block.terminate()
    category = "error" if version == "1.0" else "logStatusError"
    assert log.read_text() == f"Error [bad] {category}: faulty: failing on purpose at t=0.5 (mode 2)\n"


def test_a_run_writes_fmu_log_lists_it_and_shows_it_on_stderr(c_fmu, tmp_path, capsys):
    path = c_fmu("chatty", "2.0")
    (tmp_path / "in.csv").write_text("time,u\n0,0\n0.5,0\n0.55,2\n1,2\n")
    out = tmp_path / "out"
    args = ["run", str(path), "--input", str(tmp_path / "in.csv"), "--out", str(out), "--no-progress"]
    assert main([*args, "--log-level", "info"]) == 0
    lines = (out / "fmu.log").read_text().splitlines()
    assert len(lines) == 2 * 10 + 4  # logStep and logEvents each step; a warning from t = 0.6 to 0.9
    assert lines[0] == "OK [chatty] logStep: chatty: doStep from t=0"
    assert [line for line in lines if line.startswith("Warning")] == [
        "Warning [chatty] logStatusWarning: chatty: |u| = 2 is above the limit 1"
    ] * 4
    assert "fmu.log" in json.loads((out / "summary.json").read_text())["files"]
    assert capsys.readouterr().err.splitlines() == lines

    assert main([*args, "--log-level", "error"]) == 0  # nothing at error: no fmu.log, the old one removed
    assert not (out / "fmu.log").exists()
    assert "fmu.log" not in json.loads((out / "summary.json").read_text())["files"]
    assert capsys.readouterr().err == ""


@pytest.mark.parametrize("version, kind", [("2.0", "both"), ("3.0", "both")])
def test_an_isolated_fmu_logs_here_too(c_fmu, tmp_path, version, kind):
    """The host process sends every message ahead of the reply: the same lines as in process."""
    path = c_fmu("chatty", version, kind)
    log = tmp_path / "isolated.log"
    with capture(log, "info", terminal=False):
        block = FmuBlock("c", path, isolate=True, debug_logging=True)
        try:
            block.initialize(0.0)
            block.do_step(0.0, 0.1, {"u": np.array([0.5])})
            block.do_step(0.1, 0.1, {"u": np.array([2.0])})
            block.compute_outputs(0.2, {"u": np.array([2.0])})
        finally:
            block.terminate()
    assert log.read_text().splitlines() == [STEP_0, DONE_1, STEP_1, WARNING, DONE_2]


@pytest.mark.parametrize("version", ["1.0", "2.0", "3.0"])
def test_a_printf_format_with_arguments_is_logged_formatted_in_every_fmi_version(c_fmu, tmp_path, version):
    """FMI 1.0/2.0 exporters pass the logger a format and variadic arguments ('%s', '%d', '%%'),
    which fmpy's native proxy formats; FMI 3.0 passes the text. The messages read the same in all
    three, in fmu.log and in the error of a failing call alike."""
    log = tmp_path / "fmu.log"
    with capture(log, "warning", terminal=False):
        block = FmuBlock("p", c_fmu("printf", version, "cs"))
        try:
            block.initialize(0.0)
            for k in range(2):
                block.do_step(0.25 * k, 0.25, {"u": np.array([1.0])})
            logged = list(block._adapter.log)
        finally:
            block.terminate()
    texts = [f"printf: 'printf' finished step {k} (100% of it)" for k in (1, 2)]
    assert log.read_text().splitlines() == [f"Warning [p] logStatusWarning: {text}" for text in texts]
    assert logged == texts


def test_fmpy_reads_the_same_formatted_text_of_a_printf_fmu(c_fmu, capsys):
    """fmpy's own FMI 2.0 run of the printf FMU after cosim registered its logger: the messages pass
    through the same native proxy, formatted, and fmpy prints them as it does without cosim
    (``cosim.fmi.log_proxy`` hands back those of instances it does not own)."""
    import fmpy

    path = c_fmu("printf", "2.0", "cs")
    FmuBlock("p", path).terminate()  # cosim's logger registered first, as in a run that uses fmpy too
    capsys.readouterr()
    fmpy.simulate_fmu(str(path), stop_time=0.5, output_interval=0.25, fmi_type="CoSimulation")
    printed = [line for line in capsys.readouterr().out.splitlines() if "finished step" in line]
    assert printed == [f"[WARNING] printf: 'printf' finished step {k} (100% of it)" for k in (1, 2)]
