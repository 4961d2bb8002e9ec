/* scaled -- dahlquist with x(0) = 1e6 and the nominal value 1e6 (the spec): x' = -k*x. */
#include <math.h>

#include "model.h"

static void update(Model *m) { V(der_x) = -V(k) * V(x); }

static void cs_step(Model *m, double dt) { V(x) *= exp(-V(k) * dt); }

const ModelInterface MODEL = {.update = update, .cs_step = cs_step};
