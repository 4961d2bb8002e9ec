/* model.h -- the interface between one test model (models/NAME.c) and the FMI wrappers.
 *
 * A model is a C file that defines `const ModelInterface MODEL` (all functions optional) and
 * works on the variables of its spec through the macros of the generated header
 * model_vars.h: V(name) is the storage of variable `name` (C name: "der(h)" -> der_h,
 * "u.real" -> u_real; an lvalue for scalars, a pointer to element 0 for arrays), N(name) its
 * number of elements, VR(name) its value reference, BINLEN(name) the length of a Binary.
 * The macros refer to the model as `m`, so every model function names its argument `m`.
 *
 * The engine (engine.c) owns everything else: start values, value access by reference, the
 * continuous states (the variables with a derivative) and event indicators (variables marked
 * as such), time and state events, and the co-simulation integrator.
 */
#ifndef TESTMODELS_MODEL_H
#define TESTMODELS_MODEL_H

#include <stddef.h>
#include <stdint.h>

#include "model_vars.h" /* generated from the Python spec: Values, V_*, VR_*, NX, NZ, ... */

#define V(name) V_##name
#define N(name) N_##name
#define VR(name) VR_##name
#define BINLEN(name) BINLEN_##name
/* DER(name, order): the order-th (1 or 2) time derivative of real input `name` at the start of the
   co-simulation step, as the importer set it (an FMU that declares canInterpolateInputs). */
#define DER(name, order) (m->input_der[VR_##name][(order) - 1])

/* Same numbering as fmi1Status, fmi2Status and fmi3Status. */
typedef enum { ST_OK, ST_WARNING, ST_DISCARD, ST_ERROR, ST_FATAL } Status;

/* Phases of an instance (a simplification of the FMI state machines). */
enum { PH_INSTANTIATED, PH_INITIALIZATION, PH_RUNNING, PH_TERMINATED };

/* Everything an FMU state holds: get/set/serialize FMU state copy this struct. */
typedef struct Model {
    Values v;                  /* all variables (see model_vars.h) */
    double time;
    double start_time;
    int fmi_version;           /* 1, 2 or 3 */
    int is_cs;                 /* co-simulation (1) or model exchange (0) instance */
    int phase;
    int event_mode;            /* model exchange (FMI 2/3): in event mode (or initialization) */
    int dirty;                 /* time, states, inputs or parameters changed since update */
    int next_event_defined;    /* a time event is pending at next_event_time */
    double next_event_time;
    int terminate;             /* the model requests the end of the simulation */
    int logging_on;            /* debug logging: a bit per log category (-1: all), 0: off */
    double input_der[N_VR_ALLOC][2]; /* CS: d/dt and d2/dt2 of a real input at the step's start,
                                        by value reference (SetRealInputDerivatives; 0 if unset) */
} Model;

/* Where model->check is called. */
enum { AT_DO_STEP, AT_DERIVATIVES, AT_GET_REAL };

typedef struct {
    /* End of initialization: e.g. the first time event. */
    void (*initialize)(Model *m);
    /* Outputs, derivatives and event indicators from time, states, inputs, parameters. */
    void (*update)(Model *m);
    /* Discrete update at an event (time event due or state event); must be idempotent: the
       engine and the importer may call it more than once at the same instant. */
    void (*event)(Model *m);
    /* Co-simulation: advance the states exactly by dt with the inputs held (no events inside);
       NULL: the engine integrates with RK4 on the internal step CS_STEP. */
    void (*cs_step)(Model *m, double dt);
    /* Co-simulation: called at the end of every successful doStep. */
    void (*cs_step_done)(Model *m);
    /* Status of an FMI call at `where` (the faulty model); NULL: always ST_OK. */
    Status (*check)(Model *m, int where);
} ModelInterface;

extern const ModelInterface MODEL;

/* Log through the importer's logger (engine.c; each FMI wrapper's wrapper_log calls it).
   Messages with status ST_OK are passed on only when debug logging is on for their category
   (model_log: the wrapper's default category, passed on when debug logging is on at all);
   warnings and errors always, as the Reference FMUs do. */
void model_log(const Model *m, Status status, const char *fmt, ...)
#ifdef __GNUC__
    __attribute__((format(printf, 3, 4)))
#endif
    ;
void model_log_in(const Model *m, Status status, const char *category, const char *fmt, ...)
#ifdef __GNUC__
    __attribute__((format(printf, 4, 5)))
#endif
    ;
/* Log the printf format `fmt` with the arguments `s` and `d` (in that order) as most FMI 1.0/2.0
   exporters do: the FMI 1.0/2.0 wrappers pass the format and its arguments to the importer's
   variadic logger, which formats them; FMI 3.0 (text only) formats here. Always passed on. */
void model_log_args(const Model *m, Status status, const char *category, const char *fmt, const char *s, int d);

/* Relative tolerance used to decide that a time event is due at time t. */
#define EVENT_EPS(t) (1e-9 * (1.0 + ((t) < 0 ? -(t) : (t))))

#endif
