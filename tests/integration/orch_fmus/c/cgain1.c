/* Test FMU (FMI 1.0 co-simulation stand-alone, C): the model of cgain3.c.
 *
 *   y = k u,   x(t + h) = x(t) + h u(t);   fmiError after fail_time (with a log message).
 *
 * Value references: u 0, k 1, y 2, x 3, fail_time 4. Functions not defined here are
 * generated as stubs returning fmiError by the test fixture.
 */
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#define F(name) CGain1_##name
typedef void *fmiComponent;
typedef unsigned int fmiValueReference;
typedef double fmiReal;
typedef char fmiBoolean;
typedef const char *fmiString;
typedef enum { fmiOK, fmiWarning, fmiDiscard, fmiError, fmiFatal } fmiStatus;
typedef struct {
    void (*logger)(fmiComponent c, fmiString instanceName, fmiStatus status, fmiString category,
                   fmiString message, ...);
    void *(*allocateMemory)(size_t nobj, size_t size);
    void (*freeMemory)(void *obj);
    void (*stepFinished)(fmiComponent c, fmiStatus status);
} fmiCallbackFunctions;

typedef struct {
    double u, k, x, fail_time;
    fmiCallbackFunctions cb;
    char name[128];
} Model;

const char *F(fmiGetVersion)(void) { return "1.0"; }
const char *F(fmiGetTypesPlatform)(void) { return "standard32"; }
fmiStatus F(fmiSetDebugLogging)(fmiComponent c, fmiBoolean loggingOn) { return fmiOK; }

fmiComponent F(fmiInstantiateSlave)(fmiString instanceName, fmiString fmuGUID, fmiString fmuLocation,
                                    fmiString mimeType, fmiReal timeout, fmiBoolean visible, fmiBoolean interactive,
                                    fmiCallbackFunctions functions, fmiBoolean loggingOn) {
    Model *m = (Model *)calloc(1, sizeof(Model));
    m->k = 1.0;
    m->fail_time = 1e300;
    m->cb = functions;
    strncpy(m->name, instanceName, sizeof m->name - 1);
    return m;
}

fmiStatus F(fmiInitializeSlave)(fmiComponent c, fmiReal tStart, fmiBoolean stopTimeDefined, fmiReal tStop) {
    return fmiOK;
}
fmiStatus F(fmiTerminateSlave)(fmiComponent c) { return fmiOK; }
void F(fmiFreeSlaveInstance)(fmiComponent c) { free(c); }

fmiStatus F(fmiGetReal)(fmiComponent c, const fmiValueReference vr[], size_t nvr, fmiReal value[]) {
    Model *m = (Model *)c;
    for (size_t i = 0; i < nvr; i++) {
        switch (vr[i]) {
            case 0: value[i] = m->u; break;
            case 1: value[i] = m->k; break;
            case 2: value[i] = m->k * m->u; break;  /* y = k u */
            case 3: value[i] = m->x; break;
            case 4: value[i] = m->fail_time; break;
            default: return fmiError;
        }
    }
    return fmiOK;
}

fmiStatus F(fmiSetReal)(fmiComponent c, const fmiValueReference vr[], size_t nvr, const fmiReal value[]) {
    Model *m = (Model *)c;
    for (size_t i = 0; i < nvr; i++) {
        switch (vr[i]) {
            case 0: m->u = value[i]; break;
            case 1: m->k = value[i]; break;
            case 4: m->fail_time = value[i]; break;
            default: return fmiError;
        }
    }
    return fmiOK;
}

fmiStatus F(fmiDoStep)(fmiComponent c, fmiReal currentCommunicationPoint, fmiReal communicationStepSize,
                       fmiBoolean newStep) {
    Model *m = (Model *)c;
    double t1 = currentCommunicationPoint + communicationStepSize;
    if (t1 > m->fail_time + 1e-12) {
        if (m->cb.logger) m->cb.logger(c, m->name, fmiError, "error", "cgain1: injected failure at t=%g", t1);
        return fmiError;
    }
    m->x += communicationStepSize * m->u;  /* x(t + h) = x(t) + h u(t) */
    return fmiOK;
}
