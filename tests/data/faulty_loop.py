"""A diagram file for tests/test_fmi_isolated.py: a constant into an integrator whose parameter
``mode`` ``SWAP_PARAMETERS`` passes on to a swapped-in FMU, for the C test FMU ``faulty``
(``--plant faulty.fmu``: mode 4 segfaults in doStep from 0.5 s on). Scenarios "ok" (mode 0) and
"crash" (mode 4)."""

from cosim import Diagram
from cosim.library import Constant, Integrator

SIMULATION = {"step": 0.01, "t_end": 1.0}
SWAP_PARAMETERS = {"plant": ["mode"]}
MODES = {"ok": 0, "crash": 4}


class Plant(Integrator):
    """An integrator with the FMU's parameter ``mode`` (unused here)."""

    def __init__(self, name: str, mode: int = 0):
        super().__init__(name)
        self.add_parameter("mode", mode, description="the faulty FMU's failure mode")


def build(mode: int = 0) -> Diagram:
    d = Diagram("faulty_loop")
    d.add(Constant("ref", value=1.0))
    d.add(Plant("plant", mode=mode))
    d.connect("ref.y", "plant.u")
    return d


def list_scenarios() -> list[str]:
    return sorted(MODES)


def load_scenario(name: str) -> dict:
    return {"mode": MODES[name]}
