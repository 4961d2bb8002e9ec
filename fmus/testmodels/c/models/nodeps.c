/* nodeps -- the lag of lag.c plus a feedthrough output y2 = x + gain*u; the spec declares no
   dependencies at all. */
#include <math.h>

#include "model.h"

static void update(Model *m) {
    V(der_x) = (V(u) - V(x)) / V(T);
    V(y) = V(x);
    V(y2) = V(x) + V(gain) * V(u);
}

static void cs_step(Model *m, double dt) {
    V(x) = V(u) + (V(x) - V(u)) * exp(-dt / V(T));
}

const ModelInterface MODEL = {.update = update, .cs_step = cs_step};
