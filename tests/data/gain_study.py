"""A first-order loop as a full Study for the parameter-study and Dask sweep tests: typed parameters
with a schema (``k`` >= 0, ``shape`` one of two, ``stages`` an integer), two TOML scenarios, a metric
and a report that names its file in summary.json.

    ref --> (+) --> [ k ] --> [ 1/s ] x stages --+--> y
             ^ -                                 |
             +-----------------------------------+
"""

from pathlib import Path

from cosim import Diagram
from cosim.library import Constant, Gain, Integrator, Step, Sum
from cosim.runs.scenarios import TomlScenarios
from cosim.runs.schema import Field
from cosim.runs.study import Study


def build(k: float = 2.0, ref: float = 1.0, x0: float = 0.0, shape: str = "constant", stages: int = 1) -> Diagram:
    d = Diagram("gain_study")
    d.add(Constant("ref", value=ref) if shape == "constant" else Step("ref", t_step=0.1, after=ref))
    d.add(Sum("err", signs="+-"))
    d.add(Gain("k", gain=k))
    d.connect("ref.y", "err.u1")
    d.connect("err.y", "k.u")
    previous = "k.y"
    for i in range(stages):
        d.add(Integrator(f"lag{i}", x0=x0 if i == stages - 1 else 0.0))
        d.connect(previous, f"lag{i}.u")
        previous = f"lag{i}.y"
    d.connect(previous, "err.u2")
    return d


def metrics(result):
    last = [name for name in result.signals if name.startswith("lag")][-1]
    return {"y_end": float(result[last][-1, 0])}


def report(result, out_dir, params, scenario):
    (Path(out_dir) / "seen.txt").write_text(f"{params}")
    return {"figures": [str(Path(out_dir) / "seen.txt")]}


SCHEMA = {
    "k": Field(float, "loop gain [1/s]", low=0.0, high=50.0),
    "ref": Field(float, "reference"),
    "x0": Field(float, "initial output"),
    "shape": Field(str, "reference shape", choices=("constant", "step")),
    "stages": Field(int, "integrators in series", low=1, high=3),
}
STUDY = Study(
    build=build,
    simulation={"step": 0.01, "t_end": 1.0},
    scenarios=TomlScenarios(Path(__file__).resolve().parent / "gain_cases", SCHEMA),
    metrics=metrics,
    report=report,
)
