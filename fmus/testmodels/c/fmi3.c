/* fmi3.c -- the FMI 3.0 wrapper (Co-Simulation and Model Exchange) over engine.h. */
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "fmi3Functions.h"
#include "engine.h"

typedef struct {
    Model m; /* first: model_log casts a Model* back to its Instance */
    char name[256];
    fmi3InstanceEnvironment env;
    fmi3LogMessageCallback log;
} Instance;

void wrapper_log(const Model *m, Status status, const char *category, const char *msg) {
    const Instance *inst = (const Instance *)m;
    if (!inst->log) return;
    if (!category) category = status == ST_OK ? "logEvents" : "logStatusError";
    inst->log(inst->env, (fmi3Status)status, category, msg);
}

void model_log_args(const Model *m, Status status, const char *category, const char *fmt, const char *s, int d) {
    const Instance *inst = (const Instance *)m;
    char msg[1024];
    if (!inst->log) return;
    snprintf(msg, sizeof msg, fmt, s, d);
    inst->log(inst->env, (fmi3Status)status, category, msg);
}

#define GET_MODEL(c)                               \
    Model *m = c ? &((Instance *)c)->m : NULL;     \
    if (!m) return fmi3Error

static Model *unsupported(fmi3Instance c, const char *what) {
    Model *m = c ? &((Instance *)c)->m : NULL;
    if (m) model_log(m, ST_ERROR, "%s is not supported by this FMU", what);
    return m;
}

#define UNSUPPORTED(c, what)      \
    do {                          \
        (void)unsupported(c, what); \
        return fmi3Error;         \
    } while (0)

/* --- common functions ---------------------------------------------------------------------- */

const char *fmi3GetVersion(void) { return fmi3Version; }

fmi3Status fmi3SetDebugLogging(fmi3Instance c, fmi3Boolean loggingOn, size_t nCategories,
                               const fmi3String categories[]) {
    GET_MODEL(c);
    m->logging_on = eng_log_mask(loggingOn, nCategories, categories);
    return fmi3OK;
}

static fmi3Instance instantiate(fmi3String instanceName, fmi3String token, int is_cs,
                                fmi3Boolean loggingOn, fmi3InstanceEnvironment env,
                                fmi3LogMessageCallback log) {
    Instance *inst = calloc(1, sizeof(Instance));
    if (!inst) return NULL;
    inst->env = env;
    inst->log = log;
    snprintf(inst->name, sizeof inst->name, "%s", instanceName ? instanceName : MODEL_NAME);
    eng_reset(&inst->m, 3, is_cs);
    inst->m.logging_on = eng_log_mask(loggingOn, 0, NULL);
    if (!token || strcmp(token, eng_guid()) != 0) {
        model_log(&inst->m, ST_ERROR, "instantiate: wrong instantiationToken %s (expected %s)",
                  token ? token : "NULL", eng_guid());
        free(inst);
        return NULL;
    }
    if ((is_cs && !eng_has_cs()) || (!is_cs && !eng_has_me())) {
        model_log(&inst->m, ST_ERROR, "instantiate: this FMU does not provide %s",
                  is_cs ? "co-simulation" : "model exchange");
        free(inst);
        return NULL;
    }
    return inst;
}

fmi3Instance fmi3InstantiateModelExchange(fmi3String instanceName, fmi3String instantiationToken,
                                          fmi3String resourcePath, fmi3Boolean visible,
                                          fmi3Boolean loggingOn,
                                          fmi3InstanceEnvironment instanceEnvironment,
                                          fmi3LogMessageCallback logMessage) {
    (void)resourcePath; (void)visible;
    return instantiate(instanceName, instantiationToken, 0, loggingOn, instanceEnvironment,
                       logMessage);
}

fmi3Instance fmi3InstantiateCoSimulation(fmi3String instanceName, fmi3String instantiationToken,
                                         fmi3String resourcePath, fmi3Boolean visible,
                                         fmi3Boolean loggingOn, fmi3Boolean eventModeUsed,
                                         fmi3Boolean earlyReturnAllowed,
                                         const fmi3ValueReference requiredIntermediateVariables[],
                                         size_t nRequiredIntermediateVariables,
                                         fmi3InstanceEnvironment instanceEnvironment,
                                         fmi3LogMessageCallback logMessage,
                                         fmi3IntermediateUpdateCallback intermediateUpdate) {
    (void)resourcePath; (void)visible; (void)eventModeUsed; (void)earlyReturnAllowed;
    (void)requiredIntermediateVariables; (void)nRequiredIntermediateVariables;
    (void)intermediateUpdate;
    return instantiate(instanceName, instantiationToken, 1, loggingOn, instanceEnvironment,
                       logMessage);
}

fmi3Instance fmi3InstantiateScheduledExecution(
    fmi3String instanceName, fmi3String instantiationToken, fmi3String resourcePath,
    fmi3Boolean visible, fmi3Boolean loggingOn, fmi3InstanceEnvironment instanceEnvironment,
    fmi3LogMessageCallback logMessage, fmi3ClockUpdateCallback clockUpdate,
    fmi3LockPreemptionCallback lockPreemption, fmi3UnlockPreemptionCallback unlockPreemption) {
    (void)instanceName; (void)instantiationToken; (void)resourcePath; (void)visible;
    (void)loggingOn; (void)clockUpdate; (void)lockPreemption; (void)unlockPreemption;
    if (logMessage)
        logMessage(instanceEnvironment, fmi3Error, "logStatusError",
                   "this FMU does not provide scheduled execution");
    return NULL;
}

void fmi3FreeInstance(fmi3Instance c) { free(c); }

fmi3Status fmi3EnterInitializationMode(fmi3Instance c, fmi3Boolean toleranceDefined,
                                       fmi3Float64 tolerance, fmi3Float64 startTime,
                                       fmi3Boolean stopTimeDefined, fmi3Float64 stopTime) {
    GET_MODEL(c);
    (void)toleranceDefined; (void)tolerance; (void)stopTimeDefined; (void)stopTime;
    eng_set_start_time(m, startTime);
    eng_enter_initialization(m);
    return fmi3OK;
}

fmi3Status fmi3ExitInitializationMode(fmi3Instance c) {
    GET_MODEL(c);
    eng_exit_initialization(m);
    return fmi3OK;
}

fmi3Status fmi3EnterEventMode(fmi3Instance c) {
    GET_MODEL(c);
    m->event_mode = 1;
    return fmi3OK;
}

fmi3Status fmi3Terminate(fmi3Instance c) {
    GET_MODEL(c);
    m->phase = PH_TERMINATED;
    return fmi3OK;
}

fmi3Status fmi3Reset(fmi3Instance c) {
    int logging, is_cs;
    GET_MODEL(c);
    logging = m->logging_on;
    is_cs = m->is_cs;
    eng_reset(m, 3, is_cs);
    m->logging_on = logging;
    return fmi3OK;
}

/* --- getting and setting values -------------------------------------------------------------- */

static fmi3Status count_error(Model *m, const char *fn, size_t n, size_t nValues) {
    model_log(m, ST_ERROR, "%s: nValues = %zu, but the value references have %zu elements", fn,
              nValues, n);
    return fmi3Error;
}

#define GETTER(FN, T, CLS, CT, CONV)                                                    \
    fmi3Status FN(fmi3Instance c, const fmi3ValueReference vr[], size_t nvr, T values[], \
                  size_t nValues) {                                                     \
        size_t i, j, k = 0, n;                                                          \
        GET_MODEL(c);                                                                   \
        for (i = 0; i < nvr; i++) {                                                     \
            const CT *p = eng_var(m, vr[i], CLS, 0, &n, #FN);                           \
            if (!p) return fmi3Error;                                                   \
            if (k + n > nValues) return count_error(m, #FN, k + n, nValues);            \
            for (j = 0; j < n; j++) values[k++] = CONV(p[j]);                           \
        }                                                                               \
        if (k != nValues) return count_error(m, #FN, k, nValues);                       \
        return fmi3OK;                                                                  \
    }

#define SETTER(FN, T, CLS, CT, CONV)                                                    \
    fmi3Status FN(fmi3Instance c, const fmi3ValueReference vr[], size_t nvr,            \
                  const T values[], size_t nValues) {                                   \
        size_t i, j, k = 0, n;                                                          \
        GET_MODEL(c);                                                                   \
        for (i = 0; i < nvr; i++) {                                                     \
            CT *p = eng_var(m, vr[i], CLS, 1, &n, #FN);                                 \
            if (!p) return fmi3Error;                                                   \
            if (k + n > nValues) return count_error(m, #FN, k + n, nValues);            \
            for (j = 0; j < n; j++) p[j] = CONV(values[k++]);                           \
        }                                                                               \
        if (k != nValues) return count_error(m, #FN, k, nValues);                       \
        return fmi3OK;                                                                  \
    }

#define AS_IS(x) (x)
#define TO_BOOL(x) ((x) != 0)

static fmi3Status get_float64(fmi3Instance c, const fmi3ValueReference vr[], size_t nvr,
                              fmi3Float64 values[], size_t nValues);
GETTER(get_float64, fmi3Float64, C_F64, double, AS_IS)
GETTER(fmi3GetFloat32, fmi3Float32, C_F32, float, AS_IS)
GETTER(fmi3GetInt8, fmi3Int8, C_I8, int8_t, AS_IS)
GETTER(fmi3GetUInt8, fmi3UInt8, C_U8, uint8_t, AS_IS)
GETTER(fmi3GetInt16, fmi3Int16, C_I16, int16_t, AS_IS)
GETTER(fmi3GetUInt16, fmi3UInt16, C_U16, uint16_t, AS_IS)
GETTER(fmi3GetInt32, fmi3Int32, C_I32, int32_t, AS_IS)
GETTER(fmi3GetUInt32, fmi3UInt32, C_U32, uint32_t, AS_IS)
GETTER(fmi3GetInt64, fmi3Int64, C_I64, int64_t, AS_IS)
GETTER(fmi3GetUInt64, fmi3UInt64, C_U64, uint64_t, AS_IS)
GETTER(fmi3GetBoolean, fmi3Boolean, C_BOOL, int, TO_BOOL)
SETTER(fmi3SetFloat64, fmi3Float64, C_F64, double, AS_IS)
SETTER(fmi3SetFloat32, fmi3Float32, C_F32, float, AS_IS)
SETTER(fmi3SetInt8, fmi3Int8, C_I8, int8_t, AS_IS)
SETTER(fmi3SetUInt8, fmi3UInt8, C_U8, uint8_t, AS_IS)
SETTER(fmi3SetInt16, fmi3Int16, C_I16, int16_t, AS_IS)
SETTER(fmi3SetUInt16, fmi3UInt16, C_U16, uint16_t, AS_IS)
SETTER(fmi3SetInt32, fmi3Int32, C_I32, int32_t, AS_IS)
SETTER(fmi3SetUInt32, fmi3UInt32, C_U32, uint32_t, AS_IS)
SETTER(fmi3SetInt64, fmi3Int64, C_I64, int64_t, AS_IS)
SETTER(fmi3SetUInt64, fmi3UInt64, C_U64, uint64_t, AS_IS)
SETTER(fmi3SetBoolean, fmi3Boolean, C_BOOL, int, TO_BOOL)

fmi3Status fmi3GetFloat64(fmi3Instance c, const fmi3ValueReference vr[], size_t nvr,
                          fmi3Float64 values[], size_t nValues) {
    Status st;
    GET_MODEL(c);
    st = eng_check(m, AT_GET_REAL);
    if (st > ST_WARNING) return (fmi3Status)st;
    return get_float64(c, vr, nvr, values, nValues);
}

fmi3Status fmi3GetString(fmi3Instance c, const fmi3ValueReference vr[], size_t nvr,
                         fmi3String values[], size_t nValues) {
    size_t i, j, k = 0, n;
    GET_MODEL(c);
    for (i = 0; i < nvr; i++) {
        char(*p)[STR_CAP] = eng_var(m, vr[i], C_STR, 0, &n, "fmi3GetString");
        if (!p) return fmi3Error;
        if (k + n > nValues) return count_error(m, "fmi3GetString", k + n, nValues);
        for (j = 0; j < n; j++) values[k++] = p[j];
    }
    if (k != nValues) return count_error(m, "fmi3GetString", k, nValues);
    return fmi3OK;
}

fmi3Status fmi3SetString(fmi3Instance c, const fmi3ValueReference vr[], size_t nvr,
                         const fmi3String values[], size_t nValues) {
    size_t i, j, k = 0, n;
    GET_MODEL(c);
    for (i = 0; i < nvr; i++) {
        char(*p)[STR_CAP] = eng_var(m, vr[i], C_STR, 1, &n, "fmi3SetString");
        if (!p) return fmi3Error;
        if (k + n > nValues) return count_error(m, "fmi3SetString", k + n, nValues);
        for (j = 0; j < n; j++) {
            const char *s = values[k] ? values[k] : "";
            k++;
            if (strlen(s) >= STR_CAP) {
                model_log(m, ST_ERROR, "fmi3SetString: string longer than %d bytes",
                          STR_CAP - 1);
                return fmi3Error;
            }
            memmove(p[j], s, strlen(s) + 1);
        }
    }
    if (k != nValues) return count_error(m, "fmi3SetString", k, nValues);
    return fmi3OK;
}

fmi3Status fmi3GetBinary(fmi3Instance c, const fmi3ValueReference vr[], size_t nvr,
                         size_t valueSizes[], fmi3Binary values[], size_t nValues) {
    size_t i, j, k = 0, n;
    GET_MODEL(c);
    for (i = 0; i < nvr; i++) {
        BinaryValue *p = eng_var(m, vr[i], C_BIN, 0, &n, "fmi3GetBinary");
        if (!p) return fmi3Error;
        if (k + n > nValues) return count_error(m, "fmi3GetBinary", k + n, nValues);
        for (j = 0; j < n; j++, k++) {
            valueSizes[k] = p[j].len;
            values[k] = p[j].data;
        }
    }
    if (k != nValues) return count_error(m, "fmi3GetBinary", k, nValues);
    return fmi3OK;
}

fmi3Status fmi3SetBinary(fmi3Instance c, const fmi3ValueReference vr[], size_t nvr,
                         const size_t valueSizes[], const fmi3Binary values[], size_t nValues) {
    size_t i, j, k = 0, n;
    GET_MODEL(c);
    for (i = 0; i < nvr; i++) {
        BinaryValue *p = eng_var(m, vr[i], C_BIN, 1, &n, "fmi3SetBinary");
        if (!p) return fmi3Error;
        if (k + n > nValues) return count_error(m, "fmi3SetBinary", k + n, nValues);
        for (j = 0; j < n; j++, k++) {
            if (valueSizes[k] > BIN_CAP) {
                model_log(m, ST_ERROR, "fmi3SetBinary: more than %d bytes", BIN_CAP);
                return fmi3Error;
            }
            if (valueSizes[k]) memmove(p[j].data, values[k], valueSizes[k]);
            p[j].len = valueSizes[k];
        }
    }
    if (k != nValues) return count_error(m, "fmi3SetBinary", k, nValues);
    return fmi3OK;
}

fmi3Status fmi3GetClock(fmi3Instance c, const fmi3ValueReference vr[], size_t nvr,
                        fmi3Clock values[]) {
    size_t i;
    GET_MODEL(c);
    for (i = 0; i < nvr; i++) {
        int *p = eng_var(m, vr[i], C_CLOCK, 0, NULL, "fmi3GetClock");
        if (!p) return fmi3Error;
        values[i] = *p != 0;
        *p = 0; /* a clock reads active once */
    }
    return fmi3OK;
}

fmi3Status fmi3SetClock(fmi3Instance c, const fmi3ValueReference vr[], size_t nvr,
                        const fmi3Clock values[]) {
    size_t i;
    GET_MODEL(c);
    for (i = 0; i < nvr; i++) {
        int *p = eng_var(m, vr[i], C_CLOCK, 1, NULL, "fmi3SetClock");
        if (!p) return fmi3Error;
        *p = values[i] != 0;
    }
    return fmi3OK;
}

/* --- dependencies, FMU state, derivatives, configuration, clocks ---------------------------- */

fmi3Status fmi3GetNumberOfVariableDependencies(fmi3Instance c, fmi3ValueReference valueReference,
                                               size_t *nDependencies) {
    (void)valueReference; (void)nDependencies;
    UNSUPPORTED(c, "fmi3GetNumberOfVariableDependencies");
}

fmi3Status fmi3GetVariableDependencies(fmi3Instance c, fmi3ValueReference dependent,
                                       size_t elementIndicesOfDependent[],
                                       fmi3ValueReference independents[],
                                       size_t elementIndicesOfIndependents[],
                                       fmi3DependencyKind dependencyKinds[],
                                       size_t nDependencies) {
    (void)dependent; (void)elementIndicesOfDependent; (void)independents;
    (void)elementIndicesOfIndependents; (void)dependencyKinds; (void)nDependencies;
    UNSUPPORTED(c, "fmi3GetVariableDependencies");
}

fmi3Status fmi3GetFMUState(fmi3Instance c, fmi3FMUState *state) {
    GET_MODEL(c);
    if (!*state) *state = malloc(sizeof(Model));
    if (!*state) return fmi3Error;
    memcpy(*state, m, sizeof(Model));
    return fmi3OK;
}

fmi3Status fmi3SetFMUState(fmi3Instance c, fmi3FMUState state) {
    int logging;
    GET_MODEL(c);
    if (!state) return fmi3Error;
    logging = m->logging_on;
    memcpy(m, state, sizeof(Model));
    m->logging_on = logging;
    return fmi3OK;
}

fmi3Status fmi3FreeFMUState(fmi3Instance c, fmi3FMUState *state) {
    (void)c;
    if (!state) return fmi3Error;
    free(*state);
    *state = NULL;
    return fmi3OK;
}

fmi3Status fmi3SerializedFMUStateSize(fmi3Instance c, fmi3FMUState state, size_t *size) {
    (void)c; (void)state;
    *size = eng_serialized_size();
    return fmi3OK;
}

fmi3Status fmi3SerializeFMUState(fmi3Instance c, fmi3FMUState state, fmi3Byte serializedState[],
                                 size_t size) {
    GET_MODEL(c);
    if (!state || size < eng_serialized_size()) {
        model_log(m, ST_ERROR, "fmi3SerializeFMUState: buffer too small");
        return fmi3Error;
    }
    eng_serialize(state, serializedState);
    return fmi3OK;
}

fmi3Status fmi3DeserializeFMUState(fmi3Instance c, const fmi3Byte serializedState[], size_t size,
                                   fmi3FMUState *state) {
    GET_MODEL(c);
    if (!*state) *state = malloc(sizeof(Model));
    if (!*state) return fmi3Error;
    if (!eng_deserialize(*state, serializedState, size)) {
        model_log(m, ST_ERROR, "fmi3DeserializeFMUState: not a state of this FMU");
        return fmi3Error;
    }
    return fmi3OK;
}

fmi3Status fmi3GetDirectionalDerivative(fmi3Instance c, const fmi3ValueReference unknowns[],
                                        size_t nUnknowns, const fmi3ValueReference knowns[],
                                        size_t nKnowns, const fmi3Float64 seed[], size_t nSeed,
                                        fmi3Float64 sensitivity[], size_t nSensitivity) {
    (void)unknowns; (void)nUnknowns; (void)knowns; (void)nKnowns; (void)seed; (void)nSeed;
    (void)sensitivity; (void)nSensitivity;
    UNSUPPORTED(c, "fmi3GetDirectionalDerivative");
}

fmi3Status fmi3GetAdjointDerivative(fmi3Instance c, const fmi3ValueReference unknowns[],
                                    size_t nUnknowns, const fmi3ValueReference knowns[],
                                    size_t nKnowns, const fmi3Float64 seed[], size_t nSeed,
                                    fmi3Float64 sensitivity[], size_t nSensitivity) {
    (void)unknowns; (void)nUnknowns; (void)knowns; (void)nKnowns; (void)seed; (void)nSeed;
    (void)sensitivity; (void)nSensitivity;
    UNSUPPORTED(c, "fmi3GetAdjointDerivative");
}

fmi3Status fmi3EnterConfigurationMode(fmi3Instance c) {
    UNSUPPORTED(c, "fmi3EnterConfigurationMode");
}

fmi3Status fmi3ExitConfigurationMode(fmi3Instance c) {
    UNSUPPORTED(c, "fmi3ExitConfigurationMode");
}

fmi3Status fmi3GetIntervalDecimal(fmi3Instance c, const fmi3ValueReference vr[], size_t nvr,
                                  fmi3Float64 intervals[], fmi3IntervalQualifier qualifiers[]) {
    size_t i;
    GET_MODEL(c);
    (void)m; (void)vr;
    for (i = 0; i < nvr; i++) {
        intervals[i] = 0;
        qualifiers[i] = fmi3IntervalNotYetKnown;
    }
    return fmi3OK;
}

fmi3Status fmi3GetIntervalFraction(fmi3Instance c, const fmi3ValueReference vr[], size_t nvr,
                                   fmi3UInt64 counters[], fmi3UInt64 resolutions[],
                                   fmi3IntervalQualifier qualifiers[]) {
    (void)vr; (void)nvr; (void)counters; (void)resolutions; (void)qualifiers;
    UNSUPPORTED(c, "fmi3GetIntervalFraction");
}

fmi3Status fmi3GetShiftDecimal(fmi3Instance c, const fmi3ValueReference vr[], size_t nvr,
                               fmi3Float64 shifts[]) {
    (void)vr; (void)nvr; (void)shifts;
    UNSUPPORTED(c, "fmi3GetShiftDecimal");
}

fmi3Status fmi3GetShiftFraction(fmi3Instance c, const fmi3ValueReference vr[], size_t nvr,
                                fmi3UInt64 counters[], fmi3UInt64 resolutions[]) {
    (void)vr; (void)nvr; (void)counters; (void)resolutions;
    UNSUPPORTED(c, "fmi3GetShiftFraction");
}

fmi3Status fmi3SetIntervalDecimal(fmi3Instance c, const fmi3ValueReference vr[], size_t nvr,
                                  const fmi3Float64 intervals[]) {
    (void)vr; (void)nvr; (void)intervals;
    UNSUPPORTED(c, "fmi3SetIntervalDecimal");
}

fmi3Status fmi3SetIntervalFraction(fmi3Instance c, const fmi3ValueReference vr[], size_t nvr,
                                   const fmi3UInt64 counters[], const fmi3UInt64 resolutions[]) {
    (void)vr; (void)nvr; (void)counters; (void)resolutions;
    UNSUPPORTED(c, "fmi3SetIntervalFraction");
}

fmi3Status fmi3SetShiftDecimal(fmi3Instance c, const fmi3ValueReference vr[], size_t nvr,
                               const fmi3Float64 shifts[]) {
    (void)vr; (void)nvr; (void)shifts;
    UNSUPPORTED(c, "fmi3SetShiftDecimal");
}

fmi3Status fmi3SetShiftFraction(fmi3Instance c, const fmi3ValueReference vr[], size_t nvr,
                                const fmi3UInt64 counters[], const fmi3UInt64 resolutions[]) {
    (void)vr; (void)nvr; (void)counters; (void)resolutions;
    UNSUPPORTED(c, "fmi3SetShiftFraction");
}

fmi3Status fmi3EvaluateDiscreteStates(fmi3Instance c) {
    GET_MODEL(c);
    eng_update(m);
    return fmi3OK;
}

fmi3Status fmi3UpdateDiscreteStates(fmi3Instance c, fmi3Boolean *discreteStatesNeedUpdate,
                                    fmi3Boolean *terminateSimulation,
                                    fmi3Boolean *nominalsOfContinuousStatesChanged,
                                    fmi3Boolean *valuesOfContinuousStatesChanged,
                                    fmi3Boolean *nextEventTimeDefined,
                                    fmi3Float64 *nextEventTime) {
    EventInfo ev;
    GET_MODEL(c);
    eng_event_update(m, &ev);
    *discreteStatesNeedUpdate = fmi3False;
    *terminateSimulation = ev.terminate != 0;
    *nominalsOfContinuousStatesChanged = fmi3False;
    *valuesOfContinuousStatesChanged = ev.states_changed != 0;
    *nextEventTimeDefined = ev.next_event_defined != 0;
    *nextEventTime = ev.next_event_time;
    return fmi3OK;
}

/* --- model exchange --------------------------------------------------------------------------- */

fmi3Status fmi3EnterContinuousTimeMode(fmi3Instance c) {
    GET_MODEL(c);
    m->event_mode = 0;
    return fmi3OK;
}

fmi3Status fmi3CompletedIntegratorStep(fmi3Instance c,
                                       fmi3Boolean noSetFMUStatePriorToCurrentPoint,
                                       fmi3Boolean *enterEventMode,
                                       fmi3Boolean *terminateSimulation) {
    GET_MODEL(c);
    (void)noSetFMUStatePriorToCurrentPoint;
    *enterEventMode = fmi3False;
    *terminateSimulation = m->terminate != 0;
    return fmi3OK;
}

fmi3Status fmi3SetTime(fmi3Instance c, fmi3Float64 time) {
    GET_MODEL(c);
    eng_set_time(m, time);
    return fmi3OK;
}

fmi3Status fmi3SetContinuousStates(fmi3Instance c, const fmi3Float64 x[], size_t nx) {
    GET_MODEL(c);
    return (fmi3Status)eng_set_states(m, x, nx, "fmi3SetContinuousStates");
}

fmi3Status fmi3GetContinuousStateDerivatives(fmi3Instance c, fmi3Float64 derivatives[],
                                             size_t nx) {
    GET_MODEL(c);
    return (fmi3Status)eng_get_derivatives(m, derivatives, nx,
                                           "fmi3GetContinuousStateDerivatives");
}

fmi3Status fmi3GetEventIndicators(fmi3Instance c, fmi3Float64 eventIndicators[], size_t nz) {
    GET_MODEL(c);
    return (fmi3Status)eng_get_event_indicators(m, eventIndicators, nz, "fmi3GetEventIndicators");
}

fmi3Status fmi3GetContinuousStates(fmi3Instance c, fmi3Float64 x[], size_t nx) {
    GET_MODEL(c);
    return (fmi3Status)eng_get_states(m, x, nx, "fmi3GetContinuousStates");
}

fmi3Status fmi3GetNominalsOfContinuousStates(fmi3Instance c, fmi3Float64 nominals[], size_t nx) {
    GET_MODEL(c);
    return (fmi3Status)eng_get_nominals(m, nominals, nx, "fmi3GetNominalsOfContinuousStates");
}

fmi3Status fmi3GetNumberOfEventIndicators(fmi3Instance c, size_t *nz) {
    GET_MODEL(c);
    (void)m;
    *nz = NZ;
    return fmi3OK;
}

fmi3Status fmi3GetNumberOfContinuousStates(fmi3Instance c, size_t *nx) {
    GET_MODEL(c);
    (void)m;
    *nx = NX;
    return fmi3OK;
}

/* --- co-simulation ---------------------------------------------------------------------------- */

fmi3Status fmi3EnterStepMode(fmi3Instance c) {
    GET_MODEL(c);
    (void)m;
    return fmi3OK;
}

fmi3Status fmi3GetOutputDerivatives(fmi3Instance c, const fmi3ValueReference vr[], size_t nvr,
                                    const fmi3Int32 orders[], fmi3Float64 values[],
                                    size_t nValues) {
    (void)vr; (void)nvr; (void)orders; (void)values; (void)nValues;
    UNSUPPORTED(c, "fmi3GetOutputDerivatives (maxOutputDerivativeOrder is 0)");
}

fmi3Status fmi3DoStep(fmi3Instance c, fmi3Float64 currentCommunicationPoint,
                      fmi3Float64 communicationStepSize,
                      fmi3Boolean noSetFMUStatePriorToCurrentPoint,
                      fmi3Boolean *eventHandlingNeeded, fmi3Boolean *terminateSimulation,
                      fmi3Boolean *earlyReturn, fmi3Float64 *lastSuccessfulTime) {
    int terminated;
    Status st;
    GET_MODEL(c);
    (void)noSetFMUStatePriorToCurrentPoint;
    st = eng_do_step(m, currentCommunicationPoint, communicationStepSize, &terminated);
    *eventHandlingNeeded = fmi3False;
    *terminateSimulation = terminated != 0;
    *earlyReturn = fmi3False;
    *lastSuccessfulTime = m->time;
    if (terminated && st == ST_DISCARD) st = ST_OK; /* termination is not a failure in 3.0 */
    return (fmi3Status)st;
}

/* --- scheduled execution ---------------------------------------------------------------------- */

fmi3Status fmi3ActivateModelPartition(fmi3Instance c, fmi3ValueReference clockReference,
                                      fmi3Float64 activationTime) {
    (void)clockReference; (void)activationTime;
    UNSUPPORTED(c, "fmi3ActivateModelPartition");
}
