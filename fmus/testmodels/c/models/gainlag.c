/* gainlag -- first-order lag with a tunable gain x' = (K*u - x)/T, y = x (no direct feedthrough). */
#include <math.h>

#include "model.h"

static void update(Model *m) {
    V(der_x) = (V(K) * V(u) - V(x)) / V(T);
    V(y) = V(x);
}

/* Exact for an input and a gain held over the step. */
static void cs_step(Model *m, double dt) {
    double target = V(K) * V(u);
    V(x) = target + (V(x) - target) * exp(-dt / V(T));
}

const ModelInterface MODEL = {.update = update, .cs_step = cs_step};
