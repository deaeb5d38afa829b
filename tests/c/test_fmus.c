/* Small FMI 2.0 Co-Simulation FMUs for the master's tests, one per MODEL_* macro:
 *
 *   MODEL_TYPED    every port type: real_out = real_in + offset, int_out = int_in + int_step,
 *                  enum_out = enum_in, bool_out = bool_in xor invert,
 *                  label_length = strlen(label); String input and output (direct feedthrough)
 *   MODEL_COUNTER  like the Reference FMUs' Stair: counter = 1 + the whole seconds elapsed;
 *                  when it reaches `limit` the FMU asks to end (fmi2Discard, fmi2Terminated)
 *   MODEL_PICKY    y = integral of u; a step longer than h_max is refused with fmi2Discard
 *                  (without asking to end), as an FMU with an internal step limit does
 *
 * Written for the tests, from the FMI 2.0 standard: one state struct, the value references
 * of the modelDescription that tests/fmu_fixtures.py writes, and the calls a master makes. */
#include <math.h>
#include <stdlib.h>
#include <string.h>

#include "fmi2Functions.h"

typedef struct {
    double time, real_in, offset, y, u, h_max;
    int int_in, int_step, enum_in, bool_in, invert, counter, limit, terminated;
    char label[64], str_in[64];
    int in_init;
    const fmi2CallbackFunctions *cb;
} State;

static fmi2Status fail(State *s, const char *msg) {
    if (s && s->cb && s->cb->logger)
        s->cb->logger(s->cb->componentEnvironment, "test", fmi2Error, "logStatusError", msg);
    return fmi2Error;
}

const char *fmi2GetTypesPlatform(void) { return fmi2TypesPlatform; }
const char *fmi2GetVersion(void) { return fmi2Version; }
fmi2Status fmi2SetDebugLogging(fmi2Component c, fmi2Boolean on, size_t n, const fmi2String cat[]) {
    (void)c; (void)on; (void)n; (void)cat;
    return fmi2OK;
}

static void defaults(State *s) {
    const fmi2CallbackFunctions *cb = s->cb;
    memset(s, 0, sizeof *s);
    s->cb = cb;
    s->int_step = 1, s->enum_in = 1, s->counter = 1, s->limit = 5, s->h_max = 0.1;
    strcpy(s->label, "abc");
    strcpy(s->str_in, "hello");
}

fmi2Component fmi2Instantiate(fmi2String name, fmi2Type type, fmi2String guid, fmi2String resources,
                              const fmi2CallbackFunctions *cb, fmi2Boolean visible, fmi2Boolean logging) {
    (void)name; (void)guid; (void)resources; (void)visible; (void)logging;
    if (type != fmi2CoSimulation) return NULL;
    State *s = calloc(1, sizeof *s);
    if (!s) return NULL;
    s->cb = cb;
    defaults(s);
    return s;
}

void fmi2FreeInstance(fmi2Component c) { free(c); }

fmi2Status fmi2SetupExperiment(fmi2Component c, fmi2Boolean tol_defined, fmi2Real tol, fmi2Real start,
                               fmi2Boolean stop_defined, fmi2Real stop) {
    (void)tol_defined; (void)tol; (void)stop_defined; (void)stop;
    ((State *)c)->time = start;
    return fmi2OK;
}

fmi2Status fmi2EnterInitializationMode(fmi2Component c) { ((State *)c)->in_init = 1; return fmi2OK; }
fmi2Status fmi2ExitInitializationMode(fmi2Component c) { ((State *)c)->in_init = 0; return fmi2OK; }
fmi2Status fmi2Terminate(fmi2Component c) { (void)c; return fmi2OK; }
fmi2Status fmi2Reset(fmi2Component c) { defaults((State *)c); return fmi2OK; }

fmi2Status fmi2GetReal(fmi2Component c, const fmi2ValueReference vr[], size_t n, fmi2Real v[]) {
    State *s = c;
    for (size_t k = 0; k < n; k++) {
        switch (vr[k]) {
        case 0: v[k] = s->real_in; break;
        case 1: v[k] = s->real_in + s->offset; break;
        case 8: v[k] = s->offset; break;
        case 20: v[k] = s->y; break;
        case 21: v[k] = s->u; break;
        case 22: v[k] = s->h_max; break;
        default: return fail(s, "fmi2GetReal: unknown value reference");
        }
    }
    return fmi2OK;
}

fmi2Status fmi2SetReal(fmi2Component c, const fmi2ValueReference vr[], size_t n, const fmi2Real v[]) {
    State *s = c;
    for (size_t k = 0; k < n; k++) {
        switch (vr[k]) {
        case 0: s->real_in = v[k]; break;
        case 8: s->offset = v[k]; break;
        case 21: s->u = v[k]; break;
        case 22: s->h_max = v[k]; break;
        default: return fail(s, "fmi2SetReal: not a settable Real");
        }
    }
    return fmi2OK;
}

fmi2Status fmi2GetInteger(fmi2Component c, const fmi2ValueReference vr[], size_t n, fmi2Integer v[]) {
    State *s = c;
    for (size_t k = 0; k < n; k++) {
        switch (vr[k]) {
        case 2: v[k] = s->int_in; break;
        case 3: v[k] = s->int_in + s->int_step; break;
        case 4: v[k] = s->enum_in; break;
        case 5: v[k] = s->enum_in; break;
        case 9: v[k] = s->int_step; break;
        case 12: v[k] = (fmi2Integer)strlen(s->label); break;
        case 30: v[k] = s->counter; break;
        case 31: v[k] = s->limit; break;
        default: return fail(s, "fmi2GetInteger: unknown value reference");
        }
    }
    return fmi2OK;
}

fmi2Status fmi2SetInteger(fmi2Component c, const fmi2ValueReference vr[], size_t n, const fmi2Integer v[]) {
    State *s = c;
    for (size_t k = 0; k < n; k++) {
        switch (vr[k]) {
        case 2: s->int_in = v[k]; break;
        case 4:
            if (v[k] < 1 || v[k] > 3) return fail(s, "fmi2SetInteger: enum_in must be 1, 2 or 3");
            s->enum_in = v[k];
            break;
        case 9: s->int_step = v[k]; break;
        case 31: s->limit = v[k]; break;
        default: return fail(s, "fmi2SetInteger: not a settable Integer");
        }
    }
    return fmi2OK;
}

fmi2Status fmi2GetBoolean(fmi2Component c, const fmi2ValueReference vr[], size_t n, fmi2Boolean v[]) {
    State *s = c;
    for (size_t k = 0; k < n; k++) {
        switch (vr[k]) {
        case 6: v[k] = s->bool_in; break;
        case 7: v[k] = s->bool_in != s->invert; break;
        case 10: v[k] = s->invert; break;
        default: return fail(s, "fmi2GetBoolean: unknown value reference");
        }
    }
    return fmi2OK;
}

fmi2Status fmi2SetBoolean(fmi2Component c, const fmi2ValueReference vr[], size_t n, const fmi2Boolean v[]) {
    State *s = c;
    for (size_t k = 0; k < n; k++) {
        switch (vr[k]) {
        case 6: s->bool_in = v[k] != 0; break;
        case 10: s->invert = v[k] != 0; break;
        default: return fail(s, "fmi2SetBoolean: not a settable Boolean");
        }
    }
    return fmi2OK;
}

fmi2Status fmi2GetString(fmi2Component c, const fmi2ValueReference vr[], size_t n, fmi2String v[]) {
    State *s = c;
    for (size_t k = 0; k < n; k++) {
        switch (vr[k]) {
        case 11: v[k] = s->label; break;
        case 13: case 14: v[k] = s->str_in; break;
        default: return fail(s, "fmi2GetString: unknown value reference");
        }
    }
    return fmi2OK;
}

fmi2Status fmi2SetString(fmi2Component c, const fmi2ValueReference vr[], size_t n, const fmi2String v[]) {
    State *s = c;
    for (size_t k = 0; k < n; k++) {
        char *dst = vr[k] == 11 ? s->label : vr[k] == 13 ? s->str_in : NULL;
        if (!dst) return fail(s, "fmi2SetString: not a settable String");
        if (strlen(v[k]) >= sizeof s->label) return fail(s, "fmi2SetString: string too long");
        strcpy(dst, v[k]);
    }
    return fmi2OK;
}

fmi2Status fmi2DoStep(fmi2Component c, fmi2Real t, fmi2Real h, fmi2Boolean no_prior) {
    State *s = c;
    (void)no_prior;
    if (s->in_init) return fail(s, "fmi2DoStep in initialization mode");
    if (fabs(t - s->time) > 1e-9) return fail(s, "fmi2DoStep: wrong communication point");
#if defined(MODEL_COUNTER)
    const double end = t + h;
    double next = floor(s->time + 1e-9) + 1.0;
    while (next <= end + 1e-9) {
        s->time = next;
        s->counter++;
        if (s->counter >= s->limit) {
            s->terminated = 1;
            return fmi2Discard;
        }
        next += 1.0;
    }
    s->time = end;
#elif defined(MODEL_PICKY)
    if (h > s->h_max * (1 + 1e-12)) return fmi2Discard;
    s->y += s->u * h;
    s->time = t + h;
#else
    s->time = t + h;
#endif
    return fmi2OK;
}

fmi2Status fmi2CancelStep(fmi2Component c) { (void)c; return fmi2Error; }

fmi2Status fmi2GetStatus(fmi2Component c, const fmi2StatusKind k, fmi2Status *v) {
    (void)k; (void)v;
    return fail(c, "fmi2GetStatus: no asynchronous steps");
}

fmi2Status fmi2GetRealStatus(fmi2Component c, const fmi2StatusKind k, fmi2Real *v) {
    if (k != fmi2LastSuccessfulTime) return fail(c, "fmi2GetRealStatus: only fmi2LastSuccessfulTime");
    *v = ((State *)c)->time;
    return fmi2OK;
}

fmi2Status fmi2GetIntegerStatus(fmi2Component c, const fmi2StatusKind k, fmi2Integer *v) {
    (void)k; (void)v;
    return fail(c, "fmi2GetIntegerStatus: no such status");
}

fmi2Status fmi2GetBooleanStatus(fmi2Component c, const fmi2StatusKind k, fmi2Boolean *v) {
    if (k != fmi2Terminated) return fail(c, "fmi2GetBooleanStatus: only fmi2Terminated");
    *v = ((State *)c)->terminated;
    return fmi2OK;
}

fmi2Status fmi2GetStringStatus(fmi2Component c, const fmi2StatusKind k, fmi2String *v) {
    (void)k; (void)v;
    return fail(c, "fmi2GetStringStatus: no such status");
}

fmi2Status fmi2GetFMUstate(fmi2Component c, fmi2FMUstate *state) {
    if (!*state) *state = malloc(sizeof(State));
    if (!*state) return fail(c, "fmi2GetFMUstate: out of memory");
    memcpy(*state, c, sizeof(State));
    return fmi2OK;
}

fmi2Status fmi2SetFMUstate(fmi2Component c, fmi2FMUstate state) {
    memcpy(c, state, sizeof(State));
    return fmi2OK;
}

fmi2Status fmi2FreeFMUstate(fmi2Component c, fmi2FMUstate *state) {
    (void)c;
    free(*state);
    *state = NULL;
    return fmi2OK;
}

fmi2Status fmi2SerializedFMUstateSize(fmi2Component c, fmi2FMUstate state, size_t *size) {
    (void)state; (void)size;
    return fail(c, "not serializable");
}

fmi2Status fmi2SerializeFMUstate(fmi2Component c, fmi2FMUstate state, fmi2Byte bytes[], size_t size) {
    (void)state; (void)bytes; (void)size;
    return fail(c, "not serializable");
}

fmi2Status fmi2DeSerializeFMUstate(fmi2Component c, const fmi2Byte bytes[], size_t size, fmi2FMUstate *state) {
    (void)bytes; (void)size; (void)state;
    return fail(c, "not serializable");
}

fmi2Status fmi2GetDirectionalDerivative(fmi2Component c, const fmi2ValueReference u[], size_t nu,
                                        const fmi2ValueReference z[], size_t nz, const fmi2Real du[],
                                        fmi2Real dz[]) {
    (void)u; (void)nu; (void)z; (void)nz; (void)du; (void)dz;
    return fail(c, "no directional derivatives");
}

fmi2Status fmi2SetRealInputDerivatives(fmi2Component c, const fmi2ValueReference vr[], size_t n,
                                       const fmi2Integer order[], const fmi2Real v[]) {
    (void)vr; (void)n; (void)order; (void)v;
    return fail(c, "no input derivatives");
}

fmi2Status fmi2GetRealOutputDerivatives(fmi2Component c, const fmi2ValueReference vr[], size_t n,
                                        const fmi2Integer order[], fmi2Real v[]) {
    (void)vr; (void)n; (void)order; (void)v;
    return fail(c, "no output derivatives");
}
