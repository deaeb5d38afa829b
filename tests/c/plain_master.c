/* A minimal FMI 2.0 Co-Simulation master with no FMPy in the loop: dlopen the binary,
 * resolve the functions by their standard names, run doStep with constant inputs and print
 * the outputs. The tests compare its numbers with FMPy's, so an FMU that only works through
 * FMPy's way of calling it (argument order, callback use, mode sequence) would fail.
 *
 * usage: plain_master BINARY.so GUID T_END H  VR_IN=VALUE... -- VR_OUT...
 */
#include <dlfcn.h>
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "fmi2Functions.h"

static void logger(fmi2ComponentEnvironment env, fmi2String name, fmi2Status status, fmi2String cat,
                   fmi2String msg, ...) {
    (void)env;
    fprintf(stderr, "[%s] %s (%d): %s\n", name, cat, (int)status, msg);
}

#define LOAD(T, f) T f = (T)dlsym(h, #f); if (!f) { fprintf(stderr, "missing %s\n", #f); return 2; }
#define CHECK(call) if ((call) > fmi2Warning) { fprintf(stderr, "%s failed\n", #call); return 3; }

int main(int argc, char **argv) {
    void *h;
    fmi2CallbackFunctions cb = {logger, calloc, free, NULL, NULL};
    fmi2ValueReference vin[64], vout[64];
    fmi2Real uin[64], y[64];
    size_t nin = 0, nout = 0;
    int i, sep = 0;
    double t = 0.0, t_end, step;
    fmi2Component c;
    if (argc < 5) return 1;
    h = dlopen(argv[1], RTLD_NOW | RTLD_LOCAL);
    if (!h) { fprintf(stderr, "%s\n", dlerror()); return 2; }
    t_end = atof(argv[3]);
    step = atof(argv[4]);
    for (i = 5; i < argc; i++) {
        if (strcmp(argv[i], "--") == 0) { sep = 1; continue; }
        if (!sep) { vin[nin] = (fmi2ValueReference)atoi(argv[i]); uin[nin++] = atof(strchr(argv[i], '=') + 1); }
        else vout[nout++] = (fmi2ValueReference)atoi(argv[i]);
    }
    LOAD(fmi2InstantiateTYPE *, fmi2Instantiate)
    LOAD(fmi2SetupExperimentTYPE *, fmi2SetupExperiment)
    LOAD(fmi2EnterInitializationModeTYPE *, fmi2EnterInitializationMode)
    LOAD(fmi2ExitInitializationModeTYPE *, fmi2ExitInitializationMode)
    LOAD(fmi2SetRealTYPE *, fmi2SetReal)
    LOAD(fmi2GetRealTYPE *, fmi2GetReal)
    LOAD(fmi2DoStepTYPE *, fmi2DoStep)
    LOAD(fmi2TerminateTYPE *, fmi2Terminate)
    LOAD(fmi2FreeInstanceTYPE *, fmi2FreeInstance)
    c = fmi2Instantiate("plain", fmi2CoSimulation, argv[2], "file:///tmp", &cb, fmi2False, fmi2False);
    if (!c) return 4;
    CHECK(fmi2SetupExperiment(c, fmi2False, 0.0, 0.0, fmi2True, t_end))
    CHECK(fmi2EnterInitializationMode(c))
    CHECK(fmi2SetReal(c, vin, nin, uin))
    CHECK(fmi2ExitInitializationMode(c))
    while (t < t_end - 0.5 * step) {
        CHECK(fmi2SetReal(c, vin, nin, uin))
        CHECK(fmi2DoStep(c, t, step, fmi2True))
        t += step;
    }
    CHECK(fmi2GetReal(c, vout, nout, y))
    for (i = 0; i < (int)nout; i++) printf("%.17g\n", y[i]);
    CHECK(fmi2Terminate(c))
    fmi2FreeInstance(c);
    dlclose(h);
    return 0;
}
