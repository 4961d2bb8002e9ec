/* staircase -- time events at whole seconds: counter += 1, value = counter*step_height. */
#include <math.h>

#include "model.h"

static void initialize(Model *m) {
    m->next_event_defined = 1;
    m->next_event_time = floor(m->time + EVENT_EPS(m->time)) + 1.0;
}

static void update(Model *m) { V(value) = V(counter) * V(step_height); }

static void event(Model *m) {
    /* idempotent: only an event that is due moves next_event_time on */
    while (m->time >= m->next_event_time - EVENT_EPS(m->time)) {
        V(counter) += 1;
        m->next_event_time += 1.0;
    }
}

const ModelInterface MODEL = {.initialize = initialize, .update = update, .event = event};
