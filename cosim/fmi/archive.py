"""Zip archives (FMUs, and SSP system archives, ``cosim.ssp.read``): extracted into a private
temporary folder, safely and within a size limit (``extract_archive``).

Extraction folders live in the temporary folder (``tempfile.gettempdir()``, i.e. ``$TMPDIR``) as
``cosim_fmu_<pid>_<random>`` (FMUs) and ``cosim_ssp_<pid>_<random>`` (system archives), ``<pid>``
being the process that extracted them, and are removed:

* by their owner: ``FmuBlock.terminate`` or, when it is never called, its ``weakref.finalize``
  (also at interpreter exit, ``atexit``); a system archive's when its diagram is freed;
* when a sweep's worker process has run its scenario (``cosim.runs.executors``): every folder it
  still holds;
* on SIGTERM and SIGHUP while their default action (end the process) is in place: the handler
  installed at the first extraction removes every folder this process still holds, then ends the
  process by the same signal as before (a program that installs its own handler keeps it, and
  then ends its runs through the normal paths above);
* after SIGKILL (or any death that runs no code): by the next extraction in any process of the
  same user, which removes the ``cosim_fmu_<pid>_*`` and ``cosim_ssp_<pid>_*`` folders of
  processes that no longer exist (``remove_stale_folders``). Folders of live processes, of other
  users, and any other name are never touched.
"""

from __future__ import annotations

import os
import re
import shutil
import signal
import tempfile
import threading
import zipfile
from pathlib import Path, PurePosixPath
from typing import Callable

from cosim.fmi.errors import FmuError, FmuFileError

MAX_EXTRACTED_BYTES = 1 << 30
"""Largest total size [bytes] of an archive's files once extracted (1 GiB): a larger FMU or system
archive is refused before anything is written (a small zip file can expand to fill the disk)."""

PREFIX = "cosim_fmu_"
"""FMU extraction folders are ``<tempdir>/cosim_fmu_<pid>_<random>``."""
SSP_PREFIX = "cosim_ssp_"
"""System archive extraction folders are ``<tempdir>/cosim_ssp_<pid>_<random>``."""

_FOLDER = re.compile(rf"^(?:{PREFIX}|{SSP_PREFIX})(\d+)_")
_live: set[str] = set()
"""Folders this process extracted (or, for an isolated FMU, its host process did) that may still exist."""
_handled_signals: dict[int, object] = {}


def _unsafe_entry(name: str) -> bool:
    path = PurePosixPath(name.replace("\\", "/"))
    return path.is_absolute() or ".." in path.parts or re.match(r"^[A-Za-z]:", name) is not None


def extract_fmu(path: Path, instance: str, max_bytes: int | None = None) -> Path:
    """Extract the FMU at ``path`` into a new private temporary folder and return the folder
    (``extract_archive``; errors are ``FmuFileError`` naming the FMU and ``instance``)."""

    def error(message: str) -> FmuError:
        return FmuFileError(message, fmu=path, instance=instance)

    if not path.is_file():
        raise error("no such file")
    return extract_archive(path, PREFIX, "modelDescription.xml", "an FMU", error, max_bytes)


def extract_archive(
    path: Path, prefix: str, top: str, what: str, error: Callable[[str], Exception], max_bytes: int | None = None
) -> Path:
    """Extract the zip archive ``path`` (``what`` it is: "an FMU") into a new private temporary
    folder ``<tempdir>/<prefix><pid>_<random>`` and return the folder.

    Nothing is extracted when the file is not a zip archive, lacks the file ``top`` at its top
    level, has an entry with an absolute path or ``..``, or when its entries add up to more than
    ``max_bytes`` [bytes] (default ``MAX_EXTRACTED_BYTES``); each is ``error(message)``, raised
    after the folder is removed. Stale folders of dead processes are removed first
    (``remove_stale_folders``).
    """
    if not zipfile.is_zipfile(path):
        raise error(f"the file is not a zip archive ({what} is a zip file)")
    remove_stale_folders()
    _install_signal_cleanup()
    signals = set(_handled_signals)
    blocked = (
        signal.pthread_sigmask(signal.SIG_BLOCK, signals) if signals and hasattr(signal, "pthread_sigmask") else None
    )
    try:  # no SIGTERM between creating the folder and registering it for removal
        folder = Path(tempfile.mkdtemp(prefix=f"{prefix}{os.getpid()}_"))
        register_folder(folder)
    finally:
        if blocked is not None:
            signal.pthread_sigmask(signal.SIG_SETMASK, blocked)
    try:
        with zipfile.ZipFile(path) as archive:
            names = archive.namelist()
            unsafe = [n for n in names if _unsafe_entry(n)]
            if unsafe:
                raise error(f"archive entries with absolute paths or '..' are refused: {unsafe[:5]}")
            if top not in names:
                raise error(f"the archive has no {top} at its top level")
            check_expanded_size(archive, error, max_bytes)
            archive.extractall(folder)
    except (zipfile.BadZipFile, OSError) as exc:
        remove_folder(folder)
        raise error(f"cannot extract the archive: {exc}") from exc
    except BaseException:
        remove_folder(folder)
        raise
    return folder


def check_expanded_size(
    archive: zipfile.ZipFile, error: Callable[[str], Exception], max_bytes: int | None = None
) -> None:
    """Raise ``error(message)`` when the entries of ``archive`` add up to more than ``max_bytes``
    [bytes] (default ``MAX_EXTRACTED_BYTES``) once extracted."""
    max_bytes = MAX_EXTRACTED_BYTES if max_bytes is None else max_bytes
    size = sum(info.file_size for info in archive.infolist())
    if size > max_bytes:
        raise error(f"the archive expands to {size} bytes, more than the limit of {max_bytes}")


# ----- removal on every exit the process survives -----------------------------------------------
def register_folder(folder: str | Path) -> None:
    """Remember ``folder`` for removal on SIGTERM / SIGHUP (see the module docstring); folders
    removed meanwhile by other means are forgotten here."""
    for known in [f for f in _live if not os.path.isdir(f)]:
        _live.discard(known)
    _live.add(str(folder))
    _install_signal_cleanup()


def remove_folder(folder: str | Path) -> None:
    """Remove an extraction folder (no error when it is gone already) and forget it."""
    shutil.rmtree(folder, ignore_errors=True)
    _live.discard(str(folder))


def remove_all_folders() -> None:
    """Remove every extraction folder this process still holds."""
    for folder in list(_live):
        remove_folder(folder)


def _install_signal_cleanup() -> None:
    """On SIGTERM and SIGHUP, where the default action is in place: remove the folders, then end
    by the signal as before. Only the main thread can install handlers; others try again later."""
    if threading.current_thread() is not threading.main_thread():
        return
    for signum in (signal.SIGTERM, getattr(signal, "SIGHUP", None)):
        if signum is None or signum in _handled_signals:
            continue
        try:
            if signal.getsignal(signum) == signal.SIG_DFL:
                signal.signal(signum, _end_by_signal)
            _handled_signals[signum] = True  # a handler of the program's own is left as it is
        except (ValueError, OSError):  # not the main interpreter, or the signal cannot be caught
            _handled_signals[signum] = False


def _end_by_signal(signum: int, frame: object) -> None:
    remove_all_folders()
    signal.signal(signum, signal.SIG_DFL)
    os.kill(os.getpid(), signum)


# ----- stale folders of killed processes --------------------------------------------------------
def _alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:  # exists, belongs to someone else
        return True
    except OSError:
        return True
    return True


def remove_stale_folders(tempdir: str | Path | None = None) -> list[Path]:
    """Remove the ``cosim_fmu_<pid>_*`` and ``cosim_ssp_<pid>_*`` folders in ``tempdir`` (default:
    the temporary folder) whose process ``<pid>`` no longer exists and that belong to this user;
    returns them.

    A folder of a live process is never removed (a pid reused by another process keeps its dead
    predecessor's folder until that process ends too)."""
    root = Path(tempdir if tempdir is not None else tempfile.gettempdir())
    removed = []
    try:
        entries = list(os.scandir(root))
    except OSError:
        return removed
    uid = os.getuid() if hasattr(os, "getuid") else None
    for entry in entries:
        match = _FOLDER.match(entry.name)
        if match is None:
            continue
        pid = int(match.group(1))
        try:
            if not entry.is_dir(follow_symlinks=False):
                continue
            if uid is not None and entry.stat(follow_symlinks=False).st_uid != uid:
                continue
        except OSError:
            continue
        if pid == os.getpid() or _alive(pid):
            continue
        shutil.rmtree(entry.path, ignore_errors=True)
        removed.append(Path(entry.path))
    return removed


def remove_folders_of(pid: int, tempdir: str | Path | None = None) -> None:
    """Remove the extraction folders of process ``pid`` (one that has ended: an isolated FMU's
    host process) in ``tempdir`` (default: the temporary folder)."""
    root = Path(tempdir if tempdir is not None else tempfile.gettempdir())
    for folder in root.glob(f"{PREFIX}{int(pid)}_*"):
        remove_folder(folder)
