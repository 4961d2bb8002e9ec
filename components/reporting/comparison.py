"""Figures that compare path-following runs group by group, as thesis Figures 6.2-6.6 do.

``write_comparison(results, out_dir, summaries)`` groups the runs with
``components.reporting.grouping.group_runs`` (by scenario family, variant, or swept parameter,
from the parameters in the summaries), so that each figure answers one question with at most
``max_curves`` curves, and writes into ``out_dir/comparison/``, for each group ``G``:

=========================  =============================================================
file                       content (thesis figure)
=========================  =============================================================
G_cross_track.png          end-effector cross-track errors y and z [m] of the group's runs (6.2a-b, 6.4a-b)
G_pointing_error.png       pointing error angle phi [deg] (6.3e, 6.5e)
G_y_closeup.png            y [m] over the last ``closeup_s`` seconds (6.6)
G_effort.png               bars of ``thrust_effort`` [N s], ``joint_effort`` [N m s] (6.2f) and ``energy_per_metre``
                           [J/m] (8.1) from the summaries
=========================  =============================================================

and ``README.md``, the index: per group its question, its runs with their metrics, and its
figures; then the runs that are in no group. Within a figure each run keeps one colour and line
style (its place in the group), a reference run (a baseline) is black and dashed, and the one
legend sits beside the panels, never over the data; effort bars that span more than
``LOG_RATIO`` are on a log scale. Runs without a signal, or summaries without a metric, are left out of that figure; a
figure with nothing to show is not written. The cross-track errors are ``guidance.e_p``'s (the
path frame) when every run recorded it, else ``plant.p_e``'s (the same on the x-axis path).
"""

from __future__ import annotations

import multiprocessing
import sys
import textwrap
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path
from typing import Any, Iterable, Mapping

import numpy as np

from components.reporting.canvas import (
    STACK_MARGINS,
    TITLE_LIMIT,
    finite_limits,
    new_figure,
    save_figure,
    size_of,
    stack_layout,
)
from components.reporting.figures import RAD_TO_DEG
from components.reporting.grouping import RunGroup, alone, group_runs
from cosim.errors import cut
from cosim.files import write_text

FOLDER = "comparison"
EFFORT_METRICS = (
    ("thrust_effort", "thrust effort [N s]"),
    ("joint_effort", "joint effort [N m s]"),
    ("energy_per_metre", "energy per metre of path [J/m]"),
)
TABLE_METRICS = (
    ("y_final", "y(end) [m]"),
    ("z_final", "z(end) [m]"),
    ("y_peak_to_peak_last_50s", "p-p y, last 50 s [m]"),
    ("z_mean_last_50s", "mean z, last 50 s [m]"),
    ("thrust_effort", "thrust effort [N s]"),
    ("joint_effort", "joint effort [N m s]"),
    ("energy_per_metre", "energy per metre [J/m]"),
)
REFERENCE_STYLE = {"color": "k", "linestyle": "--"}
LINE_STYLES = ("-", "--", "-.", ":")
LOG_RATIO = 30.0
"""Effort bars are drawn on a log scale when the largest is more than this times the smallest."""


def run_styles(group: RunGroup) -> dict[str, dict[str, str]]:
    """Colour and line style of each run of ``group``: reference runs black dashed, the others in
    the colours C0, C1, ... and the line styles ``LINE_STYLES`` in turn, in their order (so that
    runs with equal curves, as joint modes 1 and 3, still show both)."""
    others = [r for r in group.runs if r not in group.reference]
    return {
        run: REFERENCE_STYLE
        if run in group.reference
        else {"color": f"C{others.index(run) % 10}", "linestyle": LINE_STYLES[others.index(run) % len(LINE_STYLES)]}
        for run in group.runs
    }


def _number(summary: Mapping[str, Any], key: str) -> float | None:
    value = summary.get(key)
    return float(value) if isinstance(value, (int, float)) and not isinstance(value, bool) else None


def _title(group: RunGroup, what: str) -> str:
    """The group's question (wrapped, so that it stays clear of the legend) and what the figure shows."""
    return textwrap.fill(cut(group.title, TITLE_LIMIT), 90) + "\n" + what


LEGEND_PAD = 0.15
"""Inches between the panels and the legend beside them."""


def _legend_beside(fig, axes) -> float:
    """One legend of every labelled line at the right edge of ``fig``, centred; returns the inches
    it takes (``stack_layout``'s ``right``: the panels end left of it)."""
    handles, labels = {}, []
    for ax in axes:
        for handle, label in zip(*ax.get_legend_handles_labels()):
            if label not in handles:
                handles[label] = handle
                labels.append(label)
    legend = fig.legend(
        [handles[label] for label in labels], labels, loc="center right", bbox_to_anchor=(1.0, 0.5), fontsize="small"
    )
    return size_of(legend, fig)[0] + LEGEND_PAD


def _overlay(
    group: RunGroup,
    results: Mapping[str, Any],
    panels: tuple[tuple[str, int, float, str], ...],
    title: str,
    window_s: float | None = None,
):
    """One panel per (signal, column, scale, ylabel), one line per run of ``group`` that has the
    signal; with ``window_s``, only the last ``window_s`` seconds, y range fitted to them. None if
    no line."""
    runs = {name: results[name] for name in group.runs if name in results and len(results[name])}
    present = [p for p in panels if any(p[0] in r for r in runs.values())]
    if not present:
        return None
    styles, labels = run_styles(group), dict(zip(group.runs, group.labels))
    fig, axes = new_figure(len(present), width=10.0)
    t_end = max(float(r.t[-1]) for r in runs.values())
    for ax, (signal, column, scale, ylabel) in zip(axes, present):
        shown = []
        for name, result in runs.items():
            if signal not in result:
                continue
            values = scale * result[signal][:, column]
            ax.plot(result.t, values, label=labels[name], linewidth=1.2, **styles[name])
            if window_s is not None:
                shown.append(values[result.t >= t_end - window_s])
        if window_s is not None:
            ax.set_xlim(t_end - window_s, t_end)
            ax.set_ylim(*finite_limits(np.concatenate(shown)))
        ax.set_ylabel(ylabel)
        ax.grid(True, alpha=0.3)
    axes[-1].set_xlabel("t [s]")
    legend_width = _legend_beside(fig, axes)
    fig.suptitle(_title(group, title), fontsize="medium")
    stack_layout(fig, right=legend_width)
    return fig


def _effort_bars(group: RunGroup, summaries: Mapping[str, Mapping[str, Any]]):
    """One bar panel per effort metric that a summary of the group holds as a number; None if none does."""
    styles, labels = run_styles(group), dict(zip(group.runs, group.labels))
    columns = []
    for key, ylabel in EFFORT_METRICS:
        values = {r: _number(summaries.get(r, {}), key) for r in group.runs}
        values = {r: v for r, v in values.items() if v is not None}
        if values:
            columns.append((ylabel, values))
    if not columns:
        return None
    fig, axes = new_figure(len(columns), width=10.0, sharex=False, row_height=3.0)
    for ax, (ylabel, values) in zip(axes, columns):
        names = list(values)
        ax.bar(range(len(names)), list(values.values()), color=[styles[n]["color"] for n in names])
        low, high = min(values.values()), max(values.values())
        if low > 0.0 and high > LOG_RATIO * low:  # e.g. one run diverged
            ax.set_yscale("log")
        ax.set_xticks(range(len(names)), [labels[n] for n in names], rotation=20, ha="right", fontsize="small")
        ax.set_ylabel(ylabel)
        ax.grid(True, axis="y", alpha=0.3)
    fig.suptitle(_title(group, "Actuator effort over the run"), fontsize="medium")
    stack_layout(fig, below_each=_names_height(axes, fig), left=_left_for_names(axes, fig))
    return fig


def _names_height(axes, fig) -> float:
    """Inches the slanted run names below every bar panel take (the tallest)."""
    return max(size_of(label, fig)[1] for ax in axes for label in ax.get_xticklabels())


def _left_for_names(axes, fig) -> float:
    """Inches left of the panels that keep the first bar's slanted name (it ends at its bar,
    ``ha="right"``) ``LEGEND_PAD`` inside the figure: the left margin L with
    ``L + f (W - right - L) - w = pad``, f the first bar's place across the panel, W the figure's
    width, w the name's."""
    width = fig.get_size_inches()[0]
    needed = 0.0
    for ax in axes:
        low, high = ax.get_xlim()
        f = (0.0 - low) / (high - low)
        name = size_of(ax.get_xticklabels()[0], fig)[0]
        needed = max(needed, (name + LEGEND_PAD - f * (width - STACK_MARGINS["right"])) / (1.0 - f))
    return needed


def group_figures(
    group: RunGroup,
    results: Mapping[str, Any],
    summaries: Mapping[str, Mapping[str, Any]] | None = None,
    closeup_s: float = 50.0,
) -> dict[str, Any]:
    """The figures of ``group`` (see the module docstring) by the part of their file name after the
    group's stem, those with something to show."""
    if closeup_s <= 0:
        raise ValueError(f"closeup_s must be positive, got {closeup_s}")
    errors = "guidance.e_p" if all("guidance.e_p" in result for result in results.values()) else "plant.p_e"
    figures = {
        "cross_track": _overlay(
            group,
            results,
            ((errors, 1, 1.0, "y_e [m]"), (errors, 2, 1.0, "z_e [m]")),
            "End-effector cross-track errors",
        ),
        "pointing_error": _overlay(
            group, results, (("direction.phi", 0, RAD_TO_DEG, "phi [deg]"),), "End-effector pointing error"
        ),
        "y_closeup": _overlay(
            group,
            results,
            ((errors, 1, 1.0, "y_e [m]"),),
            f"Close-up of the cross-track error along y, last {closeup_s:g} s",
            window_s=closeup_s,
        ),
        "effort": _effort_bars(group, summaries or {}),
    }
    return {what: fig for what, fig in figures.items() if fig is not None}


def index_text(
    groups: Iterable[RunGroup],
    files: Mapping[str, list[str]],
    summaries: Mapping[str, Mapping[str, Any]],
    left_out: Iterable[str],
) -> str:
    """The index README.md: per group its title, a table of its runs' metrics and its figures
    (``files``: group stem -> file names); then the runs in no group."""
    groups = list(groups)
    lines = [
        "# Comparison of the runs, group by group",
        "",
        "Each group answers one question: runs of one scenario family, a variant against the run it "
        "varies, or one swept parameter (`components.reporting.grouping`). Reference runs are drawn "
        "black and dashed.",
        "",
    ]
    for group in groups:
        keys = [
            (k, head)
            for k, head in TABLE_METRICS
            if any(_number(summaries.get(r, {}), k) is not None for r in group.runs)
        ]
        lines += [f"## {group.title}", ""]
        lines += ["| run | " + " | ".join(head for _, head in keys) + " |", "|---" * (len(keys) + 1) + "|"]
        for run, label in zip(group.runs, group.labels):
            values = [_number(summaries.get(run, {}), k) for k, _ in keys]
            cells = ["" if v is None else f"{v:.4g}" for v in values]
            lines.append(f"| {label if label.startswith(run) else f'{run} ({label})'} | " + " | ".join(cells) + " |")
        lines += [""] + [f"![{name}]({name})" for name in files.get(group.stem, [])] + [""]
    left_out = list(left_out)
    if left_out:
        alone_line = "Alone in their family (their results are in their folders; `cosim view` plots them): "
        lines += ["## Runs in no group", "", alone_line]
        lines += [", ".join(left_out), ""]
    return "\n".join(lines)


def write_comparison(
    results: Mapping[str, Any],
    out_dir: str | Path,
    summaries: Mapping[str, Mapping[str, Any]] | None = None,
    *,
    closeup_s: float = 50.0,
    max_curves: int = 8,
    defaults: Mapping[str, Any] | None = None,
    questions: Mapping[str, str] | None = None,
    references: Mapping[str, Iterable[str]] | None = None,
    jobs: int = 1,
) -> list[Path]:
    """Draw the figures of the module docstring for the runs ``results`` (name -> Result) and their
    ``summaries`` (name -> summary dict; its ``params`` group the runs) into ``out_dir/comparison``;
    returns the paths written (PNGs group by group, then README.md; nothing without a group).
    ``max_curves``, ``defaults``, ``questions`` and ``references``: see ``group_runs``; ``jobs``:
    the processes the groups' figures are drawn in (``_draw_groups``)."""
    if closeup_s <= 0:
        raise ValueError(f"closeup_s must be positive, got {closeup_s}")
    summaries = summaries or {}
    parameters = {name: dict(summaries.get(name, {}).get("params") or {}) for name in results}
    groups = group_runs(
        parameters, max_curves=max_curves, defaults=defaults, questions=questions, references=references
    )
    folder = Path(out_dir) / FOLDER
    files = _draw_groups(groups, results, summaries, closeup_s, folder, jobs)
    paths = [folder / name for group in groups for name in files.get(group.stem, [])]
    if not paths:
        return []
    index = folder / "README.md"
    write_text(index, index_text(groups, files, summaries, alone(parameters, groups)))
    return paths + [index]


_SHARED: tuple | None = None
"""What the processes forked by ``_draw_groups`` draw from: (groups, results, summaries, closeup_s,
folder), set before they are forked (they inherit it; nothing is pickled)."""


def _draw(indices: list[int], groups, results, summaries, closeup_s: float, folder: Path) -> dict[str, list[str]]:
    """The figures of ``groups[i]`` for i in ``indices`` saved into ``folder``: group stem -> file names."""
    files: dict[str, list[str]] = {}
    for group in (groups[i] for i in indices):
        for what, fig in group_figures(group, results, summaries, closeup_s).items():
            files.setdefault(group.stem, []).append(save_figure(fig, folder / f"{group.stem}_{what}.png").name)
    return files


def _draw_forked(indices: list[int]) -> dict[str, list[str]]:
    """``_draw`` in a process forked by ``_draw_groups``, of what it shared."""
    return _draw(indices, *_SHARED)


def _draw_groups(groups, results, summaries, closeup_s: float, folder: Path, jobs: int) -> dict[str, list[str]]:
    """Each group's figures saved into ``folder``: group stem -> file names. With ``jobs`` > 1 (and
    fork, on Linux) the groups are shared out round-robin among that many processes forked from
    this one: the same files (each figure is drawn alone), in about 1/jobs of the time."""
    global _SHARED
    shares = [list(range(k, len(groups), jobs)) for k in range(min(jobs, len(groups)))]
    if len(shares) < 2 or sys.platform != "linux":
        return _draw(list(range(len(groups))), groups, results, summaries, closeup_s, folder)
    _SHARED = (groups, results, summaries, closeup_s, folder)
    try:
        with ProcessPoolExecutor(len(shares), mp_context=multiprocessing.get_context("fork")) as pool:
            drawn = list(pool.map(_draw_forked, shares))
    finally:
        _SHARED = None
    return {stem: names for share in drawn for stem, names in share.items()}
