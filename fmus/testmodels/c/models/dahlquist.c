/* dahlquist -- x' = -k*x, exact x(t) = x(0)*exp(-k*t). */
#include <math.h>

#include "model.h"

static void update(Model *m) { V(der_x) = -V(k) * V(x); }

static void cs_step(Model *m, double dt) { V(x) *= exp(-V(k) * dt); }

const ModelInterface MODEL = {.update = update, .cs_step = cs_step};
