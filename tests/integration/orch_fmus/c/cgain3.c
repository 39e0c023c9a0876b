/* Test FMU (FMI 3.0 co-simulation, C): gain with direct feedthrough and an accumulator.
 *
 *   y = k u                      (output, depends on u)
 *   x(t + h) = x(t) + h u(t)     (output, no feedthrough)
 *
 * doStep returns fmi3Error, after logging a message, for the first step ending after
 * fail_time. Value references: u 0, k 1, y 2, x 3, fail_time 4. Functions of the FMI 3.0
 * API that are not defined here are generated as stubs returning fmi3Error by the test
 * fixture (fmpy loads every function of the API).
 */
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include "fmi3FunctionTypes.h"

typedef struct {
    double u, k, x, fail_time;
    fmi3InstanceEnvironment env;
    fmi3LogMessageCallback log;
} Model;

static double get_value(const Model *m, fmi3ValueReference vr, int *ok) {
    *ok = 1;
    switch (vr) {
        case 0: return m->u;
        case 1: return m->k;
        case 2: return m->k * m->u;  /* y = k u */
        case 3: return m->x;
        case 4: return m->fail_time;
        default: *ok = 0; return 0.0;
    }
}

const char* fmi3GetVersion(void) { return "3.0"; }

fmi3Status fmi3SetDebugLogging(fmi3Instance instance, fmi3Boolean loggingOn, size_t nCategories,
                               const fmi3String categories[]) { return fmi3OK; }

fmi3Instance fmi3InstantiateCoSimulation(fmi3String instanceName, fmi3String instantiationToken,
        fmi3String resourcePath, fmi3Boolean visible, fmi3Boolean loggingOn, fmi3Boolean eventModeUsed,
        fmi3Boolean earlyReturnAllowed, const fmi3ValueReference requiredIntermediateVariables[],
        size_t nRequiredIntermediateVariables, fmi3InstanceEnvironment instanceEnvironment,
        fmi3LogMessageCallback logMessage, fmi3IntermediateUpdateCallback intermediateUpdate) {
    Model *m = (Model *)calloc(1, sizeof(Model));
    m->k = 1.0;
    m->fail_time = 1e300;
    m->env = instanceEnvironment;
    m->log = logMessage;
    return m;
}

void fmi3FreeInstance(fmi3Instance instance) { free(instance); }

fmi3Status fmi3EnterInitializationMode(fmi3Instance instance, fmi3Boolean toleranceDefined, fmi3Float64 tolerance,
                                       fmi3Float64 startTime, fmi3Boolean stopTimeDefined, fmi3Float64 stopTime) {
    return fmi3OK;
}

fmi3Status fmi3ExitInitializationMode(fmi3Instance instance) { return fmi3OK; }

fmi3Status fmi3Terminate(fmi3Instance instance) { return fmi3OK; }

fmi3Status fmi3GetFloat64(fmi3Instance instance, const fmi3ValueReference vr[], size_t nvr, fmi3Float64 values[],
                          size_t nValues) {
    Model *m = (Model *)instance;
    for (size_t i = 0; i < nvr; i++) {
        int ok;
        values[i] = get_value(m, vr[i], &ok);
        if (!ok) return fmi3Error;
    }
    return fmi3OK;
}

fmi3Status fmi3SetFloat64(fmi3Instance instance, const fmi3ValueReference vr[], size_t nvr,
                          const fmi3Float64 values[], size_t nValues) {
    Model *m = (Model *)instance;
    for (size_t i = 0; i < nvr; i++) {
        switch (vr[i]) {
            case 0: m->u = values[i]; break;
            case 1: m->k = values[i]; break;
            case 4: m->fail_time = values[i]; break;
            default: return fmi3Error;
        }
    }
    return fmi3OK;
}

fmi3Status fmi3DoStep(fmi3Instance instance, fmi3Float64 currentCommunicationPoint,
                      fmi3Float64 communicationStepSize, fmi3Boolean noSetFMUStatePriorToCurrentPoint,
                      fmi3Boolean *eventHandlingNeeded, fmi3Boolean *terminateSimulation, fmi3Boolean *earlyReturn,
                      fmi3Float64 *lastSuccessfulTime) {
    Model *m = (Model *)instance;
    double t1 = currentCommunicationPoint + communicationStepSize;
    *eventHandlingNeeded = fmi3False;
    *terminateSimulation = fmi3False;
    *earlyReturn = fmi3False;
    *lastSuccessfulTime = t1;
    if (t1 > m->fail_time + 1e-12) {
        char msg[128];
        snprintf(msg, sizeof msg, "cgain3: injected failure at t=%g", t1);
        if (m->log) m->log(m->env, fmi3Error, "logStatusError", msg);
        return fmi3Error;
    }
    m->x += communicationStepSize * m->u;  /* x(t + h) = x(t) + h u(t) */
    return fmi3OK;
}
