/* fmi1.c -- the FMI 1.0 wrapper over engine.h: Co-Simulation (stand-alone) when the generated
 * header says HAS_CS, else Model Exchange. FMI 1.0 function names carry the model identifier
 * as prefix: FMI1(fmiDoStep) is e.g. ball_fmiDoStep. */
#include <stdarg.h>
#include <stdio.h>
#include <string.h>

#include "fmi1Functions.h"
#include "engine.h"

#define FMI1_PASTE(a, b) a##_##b
#define FMI1_NAME(id, f) FMI1_PASTE(id, f)
#define FMI1(f) FMI1_NAME(MODEL_IDENTIFIER, f)

#if defined _WIN32 || defined __CYGWIN__
#define FMI1_EXPORT __declspec(dllexport)
#else
#define FMI1_EXPORT __attribute__((visibility("default")))
#endif

#if HAS_CS && HAS_ME
#error "an FMI 1.0 FMU is either co-simulation or model exchange"
#endif

typedef struct {
    Model m; /* first: model_log casts a Model* back to its Instance */
    char name[256];
    fmi1CallbackFunctions cb;
} Instance;

void wrapper_log(const Model *m, Status status, const char *category, const char *msg) {
    const Instance *inst = (const Instance *)m;
    char format[2048];
    if (!inst->cb.logger) return;
    if (!category) category = status == ST_OK ? "log" : "error";
    eng_as_format(format, sizeof format, msg);
    inst->cb.logger((fmi1Component)inst, inst->name, (fmi1Status)status, category, format);
}

void model_log_args(const Model *m, Status status, const char *category, const char *fmt, const char *s, int d) {
    const Instance *inst = (const Instance *)m;
    if (inst->cb.logger) inst->cb.logger((fmi1Component)inst, inst->name, (fmi1Status)status, category, fmt, s, d);
}

#define GET_MODEL(c)                       \
    Model *m = c ? &((Instance *)c)->m : NULL; \
    if (!m) return fmi1Error

static Instance *instantiate(fmi1String instanceName, fmi1String guid,
                             fmi1CallbackFunctions functions, fmi1Boolean loggingOn,
                             int is_cs) {
    Instance *inst = functions.allocateMemory ? functions.allocateMemory(1, sizeof(Instance))
                                              : NULL;
    if (!inst) return NULL;
    inst->cb = functions;
    snprintf(inst->name, sizeof inst->name, "%s", instanceName ? instanceName : MODEL_NAME);
    eng_reset(&inst->m, 1, is_cs);
    inst->m.logging_on = eng_log_mask(loggingOn != fmi1False, 0, NULL);
    if (!guid || strcmp(guid, eng_guid()) != 0) {
        model_log(&inst->m, ST_ERROR, "instantiate: wrong GUID %s (expected %s)",
                  guid ? guid : "NULL", eng_guid());
        functions.freeMemory(inst);
        return NULL;
    }
    return inst;
}

static void free_instance(fmi1Component c) {
    Instance *inst = c;
    if (inst && inst->cb.freeMemory) inst->cb.freeMemory(inst);
}

/* --- common functions ---------------------------------------------------------------------- */

FMI1_EXPORT const char *FMI1(fmiGetVersion)(void) { return "1.0"; }

FMI1_EXPORT fmi1Status FMI1(fmiSetDebugLogging)(fmi1Component c, fmi1Boolean loggingOn) {
    GET_MODEL(c);
    m->logging_on = eng_log_mask(loggingOn != fmi1False, 0, NULL);
    return fmi1OK;
}

#define GETTER(FN, T, CLS, CT, CONV)                                                   \
    FMI1_EXPORT fmi1Status FMI1(FN)(fmi1Component c, const fmi1ValueReference vr[],   \
                                    size_t nvr, T value[]) {                          \
        size_t i;                                                                      \
        GET_MODEL(c);                                                                  \
        for (i = 0; i < nvr; i++) {                                                    \
            const CT *p = eng_var(m, vr[i], CLS, 0, NULL, #FN);                        \
            if (!p) return fmi1Error;                                                  \
            value[i] = CONV(p[0]);                                                     \
        }                                                                              \
        return fmi1OK;                                                                 \
    }

#define SETTER(FN, T, CLS, CT, CONV)                                                   \
    FMI1_EXPORT fmi1Status FMI1(FN)(fmi1Component c, const fmi1ValueReference vr[],   \
                                    size_t nvr, const T value[]) {                    \
        size_t i;                                                                      \
        GET_MODEL(c);                                                                  \
        for (i = 0; i < nvr; i++) {                                                    \
            CT *p = eng_var(m, vr[i], CLS, 1, NULL, #FN);                              \
            if (!p) return fmi1Error;                                                  \
            p[0] = CONV(value[i]);                                                     \
        }                                                                              \
        return fmi1OK;                                                                 \
    }

#define AS_IS(x) (x)
#define TO_BOOL(x) ((x) != 0)

GETTER(fmiGetInteger, fmi1Integer, C_I32, int32_t, AS_IS)
GETTER(fmiGetBoolean, fmi1Boolean, C_BOOL, int, TO_BOOL)
SETTER(fmiSetReal, fmi1Real, C_F64, double, AS_IS)
SETTER(fmiSetInteger, fmi1Integer, C_I32, int32_t, AS_IS)
SETTER(fmiSetBoolean, fmi1Boolean, C_BOOL, int, TO_BOOL)

FMI1_EXPORT fmi1Status FMI1(fmiGetReal)(fmi1Component c, const fmi1ValueReference vr[],
                                        size_t nvr, fmi1Real value[]) {
    size_t i;
    Status st;
    GET_MODEL(c);
    st = eng_check(m, AT_GET_REAL);
    if (st > ST_WARNING) return (fmi1Status)st;
    for (i = 0; i < nvr; i++) {
        const double *p = eng_var(m, vr[i], C_F64, 0, NULL, "fmiGetReal");
        if (!p) return fmi1Error;
        value[i] = p[0];
    }
    return fmi1OK;
}

FMI1_EXPORT fmi1Status FMI1(fmiGetString)(fmi1Component c, const fmi1ValueReference vr[],
                                          size_t nvr, fmi1String value[]) {
    size_t i;
    GET_MODEL(c);
    for (i = 0; i < nvr; i++) {
        const char *p = eng_var(m, vr[i], C_STR, 0, NULL, "fmiGetString");
        if (!p) return fmi1Error;
        value[i] = p;
    }
    return fmi1OK;
}

FMI1_EXPORT fmi1Status FMI1(fmiSetString)(fmi1Component c, const fmi1ValueReference vr[],
                                          size_t nvr, const fmi1String value[]) {
    size_t i;
    GET_MODEL(c);
    for (i = 0; i < nvr; i++) {
        char *p;
        const char *s = value[i] ? value[i] : "";
        if (strlen(s) >= STR_CAP) {
            model_log(m, ST_ERROR, "fmiSetString: string longer than %d bytes", STR_CAP - 1);
            return fmi1Error;
        }
        p = eng_var(m, vr[i], C_STR, 1, NULL, "fmiSetString");
        if (!p) return fmi1Error;
        memmove(p, s, strlen(s) + 1);
    }
    return fmi1OK;
}

#if HAS_CS
/* --- co-simulation --------------------------------------------------------------------------- */

FMI1_EXPORT const char *FMI1(fmiGetTypesPlatform)(void) { return "standard32"; }

FMI1_EXPORT fmi1Component FMI1(fmiInstantiateSlave)(fmi1String instanceName, fmi1String fmuGUID,
                                                    fmi1String fmuLocation, fmi1String mimeType,
                                                    fmi1Real timeout, fmi1Boolean visible,
                                                    fmi1Boolean interactive,
                                                    fmi1CallbackFunctions functions,
                                                    fmi1Boolean loggingOn) {
    (void)fmuLocation; (void)mimeType; (void)timeout; (void)visible; (void)interactive;
    return instantiate(instanceName, fmuGUID, functions, loggingOn, 1);
}

FMI1_EXPORT fmi1Status FMI1(fmiInitializeSlave)(fmi1Component c, fmi1Real tStart,
                                                fmi1Boolean StopTimeDefined, fmi1Real tStop) {
    GET_MODEL(c);
    (void)StopTimeDefined; (void)tStop;
    eng_set_start_time(m, tStart);
    eng_enter_initialization(m);
    eng_exit_initialization(m);
    return fmi1OK;
}

FMI1_EXPORT fmi1Status FMI1(fmiTerminateSlave)(fmi1Component c) {
    GET_MODEL(c);
    m->phase = PH_TERMINATED;
    return fmi1OK;
}

FMI1_EXPORT fmi1Status FMI1(fmiResetSlave)(fmi1Component c) {
    int logging;
    GET_MODEL(c);
    logging = m->logging_on;
    eng_reset(m, 1, 1);
    m->logging_on = logging;
    return fmi1OK;
}

FMI1_EXPORT void FMI1(fmiFreeSlaveInstance)(fmi1Component c) { free_instance(c); }

FMI1_EXPORT fmi1Status FMI1(fmiSetRealInputDerivatives)(fmi1Component c,
                                                        const fmi1ValueReference vr[],
                                                        size_t nvr, const fmi1Integer order[],
                                                        const fmi1Real value[]) {
    GET_MODEL(c);
    (void)vr; (void)nvr; (void)order; (void)value;
    model_log(m, ST_ERROR, "fmiSetRealInputDerivatives: canInterpolateInputs is false");
    return fmi1Error;
}

FMI1_EXPORT fmi1Status FMI1(fmiGetRealOutputDerivatives)(fmi1Component c,
                                                         const fmi1ValueReference vr[],
                                                         size_t nvr, const fmi1Integer order[],
                                                         fmi1Real value[]) {
    GET_MODEL(c);
    (void)vr; (void)nvr; (void)order; (void)value;
    model_log(m, ST_ERROR, "fmiGetRealOutputDerivatives: maxOutputDerivativeOrder is 0");
    return fmi1Error;
}

FMI1_EXPORT fmi1Status FMI1(fmiCancelStep)(fmi1Component c) {
    GET_MODEL(c);
    model_log(m, ST_ERROR, "fmiCancelStep: doStep never returns fmiPending");
    return fmi1Error;
}

FMI1_EXPORT fmi1Status FMI1(fmiDoStep)(fmi1Component c, fmi1Real currentCommunicationPoint,
                                       fmi1Real communicationStepSize, fmi1Boolean newStep) {
    int terminated;
    Status st;
    GET_MODEL(c);
    (void)newStep;
    st = eng_do_step(m, currentCommunicationPoint, communicationStepSize, &terminated);
    if (terminated && st < ST_DISCARD) st = ST_DISCARD;
    return (fmi1Status)st;
}

FMI1_EXPORT fmi1Status FMI1(fmiGetStatus)(fmi1Component c, const fmi1StatusKind s,
                                          fmi1Status *value) {
    GET_MODEL(c);
    (void)m;
    if (s != fmi1DoStepStatus) return fmi1Discard;
    *value = fmi1OK;
    return fmi1OK;
}

FMI1_EXPORT fmi1Status FMI1(fmiGetRealStatus)(fmi1Component c, const fmi1StatusKind s,
                                              fmi1Real *value) {
    GET_MODEL(c);
    if (s != fmi1LastSuccessfulTime) return fmi1Discard;
    *value = m->time;
    return fmi1OK;
}

FMI1_EXPORT fmi1Status FMI1(fmiGetIntegerStatus)(fmi1Component c, const fmi1StatusKind s,
                                                 fmi1Integer *value) {
    (void)c; (void)s; (void)value;
    return fmi1Discard;
}

FMI1_EXPORT fmi1Status FMI1(fmiGetBooleanStatus)(fmi1Component c, const fmi1StatusKind s,
                                                 fmi1Boolean *value) {
    (void)c; (void)s; (void)value;
    return fmi1Discard;
}

FMI1_EXPORT fmi1Status FMI1(fmiGetStringStatus)(fmi1Component c, const fmi1StatusKind s,
                                                fmi1String *value) {
    (void)c; (void)s; (void)value;
    return fmi1Discard;
}

#else
/* --- model exchange --------------------------------------------------------------------------- */

FMI1_EXPORT const char *FMI1(fmiGetModelTypesPlatform)(void) { return "standard32"; }

FMI1_EXPORT fmi1Component FMI1(fmiInstantiateModel)(fmi1String instanceName, fmi1String GUID,
                                                    fmi1CallbackFunctions functions,
                                                    fmi1Boolean loggingOn) {
    return instantiate(instanceName, GUID, functions, loggingOn, 0);
}

FMI1_EXPORT void FMI1(fmiFreeModelInstance)(fmi1Component c) { free_instance(c); }

FMI1_EXPORT fmi1Status FMI1(fmiSetTime)(fmi1Component c, fmi1Real time) {
    GET_MODEL(c);
    if (m->phase < PH_RUNNING) eng_set_start_time(m, time);
    else eng_set_time(m, time);
    return fmi1OK;
}

FMI1_EXPORT fmi1Status FMI1(fmiSetContinuousStates)(fmi1Component c, const fmi1Real x[],
                                                    size_t nx) {
    GET_MODEL(c);
    return (fmi1Status)eng_set_states(m, x, nx, "fmiSetContinuousStates");
}

FMI1_EXPORT fmi1Status FMI1(fmiCompletedIntegratorStep)(fmi1Component c,
                                                        fmi1Boolean *callEventUpdate) {
    GET_MODEL(c);
    (void)m;
    *callEventUpdate = fmi1False;
    return fmi1OK;
}

static void fill_event_info(const EventInfo *ev, fmi1EventInfo *info) {
    info->iterationConverged = fmi1True;
    info->stateValueReferencesChanged = fmi1False;
    info->stateValuesChanged = ev->states_changed ? fmi1True : fmi1False;
    info->terminateSimulation = ev->terminate ? fmi1True : fmi1False;
    info->upcomingTimeEvent = ev->next_event_defined ? fmi1True : fmi1False;
    info->nextEventTime = ev->next_event_time;
}

FMI1_EXPORT fmi1Status FMI1(fmiInitialize)(fmi1Component c, fmi1Boolean toleranceControlled,
                                           fmi1Real relativeTolerance, fmi1EventInfo *eventInfo) {
    EventInfo ev;
    GET_MODEL(c);
    (void)toleranceControlled; (void)relativeTolerance;
    eng_enter_initialization(m);
    eng_exit_initialization(m);
    eng_event_update(m, &ev); /* the initial event iteration */
    fill_event_info(&ev, eventInfo);
    return fmi1OK;
}

FMI1_EXPORT fmi1Status FMI1(fmiGetDerivatives)(fmi1Component c, fmi1Real derivatives[],
                                               size_t nx) {
    GET_MODEL(c);
    return (fmi1Status)eng_get_derivatives(m, derivatives, nx, "fmiGetDerivatives");
}

FMI1_EXPORT fmi1Status FMI1(fmiGetEventIndicators)(fmi1Component c, fmi1Real eventIndicators[],
                                                   size_t ni) {
    GET_MODEL(c);
    return (fmi1Status)eng_get_event_indicators(m, eventIndicators, ni, "fmiGetEventIndicators");
}

FMI1_EXPORT fmi1Status FMI1(fmiEventUpdate)(fmi1Component c, fmi1Boolean intermediateResults,
                                            fmi1EventInfo *eventInfo) {
    EventInfo ev;
    GET_MODEL(c);
    (void)intermediateResults;
    eng_event_update(m, &ev);
    fill_event_info(&ev, eventInfo);
    return fmi1OK;
}

FMI1_EXPORT fmi1Status FMI1(fmiGetContinuousStates)(fmi1Component c, fmi1Real states[],
                                                    size_t nx) {
    GET_MODEL(c);
    return (fmi1Status)eng_get_states(m, states, nx, "fmiGetContinuousStates");
}

FMI1_EXPORT fmi1Status FMI1(fmiGetNominalContinuousStates)(fmi1Component c, fmi1Real x_nominal[],
                                                           size_t nx) {
    GET_MODEL(c);
    return (fmi1Status)eng_get_nominals(m, x_nominal, nx, "fmiGetNominalContinuousStates");
}

FMI1_EXPORT fmi1Status FMI1(fmiGetStateValueReferences)(fmi1Component c,
                                                        fmi1ValueReference vrx[], size_t nx) {
    unsigned vrs[NX_ALLOC];
    size_t i;
    GET_MODEL(c);
    if (nx != NX) {
        model_log(m, ST_ERROR, "fmiGetStateValueReferences: nx = %zu, the model has %d", nx, NX);
        return fmi1Error;
    }
    eng_state_vrs(vrs);
    for (i = 0; i < nx; i++) vrx[i] = vrs[i];
    return fmi1OK;
}

FMI1_EXPORT fmi1Status FMI1(fmiTerminate)(fmi1Component c) {
    GET_MODEL(c);
    m->phase = PH_TERMINATED;
    return fmi1OK;
}
#endif
