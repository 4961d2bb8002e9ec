"""Helpers for users who test their own blocks and diagrams: compare results, pin golden traces,
drive one block alone.

``assert_results_equal(a, b)`` fails with the first signal, sample index and time at which two
results differ. ``check_golden(result, path)`` compares a result with a stored trace, or writes
the trace when asked to (``update=True`` or the environment variable ``COSIM_UPDATE_GOLDEN=1``;
this project's own traces: ``make golden``). A trace records the versions it was written with
(``dependency_versions()``: Python, numpy, numba, scipy, fmpy, the machine); a failed comparison
names those that differ from the running ones, since a new numpy or numba may move the last bits,
which is a reason to rewrite the traces deliberately, not a regression of the code.
``drive_block(block, inputs, n_steps, step)`` steps one block as a master would, with no diagram;
``assert_traces_equal(a, b)`` compares two such traces bit for bit.
"""

from __future__ import annotations

import os
import platform
from importlib import metadata
from pathlib import Path
from typing import Callable, Iterable, Mapping

import numpy as np

from cosim.core.diagram import Diagram
from cosim.library import Constant, CoupledMass, Gain, Integrator, Mass, Sum
from cosim.master.result import Result

VERSIONS_KEY = "dependency_versions"
"""The key of a golden trace's ``meta`` under which ``check_golden`` records ``dependency_versions()``."""

_VERSIONED = ("numpy", "numba", "scipy", "fmpy")


def first_difference(
    a: Result, b: Result, *, rtol: float = 0.0, atol: float = 0.0, signals: Iterable[str] | None = None
) -> str | None:
    """A sentence naming the first place where ``a`` and ``b`` differ, or None when they agree.

    Values agree when ``|a - b| <= atol + rtol |b|`` (NaN equals NaN); exact equality by default.
    """
    if a.t.shape != b.t.shape:
        return f"time axes differ in length: {a.t.size} samples against {b.t.size}"
    bad_t = np.flatnonzero(~_close(a.t, b.t, rtol, atol))
    if bad_t.size:
        i = bad_t[0]
        return f"time axes differ at index {i}: t = {a.t[i]!r} against {b.t[i]!r}"
    names = list(signals) if signals is not None else a.signals
    missing = [n for n in names if n not in a or n not in b] + (
        [n for n in b.signals if n not in a] if signals is None else []
    )
    if missing:
        return f"signals present in only one result: {', '.join(missing)}"
    for name in names:
        x, y = a[name], b[name]
        if x.shape != y.shape:
            return f"signal '{name}' has shape {x.shape} against {y.shape}"
        bad = np.argwhere(~_close(x, y, rtol, atol))
        if bad.size:
            i, j = bad[0]
            label = name if x.shape[1] == 1 else f"{name}[{j}]"
            return (
                f"signal '{label}' differs first at index {i} (t = {a.t[i]:.9g} s): "
                f"{x[i, j]!r} against {y[i, j]!r} (|diff| = {abs(x[i, j] - y[i, j]):.3g}, "
                f"rtol = {rtol:g}, atol = {atol:g}); {len(np.unique(bad[:, 0]))} of {x.shape[0]} samples differ"
            )
    return None


def _close(x: np.ndarray, y: np.ndarray, rtol: float, atol: float) -> np.ndarray:
    if x.dtype.kind in "biu" and y.dtype.kind in "biu":
        return x == y  # integers and booleans agree exactly or not at all
    x, y = x.astype(float, copy=False), y.astype(float, copy=False)
    both_nan = np.isnan(x) & np.isnan(y)
    with np.errstate(invalid="ignore"):
        return both_nan | (np.abs(x - y) <= atol + rtol * np.abs(y))


def assert_results_equal(
    a: Result, b: Result, *, rtol: float = 0.0, atol: float = 0.0, signals: Iterable[str] | None = None
) -> None:
    """Raise AssertionError naming the first signal, index and time where ``a`` and ``b`` differ."""
    message = first_difference(a, b, rtol=rtol, atol=atol, signals=signals)
    if message:
        raise AssertionError(message)


def check_golden(
    result: Result,
    path: str | Path,
    *,
    rtol: float = 1e-9,
    atol: float = 1e-12,
    signals: Iterable[str] | None = None,
    update: bool | None = None,
) -> None:
    """Compare ``result`` with the golden trace at ``path`` (NPZ), or (re)write it when updating.

    Updating happens when ``update`` is True, or when it is None and ``COSIM_UPDATE_GOLDEN=1``; the
    written trace keeps ``result.meta`` and adds ``meta["dependency_versions"]``
    (``dependency_versions()``). A missing golden file fails with a message saying how to create it;
    a drifted result fails with the first difference and the recorded versions that differ from the
    running ones (or that none differ, or that the trace records none). A passing comparison says
    nothing, whatever the versions.
    """
    path = Path(path)
    if update is None:
        update = os.environ.get("COSIM_UPDATE_GOLDEN") == "1"
    chosen = list(signals) if signals is not None else result.signals
    if update:
        meta = {**result.meta, VERSIONS_KEY: dependency_versions()}
        Result(result.t, {n: result[n] for n in chosen}, meta).save(path)
        return
    if not path.exists():
        raise AssertionError(
            f"golden trace '{path}' does not exist; run once with COSIM_UPDATE_GOLDEN=1 "
            "(or check_golden(..., update=True)) to write it"
        )
    golden = Result.load(path)
    message = first_difference(result, golden, rtol=rtol, atol=atol, signals=golden.signals)
    if message:
        raise AssertionError(
            f"drifted from golden trace '{path}': {message}. {_versions_note(golden.meta.get(VERSIONS_KEY))}"
        )


def dependency_versions() -> dict[str, str | None]:
    """The versions that may decide a run's last bits: Python, the installed numpy, numba, scipy and
    fmpy (their distributions' versions; None for one not installed) and the machine's architecture
    (``platform.machine()``, e.g. "x86_64")."""
    versions: dict[str, str | None] = {"python": platform.python_version()}
    for name in _VERSIONED:
        try:
            versions[name] = metadata.version(name)
        except metadata.PackageNotFoundError:
            versions[name] = None
    versions["machine"] = platform.machine()
    return versions


def _versions_note(recorded: Mapping[str, str | None] | None) -> str:
    """What a failed comparison says about the versions the trace was written with."""
    rewrite = (
        "if the new results are right, rewrite the trace deliberately with COSIM_UPDATE_GOLDEN=1 "
        "(or check_golden(..., update=True)) and say why in the commit"
    )
    if not isinstance(recorded, Mapping) or not recorded:
        return (
            "The trace records no dependency versions (written before check_golden recorded them, "
            f"or not by check_golden); {rewrite}"
        )
    running = dependency_versions()
    changed = [name for name in running if recorded.get(name) != running[name]]
    if not changed:
        listed = ", ".join(f"{name} {_shown(running[name])}" for name in running)
        return (
            f"It was written with the running versions ({listed}): the difference is a change of results, "
            "not of dependencies"
        )
    changes = "; ".join(f"{name} {_shown(recorded.get(name))}, running {_shown(running[name])}" for name in changed)
    return f"It was written with {changes}: a change of these can move the last bits; {rewrite}"


def _shown(version: str | None) -> str:
    return version if version is not None else "absent"


def drive_block(
    block,
    inputs: Callable[[float], Mapping[str, np.ndarray]],
    n_steps: int,
    step: float,
    *,
    t0: float = 0.0,
    initialize: bool = True,
) -> list[dict[str, np.ndarray]]:
    """The outputs of ``block`` at ``t0 + k step``, k = 0..n_steps, stepping it in between with
    ``inputs(t)`` held over each step, as a master does (``initialize(t0)`` first unless told not to)."""
    if initialize:
        block.initialize(t0)
    trace = []
    for k in range(n_steps + 1):
        t = t0 + k * step
        u = inputs(t)
        trace.append(block.compute_outputs(t, u))
        if k < n_steps:
            block.do_step(t, step, u)
    return trace


def assert_traces_equal(a: list[Mapping[str, np.ndarray]], b: list[Mapping[str, np.ndarray]]) -> None:
    """Raise AssertionError naming the first step and port where two ``drive_block`` traces differ."""
    if len(a) != len(b):
        raise AssertionError(f"traces have {len(a)} and {len(b)} steps")
    for k, (ya, yb) in enumerate(zip(a, b)):
        if ya.keys() != yb.keys():
            raise AssertionError(f"step {k}: ports {sorted(ya)} against {sorted(yb)}")
        for port in ya:
            if not np.array_equal(ya[port], yb[port]):
                raise AssertionError(f"{port} differs at step {k}: {ya[port]} against {yb[port]}")


# ----- a loop with a transient: the README's first-order loop ---------------------------------
def first_order_loop(k: float = 2.0) -> Diagram:
    """The README's loop ref -> err -> k -> plant (an integrator) with plant.y fed back to err:
    y' = k (1 - y), y(0) = 0, so y(t) = 1 - exp(-k t) [1], a transient that settles."""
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


def first_order_error(result: Result, k: float = 2.0) -> float:
    """The largest error [1] of ``first_order_loop``'s plant.y against 1 - exp(-k t)."""
    return float(np.abs(result["plant.y"][:, 0] - (1.0 - np.exp(-k * result.t))).max())


# ----- a reference problem of co-simulation: the two-mass oscillator --------------------------
TWO_MASS_VARIANTS: dict[str, dict[str, float]] = {
    "stiff": {"k1": 10.0, "k2": 1000.0, "kc": 100.0, "dc": 1.0},
    "non-stiff": {"k1": 10.0, "k2": 10.0, "kc": 10.0, "dc": 1.0},
}
"""The two-mass oscillator's springs [N/m] and coupling damper [N s/m] (m1 = m2 = 1 kg, no damping
to the ground): the stiff one is the benchmark of the co-simulation literature."""

TWO_MASS_START = {"x1": 1.0, "v1": 0.0, "x2": 0.0, "v2": 0.0}
"""Its initial positions [m] and velocities [m/s]."""


def two_mass_oscillator(variant: str = "stiff", **integrator_options) -> Diagram:
    """Two mass-spring systems joined by a spring-damper, force/displacement coupled: ``mass1``
    (``cosim.library.Mass``) gives its position and velocity, ``mass2``
    (``cosim.library.CoupledMass``) the coupling force back::

        mass1 --x, v--> mass2.x_c, v_c      mass2.F_c --> mass1.F
    """
    p = TWO_MASS_VARIANTS[variant]
    d = Diagram("two_mass_" + variant.replace("-", "_"))
    d.add(Mass("mass1", k=p["k1"], x0=TWO_MASS_START["x1"], v0=TWO_MASS_START["v1"], **integrator_options))
    d.add(
        CoupledMass(
            "mass2",
            k=p["k2"],
            kc=p["kc"],
            dc=p["dc"],
            x0=TWO_MASS_START["x2"],
            v0=TWO_MASS_START["v2"],
            **integrator_options,
        )
    )
    d.connect("mass1.x", "mass2.x_c")
    d.connect("mass1.v", "mass2.v_c")
    d.connect("mass2.F_c", "mass1.F")
    return d


def two_mass_exact(t: np.ndarray, variant: str = "stiff") -> np.ndarray:
    """The exact positions [m] of ``two_mass_oscillator``, shape (len(t), 2): z(t) = expm(A t) z(0)
    of the linear system z = (x1, v1, x2, v2)."""
    from scipy.linalg import expm

    p = TWO_MASS_VARIANTS[variant]
    k1, k2, kc, dc = p["k1"], p["k2"], p["kc"], p["dc"]
    A = np.array(
        [
            [0.0, 1.0, 0.0, 0.0],
            [-(k1 + kc), -dc, kc, dc],
            [0.0, 0.0, 0.0, 1.0],
            [kc, dc, -(k2 + kc), -dc],
        ]
    )
    z0 = np.array([TWO_MASS_START[n] for n in ("x1", "v1", "x2", "v2")])
    return (expm(np.asarray(t, dtype=float)[:, None, None] * A) @ z0)[:, [0, 2]]


def two_mass_error(result: Result, variant: str = "stiff") -> float:
    """The largest error of both positions over the run, relative to the largest exact position."""
    exact = two_mass_exact(result.t, variant)
    simulated = np.column_stack([result["mass1.x"][:, 0], result["mass2.x"][:, 0]])
    return float(np.abs(simulated - exact).max() / np.abs(exact).max())
