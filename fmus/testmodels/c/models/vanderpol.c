/* vanderpol -- der(x0) = x1, der(x1) = mu*(1 - x0^2)*x1 - x0 (the reference VanDerPol). */
#include "model.h"

static void update(Model *m) {
    V(der_x0) = V(x1);
    V(der_x1) = V(mu) * ((1 - V(x0) * V(x0)) * V(x1)) - V(x0);
}

const ModelInterface MODEL = {.update = update};
