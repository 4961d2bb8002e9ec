/* engine.h -- the FMI-independent core of the test FMUs, used by the wrappers fmi1.c, fmi2.c
 * and fmi3.c: value access by value reference, model-exchange evaluation, event update and
 * the co-simulation step. */
#ifndef TESTMODELS_ENGINE_H
#define TESTMODELS_ENGINE_H

#include "model.h"

/* Storage classes of variables (one array per class in Values). */
enum { C_F64, C_F32, C_I8, C_U8, C_I16, C_U16, C_I32, C_U32, C_I64, C_U64, C_BOOL, C_STR,
       C_BIN, C_CLOCK };

enum { CA_PARAMETER, CA_CALCULATED_PARAMETER, CA_INPUT, CA_OUTPUT, CA_LOCAL, CA_INDEPENDENT };
enum { VA_CONSTANT, VA_FIXED, VA_TUNABLE, VA_DISCRETE, VA_CONTINUOUS };

typedef struct {
    unsigned vr;
    int cls;          /* C_* */
    int offset;       /* index of element 0 in the class's array (-1: time) */
    int n;            /* number of elements */
    int causality;    /* CA_* */
    int variability;  /* VA_* (FMI 1.0: parameters are VA_FIXED) */
    int has_start;    /* initial exact or approx, or an input */
    const char *name;
} VarInfo;

/* Result of an event update. */
typedef struct {
    int terminate;
    int states_changed;
    int next_event_defined;
    double next_event_time;
} EventInfo;

const char *eng_guid(void);
int eng_has_cs(void);
int eng_has_me(void);

/* The debug-logging mask (Model.logging_on) for fmiXSetDebugLogging(loggingOn, n, names):
   0 when off, every category when n == 0, else the bits of the spec's categories named. */
int eng_log_mask(int on, size_t n, const char *const names[]);

/* ``msg`` as a printf format that prints it ("%" doubled), into out[size]: FMI 1.0/2.0 loggers
   take a format and arguments, which importers written in other languages cannot always
   format; the Reference FMUs pass the formatted text as the format, as the wrappers do. */
void eng_as_format(char *out, size_t size, const char *msg);

/* Pass one formatted message to the importer's logger, in `category` (NULL: the wrapper's
   default for the status); implemented by each FMI wrapper, called by model_log(_in). */
void wrapper_log(const Model *m, Status status, const char *category, const char *msg);

/* Fresh instance: start values, time 0. */
void eng_reset(Model *m, int fmi_version, int is_cs);

/* Storage of the variable `vr` of class `cls` for reading (setting = 0) or writing
   (setting = 1, checks that the variable may be set now and marks the model dirty);
   NULL after logging an error. *n receives the number of elements. Reading brings the
   outputs up to date first. */
void *eng_var(Model *m, unsigned vr, int cls, int setting, size_t *n, const char *caller);
const VarInfo *eng_find(unsigned vr);

/* Co-simulation: store the time derivatives (order 1 or 2) of continuous real inputs for the
   next steps (Model.input_der; the model's cs_step reads them with DER). */
Status eng_set_input_derivatives(Model *m, const unsigned vr[], size_t nvr, const int order[],
                                 const double value[], const char *caller);

/* Recompute outputs and derivatives if anything changed. */
void eng_update(Model *m);
Status eng_check(Model *m, int where);

/* Initialization. */
void eng_set_start_time(Model *m, double t);
void eng_enter_initialization(Model *m);
void eng_exit_initialization(Model *m);

/* Model exchange. */
void eng_set_time(Model *m, double t);
Status eng_get_states(Model *m, double x[], size_t nx, const char *caller);
Status eng_set_states(Model *m, const double x[], size_t nx, const char *caller);
Status eng_get_derivatives(Model *m, double dx[], size_t nx, const char *caller);
Status eng_get_event_indicators(Model *m, double z[], size_t nz, const char *caller);
Status eng_get_nominals(Model *m, double x[], size_t nx, const char *caller);
void eng_state_vrs(unsigned vrs[]);
void eng_event_update(Model *m, EventInfo *info);

/* Co-simulation: advance from t to t + h, handling all events in (t, t + h]. Returns the
   status; *terminated is set when the model requested termination (m->time is then the
   last successful time). */
Status eng_do_step(Model *m, double t, double h, int *terminated);

/* FMU state: the whole Model struct. */
#define ENG_STATE_MAGIC "TMSTATE1"
size_t eng_serialized_size(void);
void eng_serialize(const Model *state, unsigned char *buffer);
int eng_deserialize(Model *state, const unsigned char *buffer, size_t size);

#endif
