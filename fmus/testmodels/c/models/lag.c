/* lag -- first-order lag x' = (u - x)/T, y = x (no direct feedthrough). */
#include <math.h>

#include "model.h"

static void update(Model *m) {
    V(der_x) = (V(u) - V(x)) / V(T);
    V(y) = V(x);
}

/* Exact for an input held over the step. */
static void cs_step(Model *m, double dt) {
    V(x) = V(u) + (V(x) - V(u)) * exp(-dt / V(T));
}

const ModelInterface MODEL = {.update = update, .cs_step = cs_step};
