/* body -- planar rigid body: der(p) = v, der(v) = (F + F_ext)/m, der(theta) = omega,
   der(omega) = tau/J; the outputs are the states (no direct feedthrough). */
#include "model.h"

static void update(Model *m) {
    V(der_p_x) = V(v_x);
    V(der_p_y) = V(v_y);
    V(der_v_x) = (V(F_x) + V(F_ext_x)) / V(m);
    V(der_v_y) = (V(F_y) + V(F_ext_y)) / V(m);
    V(der_theta) = V(omega);
    V(der_omega) = V(tau) / V(J);
}

const ModelInterface MODEL = {.update = update};
