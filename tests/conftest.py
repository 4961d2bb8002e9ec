"""Shared fixtures."""

import pytest


@pytest.fixture(scope="session")
def c_fmu(tmp_path_factory):
    """c_fmu(model, version, kind="both") -> Path: a test FMU of fmus.testmodels, compiled
    from C once per test session (into a session temp folder)."""
    from fmus.testmodels import build_fmu

    out_dir = tmp_path_factory.mktemp("c_fmus")

    def build(model: str, version: str, kind: str = "both"):
        return build_fmu(model, version, kind, out_dir=out_dir)

    return build


@pytest.fixture(scope="session")
def first_order():
    """first_order(k=2.0) -> Diagram: the README's loop ref -> err -> k -> plant (an integrator)
    with plant.y fed back to err, y(t) = 1 - exp(-k t); a new diagram at every call."""
    from cosim import Diagram
    from cosim.library import Constant, Gain, Integrator, Sum

    def build(k: float = 2.0) -> Diagram:
        d = Diagram("first_order")
        d.add(Constant("ref", value=1.0))
        d.add(Sum("err", signs="+-"))
        d.add(Gain("k", gain=k))
        d.add(Integrator("plant", x0=0.0))
        d.connect("ref.y", "err.u1")
        d.connect("plant.y", "err.u2")
        d.connect("err.y", "k.u")
        d.connect("k.y", "plant.u")
        return d

    return build
