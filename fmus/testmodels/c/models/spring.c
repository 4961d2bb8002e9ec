/* spring -- planar spring and torsion spring to a fixed point: der(d) = v, der(phi) = omega,
   F = -k d, tau = -kt phi (from the states only: no direct feedthrough). */
#include "model.h"

static void update(Model *m) {
    V(der_d_x) = V(v_x);
    V(der_d_y) = V(v_y);
    V(der_phi) = V(omega);
    V(F_x) = -V(k) * V(d_x);
    V(F_y) = -V(k) * V(d_y);
    V(tau) = -V(kt) * V(phi);
}

const ModelInterface MODEL = {.update = update};
