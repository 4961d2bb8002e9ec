"""System files: SSP (``.ssp``, ``.ssd``, ``.ssv``) and OSP (``OspSystemStructure.xml``) in and out."""

from cosim.ssp.read import SystemFileError, is_system_file, read_system
from cosim.ssp.write import SspExportError, export_ssp

__all__ = ["SystemFileError", "is_system_file", "read_system", "SspExportError", "export_ssp"]
