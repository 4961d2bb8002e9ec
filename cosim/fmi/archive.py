"""The FMU archive: extracted into a private temporary folder, safely and within a size limit."""

from __future__ import annotations

import re
import shutil
import tempfile
import zipfile
from pathlib import Path, PurePosixPath

from cosim.fmi.errors import FmuError, FmuFileError

MAX_EXTRACTED_BYTES = 1 << 30
"""Largest total size [bytes] of an archive's files once extracted (1 GiB): a larger FMU is refused
before anything is written (a small zip file can expand to fill the disk)."""


def _unsafe_entry(name: str) -> bool:
    path = PurePosixPath(name.replace("\\", "/"))
    return path.is_absolute() or ".." in path.parts or re.match(r"^[A-Za-z]:", name) is not None


def extract_fmu(path: Path, instance: str, max_bytes: int = MAX_EXTRACTED_BYTES) -> Path:
    """Extract the FMU at ``path`` into a new private temporary folder and return the folder.

    Nothing is extracted when any entry has an absolute path or ``..``, or when the entries add up
    to more than ``max_bytes``; on any error the folder is removed before the error is raised.
    """
    if not path.is_file():
        raise FmuFileError("no such file", fmu=path, instance=instance)
    if not zipfile.is_zipfile(path):
        raise FmuFileError("the file is not a zip archive (an FMU is a zip file)", fmu=path, instance=instance)
    folder = Path(tempfile.mkdtemp(prefix="cosim_fmu_"))
    try:
        with zipfile.ZipFile(path) as archive:
            names = archive.namelist()
            unsafe = [n for n in names if _unsafe_entry(n)]
            if unsafe:
                raise FmuFileError(f"archive entries with absolute paths or '..' are refused: {unsafe[:5]}",
                                   fmu=path, instance=instance)
            if "modelDescription.xml" not in names:
                raise FmuFileError("the archive has no modelDescription.xml at its top level",
                                   fmu=path, instance=instance)
            size = sum(info.file_size for info in archive.infolist())
            if size > max_bytes:
                raise FmuFileError(f"the archive expands to {size} bytes, more than the limit of {max_bytes}",
                                   fmu=path, instance=instance)
            archive.extractall(folder)
    except FmuError:
        shutil.rmtree(folder, ignore_errors=True)
        raise
    except (zipfile.BadZipFile, OSError) as exc:
        shutil.rmtree(folder, ignore_errors=True)
        raise FmuFileError(f"cannot extract the archive: {exc}", fmu=path, instance=instance) from exc
    return folder
