/* chatty -- logs in several categories and statuses (see the spec): at the start of every
   doStep "chatty: doStep from t=..." (OK, logStep), at its end "chatty: step done at t=..."
   (OK, logEvents), both only with debug logging on for their category; when |u| > limit
   "chatty: |u| = ... is above the limit ..." (Warning, logStatusWarning), and doStep returns
   Warning. y = u. */
#include "model.h"

static void update(Model *m) { V(y) = V(u); }

static Status check(Model *m, int where) {
    double u = V(u) < 0 ? -V(u) : V(u);
    if (where != AT_DO_STEP) return ST_OK;
    model_log_in(m, ST_OK, "logStep", "chatty: doStep from t=%.17g", m->time);
    if (u > V(limit)) {
        model_log_in(m, ST_WARNING, "logStatusWarning", "chatty: |u| = %g is above the limit %g", u, V(limit));
        return ST_WARNING;
    }
    return ST_OK;
}

static void cs_step_done(Model *m) { model_log_in(m, ST_OK, "logEvents", "chatty: step done at t=%.17g", m->time); }

const ModelInterface MODEL = {.update = update, .check = check, .cs_step_done = cs_step_done};
