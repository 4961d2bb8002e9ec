/* ball -- bouncing ball: der(h) = v, der(v) = -g; event indicator z = h; at an impact
   (h <= 0 with v < 0) v := -e*v, and when the speed after the impact is below v_min the ball
   rests: h = v = 0 with zero derivatives and z = 1 (no more events, no Zeno behaviour). */
#include "model.h"

static void update(Model *m) {
    if (V(resting)) {
        V(der_h) = 0;
        V(der_v) = 0;
        V(z) = 1;
    } else {
        V(der_h) = V(v);
        V(der_v) = -V(g);
        V(z) = V(h);
    }
}

static void event(Model *m) {
    if (V(resting) || V(h) > 1e-9 || V(v) >= 0) return;
    V(v) = -V(e) * V(v);
    if (V(v) < V(v_min)) {
        V(resting) = 1;
        V(h) = 0;
        V(v) = 0;
        model_log(m, ST_OK, "ball: resting at t=%.17g", m->time);
    } else {
        model_log(m, ST_OK, "ball: bounce at t=%.17g, v=%g", m->time, V(v));
    }
}

const ModelInterface MODEL = {.update = update, .event = event};
