"""An OspSystemStructure.xml of the C test models ``body`` and ``spring`` joined by one power bond,
with its exact solution: for the ecco method's tests and benchmark (ours against libcosim's).

The spring (k = 8 N/m) pulls the body (m = 2 kg) along x: the body takes the force ``F.x`` and
gives its velocity ``v.x``, the spring takes the velocity and gives the force -- the two
connections of the bond ``linear`` (``powerBond`` attributes, with each variable's causality, as
libcosim asks). The spring starts stretched by d0 = ``SPRING_START`` [m], the body at rest at 0::

    d(t) = d0 cos(w t),   v(t) = -d0 w sin(w t),   p(t) = d0 (cos(w t) - 1),   w = sqrt(k / m) = 2 rad/s

Only the x direction is coupled (y and the rotation stay at rest). One bond, since libcosim 0.0.6
refuses an OSP file with more than one (its count check runs inside the loop that adds them).
"""

from __future__ import annotations

import shutil
from pathlib import Path
from typing import Mapping

import numpy as np

from .build import build_fmu

MASS, STIFFNESS = 2.0, 8.0
"""body's m [kg] and spring's k [N/m] (their start values in the models)."""
SPRING_START = 0.1
"""d.x(0) [m]: the spring's stretch at t0."""
OMEGA = float(np.sqrt(STIFFNESS / MASS))
"""The angular frequency [rad/s]."""

ECCO_SETTINGS = {
    "SafetyFactor": 0.8,
    "StepSize": 1e-3,
    "MinimumStepSize": 1e-4,
    "MaximumStepSize": 0.05,
    "MinimumChangeRate": 0.2,
    "MaximumChangeRate": 1.5,
    "ProportionalGain": 0.2,
    "IntegralGain": 0.15,
    "RelativeTolerance": 1e-4,
    "AbsoluteTolerance": 1e-4,
}
"""The ``<EccoConfiguration>`` written by default (libcosimpy's example rates, a step that can grow)."""

BOND = """
    <VariableConnection powerBond="linear">
      <Variable simulator="body" name="F.x" causality="input"/>
      <Variable simulator="spring" name="F.x" causality="output"/>
    </VariableConnection>
    <VariableConnection powerBond="linear">
      <Variable simulator="spring" name="v.x" causality="input"/>
      <Variable simulator="body" name="v.x" causality="output"/>
    </VariableConnection>"""


def write_oscillator_system(
    folder: str | Path,
    *,
    algorithm: str = "ecco",
    ecco: Mapping[str, float] | None = None,
    t0: float = 0.0,
    base_step: float = 1e-3,
    fmu_dir: str | Path | None = None,
) -> Path:
    """``folder/OspSystemStructure.xml`` with body.fmu, spring.fmu (FMI 2.0, built from C into
    ``fmu_dir``, default fmus/build/testmodels) and their OspModelDescription.xml copied beside it;
    ``ecco`` replaces the ``ECCO_SETTINGS`` it names. Returns the file's path."""
    folder = Path(folder)
    folder.mkdir(parents=True, exist_ok=True)
    for model in ("body", "spring"):
        fmu = build_fmu(model, "2.0", out_dir=fmu_dir)
        shutil.copy(fmu, folder / f"{model}.fmu")
        shutil.copy(fmu.parent / f"{model}_OspModelDescription.xml", folder)
    settings = {**ECCO_SETTINGS, **(ecco or {})}
    configuration = "".join(f"\n    <{tag}>{value!r}</{tag}>" for tag, value in settings.items())
    path = folder / "OspSystemStructure.xml"
    path.write_text(
        '<?xml version="1.0" encoding="UTF-8"?>\n'
        '<OspSystemStructure xmlns="http://opensimulationplatform.com/MSMI/OSPSystemStructure" version="0.1">\n'
        f"  <StartTime>{t0!r}</StartTime>\n  <BaseStepSize>{base_step!r}</BaseStepSize>\n"
        f"  <Algorithm>{algorithm}</Algorithm>\n"
        '  <Simulators>\n    <Simulator name="body" source="body.fmu"/>\n'
        '    <Simulator name="spring" source="spring.fmu">\n      <InitialValues>\n'
        f'        <InitialValue variable="d.x"><Real value="{SPRING_START!r}"/></InitialValue>\n'
        "      </InitialValues>\n    </Simulator>\n  </Simulators>\n"
        f"  <Connections>{BOND}\n  </Connections>\n"
        f"  <EccoConfiguration>{configuration}\n  </EccoConfiguration>\n"
        "</OspSystemStructure>\n"
    )
    return path


def oscillator_exact(t: np.ndarray, t0: float = 0.0) -> tuple[np.ndarray, np.ndarray]:
    """The exact body position p.x [m] and velocity v.x [m/s] at the times ``t`` [s]."""
    phase = OMEGA * (np.asarray(t, dtype=float) - t0)
    return SPRING_START * (np.cos(phase) - 1.0), -SPRING_START * OMEGA * np.sin(phase)


def oscillator_error(t: np.ndarray, p_x: np.ndarray, t0: float = 0.0) -> float:
    """The largest error of the body's position over the run, relative to its largest exact
    excursion (2 d0)."""
    exact, _ = oscillator_exact(t, t0)
    return float(np.abs(np.asarray(p_x, dtype=float) - exact).max() / (2 * SPRING_START))
