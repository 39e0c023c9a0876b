/*
 * A minimal FMI 2.0 co-simulation host in C, for the interoperability tests: it proves that an FMU
 * runs in a process that is not Python.
 *
 * usage: fmi2_host UNZIPPED_DIR MODEL_IDENTIFIER GUID PLAN_FILE
 *
 * The plan file is plain text:
 *   step H            communication step, s
 *   steps N           number of steps
 *   param VR VALUE    a Real start value (repeatable), set before initialisation
 *   iparam VR VALUE   an Integer start value (repeatable)
 *   bparam VR 0|1     a Boolean start value (repeatable)
 *   sparam VR TEXT    a String start value without blanks (repeatable)
 *   inputs K VR...    value references of the Real inputs
 *   outputs M VR...   value references of the Real outputs
 *   then N lines of K numbers: the inputs held over each step
 * Output (stdout): one line per communication point (N + 1 lines), "t y1 ... yM", %.17g.
 * Exit status: 0 on success, 2 on a failed FMI call, 1 on bad usage or plan.
 *
 * A pythonfmu FMU leaves the Python C API undefined: start this host with the environment that
 * `uuv-cosim inspect` (orchestration.preflight) prints, e.g. LD_PRELOAD=<libpython3.x.so> and
 * PYTHONPATH=<site-packages with the FMU's requirements>; without it dlopen fails with
 * "undefined symbol: _Py_NoneStruct".
 *
 * The host leaves with _exit() once every FMI call (fmi2Terminate, fmi2FreeInstance) has
 * returned and stdout is flushed: with pythonfmu 0.7 the embedded interpreter is finalised by
 * a static destructor of the FMU library, after which numpy's bundled libgfortran aborts in
 * its own destructor ("free(): corrupted unsorted chunks"). Skipping the exit handlers keeps
 * that crash, which happens after the simulation, out of the exit status.
 */
#include <dlfcn.h>
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <unistd.h>

#include "fmi2Functions.h"

#define MAXV 256

static void logger(fmi2ComponentEnvironment env, fmi2String name, fmi2Status status, fmi2String category,
                   fmi2String message, ...) {
    (void)env;
    va_list args;
    va_start(args, message);
    fprintf(stderr, "[%s|%d|%s] ", name ? name : "?", (int)status, category ? category : "");
    vfprintf(stderr, message, args);
    fputc('\n', stderr);
    va_end(args);
}

#define LOAD(type, name)                                                    \
    type name = (type)dlsym(lib, #name);                                    \
    if (!name) {                                                            \
        fprintf(stderr, "missing symbol %s\n", #name);                      \
        return 1;                                                           \
    }

#define CHECK(call)                                                         \
    do {                                                                    \
        fmi2Status s_ = (call);                                             \
        if (s_ > fmi2Warning) {                                             \
            fprintf(stderr, "FMI call failed (%d): %s\n", (int)s_, #call);  \
            fflush(stdout);                                                 \
            _exit(2);                                                       \
        }                                                                   \
    } while (0)

int main(int argc, char **argv) {
    if (argc != 5) {
        fprintf(stderr, "usage: %s UNZIPPED_DIR MODEL_IDENTIFIER GUID PLAN_FILE\n", argv[0]);
        return 1;
    }
    const char *dir = argv[1], *model = argv[2], *guid = argv[3];
    char path[4096], uri[4200];
    snprintf(path, sizeof path, "%s/binaries/linux64/%s.so", dir, model);
    snprintf(uri, sizeof uri, "file://%s/resources", dir);

    FILE *plan = fopen(argv[4], "r");
    if (!plan) { perror("plan"); return 1; }
    double h = 0.0;
    long steps = 0;
    int n_in = 0, n_out = 0, n_par = 0, n_ipar = 0, n_bpar = 0, n_spar = 0;
    fmi2ValueReference vr_in[MAXV], vr_out[MAXV], vr_par[MAXV], vr_ipar[MAXV], vr_bpar[MAXV], vr_spar[MAXV];
    fmi2Real par[MAXV];
    fmi2Integer ipar[MAXV];
    fmi2Boolean bpar[MAXV];
    static char stext[MAXV][256];
    fmi2String spar[MAXV];
    char key[32];
    while (fscanf(plan, "%31s", key) == 1) {
        if (!strcmp(key, "step")) {
            if (fscanf(plan, "%lf", &h) != 1) return 1;
        } else if (!strcmp(key, "steps")) {
            if (fscanf(plan, "%ld", &steps) != 1) return 1;
        } else if (!strcmp(key, "param")) {
            if (n_par >= MAXV || fscanf(plan, "%u %lf", &vr_par[n_par], &par[n_par]) != 2) return 1;
            n_par++;
        } else if (!strcmp(key, "iparam")) {
            if (n_ipar >= MAXV || fscanf(plan, "%u %d", &vr_ipar[n_ipar], &ipar[n_ipar]) != 2) return 1;
            n_ipar++;
        } else if (!strcmp(key, "bparam")) {
            int b;
            if (n_bpar >= MAXV || fscanf(plan, "%u %d", &vr_bpar[n_bpar], &b) != 2) return 1;
            bpar[n_bpar++] = b ? fmi2True : fmi2False;
        } else if (!strcmp(key, "sparam")) {
            if (n_spar >= MAXV || fscanf(plan, "%u %255s", &vr_spar[n_spar], stext[n_spar]) != 2) return 1;
            spar[n_spar] = stext[n_spar];
            n_spar++;
        } else if (!strcmp(key, "inputs")) {
            if (fscanf(plan, "%d", &n_in) != 1 || n_in > MAXV) return 1;
            for (int i = 0; i < n_in; i++) if (fscanf(plan, "%u", &vr_in[i]) != 1) return 1;
        } else if (!strcmp(key, "outputs")) {
            if (fscanf(plan, "%d", &n_out) != 1 || n_out > MAXV) return 1;
            for (int i = 0; i < n_out; i++) if (fscanf(plan, "%u", &vr_out[i]) != 1) return 1;
            break; /* input rows follow */
        } else {
            fprintf(stderr, "unknown plan key %s\n", key);
            return 1;
        }
    }

    void *lib = dlopen(path, RTLD_NOW | RTLD_LOCAL);
    if (!lib) { fprintf(stderr, "dlopen: %s\n", dlerror()); return 1; }
    LOAD(fmi2InstantiateTYPE *, fmi2Instantiate)
    LOAD(fmi2SetupExperimentTYPE *, fmi2SetupExperiment)
    LOAD(fmi2EnterInitializationModeTYPE *, fmi2EnterInitializationMode)
    LOAD(fmi2ExitInitializationModeTYPE *, fmi2ExitInitializationMode)
    LOAD(fmi2SetRealTYPE *, fmi2SetReal)
    LOAD(fmi2SetIntegerTYPE *, fmi2SetInteger)
    LOAD(fmi2SetBooleanTYPE *, fmi2SetBoolean)
    LOAD(fmi2SetStringTYPE *, fmi2SetString)
    LOAD(fmi2GetRealTYPE *, fmi2GetReal)
    LOAD(fmi2DoStepTYPE *, fmi2DoStep)
    LOAD(fmi2TerminateTYPE *, fmi2Terminate)
    LOAD(fmi2FreeInstanceTYPE *, fmi2FreeInstance)

    fmi2CallbackFunctions callbacks = {logger, calloc, free, NULL, NULL};
    fmi2Component c = fmi2Instantiate("native", fmi2CoSimulation, guid, uri, &callbacks, fmi2False, fmi2False);
    if (!c) { fprintf(stderr, "fmi2Instantiate returned NULL\n"); return 2; }
    if (n_par) CHECK(fmi2SetReal(c, vr_par, n_par, par));
    if (n_ipar) CHECK(fmi2SetInteger(c, vr_ipar, n_ipar, ipar));
    if (n_bpar) CHECK(fmi2SetBoolean(c, vr_bpar, n_bpar, bpar));
    if (n_spar) CHECK(fmi2SetString(c, vr_spar, n_spar, spar));
    CHECK(fmi2SetupExperiment(c, fmi2False, 0.0, 0.0, fmi2False, 0.0));
    CHECK(fmi2EnterInitializationMode(c));
    CHECK(fmi2ExitInitializationMode(c));

    fmi2Real u[MAXV], y[MAXV];
    for (long k = 0; k <= steps; k++) {
        double t = k * h; /* integer step counter, never t += h */
        CHECK(fmi2GetReal(c, vr_out, n_out, y));
        printf("%.17g", t);
        for (int i = 0; i < n_out; i++) printf(" %.17g", y[i]);
        putchar('\n');
        if (k == steps) break;
        for (int i = 0; i < n_in; i++) if (fscanf(plan, "%lf", &u[i]) != 1) { fprintf(stderr, "short plan\n"); return 1; }
        if (n_in) CHECK(fmi2SetReal(c, vr_in, n_in, u));
        CHECK(fmi2DoStep(c, t, h, fmi2True));
    }
    CHECK(fmi2Terminate(c));
    fmi2FreeInstance(c);
    fclose(plan);
    fflush(stdout);
    fflush(stderr);
    _exit(0);
}
