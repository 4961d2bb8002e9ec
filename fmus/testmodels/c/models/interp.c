/* interp -- y = x, x' = u, with the input along the polynomial of its derivatives over a step
   (canInterpolateInputs, fmi2SetRealInputDerivatives): u(t + s) = u + s*du + s^2/2*d2u. */
#include "model.h"

static void update(Model *m) {
    V(der_x) = V(u);
    V(y) = V(x);
}

/* Exact for the quadratic input over a whole doStep (the model has no events, so the engine
   never splits a step); the input itself is left as the importer set it. */
static void cs_step(Model *m, double dt) {
    V(x) += V(u) * dt + DER(u, 1) * dt * dt / 2.0 + DER(u, 2) * dt * dt * dt / 6.0;
}

const ModelInterface MODEL = {.update = update, .cs_step = cs_step};
