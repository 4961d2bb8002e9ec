/* stepout -- der(x) = u; co-simulation computes y only inside doStep (as 20-sim exports do):
   y := x + u at the end of each doStep and getReal returns that stored value, also after
   inputs were set; before the first doStep y is its start value. Model exchange: y = x + u. */
#include "model.h"

static void update(Model *m) {
    V(der_x) = V(u);
    if (!m->is_cs) V(y) = V(x) + V(u);
}

static void cs_step(Model *m, double dt) { V(x) += V(u) * dt; }

static void cs_step_done(Model *m) { V(y) = V(x) + V(u); }

const ModelInterface MODEL = {.update = update, .cs_step = cs_step,
                              .cs_step_done = cs_step_done};
