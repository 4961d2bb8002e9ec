"""System files written by us over FMUs we did not export (the C test FMUs) and one we did: SSD,
SSP archives and OSP system structures become diagrams that run like the hand-wired ones."""

from __future__ import annotations

import shutil
import tempfile
import zipfile
from pathlib import Path

import numpy as np
import pytest

from cosim import Diagram, Simulation
from cosim.cli import main
from cosim.fmi import FmuBlock
from cosim.fmi import archive as archive_module
from cosim.fmi.export import export_fmu
from cosim.errors import CosimError
from cosim.master.result import Result
from cosim.runs.runner import run_file
from cosim.ssp import SystemFileError, read_system
from cosim.ssp.read import system_defaults
from cosim.testing import assert_results_equal

HEADER = (
    '<?xml version="1.0" encoding="UTF-8"?>\n'
    '<ssd:SystemStructureDescription version="1.0" name="{name}" '
    'xmlns:ssd="http://ssp-standard.org/SSP1/SystemStructureDescription" '
    'xmlns:ssc="http://ssp-standard.org/SSP1/SystemStructureCommon" '
    'xmlns:ssv="http://ssp-standard.org/SSP1/SystemStructureParameterValues">\n'
)


def connector(name: str, kind: str, unit: str | None = None) -> str:
    inner = f'<ssc:Real unit="{unit}"/>' if unit else "<ssc:Real/>"
    return f'<ssd:Connector name="{name}" kind="{kind}">{inner}</ssd:Connector>'


def component(name: str, fmu: str, connectors: list[str] = (), parameters: str = "") -> str:
    return (
        f'<ssd:Component name="{name}" type="application/x-fmu-sharedlibrary" source="resources/{fmu}">'
        f"<ssd:Connectors>{''.join(connectors)}</ssd:Connectors>{parameters}</ssd:Component>"
    )


def connection(start: str, end: str, inner: str = "", extra: str = "") -> str:
    (se, sc), (ee, ec) = start.split(":"), end.split(":")
    return (
        f'<ssd:Connection startElement="{se}" startConnector="{sc}" endElement="{ee}" endConnector="{ec}"{extra}>'
        f"{inner}</ssd:Connection>"
    )


def write_ssd(
    folder: Path,
    elements: list[str],
    connections: list[str],
    *,
    units: str = "",
    step: float = 2**-6,
    stop: float = 1.0,
    name: str = "sys",
    system_connectors: str = "",
) -> Path:
    text = (
        HEADER.format(name=name) + f'<ssd:System name="{name}">{system_connectors}'
        f"<ssd:Elements>{''.join(elements)}</ssd:Elements>"
        f"<ssd:Connections>{''.join(connections)}</ssd:Connections>"
        f'<ssd:SimulationInformation><ssd:FixedStepMaster description="" stepSize="{step!r}"/>'
        f"</ssd:SimulationInformation></ssd:System>{units}"
        f'<ssd:DefaultExperiment startTime="0" stopTime="{stop!r}"/></ssd:SystemStructureDescription>\n'
    )
    path = folder / "SystemStructure.ssd"
    path.write_text(text, encoding="utf-8")
    return path


def loop_ssd(folder: Path, **options) -> Path:
    """A system of two nodeps FMUs in a loop, a.y2 -> b.u and b.y2 -> a.u (``options``: write_ssd's)."""
    return write_ssd(
        folder,
        [component("a", "nodeps.fmu"), component("b", "nodeps.fmu")],
        [connection("a:y2", "b:u"), connection("b:y2", "a:u")],
        **options,
    )


@pytest.fixture()
def resources(tmp_path, c_fmu):
    """tmp_path/resources with the FMUs the systems name."""
    folder = tmp_path / "resources"
    folder.mkdir()
    for model in ("lag", "nodeps", "types"):
        shutil.copy(c_fmu(model, "2.0"), folder / f"{model}.fmu")
    export_fmu("fmus.example_blocks:MassSpringDamper", folder / "msd.fmu")
    return folder


def run(diagram: Diagram, t_end: float = 1.0, step: float = 2**-6) -> Result:
    sim = Simulation(diagram, step=step)
    try:
        return sim.run(t_end)
    finally:
        sim.terminate()


def test_a_feedback_loop_across_two_fmus_equals_the_hand_wired_diagram(tmp_path, resources):
    path = loop_ssd(tmp_path)
    system = read_system(path)
    assert system.simulation == {"t0": 0.0, "t_end": 1.0, "step": 2**-6}
    ours = run(system.diagram)
    d = Diagram("by_hand")
    d.add(FmuBlock("a", resources / "nodeps.fmu"))
    d.add(FmuBlock("b", resources / "nodeps.fmu"))
    d.connect("a.y2", "b.u")
    d.connect("b.y2", "a.u")
    assert_results_equal(ours, run(d), signals=["a.y", "b.y", "a.y2", "b.y2"])


def test_parameter_sets_inline_and_from_ssv_files(tmp_path, resources):
    (tmp_path / "fast.ssv").write_text(
        '<?xml version="1.0"?><ssv:ParameterSet version="1.0" name="fast" '
        'xmlns:ssv="http://ssp-standard.org/SSP1/SystemStructureParameterValues"><ssv:Parameters>'
        '<ssv:Parameter name="T"><ssv:Real value="0.25"/></ssv:Parameter></ssv:Parameters></ssv:ParameterSet>'
    )
    inline = (
        '<ssd:ParameterBindings><ssd:ParameterBinding prefix="p."><ssd:ParameterValues>'
        '<ssv:ParameterSet version="1.0" name="slow"><ssv:Parameters>'
        '<ssv:Parameter name="p.T"><ssv:Real value="2.0"/></ssv:Parameter>'
        "</ssv:Parameters></ssv:ParameterSet></ssd:ParameterValues></ssd:ParameterBinding></ssd:ParameterBindings>"
    )
    from_file = '<ssd:ParameterBindings><ssd:ParameterBinding source="fast.ssv"/></ssd:ParameterBindings>'
    path = write_ssd(
        tmp_path,
        [component("slow", "lag.fmu", parameters=inline), component("fast", "lag.fmu", parameters=from_file)],
        [],
    )
    system = read_system(path, overrides={"slow.T": 4.0})
    assert system.components["fast"].parameter("T") == 0.25 and system.components["slow"].parameter("T") == 4.0
    res = run(system.diagram)
    np.testing.assert_allclose(res["fast.y"][:, 0], 1 - np.exp(-res.t / 0.25), rtol=1e-12, atol=1e-15)
    np.testing.assert_allclose(res["slow.y"][:, 0], 1 - np.exp(-res.t / 4.0), rtol=1e-12, atol=1e-15)


def test_linear_transformations_and_unit_conversions(tmp_path, resources):
    units = (
        '<ssd:Units><ssc:Unit name="mm"><ssc:BaseUnit m="1" factor="0.001"/></ssc:Unit>'
        '<ssc:Unit name="m"><ssc:BaseUnit m="1"/></ssc:Unit>'
        '<ssc:Unit name="degC"><ssc:BaseUnit K="1" offset="273.15"/></ssc:Unit>'
        '<ssc:Unit name="K"><ssc:BaseUnit K="1"/></ssc:Unit></ssd:Units>'
    )
    transform = '<ssc:LinearTransformation factor="2.0" offset="1.0"/>'
    path = write_ssd(
        tmp_path,
        [
            component("src", "lag.fmu", [connector("y", "output", "mm")]),
            component("doubled", "lag.fmu"),
            component("in_m", "lag.fmu", [connector("u", "input", "m")]),
            component("hot", "lag.fmu", [connector("u", "input", "K")]),
            component("cold", "lag.fmu", [connector("y", "output", "degC")]),
        ],
        [connection("src:y", "doubled:u", transform), connection("src:y", "in_m:u"), connection("cold:y", "hot:u")],
        units=units,
    )
    system = read_system(path)
    blocks = system.diagram.blocks
    transforms = {
        (b.parameter("factor"), b.parameter("offset")) for n, b in blocks.items() if n.startswith("transform_")
    }
    assert transforms == {(2.0, 1.0), (0.001, 0.0), (1.0, 273.15)}
    res = run(system.diagram, t_end=2**-6)
    np.testing.assert_array_equal(res["transform_1.y"][:, 0], 2.0 * res["src.y"][:, 0] + 1.0)


def test_a_unit_conversion_divides_the_offset_by_the_target_units_factor(tmp_path, resources):
    """SI = factor x + offset for each unit, so from a to b: x_b = (f_a / f_b) x_a + (o_a - o_b) / f_b.
    degF (5/9 K, offset 255.372 K) is the target that tells: 0 degC is 32 degF, 0 K is -459.67 degF."""
    units = (
        '<ssd:Units><ssc:Unit name="degC"><ssc:BaseUnit K="1" offset="273.15"/></ssc:Unit>'
        f'<ssc:Unit name="degF"><ssc:BaseUnit K="1" factor="{5 / 9!r}" offset="{273.15 - 32 * 5 / 9!r}"/></ssc:Unit>'
        '<ssc:Unit name="K"><ssc:BaseUnit K="1"/></ssc:Unit></ssd:Units>'
    )
    path = write_ssd(
        tmp_path,
        [
            component("celsius", "lag.fmu", [connector("y", "output", "degC")]),
            component("kelvin", "lag.fmu", [connector("y", "output", "K")]),
            component("from_celsius", "lag.fmu", [connector("u", "input", "degF")]),
            component("from_kelvin", "lag.fmu", [connector("u", "input", "degF")]),
        ],
        [connection("celsius:y", "from_celsius:u"), connection("kelvin:y", "from_kelvin:u")],
        units=units,
    )
    diagram = read_system(path).diagram
    into = {destination.split(".")[0]: source.split(".")[0] for source, destination in diagram.connections}
    for target, (factor, offset) in {"from_celsius": (1.8, 32.0), "from_kelvin": (1.8, -459.67)}.items():
        transform = diagram.blocks[into[target]]
        assert transform.parameter("factor") == pytest.approx(factor, rel=1e-12), target
        assert transform.parameter("offset") == pytest.approx(offset, rel=1e-12), target
    res = run(diagram, t_end=2**-6)
    converted = res[f"{into['from_celsius']}.y"][:, 0]
    np.testing.assert_allclose(converted, 1.8 * res["celsius.y"][:, 0] + 32.0, rtol=1e-12)


def test_element_wise_connections_into_and_out_of_vector_ports(tmp_path, resources):
    """msd.x[2] (the velocity, element 1 of our port x) drives a lag, whose output drives msd.f."""
    path = write_ssd(
        tmp_path,
        [component("msd", "msd.fmu"), component("lag", "lag.fmu")],
        [connection("msd:x[2]", "lag:u"), connection("lag:y", "msd:f")],
    )
    system = read_system(path)
    assert ("msd.x[1]", "lag.u") in system.diagram.connections
    ours = run(system.diagram)
    d = Diagram("by_hand")
    d.add(FmuBlock("msd", resources / "msd.fmu"))
    d.add(FmuBlock("lag", resources / "lag.fmu"))
    d.connect("msd.x[1]", "lag.u")
    d.connect("lag.y", "msd.f")
    assert_results_equal(ours, run(d), signals=["msd.x", "lag.y"])


def test_nested_systems_become_subsystems(tmp_path, resources):
    inner = (
        '<ssd:System name="inner"><ssd:Connectors>'
        + connector("drive", "input")
        + connector("out", "output")
        + "</ssd:Connectors><ssd:Elements>"
        + component("lag", "lag.fmu")
        + "</ssd:Elements><ssd:Connections>"
        + connection(":drive", "lag:u")
        + connection("lag:y", ":out")
        + "</ssd:Connections></ssd:System>"
    )
    path = write_ssd(
        tmp_path,
        [component("src", "lag.fmu"), inner, component("sink", "lag.fmu")],
        [connection("src:y", "inner:drive"), connection("inner:out", "sink:u")],
    )
    system = read_system(path)
    assert type(system.diagram.blocks["inner"]).__name__ == "Subsystem"
    ours = run(system.diagram)
    d = Diagram("flat")
    for name in ("src", "lag", "sink"):
        d.add(FmuBlock(name, resources / "lag.fmu"))
    d.connect("src.y", "lag.u")
    d.connect("lag.y", "sink.u")
    flat = run(d)
    np.testing.assert_array_equal(ours["sink.y"], flat["sink.y"])
    np.testing.assert_array_equal(ours["inner.out"], flat["lag.y"])


def test_an_ssp_archive_runs_as_its_ssd(tmp_path, resources):
    path = loop_ssd(tmp_path)
    archive = tmp_path / "loop.ssp"
    with zipfile.ZipFile(archive, "w") as z:
        z.write(path, "SystemStructure.ssd")
        z.write(resources / "nodeps.fmu", "resources/nodeps.fmu")
    assert_results_equal(run(read_system(archive).diagram), run(read_system(path).diagram))


def loop_archive(tmp_path: Path, resources: Path, **extra: bytes) -> Path:
    """loop.ssp: two nodeps FMUs in a loop (``extra``: more entries, name -> content)."""
    path = loop_ssd(tmp_path, stop=0.25)
    archive = tmp_path / "loop.ssp"
    with zipfile.ZipFile(archive, "w", compression=zipfile.ZIP_DEFLATED) as z:
        z.write(path, "SystemStructure.ssd")
        z.write(resources / "nodeps.fmu", "resources/nodeps.fmu")
        for name, content in extra.items():
            z.writestr(name, content)
    return archive


def test_a_sweep_of_an_ssp_leaves_no_extracted_folder(tmp_path, tmp_path_factory, resources, monkeypatch):
    """Each worker extracts the archive (and its FMUs); none of those folders outlives its run."""
    # Short: multiprocessing puts its sockets in $TMPDIR, and a socket path has at most 107 bytes
    # (pytest's tmp_path with xdist's popen-gwN and a long test name leaves too few). Kept after the
    # test: a forkserver started here keeps its socket in it for later tests.
    private = Path(tempfile.mkdtemp(prefix="ssp-", dir=tmp_path_factory.getbasetemp()))
    monkeypatch.setenv("TMPDIR", str(private))
    monkeypatch.setattr(tempfile, "tempdir", None)  # read $TMPDIR again, here and in the workers
    archive = loop_archive(tmp_path, resources)
    out = tmp_path / "sweep"
    assert (
        main(["sweep", str(archive), "--grid", "a.gain=0.25,0.5", "--jobs", "1", "--out", str(out), "--no-progress"])
        == 0
    )
    assert sorted(p.name for p in out.iterdir() if p.is_dir()) == ["a.gain=0.25", "a.gain=0.5"]
    assert [p.name for p in private.iterdir() if p.name.startswith("cosim_")] == []


def test_an_ssp_that_expands_beyond_the_limit_is_refused_before_anything_is_extracted(tmp_path, resources, monkeypatch):
    private = tmp_path / "tmp"
    private.mkdir()
    monkeypatch.setattr(tempfile, "tempdir", str(private))
    monkeypatch.setattr(archive_module, "MAX_EXTRACTED_BYTES", 1 << 24)  # 16 MiB, so the test writes little
    archive = loop_archive(tmp_path, resources, **{"resources/zeros.bin": bytes(1 << 24)})
    assert archive.stat().st_size < 1 << 20  # a small file expanding 16 times and more
    limit = rf"the archive expands to \d+ bytes, more than the limit of {1 << 24}"
    with pytest.raises(SystemFileError, match=limit) as info:
        read_system(archive)
    assert str(archive) in str(info.value)
    with pytest.raises(SystemFileError, match=limit):  # what cosim run reads first, the run defaults
        system_defaults(archive)
    assert list(private.iterdir()) == []


def test_every_problem_of_a_bad_system_file_at_once(tmp_path, resources):
    units = (
        '<ssd:Units><ssc:Unit name="m"><ssc:BaseUnit m="1"/></ssc:Unit>'
        '<ssc:Unit name="s"><ssc:BaseUnit s="1"/></ssc:Unit></ssd:Units>'
    )
    path = write_ssd(
        tmp_path,
        [
            component("missing", "nowhere.fmu"),
            component("lag", "lag.fmu", [connector("y", "output", "m"), connector("nope", "input")]),
            component("lag", "lag.fmu"),
            component("t1", "types.fmu"),
            component("t2", "types.fmu"),
            component("other", "lag.fmu", [connector("u", "input", "s")]),
        ],
        [
            connection("lag:y", "t1:u.integer"),
            connection("lag:y", "other:u"),
            connection("lag:ghost", "other:u"),
            connection("t1:y.real", "t2:u.real"),
            connection("t2:y.real", "t1:u.real"),
        ],
        units=units,
    )
    with pytest.raises(SystemFileError) as info:
        read_system(path)
    text = str(info.value)
    assert str(path) in text
    for expected in (
        "component 'missing': FMU",
        "nowhere.fmu' does not exist",
        "component 'lag': connector 'nope' names no input variable of the FMU",
        "duplicate name 'lag' in the system",
        "connection lag.y -> other.u: unit mismatch (m -> s): the units have different dimensions",
        "element 'lag' has no connector 'ghost'",
        "lag.y -> t1.u_integer: type mismatch (lag.y is real, t1.u_integer is integer",
    ):
        assert expected in text, expected
    assert "algebraic loop" not in text  # the loop is reported once the rest is right
    good = write_ssd(
        tmp_path,
        [component("t1", "types.fmu"), component("t2", "types.fmu")],
        [connection("t1:y.real", "t2:u.real"), connection("t2:y.real", "t1:u.real")],
    )
    with pytest.raises(SystemFileError, match=r"algebraic loop .*t1\.y_real -> t2\.u_real"):
        read_system(good)


def test_an_osp_system_structure(tmp_path, resources):
    (tmp_path / "OspSystemStructure.xml").write_text(
        '<?xml version="1.0" encoding="utf-8"?>'
        '<OspSystemStructure xmlns="http://opensimulationplatform.com/MSMI/OSPSystemStructure" version="0.1">'
        "<StartTime>0.0</StartTime><BaseStepSize>0.015625</BaseStepSize><Simulators>"
        '<Simulator name="a" source="resources/nodeps.fmu" stepSize="0.03125"><InitialValues>'
        '<InitialValue variable="T"><Real value="0.25"/></InitialValue></InitialValues></Simulator>'
        '<Simulator name="b" source="resources/nodeps.fmu"/></Simulators><Connections>'
        '<VariableConnection><Variable simulator="a" name="y2"/><Variable simulator="b" name="u"/></VariableConnection>'
        '<VariableConnection><Variable simulator="a" name="u"/><Variable simulator="b" name="y2"/></VariableConnection>'
        "</Connections></OspSystemStructure>"
    )
    system = read_system(tmp_path / "OspSystemStructure.xml")
    assert system.simulation == {"t0": 0.0, "step": 0.015625}
    a = system.diagram.blocks["a"]
    assert a.period == 0.03125 and a.parameter("T") == 0.25
    assert sorted(system.diagram.connections) == [("a.y2", "b.u"), ("b.y2", "a.u")]
    res = run(system.diagram)
    assert res["a.y"][-1, 0] > 0.3
    with pytest.raises(CosimError, match=r"no run length: pass --t-end \('.*OspSystemStructure.xml' is an OSP system"):
        run_file(tmp_path / "OspSystemStructure.xml")  # it holds no end time
    assert run_file(tmp_path / "OspSystemStructure.xml", t_end=0.5)[1]["t_reached"] == 0.5


def test_cosim_run_and_graph_take_system_files(tmp_path, resources):
    path = loop_ssd(tmp_path, stop=0.5)
    out = tmp_path / "out"
    assert main(["run", str(path), "--out", str(out), "--set", "a.gain=0.25", "--plot", "a.y", "b.*"]) == 0
    res = Result.load(out / "result.npz")
    assert res.t[-1] == 0.5 and (out / "summary.json").exists() and (out / "result.csv").exists()
    assert (out / "plot.png").stat().st_size > 1000 and "plot.png" in (out / "summary.json").read_text()
    assert main(["run", str(path), "--out", str(tmp_path / "bad"), "--plot", "nothing.*"]) == 1
    assert main(["graph", str(path), "--out", str(tmp_path / "graph.png")]) == 0
    assert (tmp_path / "graph.png").stat().st_size > 1000
