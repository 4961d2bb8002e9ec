"""Imported once by a sweep's fork server (``Study.worker_preload`` of diagrams/path_following.py),
before it forks the worker of each run: every numba kernel the blocks call, loaded from its cache
(``components.warmup.warm_up``; about 0.2 s a run), so that each worker forked from the server
starts with them loaded. A sweep's runs draw no figures (the study's ``sweep_report=False``), so
nothing of matplotlib is warmed up here.

A warm-up that fails is reported on stderr and changes nothing else: each run then does the same
work itself (an exception here would end the fork server and with it every run of the sweep).
"""

from __future__ import annotations

import sys

try:
    from components.warmup import warm_up

    warm_up()
except Exception as exc:  # see the module docstring
    print(f"the sweep workers' warm-up failed ({type(exc).__name__}: {exc}); each run warms up itself", file=sys.stderr)
