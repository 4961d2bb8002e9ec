/* faulty -- misbehaves on purpose from time fail_at on, by the parameter mode:
   0 nothing, 1 Discard, 2 Error, 3 Fatal, 4 segfault (write through a NULL pointer),
   5 exit(3), 6 hang (sleep forever) -- in doStep (when its start time is >= fail_at) and, for
   model exchange, in getDerivatives (time set >= fail_at); 7 Error from fmiXGetReal /
   fmi3GetFloat64. Modes 1-3 and 7 log "faulty: failing on purpose at t=...".
   y = time, der(x) = u. */
#define _POSIX_C_SOURCE 200809L
#include <stdlib.h>
#include <time.h>

#include "model.h"

static void update(Model *m) {
    V(der_x) = V(u);
    V(y) = m->time;
}

static Status check(Model *m, int where) {
    int mode = V(mode);
    if (m->phase != PH_RUNNING || m->time < V(fail_at) - EVENT_EPS(m->time)) return ST_OK;
    if ((where == AT_GET_REAL) != (mode == 7)) return ST_OK;
    if (where == AT_DERIVATIVES && m->is_cs) return ST_OK;
    switch (mode) {
    case 1: case 2: case 3: case 7: {
        Status st = mode == 1 ? ST_DISCARD : mode == 3 ? ST_FATAL : ST_ERROR;
        model_log(m, st, "faulty: failing on purpose at t=%.17g (mode %d)", m->time, mode);
        return st;
    }
    case 4: {
        volatile int *volatile p = NULL; /* volatile: the store must happen */
        *p = 42;
        return ST_FATAL;
    }
    case 5:
        exit(3);
    case 6:
        for (;;) {
            struct timespec ts = {1000, 0};
            nanosleep(&ts, NULL);
        }
    }
    return ST_OK;
}

static void cs_step(Model *m, double dt) { V(x) += V(u) * dt; }

const ModelInterface MODEL = {.update = update, .cs_step = cs_step, .check = check};
