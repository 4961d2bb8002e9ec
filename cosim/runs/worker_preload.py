"""Imported last by the fork server of a sweep (``cosim.runs.sweep.worker_modules``,
``cosim.runs.executors.ProcessExecutor(start_method="forkserver")``), after the diagram file's modules:
what a worker would otherwise do at its run's first compiled function. numba's CPU target loads
its registries (numpy support, scipy's BLAS) then, the first time a ``cache=True`` function is
loaded from its cache -- about 0.3 s of CPU per worker -- so the server does it once, when numba is
among the modules; each worker forked from the server finds it done."""

import sys

if "numba" in sys.modules:
    from numba.core.registry import cpu_target

    cpu_target.target_context.refresh()
