"""Running the shell commands of the README and docs/*.md as written (tests/test_readme.py,
tests/test_docs_commands.py): what they write goes into a test's temporary folder."""

from __future__ import annotations

import shlex
from pathlib import Path

LONG = ("diagrams/path_following.py", "components.snake_model")
"""What makes a command long: the path-following diagram (200 s of a 1 kHz plant by default; its runs
get ``--t-end 1``) and exporting the snake model (about 10 s each)."""


def relocated(line: str, tmp: Path, written: list[str]) -> list[str]:
    """The arguments of ``line`` with every ``--out`` and ``--html`` (and every path under what an earlier line wrote,
    ``written``: updated) in ``tmp``; a run or sweep without ``--out`` gets one there; a run of
    the path-following diagram gets ``--t-end 1``."""
    words = shlex.split(line, comments=True)[1:]
    args: list[str] = []
    for i, word in enumerate(words):
        if i and words[i - 1] in ("--out", "--html"):
            parent = str(Path(word).parent)
            written.append(word if parent == "." else parent)
            word = str(tmp / word)
        elif any(word == w or word.startswith(w + "/") for w in written):
            word = str(tmp / word)
        args.append(word)
    if args[0] in ("run", "sweep") and "--out" not in args:
        args += ["--out", str(tmp / f"out-{len(written)}")]
        written.append(f"out-{len(written)}")
    if args[0] in ("run", "sweep") and LONG[0] in args:
        if "--t-end" in args:
            del args[args.index("--t-end") : args.index("--t-end") + 2]
        args += ["--t-end", "1"]
    return args
