"""The plant's native member (``cosim.core.native``): its RK4 step and outputs called by address.

The context (``plant_member_context``, a ``MemberContext``) holds the block's ``ModelWork``, its state
array x (stepped in place), the buffers of the inputs u [N] and tau [N m] and of the outputs
[x, p_e_I, q_e, nu_e], and the RK4 substeps. ``plant_step`` is ``plant_step_kernel``'s RK4
(``rk4_into``, the same operations) with the new state written back into x; ``plant_outputs`` is
``kinematics.plant_outputs_into`` of x, which ``plant_step_kernel`` and ``plant_outputs_kernel``
evaluate too: the bits of the Python path.
"""

from __future__ import annotations

from numba import njit

from cosim.core.native import MemberContext, MemberKind, struct_at
from components.usm.kinematics import plant_outputs_into
from components.usm.rk4 import rk4_into


@njit(cache=True)
def plant_member_context(plant, x, u, tau, out, substeps):
    """The ``MemberContext`` of a plant's ``ModelWork`` ``plant``, state x, input and output buffers."""
    return MemberContext((plant, x, u, tau, out, substeps))


PLANT_CONTEXT = None
"""The numba type of the plant's context (set by ``PLANT_MEMBER`` before it compiles)."""


def plant_step(address, t, h):
    """x <- the state after one RK4 step of h [s] (``rk4_into``) with u, tau held; 0."""
    plant, x, u, tau, _, substeps = struct_at(address, PLANT_CONTEXT).data
    x_next = rk4_into(x, u, tau, h, substeps, plant.model, plant.work)
    for i in range(x.shape[0]):
        x[i] = x_next[i]
    return 0


def plant_outputs(address, t, h):
    """out <- [x, p_e_I, q_e, nu_e] of the state x (``plant_outputs_into``); 0."""
    plant, x, _, _, out, _ = struct_at(address, PLANT_CONTEXT).data
    model = plant.model
    plant_outputs_into(model.lengths, model.axes, x, plant.work[2], out)
    return 0


PLANT_MEMBER = MemberKind(plant_step, plant_outputs, "PLANT_CONTEXT")
"""The plant member's compiled calls."""
