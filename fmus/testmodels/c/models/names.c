/* names -- vector names as other exporters write them (see the spec): a 0-based parameter
   k[0], k[1] and input u[0], u[1]; 1-based outputs y[1], y[2]; outputs with a gap z[1], z[3];
   a dotted name body.v. y[i] = k[i-1]*u[i-1], z[1] = u[0] + u[1], z[3] = time,
   body.v = x, der(x) = u[0]. */
#include "model.h"

static void update(Model *m) {
    V(y_1) = V(k_0) * V(u_0);
    V(y_2) = V(k_1) * V(u_1);
    V(z_1) = V(u_0) + V(u_1);
    V(z_3) = m->time;
    V(der_x) = V(u_0);
    V(body_v) = V(x);
}

static void cs_step(Model *m, double dt) { V(x) += V(u_0) * dt; }

const ModelInterface MODEL = {.update = update, .cs_step = cs_step};
