"""Figures, 3D animation and scenario comparisons of the path-following system (thesis chapter 6).

``write_figures(result, out_dir, params)`` (``figures``), ``write_animation(result, out_dir, params,
usm_params=None)`` (``animation``), ``write_path_figure(result, out_dir, params, usm_params)``
(``path_figure``) and ``write_comparison(results, out_dir, summaries)`` (``comparison``, its runs
grouped by ``grouping.group_runs``) read a ``cosim.master.result.Result`` of
the path-following diagram with these signals, any of which may be missing (what needs it is then
left out):

``plant.p`` (3, base position, I, m), ``plant.q`` (4, base quaternion [eta, eps]), ``plant.theta``
(8, joint angles, rad), ``plant.nu`` (6, base twist [v; w], frame 1), ``plant.theta_dot`` (8),
``plant.p_e`` (3, end-effector position, I, m), ``plant.q_e`` (4), ``plant.nu_e`` (6, frame e),
``guidance.x_ref_I`` (3), ``direction.theta_ref`` (8, rad), ``direction.phi`` (1, rad),
``joints.tau`` (8, N m), ``thrusters.u`` (7, N), ``thruster_dynamics.u`` (7, N, with thruster
dynamics), ``effort.thrust_effort`` (1, N s), ``effort.joint_effort`` (1, N m s),
``effort.thrust_energy`` and ``effort.joint_energy`` (1, J). The path is the inertial x axis, z up (SPEC section 1).

Importing the package imports no matplotlib: the writers are looked up when first used (PEP 562),
so that what only needs ``scene_geometry`` (a sweep's workers, which draw nothing) does not pay
about 0.7 s of CPU for matplotlib's import.
"""

import importlib

WRITERS = {
    "write_animation": "components.reporting.animation",
    "write_comparison": "components.reporting.comparison",
    "write_figures": "components.reporting.figures",
    "write_path_figure": "components.reporting.path_figure",
}
"""Each writer's module."""

__all__ = sorted(WRITERS)


def __getattr__(name: str):
    if name not in WRITERS:
        raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
    return getattr(importlib.import_module(WRITERS[name]), name)
