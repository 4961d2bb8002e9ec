"""A first-order lag driven from outside: its input ``drive.u`` is connected to nothing (it holds
0 unless a run feeds it), so a run feeds it from a file (``--input``), gives it a start value
(``--start``) or sets it at events (a scenario's ``[[events]]``, ``--scenario-events``); see
docs/inputs.md.

    u --> [ K ] --> (+) --> [ 1/T ] --> [ 1/s ] --+--> y
                     ^ -                          |
                     +----------------------------+

| signal    | from    | to        | meaning                          |
|-----------|---------|-----------|----------------------------------|
| drive.u   | (file)  | drive     | the input u (unconnected)        |
| drive.y   | drive   | err.u1    | K u                              |
| lag.y     | lag     | err.u2    | the state y                      |
| err.y     | err     | rate.u    | K u - y                          |
| rate.y    | rate    | lag.u     | y_dot = (K u - y) / T            |
"""

from pathlib import Path

from cosim import Diagram
from cosim.library import Gain, Integrator, Sum
from cosim.runs.scenarios import TomlScenarios
from cosim.runs.schema import Field
from cosim.runs.study import Study

HERE = Path(__file__).resolve().parent


def build(K: float = 1.0, T: float = 0.5) -> Diagram:
    """The lag with gain ``K`` and time constant ``T`` [s]; ``drive.u`` is left unconnected."""
    d = Diagram("driven_lag")
    d.add(Gain("drive", gain=K)).set_input_default("u", 0.0)
    d.add(Sum("err", signs="+-"))
    d.add(Gain("rate", gain=1.0 / T))
    d.add(Integrator("lag", x0=0.0))
    d.connect("drive.y", "err.u1")
    d.connect("lag.y", "err.u2")
    d.connect("err.y", "rate.u")
    d.connect("rate.y", "lag.u")
    return d


STUDY = Study(
    build=build,
    simulation={"step": 0.01, "t_end": 6.0},
    scenarios=TomlScenarios(
        HERE / "driven_lag",
        {"K": Field(float, "gain", low=0.0), "T": Field(float, "time constant [s]", low=0.0, above=True)},
    ),
    source=__file__,
)
