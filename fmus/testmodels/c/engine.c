/* engine.c -- see engine.h. */
#include <math.h>
#include <stdarg.h>
#include <stdio.h>
#include <string.h>

#include "engine.h"
#include "model_tables.h" /* generated: VARS, N_VARS, STATE_OFF, DERIV_OFF, EI_OFF, starts */

/* Bisection of state events stops when the bracket is this short (s). */
#define EVENT_TIME_TOL 1e-10

static const char *CLASS_NAMES[] = {"Float64", "Float32", "Int8", "UInt8", "Int16", "UInt16",
                                    "Int32", "UInt32", "Int64", "UInt64", "Boolean", "String",
                                    "Binary", "Clock"};

const char *eng_guid(void) { return MODEL_GUID; }
int eng_has_cs(void) { return HAS_CS; }
int eng_has_me(void) { return HAS_ME; }

int eng_log_mask(int on, size_t n, const char *const names[]) {
    int mask = 0, k;
    size_t i;
    if (!on) return 0;
    if (n == 0) return -1;
    for (i = 0; i < n; i++)
        for (k = 0; k < N_LOG_CATEGORIES; k++)
            if (names[i] && strcmp(names[i], LOG_CATEGORIES[k]) == 0) mask |= 1 << k;
    return mask;
}

void eng_as_format(char *out, size_t size, const char *msg) {
    size_t n = 0;
    for (; *msg && n + 2 < size; msg++) {
        if (*msg == '%') out[n++] = '%';
        out[n++] = *msg;
    }
    out[n] = '\0';
}

static int log_enabled(const Model *m, Status status, const char *category) {
    int k;
    if (status != ST_OK) return 1;
    if (category)
        for (k = 0; k < N_LOG_CATEGORIES; k++)
            if (strcmp(category, LOG_CATEGORIES[k]) == 0) return ((unsigned)m->logging_on >> k) & 1u;
    return m->logging_on != 0;
}

static void vlog(const Model *m, Status status, const char *category, const char *fmt, va_list ap) {
    char msg[1024];
    if (!log_enabled(m, status, category)) return;
    vsnprintf(msg, sizeof msg, fmt, ap);
    wrapper_log(m, status, category, msg);
}

void model_log(const Model *m, Status status, const char *fmt, ...) {
    va_list ap;
    va_start(ap, fmt);
    vlog(m, status, NULL, fmt, ap);
    va_end(ap);
}

void model_log_in(const Model *m, Status status, const char *category, const char *fmt, ...) {
    va_list ap;
    va_start(ap, fmt);
    vlog(m, status, category, fmt, ap);
    va_end(ap);
}

void eng_reset(Model *m, int fmi_version, int is_cs) {
    memset(m, 0, sizeof *m);
    m->fmi_version = fmi_version;
    m->is_cs = is_cs;
    m->phase = PH_INSTANTIATED;
    set_start_values(m);
    m->dirty = 1;
}

const VarInfo *eng_find(unsigned vr) {
    int i;
    for (i = 0; i < N_VARS; i++)
        if (VARS[i].vr == vr) return &VARS[i];
    return NULL;
}

Status eng_set_input_derivatives(Model *m, const unsigned vr[], size_t nvr, const int order[],
                                 const double value[], const char *caller) {
    size_t i;
    for (i = 0; i < nvr; i++) {
        const VarInfo *vi = eng_find(vr[i]);
        if (!vi || vi->cls != C_F64 || vi->causality != CA_INPUT || vi->variability != VA_CONTINUOUS) {
            model_log(m, ST_ERROR, "%s: value reference %u is not a continuous real input", caller, vr[i]);
            return ST_ERROR;
        }
        if (order[i] < 1 || order[i] > 2) {
            model_log(m, ST_ERROR, "%s: order %d of %s is not 1 or 2", caller, order[i], vi->name);
            return ST_ERROR;
        }
        m->input_der[vr[i]][order[i] - 1] = value[i];
    }
    return ST_OK;
}

/* Model exchange (FMI 2.0/3.0): a discrete input only in initialization or event mode, as the
   reference FMUs check it. */
static int discrete_input_refused(const Model *m, const VarInfo *vi) {
    return !m->is_cs && m->fmi_version > 1 && m->phase == PH_RUNNING && !m->event_mode &&
           vi->causality == CA_INPUT && vi->variability == VA_DISCRETE;
}

static int settable(const Model *m, const VarInfo *vi) {
    if (vi->causality == CA_INPUT) return !discrete_input_refused(m, vi);
    if (vi->causality == CA_INDEPENDENT || vi->variability == VA_CONSTANT) return 0;
    if (m->phase < PH_RUNNING) return vi->has_start;
    return vi->causality == CA_PARAMETER && vi->variability == VA_TUNABLE;
}

void eng_update(Model *m) {
    if (m->dirty) {
        m->dirty = 0;
        if (MODEL.update) MODEL.update(m);
    }
}

Status eng_check(Model *m, int where) {
    return MODEL.check ? MODEL.check(m, where) : ST_OK;
}

void *eng_var(Model *m, unsigned vr, int cls, int setting, size_t *n, const char *caller) {
    const VarInfo *vi = eng_find(vr);
    if (!vi) {
        model_log(m, ST_ERROR, "%s: unknown value reference %u", caller, vr);
        return NULL;
    }
    if (vi->cls != cls) {
        model_log(m, ST_ERROR, "%s: variable %s (value reference %u) is of type %s, not %s",
                  caller, vi->name, vr, CLASS_NAMES[vi->cls], CLASS_NAMES[cls]);
        return NULL;
    }
    if (n) *n = (size_t)vi->n;
    if (setting) {
        if (!settable(m, vi)) {
            model_log(m, ST_ERROR, "%s: variable %s (value reference %u) cannot be set %s",
                      caller, vi->name, vr,
                      discrete_input_refused(m, vi)
                          ? "outside initialization and event mode (a discrete input)"
                          : m->phase < PH_RUNNING ? "(no start value)" : "after initialization");
            return NULL;
        }
        m->dirty = 1;
    } else {
        eng_update(m);
    }
    if (vi->offset < 0) return &m->time; /* FMI 3.0: the independent variable */
    switch (cls) {
    case C_F64: return &m->v.f64[vi->offset];
    case C_F32: return &m->v.f32[vi->offset];
    case C_I8: return &m->v.i8[vi->offset];
    case C_U8: return &m->v.u8[vi->offset];
    case C_I16: return &m->v.i16[vi->offset];
    case C_U16: return &m->v.u16[vi->offset];
    case C_I32: return &m->v.i32[vi->offset];
    case C_U32: return &m->v.u32[vi->offset];
    case C_I64: return &m->v.i64[vi->offset];
    case C_U64: return &m->v.u64[vi->offset];
    case C_BOOL: return &m->v.b[vi->offset];
    case C_STR: return m->v.s[vi->offset];
    case C_BIN: return &m->v.bin[vi->offset];
    case C_CLOCK: return &m->v.clk[vi->offset];
    }
    return NULL;
}

/* --- initialization --------------------------------------------------------------------- */

void eng_set_start_time(Model *m, double t) {
    m->time = t;
    m->start_time = t;
    m->dirty = 1;
}

void eng_enter_initialization(Model *m) { m->phase = PH_INITIALIZATION; }

static void process_event(Model *m) {
    eng_update(m);
    if (MODEL.event) MODEL.event(m);
    m->dirty = 1;
    eng_update(m);
}

void eng_exit_initialization(Model *m) {
    m->phase = PH_RUNNING;
    m->event_mode = !m->is_cs; /* model exchange: event mode until enterContinuousTimeMode */
    m->dirty = 1;
    eng_update(m);
    if (MODEL.initialize) MODEL.initialize(m);
    m->dirty = 1;
    eng_update(m);
    if (m->is_cs && m->next_event_defined && m->next_event_time <= m->time + EVENT_EPS(m->time))
        process_event(m);
}

/* --- model exchange ----------------------------------------------------------------------- */

static Status check_size(Model *m, size_t n, size_t expected, const char *caller) {
    if (n != expected) {
        model_log(m, ST_ERROR, "%s: called with %zu elements, the model has %zu", caller, n,
                  expected);
        return ST_ERROR;
    }
    return ST_OK;
}

void eng_set_time(Model *m, double t) {
    m->time = t;
    m->dirty = 1;
}

Status eng_get_states(Model *m, double x[], size_t nx, const char *caller) {
    size_t i;
    if (check_size(m, nx, NX, caller)) return ST_ERROR;
    for (i = 0; i < nx; i++) x[i] = m->v.f64[STATE_OFF[i]];
    return ST_OK;
}

Status eng_set_states(Model *m, const double x[], size_t nx, const char *caller) {
    size_t i;
    if (check_size(m, nx, NX, caller)) return ST_ERROR;
    for (i = 0; i < nx; i++) m->v.f64[STATE_OFF[i]] = x[i];
    m->dirty = 1;
    return ST_OK;
}

Status eng_get_derivatives(Model *m, double dx[], size_t nx, const char *caller) {
    size_t i;
    Status st;
    if (check_size(m, nx, NX, caller)) return ST_ERROR;
    st = eng_check(m, AT_DERIVATIVES);
    if (st > ST_WARNING) return st;
    eng_update(m);
    for (i = 0; i < nx; i++) dx[i] = m->v.f64[DERIV_OFF[i]];
    return st;
}

Status eng_get_event_indicators(Model *m, double z[], size_t nz, const char *caller) {
    size_t i;
    if (check_size(m, nz, NZ, caller)) return ST_ERROR;
    eng_update(m);
    for (i = 0; i < nz; i++) z[i] = m->v.f64[EI_OFF[i]];
    return ST_OK;
}

Status eng_get_nominals(Model *m, double x[], size_t nx, const char *caller) {
    size_t i;
    if (check_size(m, nx, NX, caller)) return ST_ERROR;
    for (i = 0; i < nx; i++) x[i] = STATE_NOMINAL[i];
    return ST_OK;
}

void eng_state_vrs(unsigned vrs[]) {
    int i;
    for (i = 0; i < NX; i++) vrs[i] = STATE_VR[i];
}

void eng_event_update(Model *m, EventInfo *info) {
    double x[NX_ALLOC];
    int i;
    for (i = 0; i < NX; i++) x[i] = m->v.f64[STATE_OFF[i]];
    process_event(m);
    info->states_changed = 0;
    for (i = 0; i < NX; i++)
        if (x[i] != m->v.f64[STATE_OFF[i]]) info->states_changed = 1;
    info->terminate = m->terminate;
    info->next_event_defined = m->next_event_defined && !m->terminate;
    info->next_event_time = m->next_event_time;
}

/* --- co-simulation ------------------------------------------------------------------------ */

static void read_states(const Model *m, double x[]) {
    int i;
    for (i = 0; i < NX; i++) x[i] = m->v.f64[STATE_OFF[i]];
}

static void derivatives_at(Model *m, double t, const double x[], double dx[]) {
    int i;
    m->time = t;
    for (i = 0; i < NX; i++) m->v.f64[STATE_OFF[i]] = x[i];
    m->dirty = 1;
    eng_update(m);
    for (i = 0; i < NX; i++) dx[i] = m->v.f64[DERIV_OFF[i]];
}

/* One classical Runge-Kutta step of length dt from the current time and states (or the
   model's exact step); leaves the model updated at the end of the step. */
static void continuous_step(Model *m, double dt) {
    double t0 = m->time, x0[NX_ALLOC], x[NX_ALLOC], k1[NX_ALLOC], k2[NX_ALLOC], k3[NX_ALLOC],
           k4[NX_ALLOC];
    int i;
    if (MODEL.cs_step) {
        eng_update(m);
        MODEL.cs_step(m, dt);
        m->time = t0 + dt;
        m->dirty = 1;
        eng_update(m);
        return;
    }
    if (NX == 0) {
        m->time = t0 + dt;
        m->dirty = 1;
        eng_update(m);
        return;
    }
    read_states(m, x0);
    derivatives_at(m, t0, x0, k1);
    for (i = 0; i < NX; i++) x[i] = x0[i] + dt / 2 * k1[i];
    derivatives_at(m, t0 + dt / 2, x, k2);
    for (i = 0; i < NX; i++) x[i] = x0[i] + dt / 2 * k2[i];
    derivatives_at(m, t0 + dt / 2, x, k3);
    for (i = 0; i < NX; i++) x[i] = x0[i] + dt * k3[i];
    derivatives_at(m, t0 + dt, x, k4);
    for (i = 0; i < NX; i++) x[i] = x0[i] + dt / 6 * (k1[i] + 2 * k2[i] + 2 * k3[i] + k4[i]);
    m->time = t0 + dt;
    for (i = 0; i < NX; i++) m->v.f64[STATE_OFF[i]] = x[i];
    m->dirty = 1;
    eng_update(m);
}

static void read_indicators(Model *m, double z[]) {
    int i;
    eng_update(m);
    for (i = 0; i < NZ; i++) z[i] = m->v.f64[EI_OFF[i]];
}

static int crossed(const double z0[], const double z1[]) {
    int i;
    for (i = 0; i < NZ; i++)
        if ((z0[i] > 0 && z1[i] <= 0) || (z0[i] < 0 && z1[i] >= 0)) return 1;
    return 0;
}

/* Integrate from m->time to t_target on the internal step; stop right after the first state
   event (returns 1) located by bisection to EVENT_TIME_TOL. */
static int integrate_to(Model *m, double t_target) {
    double eps = EVENT_EPS(t_target);
    while (m->time < t_target - eps) {
        double dt = t_target - m->time, z0[NZ_ALLOC], z1[NZ_ALLOC];
        Model start;
        if (!MODEL.cs_step && NX > 0 && CS_STEP > 0 && dt > CS_STEP * (1 + 1e-9)) dt = CS_STEP;
        read_indicators(m, z0);
        start = *m;
        continuous_step(m, dt);
        if (NZ == 0) continue;
        read_indicators(m, z1);
        if (crossed(z0, z1)) {
            double lo = 0, hi = dt;
            while (hi - lo > EVENT_TIME_TOL) {
                double mid = (lo + hi) / 2, zm[NZ_ALLOC];
                *m = start;
                continuous_step(m, mid);
                read_indicators(m, zm);
                if (crossed(z0, zm)) hi = mid; else lo = mid;
            }
            *m = start;
            continuous_step(m, hi);
            return 1;
        }
    }
    return 0;
}

Status eng_do_step(Model *m, double t, double h, int *terminated) {
    double t_end = t + h, eps = EVENT_EPS(t_end);
    Status st;
    int guard = 0;
    *terminated = 0;
    if (m->phase != PH_RUNNING) {
        model_log(m, ST_ERROR, "doStep: the FMU is not initialized");
        return ST_ERROR;
    }
    if (m->terminate) {
        *terminated = 1;
        return ST_DISCARD;
    }
    if (fabs(t - m->time) > EVENT_EPS(t) * 1e3) {
        model_log(m, ST_ERROR, "doStep: currentCommunicationPoint %.17g is not the FMU's time %.17g",
                  t, m->time);
        return ST_ERROR;
    }
    if (h < 0) {
        model_log(m, ST_ERROR, "doStep: negative communication step size %g", h);
        return ST_ERROR;
    }
    st = eng_check(m, AT_DO_STEP);
    if (st > ST_WARNING) return st;
    m->time = t;
    while (m->time < t_end - eps) {
        double t_seg = t_end;
        int time_event = 0;
        if (m->next_event_defined && m->next_event_time <= t_end + eps) {
            t_seg = m->next_event_time > m->time ? m->next_event_time : m->time;
            time_event = 1;
        }
        if (integrate_to(m, t_seg)) {
            process_event(m);
        } else {
            m->time = t_seg;
            m->dirty = 1;
            if (time_event) {
                double before = m->next_event_time;
                process_event(m);
                if (m->next_event_defined && m->next_event_time <= before) {
                    model_log(m, ST_WARNING, "doStep: the time event at %g did not move on",
                              before);
                    m->next_event_defined = 0;
                }
            }
        }
        if (m->terminate) {
            *terminated = 1;
            break;
        }
        if (++guard > 100000000) {
            model_log(m, ST_ERROR, "doStep: too many events in one step");
            return ST_ERROR;
        }
    }
    if (!*terminated) {
        /* an event due exactly at t_end (within eps) belongs to this step */
        if (m->next_event_defined && m->next_event_time <= t_end + eps &&
            m->next_event_time > m->time) {
            m->time = m->next_event_time;
            process_event(m);
        }
        m->time = t_end;
        m->dirty = 1;
        eng_update(m);
        *terminated = m->terminate;
    }
    if (MODEL.cs_step_done) MODEL.cs_step_done(m);
    return st;
}

/* --- FMU state ---------------------------------------------------------------------------- */

size_t eng_serialized_size(void) { return 8 + sizeof(Model); }

void eng_serialize(const Model *state, unsigned char *buffer) {
    memcpy(buffer, ENG_STATE_MAGIC, 8);
    memcpy(buffer + 8, state, sizeof(Model));
}

int eng_deserialize(Model *state, const unsigned char *buffer, size_t size) {
    if (size != eng_serialized_size() || memcmp(buffer, ENG_STATE_MAGIC, 8) != 0) return 0;
    memcpy(state, buffer + 8, sizeof(Model));
    return 1;
}
