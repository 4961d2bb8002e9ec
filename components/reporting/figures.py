"""Thesis-style figures of one path-following run (thesis Figures 6.2-6.27), one PNG per topic.

``write_figures(result, out_dir, params)`` draws, from the recorded signals of the path-following
diagram (names in ``components.reporting``):

======================  ====================================================================
file                    panels (thesis figure)
======================  ====================================================================
cross_track_errors.png  end-effector cross-track errors y and z [m] (6.2a-b, 6.4a-b, 6.14), in
                        the path frame (``guidance.e_p``) when recorded, else ``plant.p_e``
positions.png           x, y, z of end-effector and base [m] (6.7)
velocities.png          surge, sway, heave of end-effector (frame e) and base (frame 1) [m/s] (6.8)
pointing_direction.png  x axis of R_I_e against x_ref_I dashed; error angle phi [deg] (6.9a, 6.3)
joint_angles.png        z-joints and y-joints [deg], references dashed (6.9b-c, 6.15b)
joint_torques.png       z-joints and y-joints [N m] (6.15c)
thrust.png              force of each thruster [N] (6.16c); with thruster dynamics (8.1) the command
                        solid, the thrust produced dashed
effort.png              accumulated thrust effort [N s] and joint effort [N m s] (6.2f); consumed
                        energy of thrusters and joints [J] (8.1)
======================  ====================================================================

A curve whose signal is not in the result is left out, a panel without curves is left out, and a
figure without panels is not written: a result that recorded fewer signals gets fewer figures.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Any, Mapping

import numpy as np
from matplotlib.figure import Figure

from components.reporting.canvas import new_figure, save_figure, scenario_title, stack_layout
from components.usm.kinematics import base_rotation

RAD_TO_DEG = 180.0 / np.pi
POINTING_SIGNAL = "plant.x_e_I"  # derived here: the x axis of R_I_e = R(q_e) (4.11)
AXIS_NAMES = ("x", "y", "z")


@dataclass(frozen=True)
class Curve:
    """Column ``column`` of ``signal``, times ``scale``, drawn as ``label``."""

    signal: str
    column: int
    label: str
    scale: float = 1.0
    dashed: bool = False
    color: str | None = None


@dataclass(frozen=True)
class Panel:
    ylabel: str
    curves: tuple[Curve, ...]
    title: str = ""


@dataclass(frozen=True)
class FigureSpec:
    stem: str
    title: str
    panels: tuple[Panel, ...]


def pointing_directions(q_e: np.ndarray) -> np.ndarray:
    """The end-effector x axis in I, R_I_e e1 with R from (4.11), for each row [eta, eps] of ``q_e``;
    NaN where a row is not a finite nonzero quaternion (as at the end of a run that blew up)."""
    x_e_I = np.full((len(q_e), 3), np.nan)
    for k, q in enumerate(q_e):
        if np.isfinite(q).all() and q @ q > 0.0:
            x_e_I[k] = base_rotation(q)[:, 0]
    return x_e_I


def signals_with_derived(result) -> dict[str, np.ndarray]:
    """Every recorded signal by name, plus ``plant.x_e_I`` when ``plant.q_e`` was recorded."""
    signals = {name: result[name] for name in result.signals}
    if "plant.q_e" in signals:
        signals[POINTING_SIGNAL] = pointing_directions(signals["plant.q_e"])
    return signals


def _width(signals: Mapping[str, np.ndarray], names: tuple[str, ...], default: int) -> int:
    widths = [signals[name].shape[1] for name in names if name in signals]
    return max(widths) if widths else default


def _joint_panels(signals, value: str, reference: str | None, ylabel: str, scale: float) -> tuple[Panel, ...]:
    """A panel of the z-joints (odd joints 1, 3, ...) and one of the y-joints (even joints), SPEC 1;
    joint j solid, its reference dashed in the same colour."""
    names = (value,) if reference is None else (value, reference)
    n_joints = _width(signals, names, 8)
    panels = []
    for kind, first in (("z", 0), ("y", 1)):
        curves = []
        for k, column in enumerate(range(first, n_joints, 2)):
            color = f"C{k % 10}"
            curves.append(Curve(value, column, f"joint {column + 1}", scale, color=color))
            if reference is not None:
                curves.append(Curve(reference, column, f"joint {column + 1} ref.", scale, dashed=True, color=color))
        panels.append(Panel(ylabel, tuple(curves), f"joints rotating about {kind}"))
    return tuple(panels)


def _end_effector_and_base(e_signal: str, base_signal: str, column: int, note: str) -> tuple[Curve, Curve]:
    return Curve(e_signal, column, f"end-effector{note}"), Curve(base_signal, column, f"base{note}")


def figure_specs(signals: Mapping[str, np.ndarray]) -> tuple[FigureSpec, ...]:
    """What ``write_figures`` draws, sized by the widths of the recorded signals."""
    pointing = tuple(Curve(POINTING_SIGNAL, i, f"x_e {AXIS_NAMES[i]}", color=f"C{i}") for i in range(3)) + tuple(
        Curve("guidance.x_ref_I", i, f"x_ref {AXIS_NAMES[i]}", dashed=True, color=f"C{i}") for i in range(3)
    )
    n_thrusters = _width(signals, ("thrusters.u",), 7)
    errors = "guidance.e_p" if "guidance.e_p" in signals else "plant.p_e"
    return (
        FigureSpec(
            "cross_track_errors",
            "End-effector cross-track errors",
            (
                Panel("y_e [m]", (Curve(errors, 1, "end-effector"),), "cross-track error along y (path normal)"),
                Panel("z_e [m]", (Curve(errors, 2, "end-effector"),), "cross-track error along z (path binormal)"),
            ),
        ),
        FigureSpec(
            "positions",
            "End-effector and base positions",
            tuple(
                Panel(
                    f"{AXIS_NAMES[i]} [m]",
                    _end_effector_and_base("plant.p_e", "plant.p", i, ""),
                    f"{AXIS_NAMES[i]} position, inertial frame",
                )
                for i in range(3)
            ),
        ),
        FigureSpec(
            "velocities",
            "Velocities",
            tuple(
                Panel(f"{name} [m/s]", _end_effector_and_base("plant.nu_e", "plant.nu", i, " (own frame)"), name)
                for i, name in enumerate(("surge", "sway", "heave"))
            ),
        ),
        FigureSpec(
            "pointing_direction",
            "End-effector pointing direction",
            (
                Panel("component [-]", pointing, "x axis of R_I_e (solid) and reference x_ref_I (dashed), frame I"),
                Panel("phi [deg]", (Curve("direction.phi", 0, "phi", RAD_TO_DEG),), "pointing error angle"),
            ),
        ),
        FigureSpec(
            "joint_angles",
            "Joint angles, references dashed",
            _joint_panels(signals, "plant.theta", "direction.theta_ref", "angle [deg]", RAD_TO_DEG),
        ),
        FigureSpec("joint_torques", "Joint torques", _joint_panels(signals, "joints.tau", None, "torque [N m]", 1.0)),
        FigureSpec(
            "thrust",
            "Thrust",
            (
                Panel(
                    "force [N]",
                    tuple(Curve("thrusters.u", i, f"thruster {i + 1}", color=f"C{i % 10}") for i in range(n_thrusters))
                    + tuple(
                        Curve("thruster_dynamics.u", i, f"thruster {i + 1} produced", dashed=True, color=f"C{i % 10}")
                        for i in range(n_thrusters)
                    ),
                    "thrust of each thruster (dashed: produced, with thruster dynamics)",
                ),
            ),
        ),
        FigureSpec(
            "effort",
            "Actuator effort",
            (
                Panel("thrust effort [N s]", (Curve("effort.thrust_effort", 0, "integral of sum |u_i|"),)),
                Panel("joint effort [N m s]", (Curve("effort.joint_effort", 0, "integral of sum |tau_j|"),)),
                Panel(
                    "energy [J]",
                    (
                        Curve("effort.thrust_energy", 0, "thrusters: integral of sum c |u_i|^1.5"),
                        Curve("effort.joint_energy", 0, "joints: integral of sum |tau_j theta_dot_j| / eta"),
                    ),
                ),
            ),
        ),
    )


def render(
    spec: FigureSpec,
    t: np.ndarray,
    signals: Mapping[str, np.ndarray],
    params: Mapping[str, Any] | None = None,
    drawn: dict[int, tuple[Figure, list]] | None = None,
) -> Figure | None:
    """The figure of ``spec`` with the curves whose signals (and columns) exist; None if none do.
    ``drawn`` (figure and axes by number of panels, filled here) are figures to draw on again,
    cleared of their curves and legends, instead of new ones: the same picture at about two thirds
    of the cost (the axes, ticks and texts already exist)."""
    panels = [
        (panel, [c for c in panel.curves if c.signal in signals and c.column < signals[c.signal].shape[1]])
        for panel in spec.panels
    ]
    panels = [(panel, curves) for panel, curves in panels if curves]
    if not panels:
        return None
    if drawn is not None and len(panels) in drawn:
        fig, axes = drawn[len(panels)]
        for ax in axes:
            for line in list(ax.lines):
                line.remove()
            ax.get_legend().remove()
            ax.relim()  # no data: the limits follow the new curves alone
            ax.set_prop_cycle(None)  # the colours start again at C0
    else:
        fig, axes = new_figure(len(panels))
        if drawn is not None:
            drawn[len(panels)] = (fig, axes)
    for ax, (panel, curves) in zip(axes, panels):
        for curve in curves:
            ax.plot(
                t,
                curve.scale * signals[curve.signal][:, curve.column],
                label=curve.label,
                linestyle="--" if curve.dashed else "-",
                color=curve.color,
                linewidth=1.2,
            )
        ax.set_ylabel(panel.ylabel)
        # y=1.0: just above the panel, where matplotlib's automatic placement puts it too (the x tick
        # labels are below), without measuring the y axis's ticks at every draw to find that out
        ax.set_title(panel.title, fontsize="medium", y=1.0)
        ax.grid(True, alpha=0.3)
        ax.legend(loc="best", fontsize="x-small", ncol=2 if len(curves) > 4 else 1)
    axes[-1].set_xlabel("t [s]")
    fig.suptitle(scenario_title(params, spec.title))
    stack_layout(fig)
    return fig


def build_figures(result, params: Mapping[str, Any] | None = None) -> dict[str, Figure]:
    """The figures of the module docstring by file stem, those with something to show."""
    signals = signals_with_derived(result)
    figures = {spec.stem: render(spec, result.t, signals, params) for spec in figure_specs(signals)}
    return {stem: fig for stem, fig in figures.items() if fig is not None}


def write_figures(result, out_dir: str | Path, params: Mapping[str, Any] | None = None) -> list[Path]:
    """Draw the figures of the module docstring from ``result`` into ``out_dir``; returns the PNG
    paths written, in the table's order. ``params`` may carry ``scenario`` and ``description``
    for the titles. Each is saved once drawn, and the next with as many panels drawn on it again."""
    out_dir = Path(out_dir)
    signals = signals_with_derived(result)
    drawn: dict[int, tuple[Figure, list]] = {}
    paths = []
    for spec in figure_specs(signals):
        fig = render(spec, result.t, signals, params, drawn)
        if fig is not None:
            paths.append(save_figure(fig, out_dir / f"{spec.stem}.png"))
    return paths
