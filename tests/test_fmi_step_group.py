"""``cosim.fmi.step_group``: runs of co-simulation FMUs stepped from compiled code give what the
Python path gives, bit for bit, with the same statuses, messages, logs, stop requests and checkpoints.

Every test runs the same diagram twice: as the master hands it over (the FMUs in a ``FmuStepGroup``,
checked to be there) and with ``FmuBlock.step_group`` returning None (today's Python path). The FMUs
are kept out of the compiled group here (the master builds none, as where that group does not
apply), so that the master hands them to step groups: tests/test_fmi_native_member.py
checks them as members of the compiled group.
"""

from __future__ import annotations

import logging

import numpy as np
import pytest

from cosim import Diagram, Simulation
from cosim.errors import SimulationError
from cosim.fmi.block import FmuBlock
from cosim.fmi.errors import FmuCallError
from cosim.fmi.step_group import FmuStepGroup
from cosim.library import Gain, Step
from cosim.testing import first_difference
from example_diagrams import faulty_chain, resumed_after_a_detour

VERSIONS = ("1.0", "2.0", "3.0")
H = 0.01


@pytest.fixture(autouse=True)
def outside_the_compiled_group():
    """No compiled group in these runs, as where it does not apply (its own patch: ``python_path``
    undoes its own)."""
    with pytest.MonkeyPatch.context() as patch:
        patch.setattr("cosim.master.algorithms.fast_path", lambda master: None)
        yield


@pytest.fixture
def python_path(monkeypatch):
    """A switch: ``python_path(True)`` makes every FmuBlock step through Python, as before step groups."""

    def switch(on: bool) -> None:
        if on:
            monkeypatch.setattr(FmuBlock, "step_group", lambda self: None)
        else:
            monkeypatch.undo()

    return switch


def run_both(build, python_path, t_end: float, **options):
    """(compiled result, Python result, the compiled run's groups) of ``build()`` run to ``t_end``."""
    results, groups = [], None
    for python in (False, True):
        python_path(python)
        sim = Simulation(build(), step=H, **options)
        try:
            results.append(sim.run(t_end))
            if not python:
                groups = [[b.name for b in g.blocks] for g in sim.master.step_groups]
        finally:
            sim.terminate()
    python_path(False)
    return results[0], results[1], groups


def lag_chain(c_fmu, version: str, n: int = 4, period: float | None = None):
    """A step into lag0 -> lag1 -> ... -> lag{n-1} (each a C lag FMU of sample ``period``), the
    last fed back through a gain."""

    def build() -> Diagram:
        diagram = Diagram("chain")
        diagram.add(Step("step", 0.05, after=1.0))
        diagram.add(Gain("feedback", -0.5))
        for i in range(n):
            path = c_fmu("lag", version, "cs")
            diagram.add(FmuBlock(f"lag{i}", path, parameters={"T": 0.1 * (i + 1)}, period=period))
        diagram.connect("step.y", "lag0.u")
        for i in range(1, n):
            diagram.connect(f"lag{i - 1}.y", f"lag{i}.u")
        diagram.connect(f"lag{n - 1}.y", "feedback.u")
        return diagram

    return build


@pytest.mark.parametrize("version", VERSIONS)
@pytest.mark.parametrize("period", [None, 3 * H], ids=["every-step", "sampled"])
def test_a_chain_of_fmus_is_one_group_and_gives_the_python_paths_bits(c_fmu, python_path, version, period):
    compiled, python, groups = run_both(lag_chain(c_fmu, version, period=period), python_path, 1.0)
    assert groups == [["lag0", "lag1", "lag2", "lag3"]]
    assert first_difference(compiled, python) is None
    assert compiled["lag3.y"][-1, 0] > 0.3  # the step went through the whole chain


def body_and_spring(c_fmu, version: str, push: str = "zpush"):
    """The planar body on a spring (two C FMUs coupled both ways, as an OSP system is) with an
    external force from a native block (named ``push``: by name it comes after the FMUs in the
    master's order, or between them) and an integer-output FMU beside them."""

    def build() -> Diagram:
        diagram = Diagram("body_spring")
        diagram.add(FmuBlock("body", c_fmu("body", version, "cs")))
        diagram.add(FmuBlock("spring", c_fmu("spring", version, "cs")))
        diagram.add(FmuBlock("tick", c_fmu("terminator", version, "cs"), parameters={"stop_at": 100.0}))
        diagram.add(Step(push, 0.1, after=[2.0, -1.0]))
        for port in ("v_x", "v_y", "omega"):
            diagram.connect(f"body.{port}", f"spring.{port}")
        for port in ("F_x", "F_y", "tau"):
            diagram.connect(f"spring.{port}", f"body.{port}")
        diagram.connect(f"{push}.y[0]", "body.F_ext_x")
        diagram.connect(f"{push}.y[1]", "body.F_ext_y")
        return diagram

    return build


@pytest.mark.parametrize("version", VERSIONS)
@pytest.mark.parametrize(
    "push, expected", [("zpush", [["body", "spring", "tick"]]), ("push", [["body"], ["spring", "tick"]])]
)
def test_coupled_fmus_with_native_inputs_and_integer_outputs_give_the_python_paths_bits(
    c_fmu, python_path, version, push, expected
):
    """A native block between FMUs in the master's order splits the run: each group makes its
    members' calls where the master would, so the order of every call is the Python path's."""
    compiled, python, groups = run_both(body_and_spring(c_fmu, version, push), python_path, 2.0)
    assert groups == expected
    assert first_difference(compiled, python) is None
    assert np.ptp(compiled["body.p_x"]) > 0.1 and compiled["tick.count"].dtype == np.int64


def test_fmus_with_feedthrough_or_isolated_stay_on_the_python_path(c_fmu):
    diagram = Diagram("mixed")
    diagram.add(FmuBlock("types", c_fmu("types", "2.0", "cs")))  # direct feedthrough
    diagram.add(FmuBlock("lag", c_fmu("lag", "2.0", "cs"), isolate=True))
    sim = Simulation(diagram, step=H)
    try:
        sim.run(0.1)
        assert sim.master.step_groups == []
    finally:
        sim.terminate()


@pytest.mark.parametrize("version", VERSIONS)
@pytest.mark.parametrize("mode, status", [(1, 2), (2, 3), (3, 4), (7, 3)], ids=["discard", "error", "fatal", "get"])
def test_a_failing_member_fails_as_on_the_python_path(c_fmu, python_path, version, mode, status):
    seen = []
    for python in (False, True):
        python_path(python)
        sim = Simulation(faulty_chain(c_fmu, version, mode)(), step=0.125)
        assert bool(sim.master.step_groups) is not python
        try:
            with pytest.raises(SimulationError) as info:
                sim.run(1.0)
        finally:
            sim.terminate()  # safe after a fatal status: no FMI call is made then
        cause = info.value.__cause__
        assert isinstance(cause, FmuCallError) and cause.status == status
        seen.append((str(info.value), cause.call, info.value.block, info.value.time, info.value.result.t.tolist()))
    python_path(False)
    assert seen[0] == seen[1]
    assert "block 'bad' failed" in seen[0][0]
    assert status == 2 or "failing on purpose" in seen[0][0]  # (a Discard's message: see fmi2GetBooleanStatus)


@pytest.mark.parametrize("version", ("2.0", "3.0"))  # FMI 1.0 has no terminate request
def test_a_terminate_request_stops_after_every_member_stepped(c_fmu, python_path, version):
    def build() -> Diagram:
        diagram = Diagram("stops")
        diagram.add(FmuBlock("a", c_fmu("lag", version, "cs")))
        diagram.add(FmuBlock("end", c_fmu("terminator", version, "cs"), parameters={"stop_at": 0.5}))
        diagram.add(FmuBlock("z", c_fmu("lag", version, "cs")))
        diagram.add(Step("zstep", 0.0, after=1.0))
        diagram.connect("zstep.y", "a.u")
        diagram.connect("a.y", "z.u")
        return diagram

    compiled, python, groups = run_both(build, python_path, 2.0)
    assert groups == [["a", "end", "z"]]
    assert compiled.meta["stopped"] == python.meta["stopped"] and "end" in str(compiled.meta["stopped"])
    assert first_difference(compiled, python) is None and compiled.t[-1] < 1.0


@pytest.mark.parametrize("version", VERSIONS)
def test_warnings_and_debug_messages_are_logged_as_on_the_python_path(c_fmu, python_path, version, caplog):
    def build() -> Diagram:
        diagram = Diagram("chatty")
        diagram.add(Step("step", 0.03, after=2.0))  # above the limit 1 from 0.03 s: Warning
        diagram.add(FmuBlock("talk", c_fmu("chatty", version, "cs"), debug_logging=True))
        diagram.add(FmuBlock("lag", c_fmu("lag", version, "cs")))
        diagram.connect("step.y", "talk.u")
        diagram.connect("talk.y", "lag.u")
        return diagram

    logs = []
    for python in (False, True):
        python_path(python)
        caplog.clear()
        with caplog.at_level(logging.INFO, logger="cosim.fmi.logs"):
            sim = Simulation(build(), step=H)
            try:
                sim.run(0.06)
                assert bool(sim.master.step_groups) is not python
            finally:
                sim.terminate()
        logs.append(
            [(r.levelname, r.fmu_instance, r.fmu_status, r.fmu_category, r.getMessage()) for r in caplog.records]
        )
    python_path(False)
    assert logs[0] == logs[1]
    assert any(status == "Warning" and "above the limit" in text for _, _, status, _, text in logs[0])
    assert any(status == "OK" and "doStep from t=" in text for _, _, status, _, text in logs[0])


@pytest.mark.parametrize("version", ("2.0", "3.0"))
def test_a_checkpoint_restored_in_the_compiled_path_resumes_bit_for_bit(c_fmu, version):
    def check(sim):
        assert sim.master.step_groups

    expected, resumed = resumed_after_a_detour(body_and_spring(c_fmu, version), H, 0.4, 0.7, 1.0, check)
    assert first_difference(resumed, expected) is None


def test_coupling_iteration_over_a_group_gives_the_python_paths_bits(c_fmu, python_path):
    """The iteration sets the members' coupling inputs itself (iterates): the group must take them."""
    compiled, python, groups = run_both(body_and_spring(c_fmu, "2.0"), python_path, 0.5, iterate=True)
    assert groups == [["body", "spring", "tick"]]
    assert first_difference(compiled, python) is None


def test_the_group_is_an_fmu_step_group_and_tells_its_members(c_fmu):
    sim = Simulation(lag_chain(c_fmu, "2.0", n=2)(), step=H)
    try:
        (group,) = sim.master.step_groups
        assert isinstance(group, FmuStepGroup) and all(b.group is group for b in group.blocks)
        assert group.signal_names == ["lag0.y", "lag1.y"]
    finally:
        sim.terminate()
    with pytest.raises(SimulationError, match="before initialize"):  # after terminate: Python's error, no crash
        group.do_step(1.0, H)


def test_adaptive_steps_over_a_group_give_the_python_paths_bits(c_fmu, python_path):
    """Adaptive steps roll rejected steps back (``restore_point``) and step again with another h."""
    compiled, python, groups = run_both(
        body_and_spring(c_fmu, "2.0"), python_path, 0.5, method="adaptive", rtol=1e-6, atol=1e-9
    )
    assert groups == [["body", "spring", "tick"]]
    assert first_difference(compiled, python) is None
    assert len(np.unique(np.diff(compiled.t))) > 1  # the steps did change
