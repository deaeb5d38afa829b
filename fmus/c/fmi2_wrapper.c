/* FMI 2.0 Co-Simulation + Model Exchange wrapper, shared by every generated model.
 *
 * The model supplies an explicit ODE der(x) = f(t,x,u,p) and algebraic outputs
 * z = g(t,x,u,p) as CasADi-generated C (see model_interface.h). This file adds the FMI
 * state machine, value access, FMU state save/restore and serialization, directional
 * derivatives, and a fixed-step RK4 solver for Co-Simulation (inputs held over a step,
 * substep <= solver_max_step).
 */
#include <math.h>
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "fmi2Functions.h"
#include "model_interface.h"

#define NR (2 * MDL_NX + MDL_NU + MDL_NZ + MDL_NP + 1)
#define OFF_X 0
#define OFF_DX (MDL_NX)
#define OFF_U (2 * MDL_NX)
#define OFF_Z (2 * MDL_NX + MDL_NU)
#define OFF_P (2 * MDL_NX + MDL_NU + MDL_NZ)
#define OFF_MAXSTEP (NR - 1)

/* Mode bits, as in the FMI 2.0 state machine. */
enum {
    M_INSTANTIATED = 1 << 0,
    M_INIT = 1 << 1,
    M_STEP = 1 << 2,       /* CS: slaveInitialized */
    M_EVENT = 1 << 3,      /* ME */
    M_CONT = 1 << 4,       /* ME: continuous-time mode */
    M_TERMINATED = 1 << 5,
    M_ERROR = 1 << 6,
    M_FATAL = 1 << 7
};
#define M_ANY_BUT_FATAL (M_INSTANTIATED | M_INIT | M_STEP | M_EVENT | M_CONT | M_TERMINATED | M_ERROR)
#define M_RUNNING (M_STEP | M_EVENT | M_CONT)

typedef struct {
    fmi2CallbackFunctions cb;
    char *name;
    fmi2Type type;
    int mode;
    int logging;
    double time;
    double *r;
    int dirty_p;  /* calculated parameters need recomputing */
    int dirty_z;  /* der(x) and z need recomputing */
    int dirty_x0; /* calculated state starts need recomputing (before init ends) */
    /* CasADi work memory, sized for the largest function */
    const double **arg;
    double **res;
    mdl_int *iw;
    double *w;
    double *k, *xs, *jac; /* RK4 stages (4*NX), stage state (NX), Jacobian nonzeros */
} Instance;

#define STATE_MAGIC 0x43435250u /* "CCRP" */
typedef struct {
    unsigned magic;
    int nr;
    int mode;
    int dirty_p, dirty_z, dirty_x0;
    double time;
    double r[1]; /* NR values follow */
} SavedState;
#define SAVED_SIZE (sizeof(SavedState) + (NR - 1) * sizeof(double))

/* The modes in which each function may be called (FMI 2.0, sections 4.2.4 and 3.2.3):
 * one table, checked by CHECK_MODE at the top of each function. */
#define MASK_fmi2SetDebugLogging                M_ANY_BUT_FATAL
#define MASK_fmi2SetupExperiment                M_INSTANTIATED
#define MASK_fmi2EnterInitializationMode        M_INSTANTIATED
#define MASK_fmi2ExitInitializationMode         M_INIT
#define MASK_fmi2Terminate                      (M_RUNNING | M_ERROR)
#define MASK_fmi2Reset                          M_ANY_BUT_FATAL
#define MASK_fmi2GetReal                        (M_INIT | M_RUNNING | M_TERMINATED | M_ERROR)
#define MASK_fmi2SetReal                        (M_INSTANTIATED | M_INIT | M_RUNNING)
#define MASK_fmi2GetInteger                     (M_INIT | M_RUNNING | M_TERMINATED | M_ERROR)
#define MASK_fmi2SetInteger                     (M_INSTANTIATED | M_INIT | M_RUNNING)
#define MASK_fmi2GetBoolean                     (M_INIT | M_RUNNING | M_TERMINATED | M_ERROR)
#define MASK_fmi2SetBoolean                     (M_INSTANTIATED | M_INIT | M_RUNNING)
#define MASK_fmi2GetString                      (M_INIT | M_RUNNING | M_TERMINATED | M_ERROR)
#define MASK_fmi2SetString                      (M_INSTANTIATED | M_INIT | M_RUNNING)
#define MASK_fmi2GetFMUstate                    M_ANY_BUT_FATAL
#define MASK_fmi2SetFMUstate                    M_ANY_BUT_FATAL
#define MASK_fmi2FreeFMUstate                   M_ANY_BUT_FATAL
#define MASK_fmi2SerializedFMUstateSize         M_ANY_BUT_FATAL
#define MASK_fmi2SerializeFMUstate              M_ANY_BUT_FATAL
#define MASK_fmi2DeSerializeFMUstate            M_ANY_BUT_FATAL
#define MASK_fmi2GetDirectionalDerivative       (M_INIT | M_RUNNING | M_TERMINATED)
#define MASK_fmi2SetRealInputDerivatives        (M_INSTANTIATED | M_INIT | M_STEP)
#define MASK_fmi2GetRealOutputDerivatives       (M_STEP | M_TERMINATED | M_ERROR)
#define MASK_fmi2DoStep                         M_STEP
#define MASK_fmi2CancelStep                     M_STEP
#define MASK_fmi2GetStatus                      (M_STEP | M_TERMINATED | M_ERROR)
#define MASK_fmi2GetRealStatus                  (M_STEP | M_TERMINATED | M_ERROR)
#define MASK_fmi2GetIntegerStatus               (M_STEP | M_TERMINATED | M_ERROR)
#define MASK_fmi2GetBooleanStatus               (M_STEP | M_TERMINATED | M_ERROR)
#define MASK_fmi2GetStringStatus                (M_STEP | M_TERMINATED | M_ERROR)
#define MASK_fmi2EnterEventMode                 (M_EVENT | M_CONT)
#define MASK_fmi2NewDiscreteStates              M_EVENT
#define MASK_fmi2EnterContinuousTimeMode        M_EVENT
#define MASK_fmi2CompletedIntegratorStep        M_CONT
#define MASK_fmi2SetTime                        (M_EVENT | M_CONT)
#define MASK_fmi2SetContinuousStates            M_CONT
#define MASK_fmi2GetDerivatives                 (M_EVENT | M_CONT | M_TERMINATED | M_ERROR)
#define MASK_fmi2GetEventIndicators             (M_INIT | M_EVENT | M_CONT | M_TERMINATED | M_ERROR)
#define MASK_fmi2GetContinuousStates            (M_INIT | M_EVENT | M_CONT | M_TERMINATED | M_ERROR)
#define MASK_fmi2GetNominalsOfContinuousStates  M_ANY_BUT_FATAL
#define CHECK_MODE(c, F) bad_mode((c), "fmi2" #F, MASK_fmi2##F)

static const char *CATEGORIES[] = {"logEvents", "logStatusWarning", "logStatusError", "logAll"};
#define N_CATEGORIES 4

/* ------------------------------------------------------------------ logging -- */

static void logmsg(Instance *c, fmi2Status status, const char *category, const char *fmt, ...) {
    char buf[1024];
    va_list ap;
    if (!c || !c->cb.logger) return;
    if (status == fmi2OK && !c->logging) return;
    va_start(ap, fmt);
    vsnprintf(buf, sizeof buf, fmt, ap);
    va_end(ap);
    c->cb.logger(c->cb.componentEnvironment, c->name ? c->name : "?", status, category, buf);
}

#define ERR(c, ...) (logmsg((c), fmi2Error, "logStatusError", __VA_ARGS__), (c)->mode = M_ERROR, fmi2Error)

static int bad_mode(Instance *c, const char *fn, int allowed) {
    if (!c) return 1;
    if (c->mode & allowed) return 0;
    logmsg(c, fmi2Error, "logStatusError", "%s must not be called in the current state (mode 0x%x)", fn, c->mode);
    c->mode = M_ERROR;
    return 1;
}

/* ------------------------------------------------------------------- model --- */

static void *c_alloc(Instance *c, size_t n, size_t size) {
    return c->cb.allocateMemory ? c->cb.allocateMemory(n, size) : calloc(n, size);
}
static void c_free(Instance *c, void *p) {
    if (!p) return;
    if (c->cb.freeMemory) c->cb.freeMemory(p); else free(p);
}

/* The Jacobian's nonzeros, and one entry of it (0 where the pattern has none). CasADi's
 * compact pattern: {nrow, ncol, 1} when dense (column-major), else {nrow, ncol,
 * colind[ncol+1], row[nnz]} (colind[0] = 0). */
static int jac_dense(const mdl_int *sp) { return sp[2] == 1; }
static mdl_int jac_nnz(void) {
    const mdl_int *sp = mdl_jac_sparsity_out(0);
    return jac_dense(sp) ? sp[0] * sp[1] : sp[2 + sp[1]];
}
static double jac_entry(const Instance *c, int row, int col) {
    const mdl_int *sp = mdl_jac_sparsity_out(0);
    const mdl_int *colind = sp + 2, *rows = sp + 3 + sp[1];
    mdl_int lo, hi;
    if (jac_dense(sp)) return c->jac[(mdl_int)col * sp[0] + row];
    lo = colind[col];
    hi = colind[col + 1];
    while (lo < hi) { /* rows are sorted within a column */
        mdl_int mid = lo + (hi - lo) / 2;
        if (rows[mid] < row) lo = mid + 1; else hi = mid;
    }
    return lo < colind[col + 1] && rows[lo] == row ? c->jac[lo] : 0.0;
}

static void call(Instance *c, mdl_eval_t f, double t, const double *x, double *out) {
    c->arg[0] = &t;
    c->arg[1] = x;
    c->arg[2] = c->r + OFF_U;
    c->arg[3] = c->r + OFF_P;
    c->res[0] = out;
    f(c->arg, c->res, c->iw, c->w, 0);
}

static void update_params(Instance *c) {
    if (!c->dirty_p) return;
    if (MDL_NP > MDL_NP_IND) call(c, mdl_pcalc, c->time, c->r + OFF_X, c->r + OFF_P + MDL_NP_IND);
    c->dirty_p = 0;
}

static void update_x0(Instance *c) {
    double x0[MDL_NX > 0 ? MDL_NX : 1];
    int i;
    if (!c->dirty_x0) return;
    update_params(c);
    if (MDL_NX > 0) {
        call(c, mdl_x0, c->time, c->r + OFF_X, x0);
        for (i = 0; i < MDL_NX; i++)
            if (MDL_X_CALC[i]) c->r[OFF_X + i] = x0[i];
    }
    c->dirty_x0 = 0;
    c->dirty_z = 1;
}

static void update_outputs(Instance *c) {
    if (c->mode & (M_INSTANTIATED | M_INIT)) update_x0(c);
    update_params(c);
    if (!c->dirty_z) return;
    if (MDL_NX > 0) call(c, mdl_f, c->time, c->r + OFF_X, c->r + OFF_DX);
    if (MDL_NZ > 0) call(c, mdl_g, c->time, c->r + OFF_X, c->r + OFF_Z);
    c->dirty_z = 0;
}

static void reset_values(Instance *c) {
    int i;
    for (i = 0; i < NR; i++) c->r[i] = 0.0;
    for (i = 0; i < MDL_NX; i++) c->r[OFF_X + i] = MDL_X_START[i];
    for (i = 0; i < MDL_NU; i++) c->r[OFF_U + i] = MDL_U_START[i];
    for (i = 0; i < MDL_NP_IND; i++) c->r[OFF_P + i] = MDL_P_START[i];
    c->r[OFF_MAXSTEP] = MDL_MAX_STEP_DEFAULT;
    c->time = 0.0;
    c->dirty_p = c->dirty_z = c->dirty_x0 = 1;
}

/* ------------------------------------------------------------- inquiry/setup --- */

const char *fmi2GetTypesPlatform(void) { return fmi2TypesPlatform; }
const char *fmi2GetVersion(void) { return fmi2Version; }

fmi2Status fmi2SetDebugLogging(fmi2Component comp, fmi2Boolean loggingOn, size_t n, const fmi2String cats[]) {
    Instance *c = (Instance *)comp;
    size_t i;
    int j, ok;
    if (CHECK_MODE(c, SetDebugLogging)) return fmi2Error;
    for (i = 0; i < n; i++) {
        ok = 0;
        for (j = 0; j < N_CATEGORIES; j++)
            if (cats[i] && strcmp(cats[i], CATEGORIES[j]) == 0) ok = 1;
        if (!ok) {
            logmsg(c, fmi2Error, "logStatusError", "fmi2SetDebugLogging: unknown log category '%s'", cats[i] ? cats[i] : "(null)");
            return fmi2Error;
        }
    }
    c->logging = loggingOn ? 1 : 0;
    return fmi2OK;
}

static int work_max(mdl_work_t fn, mdl_int *a, mdl_int *r, mdl_int *iw, mdl_int *w) {
    mdl_int sa, sr, si, sw;
    fn(&sa, &sr, &si, &sw);
    if (sa > *a) *a = sa;
    if (sr > *r) *r = sr;
    if (si > *iw) *iw = si;
    if (sw > *w) *w = sw;
    return 0;
}

fmi2Component fmi2Instantiate(fmi2String name, fmi2Type type, fmi2String guid, fmi2String resources,
                              const fmi2CallbackFunctions *functions, fmi2Boolean visible, fmi2Boolean loggingOn) {
    Instance tmp, *c;
    mdl_int na = 4, nres = 1, niw = 0, nw = 0;
    (void)resources;
    (void)visible;
    memset(&tmp, 0, sizeof tmp);
    if (functions) tmp.cb = *functions;
    tmp.name = (char *)(name ? name : "?");
    tmp.logging = 1;
    if (!name || !*name) {
        logmsg(&tmp, fmi2Error, "logStatusError", "fmi2Instantiate: instanceName must be a non-empty string");
        return NULL;
    }
    if (!guid || strcmp(guid, MDL_GUID) != 0) {
        logmsg(&tmp, fmi2Error, "logStatusError", "fmi2Instantiate: GUID '%s' does not match this FMU's '%s' (modelDescription.xml and binary disagree)",
               guid ? guid : "(null)", MDL_GUID);
        return NULL;
    }
    if (type != fmi2ModelExchange && type != fmi2CoSimulation) {
        logmsg(&tmp, fmi2Error, "logStatusError", "fmi2Instantiate: unknown fmuType %d", (int)type);
        return NULL;
    }
#ifdef MDL_DISCRETE
    if (type != fmi2CoSimulation) {
        logmsg(&tmp, fmi2Error, "logStatusError", "fmi2Instantiate: this FMU is a discrete-time model: Co-Simulation only");
        return NULL;
    }
#endif
    c = (Instance *)c_alloc(&tmp, 1, sizeof(Instance));
    if (!c) return NULL;
    *c = tmp;
    c->name = (char *)c_alloc(c, strlen(name) + 1, 1);
    if (c->name) strcpy(c->name, name);
    c->type = type;
    c->logging = loggingOn ? 1 : 0;
    work_max(mdl_f_work, &na, &nres, &niw, &nw);
    work_max(mdl_g_work, &na, &nres, &niw, &nw);
    work_max(mdl_jac_work, &na, &nres, &niw, &nw);
    work_max(mdl_pcalc_work, &na, &nres, &niw, &nw);
    work_max(mdl_x0_work, &na, &nres, &niw, &nw);
#ifdef MDL_DISCRETE
    work_max(mdl_map_work, &na, &nres, &niw, &nw);
#endif
    c->arg = (const double **)c_alloc(c, (size_t)na, sizeof(double *));
    c->res = (double **)c_alloc(c, (size_t)nres, sizeof(double *));
    c->iw = (mdl_int *)c_alloc(c, (size_t)(niw > 0 ? niw : 1), sizeof(mdl_int));
    c->w = (double *)c_alloc(c, (size_t)(nw > 0 ? nw : 1), sizeof(double));
    c->r = (double *)c_alloc(c, NR, sizeof(double));
    c->k = (double *)c_alloc(c, (size_t)(4 * MDL_NX + 2 * MDL_NZ + 1), sizeof(double));
    c->xs = (double *)c_alloc(c, (size_t)(MDL_NX + 1), sizeof(double));
    c->jac = (double *)c_alloc(c, (size_t)(jac_nnz() + 1), sizeof(double));
    if (!c->name || !c->arg || !c->res || !c->iw || !c->w || !c->r || !c->k || !c->xs || !c->jac) {
        logmsg(c, fmi2Error, "logStatusError", "fmi2Instantiate: out of memory");
        fmi2FreeInstance(c); /* frees what was allocated */
        return NULL;
    }
    reset_values(c);
    c->mode = M_INSTANTIATED;
    return (fmi2Component)c;
}

void fmi2FreeInstance(fmi2Component comp) {
    Instance *c = (Instance *)comp;
    if (!c) return;
    c_free(c, (void *)c->arg);
    c_free(c, c->res);
    c_free(c, c->iw);
    c_free(c, c->w);
    c_free(c, c->r);
    c_free(c, c->k);
    c_free(c, c->xs);
    c_free(c, c->jac);
    c_free(c, c->name);
    c_free(c, c);
}

fmi2Status fmi2SetupExperiment(fmi2Component comp, fmi2Boolean tolDefined, fmi2Real tol, fmi2Real startTime,
                               fmi2Boolean stopDefined, fmi2Real stopTime) {
    Instance *c = (Instance *)comp;
    (void)tolDefined;
    (void)tol;
    if (CHECK_MODE(c, SetupExperiment)) return fmi2Error;
    if (stopDefined && stopTime < startTime)
        return ERR(c, "fmi2SetupExperiment: stopTime %g is before startTime %g", stopTime, startTime);
    c->time = startTime;
    c->dirty_z = 1;
    return fmi2OK;
}

fmi2Status fmi2EnterInitializationMode(fmi2Component comp) {
    Instance *c = (Instance *)comp;
    if (CHECK_MODE(c, EnterInitializationMode)) return fmi2Error;
    c->mode = M_INIT;
    return fmi2OK;
}

fmi2Status fmi2ExitInitializationMode(fmi2Component comp) {
    Instance *c = (Instance *)comp;
    int i;
    if (CHECK_MODE(c, ExitInitializationMode)) return fmi2Error;
    update_outputs(c);
    for (i = 0; i < NR; i++)
        if (!isfinite(c->r[i]))
            return ERR(c, "fmi2ExitInitializationMode: '%s' is not finite after initialization (check parameters)", MDL_NAMES[i]);
    c->mode = c->type == fmi2CoSimulation ? M_STEP : M_EVENT;
    return fmi2OK;
}

fmi2Status fmi2Terminate(fmi2Component comp) {
    Instance *c = (Instance *)comp;
    if (CHECK_MODE(c, Terminate)) return fmi2Error;
    c->mode = M_TERMINATED;
    return fmi2OK;
}

fmi2Status fmi2Reset(fmi2Component comp) {
    Instance *c = (Instance *)comp;
    if (CHECK_MODE(c, Reset)) return fmi2Error;
    reset_values(c);
    c->mode = M_INSTANTIATED;
    return fmi2OK;
}

/* ------------------------------------------------------------- value access --- */

enum { K_STATE, K_DER, K_INPUT, K_LOCAL, K_PARAM, K_CALCPARAM, K_SOLVER };

static int kind_of(int i) {
    if (i < OFF_DX) return K_STATE;
    if (i < OFF_U) return K_DER;
    if (i < OFF_Z) return K_INPUT;
    if (i < OFF_P) return K_LOCAL;
    if (i < OFF_P + MDL_NP_IND) return K_PARAM;
    if (i < OFF_MAXSTEP) return K_CALCPARAM;
    return K_SOLVER;
}

static int real_vr_ok(Instance *c, const char *fn, fmi2ValueReference vr) {
    if (vr >= (fmi2ValueReference)NR || ((kind_of((int)vr) == K_PARAM || kind_of((int)vr) == K_CALCPARAM) &&
                                             MDL_P_TYPE[vr - OFF_P] != MDL_T_REAL)) {
        logmsg(c, fmi2Error, "logStatusError", "%s: %u is not the value reference of a Real variable", fn, (unsigned)vr);
        c->mode = M_ERROR;
        return 0;
    }
    return 1;
}

fmi2Status fmi2GetReal(fmi2Component comp, const fmi2ValueReference vr[], size_t n, fmi2Real value[]) {
    Instance *c = (Instance *)comp;
    size_t i;
    if (CHECK_MODE(c, GetReal)) return fmi2Error;
    if (n && (!vr || !value)) return ERR(c, "fmi2GetReal: NULL array");
    update_outputs(c);
    for (i = 0; i < n; i++) {
        if (!real_vr_ok(c, "fmi2GetReal", vr[i])) return fmi2Error;
        value[i] = c->r[vr[i]];
    }
    return fmi2OK;
}

static fmi2Status set_one(Instance *c, const char *fn, int idx, double v) {
    int k = kind_of(idx);
    int before_init = c->mode & (M_INSTANTIATED | M_INIT);
    switch (k) {
    case K_INPUT:
        break;
    case K_PARAM:
    case K_SOLVER:
        if (!(c->mode & (M_INSTANTIATED | M_INIT | M_STEP | M_EVENT)))
            return ERR(c, "%s: parameter '%s' can only be set before initialization, in step mode (CS) or event mode (ME)", fn, MDL_NAMES[idx]);
        if (k == K_SOLVER && !(v > 0.0 && isfinite(v)))
            return ERR(c, "%s: solver_max_step must be a positive number of seconds (got %g)", fn, v);
        if (k == K_PARAM && !(v >= MDL_P_MIN[idx - OFF_P] && v <= MDL_P_MAX[idx - OFF_P]))
            return ERR(c, "%s: parameter '%s' = %g is outside its range [%g, %g] (the min and max of the "
                       "modelDescription)", fn, MDL_NAMES[idx], v, MDL_P_MIN[idx - OFF_P], MDL_P_MAX[idx - OFF_P]);
        c->dirty_p = 1;
        if (before_init) c->dirty_x0 = 1;
        break;
    case K_STATE:
        if (!(c->mode & M_INSTANTIATED) || MDL_X_CALC[idx - OFF_X])
            return ERR(c, "%s: state '%s' can only be given a start value before initialization%s", fn, MDL_NAMES[idx],
                       MDL_X_CALC[idx - OFF_X] ? " (and this one is calculated from parameters)" : "");
        break;
    default:
        return ERR(c, "%s: '%s' is %s and cannot be set", fn, MDL_NAMES[idx],
                   k == K_DER ? "a derivative" : k == K_LOCAL ? "computed by the model (output or local)" : "a calculated parameter");
    }
    c->r[idx] = v;
#ifdef MDL_DISCRETE
    /* A discrete model's outputs after a step are that step's (ModelStructure: no
       dependencies): a new input acts from the next step on. */
    if (k == K_INPUT && (c->mode & M_STEP)) return fmi2OK;
#endif
    c->dirty_z = 1;
    return fmi2OK;
}

fmi2Status fmi2SetReal(fmi2Component comp, const fmi2ValueReference vr[], size_t n, const fmi2Real value[]) {
    Instance *c = (Instance *)comp;
    size_t i;
    if (CHECK_MODE(c, SetReal)) return fmi2Error;
    if (n && (!vr || !value)) return ERR(c, "fmi2SetReal: NULL array");
    for (i = 0; i < n; i++) {
        if (!real_vr_ok(c, "fmi2SetReal", vr[i])) return fmi2Error;
        if (set_one(c, "fmi2SetReal", (int)vr[i], value[i]) != fmi2OK) return fmi2Error;
    }
    return fmi2OK;
}

static int param_vr(Instance *c, const char *fn, fmi2ValueReference vr, int count, const int *table) {
    if (vr >= (fmi2ValueReference)count) {
        logmsg(c, fmi2Error, "logStatusError", "%s: %u is not a value reference of this type (this FMU has %d)", fn, (unsigned)vr, count);
        c->mode = M_ERROR;
        return -1;
    }
    return OFF_P + table[vr];
}

fmi2Status fmi2GetInteger(fmi2Component comp, const fmi2ValueReference vr[], size_t n, fmi2Integer value[]) {
    Instance *c = (Instance *)comp;
    size_t i;
    int idx;
    if (CHECK_MODE(c, GetInteger)) return fmi2Error;
    if (n && (!vr || !value)) return ERR(c, "fmi2GetInteger: NULL array");
    for (i = 0; i < n; i++) {
        if ((idx = param_vr(c, "fmi2GetInteger", vr[i], MDL_N_INT, MDL_INT_P)) < 0) return fmi2Error;
        value[i] = (fmi2Integer)c->r[idx];
    }
    return fmi2OK;
}

fmi2Status fmi2SetInteger(fmi2Component comp, const fmi2ValueReference vr[], size_t n, const fmi2Integer value[]) {
    Instance *c = (Instance *)comp;
    size_t i;
    int idx;
    if (CHECK_MODE(c, SetInteger)) return fmi2Error;
    if (n && (!vr || !value)) return ERR(c, "fmi2SetInteger: NULL array");
    for (i = 0; i < n; i++) {
        if ((idx = param_vr(c, "fmi2SetInteger", vr[i], MDL_N_INT, MDL_INT_P)) < 0) return fmi2Error;
        if (set_one(c, "fmi2SetInteger", idx, (double)value[i]) != fmi2OK) return fmi2Error;
    }
    return fmi2OK;
}

fmi2Status fmi2GetBoolean(fmi2Component comp, const fmi2ValueReference vr[], size_t n, fmi2Boolean value[]) {
    Instance *c = (Instance *)comp;
    size_t i;
    int idx;
    if (CHECK_MODE(c, GetBoolean)) return fmi2Error;
    if (n && (!vr || !value)) return ERR(c, "fmi2GetBoolean: NULL array");
    for (i = 0; i < n; i++) {
        if ((idx = param_vr(c, "fmi2GetBoolean", vr[i], MDL_N_BOOL, MDL_BOOL_P)) < 0) return fmi2Error;
        value[i] = c->r[idx] != 0.0 ? fmi2True : fmi2False;
    }
    return fmi2OK;
}

fmi2Status fmi2SetBoolean(fmi2Component comp, const fmi2ValueReference vr[], size_t n, const fmi2Boolean value[]) {
    Instance *c = (Instance *)comp;
    size_t i;
    int idx;
    if (CHECK_MODE(c, SetBoolean)) return fmi2Error;
    if (n && (!vr || !value)) return ERR(c, "fmi2SetBoolean: NULL array");
    for (i = 0; i < n; i++) {
        if ((idx = param_vr(c, "fmi2SetBoolean", vr[i], MDL_N_BOOL, MDL_BOOL_P)) < 0) return fmi2Error;
        if (set_one(c, "fmi2SetBoolean", idx, value[i] ? 1.0 : 0.0) != fmi2OK) return fmi2Error;
    }
    return fmi2OK;
}

fmi2Status fmi2GetString(fmi2Component comp, const fmi2ValueReference vr[], size_t n, fmi2String value[]) {
    Instance *c = (Instance *)comp;
    (void)vr;
    (void)value;
    if (CHECK_MODE(c, GetString)) return fmi2Error;
    if (n > 0) return ERR(c, "fmi2GetString: this FMU has no String variables");
    return fmi2OK;
}

fmi2Status fmi2SetString(fmi2Component comp, const fmi2ValueReference vr[], size_t n, const fmi2String value[]) {
    Instance *c = (Instance *)comp;
    (void)vr;
    (void)value;
    if (CHECK_MODE(c, SetString)) return fmi2Error;
    if (n > 0) return ERR(c, "fmi2SetString: this FMU has no String variables");
    return fmi2OK;
}

/* -------------------------------------------------------------- FMU state --- */

fmi2Status fmi2GetFMUstate(fmi2Component comp, fmi2FMUstate *state) {
    Instance *c = (Instance *)comp;
    SavedState *s;
    if (CHECK_MODE(c, GetFMUstate)) return fmi2Error;
    if (!state) return ERR(c, "fmi2GetFMUstate: NULL state pointer");
    s = (SavedState *)*state;
    if (!s) {
        s = (SavedState *)c_alloc(c, 1, SAVED_SIZE);
        if (!s) return ERR(c, "fmi2GetFMUstate: out of memory");
    }
    s->magic = STATE_MAGIC;
    s->nr = NR;
    s->mode = c->mode;
    s->dirty_p = c->dirty_p;
    s->dirty_z = c->dirty_z;
    s->dirty_x0 = c->dirty_x0;
    s->time = c->time;
    memcpy(s->r, c->r, NR * sizeof(double));
    *state = (fmi2FMUstate)s;
    return fmi2OK;
}

static fmi2Status restore(Instance *c, const SavedState *s, const char *fn) {
    if (!s || s->magic != STATE_MAGIC || s->nr != NR)
        return ERR(c, "%s: not an FMU state of this model (%s)", fn, s ? "wrong layout" : "NULL");
    c->mode = s->mode;
    c->dirty_p = s->dirty_p;
    c->dirty_z = s->dirty_z;
    c->dirty_x0 = s->dirty_x0;
    c->time = s->time;
    memcpy(c->r, s->r, NR * sizeof(double));
    return fmi2OK;
}

fmi2Status fmi2SetFMUstate(fmi2Component comp, fmi2FMUstate state) {
    Instance *c = (Instance *)comp;
    if (CHECK_MODE(c, SetFMUstate)) return fmi2Error;
    return restore(c, (const SavedState *)state, "fmi2SetFMUstate");
}

fmi2Status fmi2FreeFMUstate(fmi2Component comp, fmi2FMUstate *state) {
    Instance *c = (Instance *)comp;
    if (CHECK_MODE(c, FreeFMUstate)) return fmi2Error;
    if (!state) return fmi2OK;
    c_free(c, *state);
    *state = NULL;
    return fmi2OK;
}

fmi2Status fmi2SerializedFMUstateSize(fmi2Component comp, fmi2FMUstate state, size_t *size) {
    Instance *c = (Instance *)comp;
    (void)state;
    if (CHECK_MODE(c, SerializedFMUstateSize)) return fmi2Error;
    if (!size) return ERR(c, "fmi2SerializedFMUstateSize: NULL size pointer");
    *size = SAVED_SIZE;
    return fmi2OK;
}

fmi2Status fmi2SerializeFMUstate(fmi2Component comp, fmi2FMUstate state, fmi2Byte bytes[], size_t size) {
    Instance *c = (Instance *)comp;
    const SavedState *s = (const SavedState *)state;
    if (CHECK_MODE(c, SerializeFMUstate)) return fmi2Error;
    if (!s || s->magic != STATE_MAGIC) return ERR(c, "fmi2SerializeFMUstate: not an FMU state of this model");
    if (size < SAVED_SIZE) return ERR(c, "fmi2SerializeFMUstate: buffer of %zu bytes is smaller than %zu", size, (size_t)SAVED_SIZE);
    memcpy(bytes, s, SAVED_SIZE);
    return fmi2OK;
}

fmi2Status fmi2DeSerializeFMUstate(fmi2Component comp, const fmi2Byte bytes[], size_t size, fmi2FMUstate *state) {
    Instance *c = (Instance *)comp;
    SavedState *s;
    if (CHECK_MODE(c, DeSerializeFMUstate)) return fmi2Error;
    if (!bytes || !state) return ERR(c, "fmi2DeSerializeFMUstate: NULL argument");
    if (size != SAVED_SIZE || ((const SavedState *)bytes)->magic != STATE_MAGIC || ((const SavedState *)bytes)->nr != NR)
        return ERR(c, "fmi2DeSerializeFMUstate: %zu bytes are not a serialized state of this model", size);
    s = (SavedState *)*state;
    if (!s) {
        s = (SavedState *)c_alloc(c, 1, SAVED_SIZE);
        if (!s) return ERR(c, "fmi2DeSerializeFMUstate: out of memory");
    }
    memcpy(s, bytes, SAVED_SIZE);
    *state = (fmi2FMUstate)s;
    return fmi2OK;
}

/* ------------------------------------------------------ directional derivative --- */

fmi2Status fmi2GetDirectionalDerivative(fmi2Component comp, const fmi2ValueReference vUnknown[], size_t nU,
                                        const fmi2ValueReference vKnown[], size_t nK, const fmi2Real dvKnown[],
                                        fmi2Real dvUnknown[]) {
    Instance *c = (Instance *)comp;
    size_t i, j;
    int row, col;
    if (CHECK_MODE(c, GetDirectionalDerivative)) return fmi2Error;
#ifdef MDL_DISCRETE
    return ERR(c, "fmi2GetDirectionalDerivative: not provided by this discrete-time model "
                  "(providesDirectionalDerivative=false)");
#endif
    if ((nU && (!vUnknown || !dvUnknown)) || (nK && (!vKnown || !dvKnown)))
        return ERR(c, "fmi2GetDirectionalDerivative: NULL array");
    if (c->mode & M_INIT) update_x0(c);
    update_params(c);
    call(c, mdl_jac, c->time, c->r + OFF_X, c->jac);
    for (i = 0; i < nU; i++) {
        int k = vUnknown[i] < (fmi2ValueReference)NR ? kind_of((int)vUnknown[i]) : -1;
        if (k == K_DER) row = (int)vUnknown[i] - OFF_DX;
        else if (k == K_LOCAL) row = MDL_NX + (int)vUnknown[i] - OFF_Z;
        else if (k == K_STATE) row = -1; /* a state that is an output: d x / d x = 1 */
        else return ERR(c, "fmi2GetDirectionalDerivative: unknown %u is not a state, derivative, output or local variable", (unsigned)vUnknown[i]);
        dvUnknown[i] = 0.0;
        for (j = 0; j < nK; j++) {
            int kk = vKnown[j] < (fmi2ValueReference)NR ? kind_of((int)vKnown[j]) : -1;
            if (kk == K_STATE) col = (int)vKnown[j] - OFF_X;
            else if (kk == K_INPUT) col = MDL_NX + (int)vKnown[j] - OFF_U;
            else return ERR(c, "fmi2GetDirectionalDerivative: known %u is not a state or input", (unsigned)vKnown[j]);
            if (row >= 0) dvUnknown[i] += jac_entry(c, row, col) * dvKnown[j];
            else if (vKnown[j] == vUnknown[i]) dvUnknown[i] += dvKnown[j];
        }
    }
    return fmi2OK;
}

/* -------------------------------------------------------------- Co-Simulation --- */

fmi2Status fmi2SetRealInputDerivatives(fmi2Component comp, const fmi2ValueReference vr[], size_t n,
                                       const fmi2Integer order[], const fmi2Real value[]) {
    Instance *c = (Instance *)comp;
    (void)vr;
    (void)order;
    (void)value;
    if (CHECK_MODE(c, SetRealInputDerivatives)) return fmi2Error;
    if (n == 0) return fmi2OK;
    return ERR(c, "fmi2SetRealInputDerivatives: not supported (canInterpolateInputs=false; inputs are held over a step)");
}

fmi2Status fmi2GetRealOutputDerivatives(fmi2Component comp, const fmi2ValueReference vr[], size_t n,
                                        const fmi2Integer order[], fmi2Real value[]) {
    Instance *c = (Instance *)comp;
    (void)vr;
    (void)order;
    (void)value;
    if (CHECK_MODE(c, GetRealOutputDerivatives)) return fmi2Error;
    if (n == 0) return fmi2OK;
    return ERR(c, "fmi2GetRealOutputDerivatives: not supported (maxOutputDerivativeOrder=0)");
}

static void rk4(Instance *c, double t, double h) {
    double *x = c->r + OFF_X, *k1 = c->k, *k2 = c->k + MDL_NX, *k3 = c->k + 2 * MDL_NX, *k4 = c->k + 3 * MDL_NX;
    int i;
    call(c, mdl_f, t, x, k1);
    for (i = 0; i < MDL_NX; i++) c->xs[i] = x[i] + 0.5 * h * k1[i];
    call(c, mdl_f, t + 0.5 * h, c->xs, k2);
    for (i = 0; i < MDL_NX; i++) c->xs[i] = x[i] + 0.5 * h * k2[i];
    call(c, mdl_f, t + 0.5 * h, c->xs, k3);
    for (i = 0; i < MDL_NX; i++) c->xs[i] = x[i] + h * k3[i];
    call(c, mdl_f, t + h, c->xs, k4);
    for (i = 0; i < MDL_NX; i++) x[i] += h / 6.0 * (k1[i] + 2.0 * k2[i] + 2.0 * k3[i] + k4[i]);
}

#ifdef MDL_DISCRETE
/* n blocks of dt: x <- map(x); z <- the last block's z, or the blocks' mean (MDL_Z_MEAN). */
static void discrete_step(Instance *c, double t, double dt, long n) {
    double *x = c->r + OFF_X, *x_next = c->k, *z_block = c->k + MDL_NX, *z_sum = z_block + MDL_NZ;
    long b;
    int i;
    for (i = 0; i < MDL_NZ; i++) z_sum[i] = 0.0;
    for (b = 0; b < n; b++) {
        double tb = t + (double)b * dt;
        c->arg[0] = &tb;
        c->arg[1] = x;
        c->arg[2] = c->r + OFF_U;
        c->arg[3] = c->r + OFF_P;
        c->arg[4] = &dt;
        c->res[0] = x_next;
        c->res[1] = z_block;
        mdl_map(c->arg, c->res, c->iw, c->w, 0);
        memcpy(x, x_next, MDL_NX * sizeof(double));
        for (i = 0; i < MDL_NZ; i++) z_sum[i] += z_block[i];
    }
    for (i = 0; i < MDL_NZ; i++) c->r[OFF_Z + i] = MDL_Z_MEAN[i] ? z_sum[i] / (double)n : z_block[i];
    c->dirty_z = 0;
}
#endif

fmi2Status fmi2DoStep(fmi2Component comp, fmi2Real t, fmi2Real h, fmi2Boolean noSetFMUStatePriorToCurrentPoint) {
    Instance *c = (Instance *)comp;
    double dt, tol;
    long n, i;
    (void)noSetFMUStatePriorToCurrentPoint;
    if (CHECK_MODE(c, DoStep)) return fmi2Error;
    if (c->type != fmi2CoSimulation) return ERR(c, "fmi2DoStep: instance was not instantiated for Co-Simulation");
    if (!(h > 0.0)) return ERR(c, "fmi2DoStep: communicationStepSize must be > 0 (got %g)", h);
    tol = 1e-9 * (fabs(c->time) > 1.0 ? fabs(c->time) : 1.0);
    if (fabs(t - c->time) > tol)
        return ERR(c, "fmi2DoStep: currentCommunicationPoint %.17g does not match the FMU's time %.17g", t, c->time);
    update_params(c);
    n = (long)ceil(h / c->r[OFF_MAXSTEP] - 1e-9);
    if (n < 1) n = 1;
    dt = h / (double)n;
#ifdef MDL_DISCRETE
    discrete_step(c, t, dt, n);
#else
    for (i = 0; i < n; i++) rk4(c, t + (double)i * dt, dt);
    c->dirty_z = 1;
#endif
    c->time = t + h;
    for (i = 0; i < MDL_NX; i++)
        if (!isfinite(c->r[OFF_X + i]))
            return ERR(c, "fmi2DoStep: state '%s' became %g at t=%g: the model diverged (reduce solver_max_step or check inputs)",
                       MDL_NAMES[OFF_X + i], c->r[OFF_X + i], c->time);
    return fmi2OK;
}

fmi2Status fmi2CancelStep(fmi2Component comp) {
    Instance *c = (Instance *)comp;
    if (CHECK_MODE(c, CancelStep)) return fmi2Error;
    return ERR(c, "fmi2CancelStep: doStep never runs asynchronously in this FMU");
}

fmi2Status fmi2GetStatus(fmi2Component comp, const fmi2StatusKind s, fmi2Status *value) {
    Instance *c = (Instance *)comp;
    if (CHECK_MODE(c, GetStatus)) return fmi2Error;
    if (s == fmi2DoStepStatus && value) {
        *value = fmi2OK;
        return fmi2OK;
    }
    return fmi2Discard;
}

fmi2Status fmi2GetRealStatus(fmi2Component comp, const fmi2StatusKind s, fmi2Real *value) {
    Instance *c = (Instance *)comp;
    if (CHECK_MODE(c, GetRealStatus)) return fmi2Error;
    if (s == fmi2LastSuccessfulTime && value) {
        *value = c->time;
        return fmi2OK;
    }
    return fmi2Discard;
}

fmi2Status fmi2GetIntegerStatus(fmi2Component comp, const fmi2StatusKind s, fmi2Integer *value) {
    Instance *c = (Instance *)comp;
    (void)s;
    (void)value;
    if (CHECK_MODE(c, GetIntegerStatus)) return fmi2Error;
    return fmi2Discard;
}

fmi2Status fmi2GetBooleanStatus(fmi2Component comp, const fmi2StatusKind s, fmi2Boolean *value) {
    Instance *c = (Instance *)comp;
    if (CHECK_MODE(c, GetBooleanStatus)) return fmi2Error;
    if (s == fmi2Terminated && value) {
        *value = fmi2False;
        return fmi2OK;
    }
    return fmi2Discard;
}

fmi2Status fmi2GetStringStatus(fmi2Component comp, const fmi2StatusKind s, fmi2String *value) {
    Instance *c = (Instance *)comp;
    (void)s;
    (void)value;
    if (CHECK_MODE(c, GetStringStatus)) return fmi2Error;
    return fmi2Discard;
}

/* ------------------------------------------------------------ Model Exchange --- */

static int me_only(Instance *c, const char *fn) {
    if (c->type == fmi2ModelExchange) return 0;
    logmsg(c, fmi2Error, "logStatusError", "%s: instance was not instantiated for Model Exchange", fn);
    c->mode = M_ERROR;
    return 1;
}

fmi2Status fmi2EnterEventMode(fmi2Component comp) {
    Instance *c = (Instance *)comp;
    if (CHECK_MODE(c, EnterEventMode) || me_only(c, "fmi2EnterEventMode")) return fmi2Error;
    c->mode = M_EVENT;
    return fmi2OK;
}

fmi2Status fmi2NewDiscreteStates(fmi2Component comp, fmi2EventInfo *info) {
    Instance *c = (Instance *)comp;
    if (CHECK_MODE(c, NewDiscreteStates) || me_only(c, "fmi2NewDiscreteStates")) return fmi2Error;
    if (!info) return ERR(c, "fmi2NewDiscreteStates: NULL eventInfo");
    info->newDiscreteStatesNeeded = fmi2False;
    info->terminateSimulation = fmi2False;
    info->nominalsOfContinuousStatesChanged = fmi2False;
    info->valuesOfContinuousStatesChanged = fmi2False;
    info->nextEventTimeDefined = fmi2False;
    info->nextEventTime = 0.0;
    return fmi2OK;
}

fmi2Status fmi2EnterContinuousTimeMode(fmi2Component comp) {
    Instance *c = (Instance *)comp;
    if (CHECK_MODE(c, EnterContinuousTimeMode) || me_only(c, "fmi2EnterContinuousTimeMode")) return fmi2Error;
    c->mode = M_CONT;
    return fmi2OK;
}

fmi2Status fmi2CompletedIntegratorStep(fmi2Component comp, fmi2Boolean noSetPrior, fmi2Boolean *enterEventMode,
                                       fmi2Boolean *terminate) {
    Instance *c = (Instance *)comp;
    (void)noSetPrior;
    if (CHECK_MODE(c, CompletedIntegratorStep) || me_only(c, "fmi2CompletedIntegratorStep")) return fmi2Error;
    if (!enterEventMode || !terminate) return ERR(c, "fmi2CompletedIntegratorStep: NULL argument");
    *enterEventMode = fmi2False;
    *terminate = fmi2False;
    return fmi2OK;
}

fmi2Status fmi2SetTime(fmi2Component comp, fmi2Real time) {
    Instance *c = (Instance *)comp;
    if (CHECK_MODE(c, SetTime) || me_only(c, "fmi2SetTime")) return fmi2Error;
    c->time = time;
    c->dirty_z = 1;
    return fmi2OK;
}

fmi2Status fmi2SetContinuousStates(fmi2Component comp, const fmi2Real x[], size_t nx) {
    Instance *c = (Instance *)comp;
    if (CHECK_MODE(c, SetContinuousStates) || me_only(c, "fmi2SetContinuousStates")) return fmi2Error;
    if (nx != (size_t)MDL_NX) return ERR(c, "fmi2SetContinuousStates: nx=%zu, but the model has %d states", nx, MDL_NX);
    if (nx && !x) return ERR(c, "fmi2SetContinuousStates: NULL array");
    if (nx) memcpy(c->r + OFF_X, x, nx * sizeof(double));
    c->dirty_z = 1;
    return fmi2OK;
}

fmi2Status fmi2GetDerivatives(fmi2Component comp, fmi2Real dx[], size_t nx) {
    Instance *c = (Instance *)comp;
    if (CHECK_MODE(c, GetDerivatives) || me_only(c, "fmi2GetDerivatives"))
        return fmi2Error;
    if (nx != (size_t)MDL_NX) return ERR(c, "fmi2GetDerivatives: nx=%zu, but the model has %d states", nx, MDL_NX);
    if (nx && !dx) return ERR(c, "fmi2GetDerivatives: NULL array");
    update_outputs(c);
    if (nx) memcpy(dx, c->r + OFF_DX, nx * sizeof(double));
    return fmi2OK;
}

fmi2Status fmi2GetEventIndicators(fmi2Component comp, fmi2Real ind[], size_t ni) {
    Instance *c = (Instance *)comp;
    (void)ind;
    if (CHECK_MODE(c, GetEventIndicators) ||
        me_only(c, "fmi2GetEventIndicators"))
        return fmi2Error;
    if (ni != 0) return ERR(c, "fmi2GetEventIndicators: ni=%zu, but the model has no event indicators", ni);
    return fmi2OK;
}

fmi2Status fmi2GetContinuousStates(fmi2Component comp, fmi2Real x[], size_t nx) {
    Instance *c = (Instance *)comp;
    if (CHECK_MODE(c, GetContinuousStates) ||
        me_only(c, "fmi2GetContinuousStates"))
        return fmi2Error;
    if (nx != (size_t)MDL_NX) return ERR(c, "fmi2GetContinuousStates: nx=%zu, but the model has %d states", nx, MDL_NX);
    if (nx && !x) return ERR(c, "fmi2GetContinuousStates: NULL array");
    if (c->mode & M_INIT) update_x0(c);
    if (nx) memcpy(x, c->r + OFF_X, nx * sizeof(double));
    return fmi2OK;
}

fmi2Status fmi2GetNominalsOfContinuousStates(fmi2Component comp, fmi2Real nominals[], size_t nx) {
    Instance *c = (Instance *)comp;
    size_t i;
    if (CHECK_MODE(c, GetNominalsOfContinuousStates) || me_only(c, "fmi2GetNominalsOfContinuousStates"))
        return fmi2Error;
    if (nx != (size_t)MDL_NX) return ERR(c, "fmi2GetNominalsOfContinuousStates: nx=%zu, but the model has %d states", nx, MDL_NX);
    if (nx && !nominals) return ERR(c, "fmi2GetNominalsOfContinuousStates: NULL array");
    for (i = 0; i < nx; i++) nominals[i] = 1.0;
    return fmi2OK;
}
