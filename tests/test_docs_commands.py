"""The shell commands of docs/*.md run as written and show what the text claims.

A command is a line of a ```sh / ```bash / ```console / ```shell or untagged block, or of an
indented code block, that starts with ``cosim``, ``.venv/bin/cosim``, ``fmpy`` or ``ls``. The
lines of one page run in its order, in a temporary folder for what they write
(``doc_commands.relocated``: ``--out`` and ``--html`` there, and the paths under them that later
lines name); runs of the path-following diagram get ``--t-end 1`` (the pages say so), and a
command given again on the same page runs once. Every ``cosim`` command must exit 0 and a run
or sweep must leave completed summaries; ``CLAIMS`` checks what the text says a command shows
(the files listed, the recorded signals, the printed lines, a server's answer). A line that
cannot run as written is in ``NOT_RUN`` with the reason, and every entry there must still match
a line, so that neither list goes stale.
"""

from __future__ import annotations

import json
import os
import re
import shlex
import signal
import subprocess
import sys
import urllib.request
from pathlib import Path
from typing import Callable

import pytest

from cosim.cli import main
from cosim.master.result import Result
from doc_commands import LONG, relocated

ROOT = Path(__file__).resolve().parents[1]
DOCS = sorted((ROOT / "docs").glob("*.md"))
PROGRAMS = ("cosim ", ".venv/bin/cosim ", "fmpy ", "ls ")

NOT_RUN = {
    "FILE.py": "a placeholder for the reader's diagram file",
    "X.fmu": "a placeholder for the reader's FMU",
    "Plant.fmu": "a placeholder for the reader's FMU",
    "DP-Ship.ssp": "the reader's system file (DNV's dp-ship, which is not shipped here)",
    "SystemStructure.ssd": "a placeholder for the reader's system file",
    "OspSystemStructure.xml": "a placeholder for the reader's system file",
    "cosim sweep ...": "not a command: it says a system file takes a diagram file's place",
    "--out DIR": "a placeholder folder, for sweeps of many 200 s path-following runs (hours)",
    "--scenario my-run": "the scenario the page shows the reader writing, with the reader's own robot file",
    "--scenarios '*' --jobs 2 --out results/sweep": "every scenario for 200 s: the hour the page's numbers took",
    "--scenarios '6.2*' --plant": "eight runs of the FMU-hosted plant: minutes even at --t-end 1 (one is run above it)",
}

KNOWN_ABORTS = {
    "fmpy simulate fmus/build/SnakeModel.fmu": "after the simulation, pythonfmu's teardown in fmpy's process "
    "aborts in about 1 of 3 runs ('corrupted double-linked list', SIGABRT; NTNU-IHB/PythonFMU#228, open)",
}
"""Commands allowed to end by SIGABRT with the heap-corruption message, for the reason given."""


def commands(page: Path) -> list[str]:
    """The command lines of ``page`` (see the module docstring), in its order."""
    lines, found = page.read_text().splitlines(), []
    fenced: str | None = None  # the language of the open fence
    for i, line in enumerate(lines):
        if line.startswith("```"):
            fenced = None if fenced is not None else line[3:].strip()
            continue
        in_block = fenced in ("sh", "bash", "console", "shell", "") if fenced is not None else False
        indented = (
            fenced is None and line.startswith("    ") and (i == 0 or not lines[i - 1].strip() or _code(lines, i))
        )
        text = line.strip().removeprefix("$ ")
        if (in_block or indented) and text.startswith(PROGRAMS):
            found.append(text)
    return found


def _code(lines: list[str], i: int) -> bool:
    """Whether line ``i`` continues an indented code block (the lines above it to a blank one are
    indented too)."""
    j = i - 1
    while j >= 0 and lines[j].strip():
        if not lines[j].startswith("    "):
            return False
        j -= 1
    return True


def skipped(line: str) -> str | None:
    return next((why for what, why in NOT_RUN.items() if what in line), None)


def runnable(page: Path) -> list[str]:
    seen: list[str] = []
    for line in commands(page):
        if skipped(line) is None and line not in seen:
            seen.append(line)
    return seen


# ----- what the text claims a command shows -------------------------------------------------------
def _listed_files(tmp: Path, line: str, output: str) -> None:
    """``ls DIR   # a b c``: the folder holds exactly the files listed."""
    folder, listed = shlex.split(line, comments=True)[1], line.split("#", 1)[1].split()
    assert sorted(p.name for p in (tmp / folder).iterdir()) == sorted(listed), line


def _recorded(tmp: Path, line: str, output: str) -> None:
    """``--record 'plant.*' k.y  # k.y and plant.y``."""
    assert sorted(Result.load(tmp / "results/two/result.npz").signals) == ["k.y", "plant.y"]


def _paced(tmp: Path, line: str, output: str) -> None:
    """The two lines the page shows under its real-time run."""
    assert re.search(r"simulated 1 s in [\d.]+ s .*results in .*results/rt", output), output
    assert re.search(r"paced at 1x real time: \d+ of 99 steps late", output), output
    assert json.loads((tmp / "results/rt/summary.json").read_text())["real_time"]["steps"] == 99


def _grid(tmp: Path, line: str, output: str) -> None:
    """``--grid k=1,2,4``: a folder per value and the metrics table."""
    folder = tmp / "results/k_sweep"
    assert sorted(p.name for p in folder.iterdir() if p.is_dir()) == ["k=1.0", "k=2.0", "k=4.0"]
    assert len((folder / "metrics.csv").read_text().splitlines()) == 4


def _html(tmp: Path, line: str, output: str) -> None:
    """One self-contained file: plotly inlined, the runs embedded."""
    text = (tmp / "k_sweep.html").read_text()
    assert "plotly" in text and "k=4.0" in text and len(text) > 1e6  # plotly.js itself is 3 MB


def _exported(path: str) -> Callable[[Path, str, str], None]:
    def check(tmp: Path, line: str, output: str) -> None:
        assert (tmp / path).is_file() and (tmp / path).stat().st_size > 1000, path

    return check


def _fmpy_valid(tmp: Path, line: str, output: str) -> None:
    assert "No problems found" in output, output


CLAIMS: dict[str, Callable[[Path, str, str], None]] = {
    "ls results/fast": _listed_files,
    "--record 'plant.*' k.y": _recorded,
    "--real-time --out results/rt": _paced,
    "--grid k=1,2,4": _grid,
    "--html k_sweep.html": _html,
    "--out fmus/build/SnakeModel.fmu": _exported("fmus/build/SnakeModel.fmu"),
    "--out fmus/build/SnakeModelHeavy.fmu": _exported("fmus/build/SnakeModelHeavy.fmu"),
    "--out build/pf.ssp --osp": _exported("build/pf.ssp"),
    "fmpy validate": _fmpy_valid,
}


# ----- running one line ---------------------------------------------------------------------------
def run_line(line: str, tmp: Path, written: list[str], capsys) -> str:
    """Run one command line; what it printed."""
    words = line.removeprefix(".venv/bin/").split(" ", 1)
    program, args = words[0], relocated(line.removeprefix(".venv/bin/"), tmp, written)
    if program == "ls":
        return ""
    if program == "fmpy":
        done = subprocess.run(
            [str(Path(sys.executable).parent / "fmpy"), *args], cwd=tmp, capture_output=True, text=True, timeout=300
        )
        known = next((why for what, why in KNOWN_ABORTS.items() if what in line), None)
        aborted = known is not None and done.returncode == -signal.SIGABRT and "corrupted" in done.stderr
        assert done.returncode == 0 or aborted, done.stderr
        return done.stdout
    if args[0] == "view" and "--html" not in args:
        return serve(args, tmp)
    capsys.readouterr()
    assert main(args) == 0, line
    output = "".join(capsys.readouterr())
    if args[0] in ("run", "sweep"):
        out = Path(args[args.index("--out") + 1])
        summaries = [out / "summary.json"] if args[0] == "run" else list(out.glob("*/summary.json"))
        assert summaries and all(json.loads(s.read_text())["status"] == "completed" for s in summaries), line
    return output


def serve(args: list[str], tmp: Path) -> str:
    """``cosim view DIR [--port P] [--no-browser]`` as its own process: it prints its address,
    answers there, and stops on Ctrl-C (SIGINT). A fixed port becomes 0 (a free one: other
    processes on this machine may hold 8050); the browser it opens is ``true``."""
    if "--port" in args:
        args[args.index("--port") + 1] = "0"
    env = {
        **os.environ,
        "BROWSER": "true",
        "PYTHONPATH": os.pathsep.join([str(ROOT), os.environ.get("PYTHONPATH", "")]),
    }
    process = subprocess.Popen(
        [sys.executable, "-m", "cosim.cli", *args],
        cwd=ROOT,
        env=env,
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )
    try:
        first = process.stdout.readline()
        match = re.fullmatch(r"cosim view: (.+) at (http://127\.0\.0\.1:\d+/) \(Ctrl-C stops\)\n", first)
        assert match and match.group(1) == args[1], first + process.stderr.read()
        with urllib.request.urlopen(match.group(2) + "api/index", timeout=30) as answer:
            assert json.load(answer)["runs"], "no runs in the view's index"
        process.send_signal(signal.SIGINT)
        out, err = process.communicate(timeout=30)
    finally:
        process.kill()
        process.wait()
    assert process.returncode == 0, err
    return first + out


# ----- the tests ----------------------------------------------------------------------------------
@pytest.mark.parametrize(
    "page",
    [
        pytest.param(
            page,
            id=page.name,
            marks=[pytest.mark.slow] if any(k in line for line in runnable(page) for k in LONG) else [],
        )
        for page in DOCS
        if runnable(page)
    ],
)
def test_the_pages_commands_run_as_written_and_show_what_it_says(page, tmp_path, monkeypatch, capsys):
    monkeypatch.chdir(ROOT)  # they name the project's files from its root
    written: list[str] = []
    for line in runnable(page):
        output = run_line(line, tmp_path, written, capsys)
        for what, check in CLAIMS.items():
            if what in line:
                check(tmp_path, line, output)


def test_every_command_runs_or_says_why_not_and_every_claim_and_reason_is_used():
    lines = [line for page in DOCS for line in commands(page)]
    assert len(lines) > 30  # the extraction finds the pages' commands
    for what in NOT_RUN:
        assert any(what in line for line in lines), f"NOT_RUN {what!r} matches no command of docs/"
    for what in CLAIMS:
        assert any(what in line and skipped(line) is None for line in lines), f"CLAIMS {what!r} checks no command"
    for page in DOCS:
        for line in runnable(page):
            if LONG[0] in line and line.split()[1] in ("run", "sweep"):
                said = "tests/test_docs_commands.py runs" in page.read_text() and "`--t-end 1`" in page.read_text()
                assert said, f"{page.name} must say that its long runs are tested with --t-end 1"
