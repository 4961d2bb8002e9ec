"""What a run that has ended writes into its output folder: the result files, the summary, and the
figures (the study's report, ``signals.png`` without one, ``plot.png`` for ``--plot``).

Every file is written atomically (``cosim.files``); figures are drawn into a temporary folder and
moved in once the summary lists them, so a kill never leaves a half-drawn figure under its name.
"""

from __future__ import annotations

import contextlib
import os
import shutil
import signal
import sys
from pathlib import Path
from typing import Any

from cosim.errors import CosimError, cut, signal_name
from cosim.files import temporary_folder, write_json
from cosim.master.result import Result
from cosim.runs.checkpoints import Checkpoints
from cosim.runs.options import DEFAULT_FORMATS
from cosim.runs.out_folder import CHECKPOINT_FILE, FMU_LOG, SUMMARY_FILE, UNITS_FILE, result_files
from cosim.runs.scenarios import Scenario
from cosim.runs.signals import RunSignals
from cosim.runs.study import Study


def write_summary(out: Path, summary: dict[str, Any], config: dict[str, Any]) -> None:
    """``out/summary.json``: the summary with the run's configuration."""
    write_json(out / SUMMARY_FILE, {**summary, "config": config})


def write_results(
    result: Result | None, summary: dict[str, Any], config: dict[str, Any], out: Path, checkpoints: Checkpoints
) -> list[str]:
    """The result files and the summary (the checkpoint kept only for a run interrupted before its
    end, not for one whose figures are pending); returns
    the files written, with the FMUs' log when there is one. A write that fails (a full disk) is
    said in the summary if it still fits."""
    files = [SUMMARY_FILE]
    if result is not None:
        names = result_files(config.get("formats", DEFAULT_FORMATS))  # a checkpoint from before --format
        if "result.csv" in names:
            names.insert(names.index("result.csv") + 1, UNITS_FILE)
        try:
            for name in names:
                if name != UNITS_FILE:
                    result.save(out / name)
        except CosimError as exc:  # the failed file's temporary copy is gone
            summary.update(
                status="failed",
                error=cut(exc, 2000),
                files=[n for n in (*names, SUMMARY_FILE) if (out / n).exists() or n == SUMMARY_FILE],
            )
            with contextlib.suppress(CosimError):
                write_summary(out, summary, config)
            raise
        files[:0] = [name for name in names if (out / name).exists()]  # no units sidecar without units
    if checkpoints.path.exists():
        if summary["status"] == "interrupted" and not summary.get("figures_pending"):
            files.append(CHECKPOINT_FILE)
            summary["checkpoint"] = CHECKPOINT_FILE
        else:
            checkpoints.remove()
    if checkpoints.count:
        summary["checkpoints"] = checkpoints.statistics()
    if (out / FMU_LOG).exists():
        files.append(FMU_LOG)
    summary["files"] = files
    write_summary(out, summary, config)
    return files


def write_figures(
    study: Study,
    result: Result,
    summary: dict[str, Any],
    config: dict[str, Any],
    out: Path,
    signals: RunSignals,
    files: list[str],
    in_sweep: bool = False,
) -> None:
    """Draw the figures of a run whose results are written, and list them in the summary. A signal
    while drawing skips them: a completed run is then "interrupted" with its ``figures_pending``
    (resuming it draws them); a report that fails fails a completed run (its results stay)."""
    if signals.enabled and summary["status"] != "completed":
        print(
            f"cosim: results written to {out}/; drawing the figures (a second Ctrl-C skips them)",
            file=sys.stderr,
            flush=True,
        )
    signals.phase = "figures"
    try:
        scenario = (  # its parameters are in params
            Scenario(summary["scenario"], description=summary.get("description"))
            if summary["scenario"] is not None
            else None
        )
        figures, entries = draw(study, result, out, summary["params"], scenario, config.get("plot"), in_sweep)
    except KeyboardInterrupt:
        signals.phase = "writing"
        signals.signum = signals.signum or signal.SIGINT
        if summary["status"] == "completed":
            summary.update(status="interrupted", signal=signal_name(signals.signum), figures_pending=True)
        else:
            summary["figures_skipped"] = signal_name(signals.signum)
    except Exception as exc:
        signals.phase = "writing"
        if summary["status"] != "completed":  # the run's own failure or interruption stays the news
            summary["report_error"] = cut(f"{type(exc).__name__}: {exc}", 2000)
        else:
            summary.update(status="failed", error=cut(f"report() failed: {type(exc).__name__}: {exc}", 2000))
            write_summary(out, summary, config)
            raise CosimError(
                f"the run completed and its results are in {out}/, but report() of "
                f"'{config['diagram']}' failed: {type(exc).__name__}: {cut(exc, 300)}"
            ) from exc
    else:
        signals.phase = "writing"
        summary.update(entries)
        summary["files"] = files + [name for name in figures if name not in files]
    write_summary(out, summary, config)


def draw(
    study: Study,
    result: Result,
    out: Path,
    params,
    scenario: Scenario | None,
    plot: list[str] | None = None,
    in_sweep: bool = False,
) -> tuple[list[str], dict[str, Any]]:
    """Draw the figures into a temporary folder in ``out``, then move them in; returns their names
    (relative to ``out``) and the report's summary entries (its paths pointed at ``out``)."""
    staging = temporary_folder(out, "figures")
    try:
        entries = study.summary_entries(result, staging, params, scenario, in_sweep)
        if study.run_report(in_sweep) is None:
            default_figure(result, staging / "signals.png")
        if plot:
            if not result.select(plot):
                raise CosimError(
                    f"--plot {' '.join(plot)} matches no recorded signal; recorded: "
                    f"{cut(', '.join(result.signals), 400)}"
                )
            default_figure(result, staging / "plot.png", plot)
        names = sorted(str(p.relative_to(staging)) for p in staging.rglob("*") if p.is_file())
        entries = relocated(entries, str(staging), str(out))
        for name in names:
            (out / name).parent.mkdir(parents=True, exist_ok=True)
            os.replace(staging / name, out / name)
        return names, entries
    finally:
        shutil.rmtree(staging, ignore_errors=True)


def relocated(value: Any, old: str, new: str) -> Any:
    """``value`` with every string that starts with the folder ``old`` starting with ``new`` instead."""
    if isinstance(value, str) and (value == old or value.startswith(old + os.sep)):
        return new + value[len(old) :]
    if isinstance(value, dict):
        return {k: relocated(v, old, new) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return type(value)(relocated(v, old, new) for v in value)
    return value


def default_figure(result: Result, path: Path, signals: list[str] | None = None) -> None:
    """Every recorded signal (or those ``signals`` names or matches) against time, into ``path``."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig = result.plot(signals)
    fig.savefig(path, dpi=120, bbox_inches="tight")
    plt.close(fig)
