"""``cosim.fmi.native_member``: co-simulation FMUs as members of the compiled group give what the
Python path gives, bit for bit, with the same statuses, messages, logs, stop requests and checkpoints.

Every test runs the same diagram twice: as the master builds it (the FMUs members of the compiled
group, checked to be there) and with ``FmuBlock.native_member`` and ``FmuBlock.step_group`` returning
None (the Python path, each FMU stepped by its block's own calls).
"""

from __future__ import annotations

import logging
from pathlib import Path

import numpy as np
import pytest

from cosim import Diagram, Simulation
from cosim.errors import SimulationError
from cosim.fmi.block import FmuBlock
from cosim.fmi.errors import FmuCallError
from cosim.fmi.export import export_fmu
from cosim.library import Gain, Step, Sum
from cosim.runs.diagram_file import build_diagram, load_diagram_file
from cosim.runs.swaps import swap_blocks
from cosim.testing import first_difference
from example_diagrams import faulty_chain, resumed_after_a_detour

ROOT = Path(__file__).resolve().parents[1]
VERSIONS = ("1.0", "2.0", "3.0")
H = 0.01


@pytest.fixture
def python_path(monkeypatch):
    """A switch: ``python_path(True)`` makes every FmuBlock step through its own Python calls."""

    def switch(on: bool) -> None:
        if on:
            monkeypatch.setattr(FmuBlock, "native_member", lambda self: None)
            monkeypatch.setattr(FmuBlock, "step_group", lambda self: None)
        else:
            monkeypatch.undo()

    return switch


def members(sim: Simulation) -> list[str]:
    fast = sim.master.fast
    return [] if fast is None else list(fast.group.members)


def run_both(build, python_path, t_end: float, step: float = H, point_by_point: bool = False):
    """(grouped result, Python result, the FMUs among the grouped run's members) of ``build()`` run
    to ``t_end``; ``point_by_point``: the grouped run's loop in Python, the group called at each point
    (else the run loop is compiled where every block is a member: ``cosim.master.compiled_run``)."""
    results, grouped = [], None
    for python in (False, True):
        python_path(python)
        sim = Simulation(build(), step=step)
        try:
            names = [n for n in members(sim) if isinstance(sim.diagram.blocks[n], FmuBlock)]
            if python:
                assert names == [] and not sim.master.step_groups
            else:
                grouped = names
            if point_by_point:
                sim.compiled_run = None
            results.append(sim.run(t_end))
        finally:
            sim.terminate()
    python_path(False)
    return results[0], results[1], grouped


def compiled_run(build, step: float = H) -> bool:
    """Whether a run of ``build()`` has its run loop compiled (``cosim.master.compiled_run``: every
    block a member), as the runs of these tests with FMUs alone do."""
    sim = Simulation(build(), step=step)
    try:
        return sim.compiled_run is not None
    finally:
        sim.terminate()


def one_lag(c_fmu, version: str, period: float | None = None, held: bool = False):
    """A step into a lag FMU; ``held``: its input held at 0.05 instead (the FMU alone)."""

    def build() -> Diagram:
        diagram = Diagram("one")
        diagram.add(FmuBlock("lag", c_fmu("lag", version, "cs"), parameters={"T": 0.2}, period=period))
        if held:
            diagram.blocks["lag"].set_input_default("u", [0.05])
        else:
            diagram.add(Step("step", 0.05, after=1.0))
            diagram.connect("step.y", "lag.u")
        return diagram

    return build


def lag_chain(c_fmu, version: str, n: int = 3):
    """lag0 (its input held at 1) -> lag1 -> ... -> lag{n-1}: FMUs alone."""

    def build() -> Diagram:
        diagram = Diagram("lags")
        for i in range(n):
            diagram.add(FmuBlock(f"lag{i}", c_fmu("lag", version, "cs"), parameters={"T": 0.1 * (i + 1)}))
        diagram.blocks["lag0"].set_input_default("u", [1.0])
        for i in range(1, n):
            diagram.connect(f"lag{i - 1}.y", f"lag{i}.u")
        return diagram

    return build


def chain_with_feedback(c_fmu, version: str, n: int = 3):
    """step - 0.5 lag{n-1} -> lag0 -> lag1 -> ... -> lag{n-1}, the feedback through a gain and a sum."""

    def build() -> Diagram:
        diagram = Diagram("chain")
        diagram.add(Step("step", 0.05, after=1.0))
        diagram.add(Sum("sum", "++"))
        diagram.add(Gain("feedback", -0.5))
        for i in range(n):
            diagram.add(FmuBlock(f"lag{i}", c_fmu("lag", version, "cs"), parameters={"T": 0.1 * (i + 1)}))
        diagram.connect("step.y", "sum.u1")
        diagram.connect("feedback.y", "sum.u2")
        diagram.connect("sum.y", "lag0.u")
        for i in range(1, n):
            diagram.connect(f"lag{i - 1}.y", f"lag{i}.u")
        diagram.connect(f"lag{n - 1}.y", "feedback.u")
        return diagram

    return build


@pytest.mark.parametrize("version", VERSIONS)
@pytest.mark.parametrize("period", [None, 3 * H], ids=["every-step", "sampled"])
@pytest.mark.parametrize("held", [False, True], ids=["after-a-step-block-point-by-point", "alone-compiled-run"])
def test_one_fmu_is_a_member_and_gives_the_python_paths_bits(c_fmu, python_path, version, period, held):
    build = one_lag(c_fmu, version, period, held)
    assert compiled_run(build)
    grouped, python, names = run_both(build, python_path, 1.5, point_by_point=not held)
    assert names == ["lag"]
    assert first_difference(grouped, python) is None
    assert grouped["lag.y"][-1, 0] > 0.04  # the step went through


@pytest.mark.parametrize("version", VERSIONS)
def test_a_chain_of_fmus_with_feedback_gives_the_python_paths_bits(c_fmu, python_path, version):
    grouped, python, names = run_both(chain_with_feedback(c_fmu, version), python_path, 2.0)
    assert names == ["lag0", "lag1", "lag2"]
    assert first_difference(grouped, python) is None
    assert grouped["feedback.y"][-1, 0] < -0.01  # the feedback went round


@pytest.fixture(scope="module")
def snake_fmu(tmp_path_factory) -> Path:
    return export_fmu("components.snake_model:SnakeModel", tmp_path_factory.mktemp("member") / "SnakeModel.fmu")


@pytest.mark.slow
def test_the_fmu_plant_among_the_native_blocks_gives_the_python_paths_bits(snake_fmu, python_path):
    module = load_diagram_file(str(ROOT / "diagrams" / "path_following.py"))

    def build() -> Diagram:
        diagram = build_diagram(module, {})
        swap_blocks(diagram, module, {"plant": snake_fmu})
        return diagram

    assert compiled_run(build, step=1e-3)  # the FMU plant with the native controllers: every block a member
    grouped, python, names = run_both(build, python_path, 0.1, step=1e-3)
    assert names == ["plant"]
    assert first_difference(grouped, python) is None
    assert np.abs(grouped["plant.theta_dot"][-1]).max() > 0.0


@pytest.mark.parametrize("version", VERSIONS)
@pytest.mark.parametrize("mode, status", [(1, 2), (2, 3), (3, 4), (7, 3)], ids=["discard", "error", "fatal", "get"])
def test_a_failing_member_fails_as_on_the_python_path(c_fmu, python_path, version, mode, status):
    seen = []
    for python in (False, True):
        python_path(python)
        sim = Simulation(faulty_chain(c_fmu, version, mode)(), step=0.125)
        assert (members(sim) == []) is python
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
    assert status == 2 or "failing on purpose" in seen[0][0]


@pytest.mark.parametrize("version", ("2.0", "3.0"))  # FMI 1.0 has no terminate request
def test_a_terminate_request_beside_the_members_stops_after_every_member_stepped(c_fmu, python_path, version):
    """The terminator (an Integer output: outside the group) asks to stop; the members around it
    step and give their outputs at that point, as on the Python path (a member's own request:
    tests/test_master_compiled_group.py, the failure hook)."""

    def build() -> Diagram:
        diagram = Diagram("stops")
        diagram.add(FmuBlock("a", c_fmu("lag", version, "cs")))
        diagram.add(FmuBlock("end", c_fmu("terminator", version, "cs"), parameters={"stop_at": 0.5}))
        diagram.add(FmuBlock("z", c_fmu("lag", version, "cs")))
        diagram.add(Step("zstep", 0.0, after=1.0))
        diagram.connect("zstep.y", "a.u")
        diagram.connect("a.y", "z.u")
        return diagram

    grouped, python, names = run_both(build, python_path, 2.0)
    assert names == ["a", "z"]
    assert grouped.meta["stopped"] == python.meta["stopped"] and "end" in str(grouped.meta["stopped"])
    assert first_difference(grouped, python) is None and grouped.t[-1] < 1.0


@pytest.mark.parametrize("version", VERSIONS)
@pytest.mark.parametrize("held", [False, True], ids=["after-a-step-block-point-by-point", "alone-compiled-run"])
def test_warnings_and_debug_messages_are_logged_as_on_the_python_path(c_fmu, python_path, version, held, caplog):
    def build() -> Diagram:
        diagram = Diagram("chatty")
        talk = FmuBlock("talk", c_fmu("chatty", version, "cs"), debug_logging=True, feedthrough="none")
        diagram.add(talk)  # y = u read after doStep: no direct feedthrough, a member
        diagram.add(FmuBlock("lag", c_fmu("lag", version, "cs")))
        if held:  # above the limit 1 from the start: Warnings
            talk.set_input_default("u", [2.0])
        else:
            diagram.add(Step("step", 0.03, after=2.0))  # above the limit 1 from 0.03 s: Warning
            diagram.connect("step.y", "talk.u")
        diagram.connect("talk.y", "lag.u")
        return diagram

    assert compiled_run(build)
    logs = []
    for python in (False, True):
        python_path(python)
        caplog.clear()
        with caplog.at_level(logging.INFO, logger="cosim.fmi.logs"):
            sim = Simulation(build(), step=H)
            try:
                assert ({"lag", "talk"} <= set(members(sim))) is not python
                if not held:
                    sim.compiled_run = None  # the group called point by point
                sim.run(0.06)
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
@pytest.mark.parametrize("chain", [chain_with_feedback, lag_chain], ids=["with-native-blocks", "alone"])
def test_a_checkpoint_restored_mid_run_resumes_bit_for_bit(c_fmu, version, chain):
    build = chain(c_fmu, version)
    assert compiled_run(build)

    def check(sim):
        assert {"lag0", "lag1", "lag2"} <= set(members(sim))

    # saved at 0.8 s, on past the checkpoint (over the step at 1 s), then back
    expected, resumed = resumed_after_a_detour(build, H, 0.8, 1.5, 2.0, check)
    assert first_difference(resumed, expected) is None


def test_fmus_with_integer_ports_or_input_derivatives_have_no_member(c_fmu):
    blocks = [
        FmuBlock("lag", c_fmu("lag", "2.0", "cs")),
        FmuBlock("through", c_fmu("lag", "2.0", "cs"), feedthrough="all"),
        FmuBlock("tick", c_fmu("terminator", "2.0", "cs")),  # an Integer output
        FmuBlock("smooth", c_fmu("interp", "2.0", "cs")),  # canInterpolateInputs: takes derivatives
    ]
    try:
        assert [block.native_member() is None for block in blocks] == [False, False, True, True]
    finally:
        for block in blocks:
            block.terminate()


def through_chain(c_fmu, version: str, held: bool):
    """A step (or, ``held``, nothing: lag0's input held at 1) -> lag0 -> nodeps -> lag1, nodeps's
    y2 = x + 0.5 u with direct feedthrough (``feedthrough="all"``: its dependencies are undeclared)
    into lag1, so that lag1 sees lag0's output of the same point through it."""

    def build() -> Diagram:
        diagram = Diagram("through")
        diagram.add(FmuBlock("lag0", c_fmu("lag", version, "cs"), parameters={"T": 0.1}))
        diagram.add(FmuBlock("mid", c_fmu("nodeps", version, "cs"), feedthrough="all"))
        diagram.add(FmuBlock("lag1", c_fmu("lag", version, "cs"), parameters={"T": 0.2}))
        if held:
            diagram.blocks["lag0"].set_input_default("u", [1.0])
        else:
            diagram.add(Step("step", 1.0, after=0.5))
            diagram.connect("step.y", "lag0.u")
        diagram.connect("lag0.y", "mid.u")
        diagram.connect("mid.y2", "lag1.u")
        return diagram

    return build


@pytest.mark.parametrize("version", VERSIONS)
@pytest.mark.parametrize("held", [False, True], ids=["after-a-step-block-point-by-point", "alone-compiled-run"])
def test_an_fmu_with_direct_feedthrough_is_a_member_and_gives_the_python_paths_bits(c_fmu, python_path, version, held):
    build = through_chain(c_fmu, version, held)
    assert compiled_run(build)
    grouped, python, names = run_both(build, python_path, 1.5, point_by_point=not held)
    assert sorted(names) == ["lag0", "lag1", "mid"]
    assert first_difference(grouped, python) is None
    np.testing.assert_array_equal(grouped["mid.y2"], grouped["mid.y"] + 0.5 * grouped["lag0.y"])  # this point's u


@pytest.mark.parametrize("version", VERSIONS)
def test_fmus_in_and_out_of_the_group_coupled_both_ways_give_the_python_paths_bits(c_fmu, python_path, version):
    """The body (fed by elements of a native output) and the integer-output FMU step through Python,
    the spring in the group, the two FMUs coupled both ways."""

    def build() -> Diagram:
        diagram = Diagram("body_spring")
        diagram.add(FmuBlock("body", c_fmu("body", version, "cs")))
        diagram.add(FmuBlock("spring", c_fmu("spring", version, "cs")))
        diagram.add(FmuBlock("tick", c_fmu("terminator", version, "cs"), parameters={"stop_at": 100.0}))
        diagram.add(Step("push", 0.1, after=[2.0, -1.0]))
        for port in ("v_x", "v_y", "omega"):
            diagram.connect(f"body.{port}", f"spring.{port}")
        for port in ("F_x", "F_y", "tau"):
            diagram.connect(f"spring.{port}", f"body.{port}")
        diagram.connect("push.y[0]", "body.F_ext_x")
        diagram.connect("push.y[1]", "body.F_ext_y")
        return diagram

    grouped, python, names = run_both(build, python_path, 1.0)
    assert names == ["spring"]
    assert first_difference(grouped, python) is None
    assert np.abs(grouped["body.v_x"]).max() > 0.0
