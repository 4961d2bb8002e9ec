"""Output files written atomically: a file appears under its final name complete or not at all.

``atomic_path(path)`` yields a temporary path in the same folder (so the rename never crosses a
file system) with the same suffix; when the block ends without an error the file's data are flushed
to disk (fsync) and it is renamed onto ``path`` with ``os.replace``, which replaces an existing file
in one step. On any error (a full disk, a signal, a bug in the writer) the temporary file is removed
and ``path`` keeps what it held before. A process killed while writing (SIGKILL) leaves a temporary
file whose name contains ``TEMP_MARK``; ``remove_temporaries`` clears those at the next run.

Writing errors (``OSError``) become ``cosim.CosimError`` naming the file and the reason.
"""

from __future__ import annotations

import contextlib
import json
import os
import shutil
import tempfile
from pathlib import Path
from typing import Any, Iterator

from cosim.errors import CosimError

TEMP_MARK = ".cosim-tmp"
"""Part of the name of every temporary file and folder (``.NAME.XXXX.cosim-tmp.SUFFIX``)."""


def _umask() -> int:
    mask = os.umask(0)
    os.umask(mask)
    return mask


_MODE = 0o666 & ~_umask()  # what open() would give a new file (mkstemp gives 0600)


@contextlib.contextmanager
def atomic_path(path: str | Path) -> Iterator[Path]:
    """A temporary path to write ``path``'s new content to; renamed onto ``path`` on success."""
    path = Path(path)
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
        fd, name = tempfile.mkstemp(prefix=f".{path.name}.", suffix=f"{TEMP_MARK}{path.suffix}", dir=path.parent)
        os.close(fd)
    except OSError as exc:
        raise CosimError(f"cannot write '{path}': {exc.strerror or exc}") from exc
    tmp = Path(name)
    try:
        yield tmp
        fd = os.open(tmp, os.O_RDONLY)
        try:
            os.fsync(fd)
        finally:
            os.close(fd)
        os.chmod(tmp, _MODE)
        os.replace(tmp, path)
    except OSError as exc:
        _remove(tmp)
        raise CosimError(f"cannot write '{path}': {exc.strerror or exc}") from exc
    except BaseException:
        _remove(tmp)
        raise


def write_bytes(path: str | Path, data: bytes) -> Path:
    """Write ``data`` to ``path`` atomically."""
    with atomic_path(path) as tmp:
        with open(tmp, "wb") as f:
            f.write(data)
    return Path(path)


def write_text(path: str | Path, text: str) -> Path:
    """Write ``text`` (UTF-8) to ``path`` atomically."""
    return write_bytes(path, text.encode("utf-8"))


def write_json(path: str | Path, value: Any) -> Path:
    """Write ``value`` as indented JSON to ``path`` atomically; arrays become lists, other objects text."""
    return write_text(path, json.dumps(value, indent=2, default=json_default) + "\n")


def json_default(value: Any) -> Any:
    if hasattr(value, "tolist"):
        return value.tolist()
    return str(value)


def temporary_folder(parent: Path, label: str) -> Path:
    """A new empty folder in ``parent`` for staging files before they are moved into ``parent``."""
    return Path(tempfile.mkdtemp(prefix=f".{label}.", suffix=TEMP_MARK, dir=parent))


def remove_temporaries(folder: Path) -> None:
    """Remove the temporary files and folders that killed writers left in ``folder``."""
    for path in folder.glob(f".*{TEMP_MARK}*"):
        if path.is_dir() and not path.is_symlink():
            shutil.rmtree(path, ignore_errors=True)
        else:
            _remove(path)


def _remove(path: Path) -> None:
    with contextlib.suppress(FileNotFoundError):
        os.unlink(path)
