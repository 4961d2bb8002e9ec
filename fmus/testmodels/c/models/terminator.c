/* terminator -- count += 1 at every whole second; at t = stop_at the model requests the end
   of the simulation (the wrappers turn m->terminate into fmiDiscard / fmi2Discard with
   fmi2Terminated / fmi3 terminateSimulation, and ME terminateSimulation). */
#include <math.h>

#include "model.h"

static double next_tick(const Model *m) { return floor(m->time + EVENT_EPS(m->time)) + 1.0; }

static void schedule(Model *m) {
    double tick = next_tick(m);
    m->next_event_defined = !m->terminate;
    m->next_event_time = tick < V(stop_at) ? tick : V(stop_at);
}

static void initialize(Model *m) {
    schedule(m);
    if (m->time >= V(stop_at) - EVENT_EPS(m->time)) m->terminate = 1;
}

static void update(Model *m) { V(t_out) = m->time; }

static void event(Model *m) {
    double eps = EVENT_EPS(m->time);
    if (!m->next_event_defined || m->time < m->next_event_time - eps) return;
    if (fabs(m->time - floor(m->time + eps)) <= eps && m->time > m->start_time + eps)
        V(count) += 1;
    if (m->time >= V(stop_at) - eps && !m->terminate) {
        m->terminate = 1;
        model_log(m, ST_OK, "terminator: requesting termination at t=%.17g", m->time);
    }
    schedule(m);
}

const ModelInterface MODEL = {.initialize = initialize, .update = update, .event = event};
