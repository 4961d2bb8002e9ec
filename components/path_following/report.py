"""The figures of a path-following run and of a sweep (``components.reporting``), as the study's
``report`` and ``compare`` (``cosim.runs.study``)."""

from __future__ import annotations

import inspect
from pathlib import Path
from typing import Any, Callable, Mapping

from components import reporting  # its writers (and matplotlib) imported when a report first draws
from components.paths import make_path
from components.reporting.scene_geometry import path_points
from components.usm.params import UsmParams, load_params


class Report:
    """``report(result, out_dir, params, scenario)``: thesis-style figures and the 3D animation into
    ``out_dir``, titled with the scenario's name and description (``scenario``, a
    ``cosim.runs.scenarios.Scenario`` or None); ``params`` are completed with ``build``'s defaults;
    ``model(params)`` gives the robot whose link lengths the animation draws (default: the run's
    model variant); a ``path`` other than the x-axis adds ``path_3d.png`` and is drawn in the
    animation. Returns the written files for summary.json. (A sweep's runs draw none of it: the
    study's ``sweep_report=False``.)"""

    def __init__(self, build: Callable, model: Callable[[Mapping[str, Any]], UsmParams] | None = None):
        self.defaults = {k: v.default for k, v in inspect.signature(build).parameters.items()}
        self.model = model or self.variant_model

    @staticmethod
    def variant_model(params: Mapping[str, Any]) -> UsmParams:
        """The built-in model of the run's ``variant`` and ``rigid_inertia_scale``."""
        return load_params(None, variant=params["variant"], rigid_inertia_scale=params["rigid_inertia_scale"])

    def __call__(self, result, out_dir, params: Mapping[str, Any], scenario=None) -> dict[str, Any]:
        full = {**self.defaults, **params}
        if scenario is not None:
            full.update(scenario=scenario.name, description=scenario.description)
        usm_params = self.model(full)
        figures = reporting.write_figures(result, Path(out_dir), full)
        path_figure = reporting.write_path_figure(result, Path(out_dir), full, usm_params)
        figures += [] if path_figure is None else [path_figure]
        points = None
        if full.get("path") is not None and "plant.p_e" in result:
            points = path_points(make_path(full["path"]), result["plant.p_e"])
        animation = reporting.write_animation(result, Path(out_dir), full, usm_params, path_points=points)
        return {"figures": [str(p) for p in figures], "animation": None if animation is None else str(animation)}


QUESTIONS = {
    "6.2": "6.2 body shapes: which curvature shape brings the end-effector to the path best?",
    "6.3": "6.3 large initial errors: do the runs turn back to the path from far off and from the opposite heading?",
    "6.4": "6.4 joint control modes (Table 6.4): what do hydrostatic compensation and saturation change?",
    "6.5": "6.5 thrust allocation (Table 6.5): what does each combination add to joints-only direction control?",
}
"""The question each scenario family of thesis chapter 6 answers: the title of its comparison figures."""
REFERENCES = {"6.5": ("6.2-uniform",)}
"""Baseline runs drawn in a family's figures: the allocation runs beside joints only with their shape."""


def compare(results, out_dir, summaries, jobs: int = 1) -> list[Path]:
    """The comparison figures of a sweep (thesis Figures 6.2-6.6) grouped by family, variant or swept
    parameter (``components.reporting.comparison``), with ``QUESTIONS`` as the families' titles and
    ``REFERENCES`` as their baselines, drawn in ``jobs`` processes."""
    return reporting.write_comparison(
        results, Path(out_dir), summaries, questions=QUESTIONS, references=REFERENCES, jobs=jobs
    )
