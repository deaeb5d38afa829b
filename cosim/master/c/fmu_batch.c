/* Step a run of FMUs in one call: for each member, gather its inputs from the master's
 * signal vector (Gauss-Seidel: earlier members' outputs are already fresh there), then
 * fmi2SetReal, fmi2DoStep, fmi2GetReal straight into the member's output slice of the
 * signal vector. The same calls, in the same order, as the per-FMU Python path: the
 * results are bit-identical; only the Python and ctypes overhead per call is gone. */
#include <stddef.h>

typedef int (*set_real_t)(void *, const unsigned int *, size_t, const double *);
typedef int (*do_step_t)(void *, double, double, int);
typedef int (*get_real_t)(void *, const unsigned int *, size_t, double *);

typedef struct {
    void *component;
    set_real_t set_real;
    do_step_t do_step;
    get_real_t get_real;
    const unsigned int *vr_in;
    size_t n_in;
    const unsigned int *vr_out;
    size_t n_out;
    const long long *src; /* signal index of every input; NULL: inputs already in u */
    double *u;            /* the member's input values (n_in) */
    double *y;            /* its outputs: a slice of the signal vector (n_out) */
} member_t;

/* Returns -1 when all members stepped, else the failing member's position; *stage says
 * which call failed (0 set, 1 step, 2 get) and *status what it returned. */
int fmu_batch_step(member_t *m, int n, const double *signals, double t, double h, int *stage, int *status) {
    int i, s;
    size_t k;
    for (i = 0; i < n; i++) {
        member_t *p = m + i;
        if (p->src)
            for (k = 0; k < p->n_in; k++) p->u[k] = signals[p->src[k]];
        if (p->n_in && (s = p->set_real(p->component, p->vr_in, p->n_in, p->u)) > 1) {
            *stage = 0, *status = s;
            return i;
        }
        if ((s = p->do_step(p->component, t, h, 0)) > 1) {
            *stage = 1, *status = s;
            return i;
        }
        if (p->n_out && (s = p->get_real(p->component, p->vr_out, p->n_out, p->y)) > 1) {
            *stage = 2, *status = s;
            return i;
        }
    }
    return -1;
}
