/* fmi2.c -- the FMI 2.0 wrapper (Co-Simulation and Model Exchange) over engine.h. */
#include <stdarg.h>
#include <stdio.h>
#include <string.h>

#include "fmi2Functions.h"
#include "engine.h"

typedef struct {
    Model m; /* first: model_log casts a Model* back to its Instance */
    char name[256];
    fmi2CallbackFunctions cb;
    int terminated_status; /* fmi2GetBooleanStatus(fmi2Terminated) */
} Instance;

void wrapper_log(const Model *m, Status status, const char *category, const char *msg) {
    const Instance *inst = (const Instance *)m;
    char format[2048];
    if (!inst->cb.logger) return;
    if (!category) category = status == ST_OK ? "logAll" : "logStatusError";
    eng_as_format(format, sizeof format, msg);
    inst->cb.logger(inst->cb.componentEnvironment, inst->name, (fmi2Status)status, category, format);
}

void model_log_args(const Model *m, Status status, const char *category, const char *fmt, const char *s, int d) {
    const Instance *inst = (const Instance *)m;
    if (inst->cb.logger) inst->cb.logger(inst->cb.componentEnvironment, inst->name, (fmi2Status)status, category, fmt, s, d);
}

static Model *model_of(fmi2Component c) { return c ? &((Instance *)c)->m : NULL; }

#define GET_MODEL(c)                       \
    Model *m = model_of(c);                \
    if (!m) return fmi2Error

/* --- common functions ---------------------------------------------------------------------- */

const char *fmi2GetTypesPlatform(void) { return fmi2TypesPlatform; }
const char *fmi2GetVersion(void) { return fmi2Version; }

fmi2Status fmi2SetDebugLogging(fmi2Component c, fmi2Boolean loggingOn, size_t nCategories,
                               const fmi2String categories[]) {
    GET_MODEL(c);
    m->logging_on = eng_log_mask(loggingOn != fmi2False, nCategories, categories);
    return fmi2OK;
}

fmi2Component fmi2Instantiate(fmi2String instanceName, fmi2Type fmuType, fmi2String fmuGUID,
                              fmi2String fmuResourceLocation,
                              const fmi2CallbackFunctions *functions, fmi2Boolean visible,
                              fmi2Boolean loggingOn) {
    Instance *inst;
    (void)fmuResourceLocation;
    (void)visible;
    if (!functions || !functions->allocateMemory || !functions->freeMemory) return NULL;
    inst = functions->allocateMemory(1, sizeof(Instance));
    if (!inst) return NULL;
    inst->cb = *functions;
    snprintf(inst->name, sizeof inst->name, "%s", instanceName ? instanceName : MODEL_NAME);
    eng_reset(&inst->m, 2, fmuType == fmi2CoSimulation);
    inst->m.logging_on = eng_log_mask(loggingOn != fmi2False, 0, NULL);
    if (!fmuGUID || strcmp(fmuGUID, eng_guid()) != 0) {
        model_log(&inst->m, ST_ERROR, "fmi2Instantiate: wrong GUID %s (expected %s)",
                  fmuGUID ? fmuGUID : "NULL", eng_guid());
        functions->freeMemory(inst);
        return NULL;
    }
    if ((fmuType == fmi2CoSimulation && !eng_has_cs()) ||
        (fmuType == fmi2ModelExchange && !eng_has_me())) {
        model_log(&inst->m, ST_ERROR, "fmi2Instantiate: this FMU does not provide %s",
                  fmuType == fmi2CoSimulation ? "co-simulation" : "model exchange");
        functions->freeMemory(inst);
        return NULL;
    }
    return inst;
}

void fmi2FreeInstance(fmi2Component c) {
    Instance *inst = c;
    if (inst) inst->cb.freeMemory(inst);
}

fmi2Status fmi2SetupExperiment(fmi2Component c, fmi2Boolean toleranceDefined,
                               fmi2Real tolerance, fmi2Real startTime,
                               fmi2Boolean stopTimeDefined, fmi2Real stopTime) {
    GET_MODEL(c);
    (void)toleranceDefined;
    (void)tolerance;
    (void)stopTimeDefined;
    (void)stopTime;
    eng_set_start_time(m, startTime);
    return fmi2OK;
}

fmi2Status fmi2EnterInitializationMode(fmi2Component c) {
    GET_MODEL(c);
    eng_enter_initialization(m);
    return fmi2OK;
}

fmi2Status fmi2ExitInitializationMode(fmi2Component c) {
    GET_MODEL(c);
    eng_exit_initialization(m);
    return fmi2OK;
}

fmi2Status fmi2Terminate(fmi2Component c) {
    GET_MODEL(c);
    m->phase = PH_TERMINATED;
    return fmi2OK;
}

fmi2Status fmi2Reset(fmi2Component c) {
    Instance *inst = c;
    int logging, is_cs;
    GET_MODEL(c);
    logging = m->logging_on;
    is_cs = m->is_cs;
    eng_reset(m, 2, is_cs);
    m->logging_on = logging;
    inst->terminated_status = 0;
    return fmi2OK;
}

/* --- getting and setting values -------------------------------------------------------------- */

#define GETTER(FN, T, CLS, CT, CONV)                                          \
    fmi2Status FN(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, \
                  T value[]) {                                                \
        size_t i;                                                             \
        GET_MODEL(c);                                                         \
        for (i = 0; i < nvr; i++) {                                           \
            const CT *p = eng_var(m, vr[i], CLS, 0, NULL, #FN);               \
            if (!p) return fmi2Error;                                         \
            value[i] = CONV(p[0]);                                            \
        }                                                                     \
        return fmi2OK;                                                        \
    }

#define SETTER(FN, T, CLS, CT, CONV)                                          \
    fmi2Status FN(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, \
                  const T value[]) {                                          \
        size_t i;                                                             \
        GET_MODEL(c);                                                         \
        for (i = 0; i < nvr; i++) {                                           \
            CT *p = eng_var(m, vr[i], CLS, 1, NULL, #FN);                     \
            if (!p) return fmi2Error;                                         \
            p[0] = CONV(value[i]);                                            \
        }                                                                     \
        return fmi2OK;                                                        \
    }

#define AS_IS(x) (x)
#define TO_BOOL(x) ((x) != 0)

static fmi2Status get_real_checked(fmi2Component c, const fmi2ValueReference vr[],
                                   size_t nvr, fmi2Real value[]);
GETTER(get_real_checked, fmi2Real, C_F64, double, AS_IS)
GETTER(fmi2GetInteger, fmi2Integer, C_I32, int32_t, AS_IS)
GETTER(fmi2GetBoolean, fmi2Boolean, C_BOOL, int, TO_BOOL)
SETTER(fmi2SetReal, fmi2Real, C_F64, double, AS_IS)
SETTER(fmi2SetInteger, fmi2Integer, C_I32, int32_t, AS_IS)
SETTER(fmi2SetBoolean, fmi2Boolean, C_BOOL, int, TO_BOOL)

fmi2Status fmi2GetReal(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                       fmi2Real value[]) {
    Status st;
    GET_MODEL(c);
    st = eng_check(m, AT_GET_REAL);
    if (st > ST_WARNING) return (fmi2Status)st;
    return get_real_checked(c, vr, nvr, value);
}

fmi2Status fmi2GetString(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                         fmi2String value[]) {
    size_t i;
    GET_MODEL(c);
    for (i = 0; i < nvr; i++) {
        const char *p = eng_var(m, vr[i], C_STR, 0, NULL, "fmi2GetString");
        if (!p) return fmi2Error;
        value[i] = p;
    }
    return fmi2OK;
}

fmi2Status fmi2SetString(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                         const fmi2String value[]) {
    size_t i;
    GET_MODEL(c);
    for (i = 0; i < nvr; i++) {
        char *p;
        const char *s = value[i] ? value[i] : "";
        if (strlen(s) >= STR_CAP) {
            model_log(m, ST_ERROR, "fmi2SetString: string longer than %d bytes", STR_CAP - 1);
            return fmi2Error;
        }
        p = eng_var(m, vr[i], C_STR, 1, NULL, "fmi2SetString");
        if (!p) return fmi2Error;
        memmove(p, s, strlen(s) + 1);
    }
    return fmi2OK;
}

/* --- FMU state --------------------------------------------------------------------------------- */

fmi2Status fmi2GetFMUstate(fmi2Component c, fmi2FMUstate *state) {
    Instance *inst = c;
    GET_MODEL(c);
    if (!*state) *state = inst->cb.allocateMemory(1, sizeof(Model));
    if (!*state) return fmi2Error;
    memcpy(*state, m, sizeof(Model));
    return fmi2OK;
}

fmi2Status fmi2SetFMUstate(fmi2Component c, fmi2FMUstate state) {
    int logging;
    GET_MODEL(c);
    if (!state) return fmi2Error;
    logging = m->logging_on;
    memcpy(m, state, sizeof(Model));
    m->logging_on = logging;
    return fmi2OK;
}

fmi2Status fmi2FreeFMUstate(fmi2Component c, fmi2FMUstate *state) {
    Instance *inst = c;
    if (!inst || !state) return fmi2Error;
    if (*state) inst->cb.freeMemory(*state);
    *state = NULL;
    return fmi2OK;
}

fmi2Status fmi2SerializedFMUstateSize(fmi2Component c, fmi2FMUstate state, size_t *size) {
    (void)c;
    (void)state;
    *size = eng_serialized_size();
    return fmi2OK;
}

fmi2Status fmi2SerializeFMUstate(fmi2Component c, fmi2FMUstate state, fmi2Byte buffer[],
                                 size_t size) {
    GET_MODEL(c);
    if (!state || size < eng_serialized_size()) {
        model_log(m, ST_ERROR, "fmi2SerializeFMUstate: buffer too small");
        return fmi2Error;
    }
    eng_serialize(state, (unsigned char *)buffer);
    return fmi2OK;
}

fmi2Status fmi2DeSerializeFMUstate(fmi2Component c, const fmi2Byte buffer[], size_t size,
                                   fmi2FMUstate *state) {
    Instance *inst = c;
    GET_MODEL(c);
    if (!*state) *state = inst->cb.allocateMemory(1, sizeof(Model));
    if (!*state) return fmi2Error;
    if (!eng_deserialize(*state, (const unsigned char *)buffer, size)) {
        model_log(m, ST_ERROR, "fmi2DeSerializeFMUstate: not a state of this FMU");
        return fmi2Error;
    }
    return fmi2OK;
}

fmi2Status fmi2GetDirectionalDerivative(fmi2Component c, const fmi2ValueReference vUnknown_ref[],
                                        size_t nUnknown, const fmi2ValueReference vKnown_ref[],
                                        size_t nKnown, const fmi2Real dvKnown[],
                                        fmi2Real dvUnknown[]) {
    GET_MODEL(c);
    (void)vUnknown_ref; (void)nUnknown; (void)vKnown_ref; (void)nKnown; (void)dvKnown;
    (void)dvUnknown;
    model_log(m, ST_ERROR, "fmi2GetDirectionalDerivative is not provided");
    return fmi2Error;
}

/* --- model exchange --------------------------------------------------------------------------- */

fmi2Status fmi2EnterEventMode(fmi2Component c) {
    GET_MODEL(c);
    m->event_mode = 1;
    return fmi2OK;
}

fmi2Status fmi2NewDiscreteStates(fmi2Component c, fmi2EventInfo *info) {
    EventInfo ev;
    GET_MODEL(c);
    eng_event_update(m, &ev);
    info->newDiscreteStatesNeeded = fmi2False;
    info->terminateSimulation = ev.terminate ? fmi2True : fmi2False;
    info->nominalsOfContinuousStatesChanged = fmi2False;
    info->valuesOfContinuousStatesChanged = ev.states_changed ? fmi2True : fmi2False;
    info->nextEventTimeDefined = ev.next_event_defined ? fmi2True : fmi2False;
    info->nextEventTime = ev.next_event_time;
    return fmi2OK;
}

fmi2Status fmi2EnterContinuousTimeMode(fmi2Component c) {
    GET_MODEL(c);
    m->event_mode = 0;
    return fmi2OK;
}

fmi2Status fmi2CompletedIntegratorStep(fmi2Component c, fmi2Boolean noSetFMUStatePriorToCurrentPoint,
                                       fmi2Boolean *enterEventMode,
                                       fmi2Boolean *terminateSimulation) {
    GET_MODEL(c);
    (void)noSetFMUStatePriorToCurrentPoint;
    *enterEventMode = fmi2False;
    *terminateSimulation = m->terminate ? fmi2True : fmi2False;
    return fmi2OK;
}

fmi2Status fmi2SetTime(fmi2Component c, fmi2Real time) {
    GET_MODEL(c);
    eng_set_time(m, time);
    return fmi2OK;
}

fmi2Status fmi2SetContinuousStates(fmi2Component c, const fmi2Real x[], size_t nx) {
    GET_MODEL(c);
    return (fmi2Status)eng_set_states(m, x, nx, "fmi2SetContinuousStates");
}

fmi2Status fmi2GetDerivatives(fmi2Component c, fmi2Real derivatives[], size_t nx) {
    GET_MODEL(c);
    return (fmi2Status)eng_get_derivatives(m, derivatives, nx, "fmi2GetDerivatives");
}

fmi2Status fmi2GetEventIndicators(fmi2Component c, fmi2Real eventIndicators[], size_t ni) {
    GET_MODEL(c);
    return (fmi2Status)eng_get_event_indicators(m, eventIndicators, ni,
                                                "fmi2GetEventIndicators");
}

fmi2Status fmi2GetContinuousStates(fmi2Component c, fmi2Real x[], size_t nx) {
    GET_MODEL(c);
    return (fmi2Status)eng_get_states(m, x, nx, "fmi2GetContinuousStates");
}

fmi2Status fmi2GetNominalsOfContinuousStates(fmi2Component c, fmi2Real x_nominal[], size_t nx) {
    GET_MODEL(c);
    return (fmi2Status)eng_get_nominals(m, x_nominal, nx, "fmi2GetNominalsOfContinuousStates");
}

/* --- co-simulation ---------------------------------------------------------------------------- */

fmi2Status fmi2SetRealInputDerivatives(fmi2Component c, const fmi2ValueReference vr[],
                                       size_t nvr, const fmi2Integer order[],
                                       const fmi2Real value[]) {
    GET_MODEL(c);
#if CAN_INTERPOLATE_INPUTS
    return (fmi2Status)eng_set_input_derivatives(m, vr, nvr, order, value, "fmi2SetRealInputDerivatives");
#else
    (void)vr; (void)nvr; (void)order; (void)value;
    model_log(m, ST_ERROR, "fmi2SetRealInputDerivatives: canInterpolateInputs is false");
    return fmi2Error;
#endif
}

fmi2Status fmi2GetRealOutputDerivatives(fmi2Component c, const fmi2ValueReference vr[],
                                        size_t nvr, const fmi2Integer order[],
                                        fmi2Real value[]) {
    GET_MODEL(c);
    (void)vr; (void)nvr; (void)order; (void)value;
    model_log(m, ST_ERROR, "fmi2GetRealOutputDerivatives: maxOutputDerivativeOrder is 0");
    return fmi2Error;
}

fmi2Status fmi2DoStep(fmi2Component c, fmi2Real currentCommunicationPoint,
                      fmi2Real communicationStepSize, fmi2Boolean noSetFMUStatePriorToCurrentPoint) {
    Instance *inst = c;
    int terminated;
    Status st;
    GET_MODEL(c);
    (void)noSetFMUStatePriorToCurrentPoint;
    st = eng_do_step(m, currentCommunicationPoint, communicationStepSize, &terminated);
    if (terminated) {
        inst->terminated_status = 1;
        if (st < ST_DISCARD) st = ST_DISCARD;
    }
    return (fmi2Status)st;
}

fmi2Status fmi2CancelStep(fmi2Component c) {
    GET_MODEL(c);
    model_log(m, ST_ERROR, "fmi2CancelStep: doStep never returns fmi2Pending");
    return fmi2Error;
}

fmi2Status fmi2GetStatus(fmi2Component c, const fmi2StatusKind s, fmi2Status *value) {
    GET_MODEL(c);
    (void)m;
    if (s != fmi2DoStepStatus) return fmi2Discard;
    *value = fmi2OK;
    return fmi2OK;
}

fmi2Status fmi2GetRealStatus(fmi2Component c, const fmi2StatusKind s, fmi2Real *value) {
    GET_MODEL(c);
    if (s != fmi2LastSuccessfulTime) return fmi2Discard;
    *value = m->time;
    return fmi2OK;
}

fmi2Status fmi2GetIntegerStatus(fmi2Component c, const fmi2StatusKind s, fmi2Integer *value) {
    (void)c; (void)s; (void)value;
    return fmi2Discard;
}

fmi2Status fmi2GetBooleanStatus(fmi2Component c, const fmi2StatusKind s, fmi2Boolean *value) {
    Instance *inst = c;
    GET_MODEL(c);
    (void)m;
    if (s != fmi2Terminated) return fmi2Discard;
    *value = inst->terminated_status ? fmi2True : fmi2False;
    return fmi2OK;
}

fmi2Status fmi2GetStringStatus(fmi2Component c, const fmi2StatusKind s, fmi2String *value) {
    (void)c; (void)s; (void)value;
    return fmi2Discard;
}
