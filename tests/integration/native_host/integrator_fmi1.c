/*
 * "Integrator": a tiny FMI 1.0 co-simulation (stand-alone) FMU in C, for the SSP import tests
 * (tests/integration/test_interop_ssp_import.py writes its model description).
 *
 *   x' = gain * u, u held over the step:  x(t + h) = x(t) + gain * u * h  (exact)
 *
 * Value references: 0 u (Real input), 1 gain (Real parameter), 2 x0 (Real parameter, x at the
 * start time), 3 x (Real output). FMI 1.0 prefixes every function with the model identifier.
 */
#include <stddef.h>
#include <stdlib.h>
#include <string.h>

typedef void *fmiComponent;
typedef unsigned int fmiValueReference;
typedef double fmiReal;
typedef int fmiInteger;
typedef char fmiBoolean;
typedef const char *fmiString;
typedef enum { fmiOK, fmiWarning, fmiDiscard, fmiError, fmiFatal, fmiPending } fmiStatus;
typedef enum { fmiDoStepStatus, fmiPendingStatus, fmiLastSuccessfulTime } fmiStatusKind;
typedef struct {
    void (*logger)(fmiComponent, fmiString, fmiStatus, fmiString, fmiString, ...);
    void *(*allocateMemory)(size_t, size_t);
    void (*freeMemory)(void *);
    void (*stepFinished)(fmiComponent, fmiStatus);
} fmiCallbackFunctions;

#define F(name) Integrator_##name
#define GUID "{7d0c1e2a-93b4-4c55-8f60-1a2b3c4d5e02}"

typedef struct {
    double u, gain, x0, x;
} Integrator;

const char *F(fmiGetTypesPlatform)(void) { return "standard32"; }
const char *F(fmiGetVersion)(void) { return "1.0"; }

fmiComponent F(fmiInstantiateSlave)(fmiString name, fmiString guid, fmiString location, fmiString mime,
                                    fmiReal timeout, fmiBoolean visible, fmiBoolean interactive,
                                    fmiCallbackFunctions functions, fmiBoolean logging) {
    (void)name; (void)location; (void)mime; (void)timeout; (void)visible; (void)interactive; (void)functions;
    (void)logging;
    if (strcmp(guid, GUID) != 0) return NULL;
    Integrator *s = calloc(1, sizeof(Integrator));
    if (s) s->gain = 1.0;
    return s;
}

fmiStatus F(fmiInitializeSlave)(fmiComponent c, fmiReal tStart, fmiBoolean stopDefined, fmiReal tStop) {
    (void)tStart; (void)stopDefined; (void)tStop;
    Integrator *s = c;
    s->x = s->x0;
    return fmiOK;
}

fmiStatus F(fmiTerminateSlave)(fmiComponent c) { (void)c; return fmiOK; }
fmiStatus F(fmiResetSlave)(fmiComponent c) { (void)c; return fmiError; }
void F(fmiFreeSlaveInstance)(fmiComponent c) { free(c); }
fmiStatus F(fmiSetDebugLogging)(fmiComponent c, fmiBoolean on) { (void)c; (void)on; return fmiOK; }

fmiStatus F(fmiSetReal)(fmiComponent c, const fmiValueReference vr[], size_t n, const fmiReal v[]) {
    Integrator *s = c;
    for (size_t i = 0; i < n; i++) {
        if (vr[i] == 0) s->u = v[i];
        else if (vr[i] == 1) s->gain = v[i];
        else if (vr[i] == 2) s->x0 = v[i];
        else return fmiError;
    }
    return fmiOK;
}

fmiStatus F(fmiGetReal)(fmiComponent c, const fmiValueReference vr[], size_t n, fmiReal v[]) {
    Integrator *s = c;
    for (size_t i = 0; i < n; i++) {
        if (vr[i] == 0) v[i] = s->u;
        else if (vr[i] == 1) v[i] = s->gain;
        else if (vr[i] == 2) v[i] = s->x0;
        else if (vr[i] == 3) v[i] = s->x;
        else return fmiError;
    }
    return fmiOK;
}

fmiStatus F(fmiDoStep)(fmiComponent c, fmiReal t, fmiReal h, fmiBoolean newStep) {
    (void)t; (void)newStep;
    Integrator *s = c;
    /* x(t + h) = x(t) + gain u h */
    s->x += s->gain * s->u * h;
    return fmiOK;
}

/* no Integer, Boolean or String variables; the other calls are unsupported but must exist */
fmiStatus F(fmiSetInteger)(fmiComponent c, const fmiValueReference vr[], size_t n, const fmiInteger v[]) {
    (void)c; (void)vr; (void)v;
    return n ? fmiError : fmiOK;
}
fmiStatus F(fmiSetBoolean)(fmiComponent c, const fmiValueReference vr[], size_t n, const fmiBoolean v[]) {
    (void)c; (void)vr; (void)v;
    return n ? fmiError : fmiOK;
}
fmiStatus F(fmiSetString)(fmiComponent c, const fmiValueReference vr[], size_t n, const fmiString v[]) {
    (void)c; (void)vr; (void)v;
    return n ? fmiError : fmiOK;
}
fmiStatus F(fmiGetInteger)(fmiComponent c, const fmiValueReference vr[], size_t n, fmiInteger v[]) {
    (void)c; (void)vr; (void)v;
    return n ? fmiError : fmiOK;
}
fmiStatus F(fmiGetBoolean)(fmiComponent c, const fmiValueReference vr[], size_t n, fmiBoolean v[]) {
    (void)c; (void)vr; (void)v;
    return n ? fmiError : fmiOK;
}
fmiStatus F(fmiGetString)(fmiComponent c, const fmiValueReference vr[], size_t n, fmiString v[]) {
    (void)c; (void)vr; (void)v;
    return n ? fmiError : fmiOK;
}
fmiStatus F(fmiSetRealInputDerivatives)(fmiComponent c, const fmiValueReference vr[], size_t n,
                                        const fmiInteger order[], const fmiReal v[]) {
    (void)c; (void)vr; (void)n; (void)order; (void)v;
    return fmiError;
}
fmiStatus F(fmiGetRealOutputDerivatives)(fmiComponent c, const fmiValueReference vr[], size_t n,
                                         const fmiInteger order[], fmiReal v[]) {
    (void)c; (void)vr; (void)n; (void)order; (void)v;
    return fmiError;
}
fmiStatus F(fmiCancelStep)(fmiComponent c) { (void)c; return fmiError; }
fmiStatus F(fmiGetStatus)(fmiComponent c, const fmiStatusKind k, fmiStatus *v) {
    (void)c; (void)k; (void)v;
    return fmiDiscard;
}
fmiStatus F(fmiGetRealStatus)(fmiComponent c, const fmiStatusKind k, fmiReal *v) {
    (void)c; (void)k; (void)v;
    return fmiDiscard;
}
fmiStatus F(fmiGetIntegerStatus)(fmiComponent c, const fmiStatusKind k, fmiInteger *v) {
    (void)c; (void)k; (void)v;
    return fmiDiscard;
}
fmiStatus F(fmiGetBooleanStatus)(fmiComponent c, const fmiStatusKind k, fmiBoolean *v) {
    (void)c; (void)k; (void)v;
    return fmiDiscard;
}
fmiStatus F(fmiGetStringStatus)(fmiComponent c, const fmiStatusKind k, fmiString *v) {
    (void)c; (void)k; (void)v;
    return fmiDiscard;
}
