"""System files <-> ``Diagram``, and nothing else: SSP (``.ssp``, ``.ssd``, ``.ssv``) and OSP
(``OspSystemStructure.xml``) in and out.

* ``read``  -- a system file read into a ``Diagram`` of ``FmuBlock``s and its run defaults;
* ``write`` -- a ``Diagram`` written as an SSP archive of FMUs (and an OSP folder), each block
  exported by ``cosim.fmi.export``.

Not here: anything that needs a diagram file or a ``Study``: a system file taken as a diagram file
(``cosim.runs.diagram_file.system_file_module``, so ``cosim run System.ssp`` works) and the export
of a diagram file (``cosim.runs.export.export_ssp``, ``cosim export-ssp``) are ``cosim.runs``'s.
It imports ``cosim.fmi`` and the layers below it, never ``cosim.runs`` (tests/test_layers.py).
"""

from cosim.ssp.read import SystemFileError, is_system_file, read_system
from cosim.ssp.write import SspExportError, write_system

__all__ = ["SystemFileError", "is_system_file", "read_system", "SspExportError", "write_system"]
