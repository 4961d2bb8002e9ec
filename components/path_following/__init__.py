"""The USM path-following study (thesis chapters 5-7) around the wiring of diagrams/path_following.py.

* ``initial_state``: ``heading_quaternion``, the initial base attitude of a scenario;
* ``config``: ``configure(params, folder)``, build's flat parameters grouped by block (plant,
  guidance, direction, joints, thrust, options), what the diagram's block factories take;
* ``parameters``: the ranges and choices of the diagram's build parameters, ``parameter_schema(build)``
  (what its TOML scenarios and ``--set`` values are checked against);
* ``metrics``: the summary figures of a run (cross-track errors, oscillation, efforts);
* ``report``: ``Report(build)``, thesis-style figures and the 3D animation of a run, titled with the
  scenario's name and description; ``compare``, the comparison figures of a sweep, group by group.

The figures themselves are ``components.reporting``'s; the generic study contract and the TOML
scenario machinery are ``cosim.runs.study`` and ``cosim.runs.scenarios``.
"""

from components.path_following.initial_state import heading_quaternion
from components.path_following.metrics import LAST_WINDOW, metrics
from components.path_following.parameters import JOINT_REFERENCES, THRUST_MODES, parameter_schema
from components.path_following.report import Report, compare

__all__ = [
    "JOINT_REFERENCES",
    "LAST_WINDOW",
    "Report",
    "THRUST_MODES",
    "compare",
    "heading_quaternion",
    "metrics",
    "parameter_schema",
]
