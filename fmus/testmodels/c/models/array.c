/* array (FMI 3.0) -- y[i,j] = K[i,j]*u[j] (row-major, K is 2x3), n = [7, 8] + n_offset. */
#include "model.h"

static void update(Model *m) {
    int i, j;
    for (i = 0; i < 2; i++)
        for (j = 0; j < 3; j++) V(y)[3 * i + j] = V(K)[3 * i + j] * V(u)[j];
    for (i = 0; i < N(n); i++) V(n)[i] = 7 + i + V(n_offset);
}

const ModelInterface MODEL = {.update = update};
