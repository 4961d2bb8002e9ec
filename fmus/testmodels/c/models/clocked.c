/* clocked (FMI 3.0) -- a description-level test: a Clock input "tick" and y = 2*u clocked by
   it; the C just computes y = 2*u on every evaluation and stores the clock. */
#include "model.h"

static void update(Model *m) { V(y) = 2 * V(u); }

const ModelInterface MODEL = {.update = update};
