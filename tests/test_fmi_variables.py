"""cosim.fmi.variables: FMI variables grouped into ports by their names, and the FMU's own names
kept in ports, connections and results (the test model ``names``, checked against fmpy)."""

from pathlib import Path
from types import SimpleNamespace

import numpy as np
import pytest

from cosim import Diagram, Simulation
from cosim.fmi import FmuBlock, group_variables
from cosim.library import Gain, TimeSeries
from cosim.master.result import Result

VERSIONS = [("1.0", "cs"), ("2.0", "both"), ("3.0", "both")]


def groups_of(*names: str, types: dict[str, str] | None = None) -> dict[str, list[str]]:
    variables = [SimpleNamespace(name=n, shape=(), type=(types or {}).get(n, "Real")) for n in names]
    return {name: [v.name for v in g.variables] for name, g in group_variables(variables, Path("x.fmu"), "x").items()}


def test_vector_names_from_0_and_from_1_are_grouped_in_index_order():
    assert groups_of("u[1]", "u[0]", "y[2]", "y[1]") == {"u": ["u[0]", "u[1]"], "y": ["y[1]", "y[2]"]}
    groups = group_variables(
        [SimpleNamespace(name=f"K[{i},{j}]", shape=(), type="Real") for i in (1, 0) for j in (0, 1, 2)],
        Path("x.fmu"),
        "x",
    )
    assert groups["K"].shape == (2, 3)
    assert groups["K"].element_names == ("K[0,0]", "K[0,1]", "K[0,2]", "K[1,0]", "K[1,1]", "K[1,2]")


@pytest.mark.parametrize(
    "names, types",
    [
        (("x[1]", "x[3]"), None),  # a gap
        (("x[0]", "x[2]"), None),  # a gap from 0
        (("x[2]", "x[3]"), None),  # not from 0 or 1
        (("x[1]", "x[2]"), {"x[2]": "Integer"}),  # two types
    ],
)
def test_indexed_names_that_are_no_proper_array_stay_scalars(names, types):
    expected = {name.replace("[", "_").replace("]", "_"): [name] for name in names}
    assert groups_of(*names, types=types) == expected


def test_a_plain_name_beside_indexed_ones_and_colliding_port_names_all_load():
    assert groups_of("x", "x[1]", "x[2]") == {"x": ["x"], "x_1_": ["x[1]"], "x_2_": ["x[2]"]}
    assert groups_of("a.b", "a_b", "a b") == {"a_b": ["a.b"], "a_b_2": ["a_b"], "a_b_3": ["a b"]}


@pytest.mark.parametrize("version, kind", VERSIONS)
def test_the_names_model_loads_with_the_fmus_own_names(c_fmu, version, kind):
    """0-based u[0], u[1] and k[0], k[1], 1-based y[1], y[2] are vectors; z[1], z[3] (a gap) and
    body.v scalars; every element carries its FMI name, the names fmpy reads."""
    from fmpy import read_model_description

    path = c_fmu("names", version, kind)
    block = FmuBlock("n", path)
    try:
        ports = {**block.input_ports, **block.output_ports}
        assert {name: port.element_names for name, port in ports.items()} == {
            "u": ("u[0]", "u[1]"),
            "y": ("y[1]", "y[2]"),
            "z_1_": ("z[1]",),
            "z_3_": ("z[3]",),
            "body_v": ("body.v",),
        }
        assert block.parameter("k").tolist() == [2.0, 3.0]
        fmpy_names = {
            v.name for v in read_model_description(str(path)).modelVariables if v.causality in ("input", "output")
        }
        assert {name for port in ports.values() for name in port.element_names} == fmpy_names
        assert block.variable_port("y[1]") == ("y", 0, "output")
        assert block.variable_port("u[0]") == ("u", 0, "input")
    finally:
        block.terminate()


def names_diagram(path: Path, times: np.ndarray, u: np.ndarray, k0: float) -> Diagram:
    """The names FMU fed u[0], u[1] from a table, connected and read by its FMI names."""
    d = Diagram("names_run")
    fmu = d.add(FmuBlock("n", path))
    fmu.set_variable("k[0]", k0)
    d.add(TimeSeries("u0", times, u[:, 0]))
    d.add(TimeSeries("u1", times, u[:, 1]))
    d.add(Gain("g", 10.0))
    d.add(Gain("h", 1.0))
    d.connect("u0.y", "n.u[0]")
    d.connect("u1.y", "n.u[1]")
    d.connect("n.y[1]", "g.u")  # the port y's element 1 (0-based): the FMU's y[2]
    d.connect("n.body.v", "h.u")  # an FMU name that is no port name: the port body_v
    return d


@pytest.mark.parametrize("version, kind", VERSIONS)
def test_results_use_the_fmus_names_and_match_fmpy(c_fmu, tmp_path, version, kind):
    """Same FMU, same inputs (linear in t), same step 0.01 s: fmpy.simulate_fmu and a cosim run
    agree to 1e-12 under the FMU's own names. fmpy records the outputs at t_k after doStep, before
    it sets the inputs of t_k; FmuBlock does so for outputs without declared feedthrough (all of
    FMI 1.0, z[3] and body.v) and sets the inputs first for the others (y, z[1] in FMI 2.0/3.0):
    those are fmpy's one sample later."""
    from fmpy import simulate_fmu

    path = c_fmu("names", version, kind)
    times = np.array([0.0, 0.5, 1.0, 2.0])
    u = np.array([[1.0, -1.0], [2.0, 0.5], [-1.0, 1.5], [0.0, 3.0]])
    signal = np.array(list(zip(times, u[:, 0], u[:, 1])), dtype=[("time", float), ("u[0]", float), ("u[1]", float)])
    reference = simulate_fmu(
        str(path), stop_time=2.0, step_size=0.01, output_interval=0.01, input=signal, start_values={"k[0]": 4.0}
    )
    d = names_diagram(path, times, u, k0=4.0)
    sim = Simulation(d, step=0.01)
    result = sim.run(2.0)
    sim.terminate()
    assert np.allclose(result.t, reference["time"], rtol=0, atol=1e-12)
    for name in ("y[1]", "y[2]", "z[1]", "z[3]", "body.v"):
        ours, theirs = result[f"n.{name}"][:, 0], reference[name]
        if version != "1.0" and name in ("y[1]", "y[2]", "z[1]"):
            ours, theirs = ours[:-1], theirs[1:]
        assert np.allclose(ours, theirs, rtol=0, atol=1e-12), name
    assert np.array_equal(result["g.y"][:, 0], 10 * result["n.y[2]"][:, 0])
    assert np.array_equal(result["h.y"], result["n.body.v"])
    assert d.connections[-1] == ("n.body_v", "h.u")
    u0 = np.interp(result.t, times, u[:, 0])
    assert np.allclose(result["n.y[1]"][:, 0], 4.0 * (u0 if version != "1.0" else np.r_[u0[0], u0[:-1]]), atol=1e-12)

    result.save(tmp_path / "r.csv")
    header = (tmp_path / "r.csv").read_text().splitlines()[0].split(",")
    assert {"n.y[1]", "n.y[2]", "n.z[1]", "n.z[3]", "n.body.v"} <= set(header)
    again = Result.load(tmp_path / "r.csv")
    assert np.array_equal(again["n.y[2]"], result["n.y[2]"])
    result.save(tmp_path / "r.npz")
    assert np.array_equal(Result.load(tmp_path / "r.npz")["n.body.v"], result["n.body.v"])
    assert result.select(["n.y[1]"]) == ["n.y[1]"]
    labels = [[line.get_label() for line in result.plot(names).axes[0].lines] for names in (["n.y"], ["n.y[2]"])]
    assert labels == [["n.y[1]", "n.y[2]"], ["n.y[2]"]]


def test_a_connection_by_a_name_the_block_does_not_have_is_an_error(c_fmu):
    d = Diagram("bad")
    d.add(FmuBlock("n", c_fmu("names", "2.0")))
    d.add(Gain("g", 1.0))
    d.connect("n.y[3]", "g.u")
    with pytest.raises(Exception, match=r"n\.y\[3\].*out of range"):
        Simulation(d, step=0.1)
    d.blocks["n"].terminate()


def test_fmu_names_connect_where_they_are_no_port_name_also_before_the_block_is_added(c_fmu):
    d = Diagram("early")
    d.connect("n.body.v", "g.u")  # neither block added yet: resolved by validate
    d.connect("n.z[3]", "h.u")
    d.add(FmuBlock("n", c_fmu("names", "2.0")))
    d.add(Gain("g", 1.0))
    d.add(Gain("h", 1.0))
    try:
        d.validate()
        assert d.connections == [("n.body_v", "g.u"), ("n.z_3_", "h.u")]
    finally:
        d.blocks["n"].terminate()
