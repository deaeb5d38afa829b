/* The stepping kernel: the master's fixed-step loop over components that step in C (a
 * batch of FMUs, the robot block, the compiled CAN bus), with the signal exchange, the
 * NaN screen, the robot's invariant screen and the recorded rows, for as many steps as
 * it can go without Python.
 *
 * It returns to Python (kernel_run's result, K_*) when Python has something to do: the
 * host is due, the row buffer is full, the robot's walls are due, the bus wants its host
 * function or its out struct drained, a screen saw something Python must judge, a stage
 * failed, or the steps asked for are done. Python does it and calls again; the kernel goes
 * on where it stopped, in the middle of a step if it stopped there. Every operation is
 * the Python loop's own, in its order and with its roundings (built without fused
 * multiply-add): the results are bit-identical to it.
 *
 * The screens only decide when Python must look: a value the robot's invariants might
 * reject (a NaN, a deep contact, a large force, an end of the chain near an open end of
 * the pipe) stops the kernel, and Python's check, the authority, decides. */
#include <math.h>
#include <stdint.h>
#include <string.h>

enum { STAGE_FMUS = 1, STAGE_ROBOT = 2, STAGE_BUS = 3 };
enum {
    K_DONE = 0,        /* the steps asked for are done (or the next would be shorter) */
    K_HOST = 1,        /* the master's host is due at K->t */
    K_ROWS = 2,        /* the row buffer is full */
    K_WALLS = 3,       /* the robot's walls are due (refresh them, then go on) */
    K_INVARIANTS = 4,  /* the robot's invariants must be checked at the step's end */
    K_NONFINITE = 5,   /* an output is not finite */
    K_BUS_HOST = 6,    /* the bus's host function is due at cbus_resume_t */
    K_BUS_FULL = 7,    /* the bus's out struct is to be drained */
    K_FAILED = 8       /* a stage failed: stage, member, call and status say how */
};

/* the functions the stages call, from their own libraries */
typedef int (*fmu_batch_t)(void *members, int n, const double *signals, double t, double h, int *stage,
                           int *status);
typedef int (*casadi_fn_t)(const double **arg, double **res, long long *iw, double *w, int mem);
typedef int (*bus_run_t)(void *s, void *o, const double *u, double *y, int64_t end_ns);
typedef void (*host_fn_t)(void *ctx, int64_t t_ns, const double *values, double *out);
typedef int64_t (*bus_time_t)(const void *s);
typedef void (*bus_result_t)(void *s, const double *x);

typedef struct {
    fmu_batch_t fn;
    void *members;
    int n;
} fmus_t;

typedef struct {
    int64_t lo, hi, stride;        /* a block of outputs: y[lo], y[lo + stride], ... y[hi] */
} span_t;

typedef void (*walls_query_t)(const void *tables, int64_t n, const double *p, const double *guess, void *block);

/* NetworkWalls of the robot's refresh_walls: one pipe query at the contact centres (none
 * while they stay where they were), each contact's own and opposite wall row picked by its
 * side, and the frame at the query point nearest the reference point. */
typedef struct {
    walls_query_t fn;              /* NULL: Python refreshes the walls */
    const void *tables;
    void *block[2];                /* the kernel's query results (cosim/pipe/c/walls.c's layout) */
    int next, last_block;          /* the block the next query fills; the one the last filled */
    int has_query;
    int64_t n, queried;            /* contacts; queries since Python last adopted one */
    const double *centres;         /* the block's contact centres (n, 2) */
    double *last;                  /* the points of the current query (n, 2) */
    const double *rows[2], *point, *tangent, *s;   /* the current query's (left, right; n each) */
    const int64_t *sides;          /* +1: the own wall is the left one */
    double *walls;                 /* the block's walls (n, 2, 8), then the frame (5) */
} walls_t;

typedef struct {
    casadi_fn_t fn;
    const double **arg[2];         /* the two argument sets (state and next state swapped) */
    double **res[2];
    long long *iw;
    double *w;
    int cur;                       /* which set holds the state now */
    double *u_blk, *h_blk, *y_blk, *acc;
    const uint8_t *mean;           /* outputs averaged over the blocks of a long step */
    int64_t nu, ny;
    double h_block_max;            /* the longest block (s) */
    int64_t refresh_every, k;      /* the walls: every refresh_every steps (0 never); steps so far */
    int walls_done;                /* the walls of this step are refreshed */
    walls_t walls;
    int64_t t_ns;                  /* the end of its last step */
    /* the invariants' screen */
    span_t clear, normal;
    double min_clearance, force_limit, reach, margin;
    int n_ends;
    double ends[2][5];             /* px, py, out_x, out_y, radius of each open end */
    const double *lengths;         /* body lengths; the angles are state[2 .. 2 + n_bodies) */
    int64_t n_bodies;
} robot_t;

typedef struct {
    bus_run_t fn;
    void *s, *o;
    int64_t calls;
    /* the host function in C (NULL: Python runs it): called at the control cycle the bus
     * stopped at, its results handed back to the bus */
    host_fn_t host;
    void *host_ctx;
    bus_time_t resume_t;
    bus_result_t result;
    const double *values;
    double *results;
} bus_t;

typedef struct {
    int kind;
    int comp;                      /* the component's index in the master */
    void *ctx;
    const int64_t *src;            /* Gauss-Seidel: where each input comes from (NULL: none) */
    int64_t n_in, n_out;
    double *u, *y;                 /* the master's input view and the output slice */
} stage_t;

typedef struct {
    /* the plan */
    stage_t *stages;
    int n_stages, jacobi, check_finite;
    double *signals, *U;
    const int64_t *src_all;
    int64_t n_inputs, n_outputs;
    /* time (ns) */
    int64_t t, t0, h, stop, host_next;
    /* rows */
    int64_t record_every, *row_t, rows_cap, rows_n, n_cols;
    double *row_v;
    const int64_t *rec_y, *rec_u;
    int64_t n_rec_y, n_rec_u;
    /* where a call stopped: 0 between steps, 1 in the stages, 2 stages done */
    int phase, pos, again, recording;
    int64_t step_t, step_end;
    /* counters and the failure */
    int64_t steps, component_steps;
    int failed_stage, failed_member, failed_call, failed_status;
} kernel_t;

static void take(double *out, const double *from, const int64_t *idx, int64_t n) {
    for (int64_t k = 0; k < n; k++) out[k] = from[idx[k]];
}

static double *row(kernel_t *K) { return K->row_v + K->rows_n * K->n_cols; }

/* -- the robot ------------------------------------------------------------------------ */
static int block(robot_t *r, double h) {
    *r->h_blk = h;
    int rc = r->fn(r->arg[r->cur], r->res[r->cur], r->iw, r->w, 0);
    r->cur ^= 1;
    return rc;
}

static void query(walls_t *W) {
    int64_t n = W->n;
    const double *out = W->block[W->next];
    W->fn(W->tables, n, W->centres, W->has_query ? W->s : NULL, W->block[W->next]);
    W->rows[0] = out, W->rows[1] = out + 8 * n, W->point = out + 16 * n, W->tangent = out + 18 * n;
    W->s = out + 22 * n;
    memcpy(W->last, W->centres, (size_t)(2 * n) * sizeof(double));
    W->has_query = 1, W->last_block = W->next, W->next ^= 1, W->queried++;
}

/* numpy's argmin of the squared distances: the first minimum, or the first NaN */
static int64_t nearest(const walls_t *W, const double *p) {
    int64_t best = 0;
    double d_best = 0.0;
    for (int64_t i = 0; i < W->n; i++) {
        double dx = W->last[2 * i] - p[0], dy = W->last[2 * i + 1] - p[1];
        double d = dx * dx + dy * dy;
        if (isnan(d)) return i;
        if (i == 0 || d < d_best) best = i, d_best = d;
    }
    return best;
}

static void refresh(walls_t *W, const double *state) {
    int64_t n = W->n;
    int same = W->has_query;
    for (int64_t k = 0; k < 2 * n && same; k++)
        if (!(W->centres[k] == W->last[k])) same = 0;
    if (!same) query(W);
    for (int64_t i = 0; i < n; i++) {
        const double *own = W->rows[W->sides[i] > 0 ? 0 : 1], *opp = W->rows[-W->sides[i] > 0 ? 0 : 1];
        memcpy(W->walls + 16 * i, own + 8 * i, 8 * sizeof(double));
        memcpy(W->walls + 16 * i + 8, opp + 8 * i, 8 * sizeof(double));
    }
    int64_t k = nearest(W, state);
    double *frame = W->walls + 16 * n;
    frame[0] = W->point[2 * k], frame[1] = W->point[2 * k + 1];
    frame[2] = W->tangent[2 * k], frame[3] = W->tangent[2 * k + 1], frame[4] = W->s[k];
}

/* RobotComponent.step: ceil(h / block) blocks, loads and forces averaged over them */
static int robot_blocks(robot_t *r, int64_t h_ns) {
    double h = (double)h_ns * 1e-9;
    double c = ceil(h / r->h_block_max - 1e-9);
    int64_t n = c < 1.0 ? 1 : (int64_t)c;
    if (n == 1) return block(r, h);
    for (int64_t k = 0; k < r->ny; k++) r->acc[k] = 0.0;
    for (int64_t i = 0; i < n; i++) {
        if (block(r, h / (double)n)) return 1;
        for (int64_t k = 0; k < r->ny; k++) r->acc[k] += r->y_blk[k];
    }
    for (int64_t k = 0; k < r->ny; k++)
        if (r->mean[k]) r->y_blk[k] = r->acc[k] / (double)n;
    return 0;
}

/* Whether PipeInvariants.check could reject the robot's present state: its own tests on
 * the contacts (a NaN fails them), its own test of the lead end's distance from an open
 * end; past that, the chain ends with a margin (Python's sums may round differently). */
/* not inlined: the bench counts it as the invariants' part */
__attribute__((noinline)) static int invariant_screen(const robot_t *r, const double *y, const double *x) {
    for (int64_t k = r->clear.lo; k <= r->clear.hi; k += r->clear.stride)
        if (!(y[k] >= r->min_clearance)) return 1;
    for (int64_t k = r->normal.lo; k <= r->normal.hi; k += r->normal.stride)
        if (!(y[k] <= r->force_limit)) return 1;
    for (int e = 0; e < r->n_ends; e++) {
        const double *p = r->ends[e];
        if (!((x[0] - p[0]) * p[2] + (x[1] - p[1]) * p[3] > -r->reach)) continue;
        double c[2], s[2], cs = 0.0, sn = 0.0;
        for (int64_t k = 0; k < r->n_bodies; k++) {
            cs += r->lengths[k] * cos(x[2 + k]);
            sn += r->lengths[k] * sin(x[2 + k]);
        }
        c[0] = x[0], s[0] = x[1], c[1] = x[0] + cs, s[1] = x[1] + sn;
        for (int j = 0; j < 2; j++) {
            double rx = c[j] - p[0], ry = s[j] - p[1];
            if (rx * p[2] + ry * p[3] > -r->margin && fabs(rx * p[3] - ry * p[2]) < p[4] + r->margin) return 1;
        }
    }
    return 0;
}

/* RobotInPipe.step after its inputs are set: the walls when due, the blocks, the screen */
static int robot_stage(kernel_t *K, stage_t *st) {
    robot_t *r = st->ctx;
    if (r->refresh_every && r->k % r->refresh_every == 0 && !r->walls_done) {
        if (!r->walls.fn) {
            r->walls_done = 1;        /* Python refreshes them before it calls again */
            return K_WALLS;
        }
        refresh(&r->walls, r->arg[r->cur][0]);
    }
    r->walls_done = 0;
    r->k++;
    memcpy(r->u_blk, st->u, (size_t)r->nu * sizeof(double));
    if (robot_blocks(r, K->step_end - K->step_t)) {
        K->failed_call = 1;
        return K_FAILED;
    }
    r->t_ns = K->step_end;
    memcpy(st->y, r->y_blk, (size_t)st->n_out * sizeof(double));
    return invariant_screen(r, r->y_blk, r->arg[r->cur][0]) ? K_INVARIANTS : 0;
}

/* -- the stages ----------------------------------------------------------------------- */
static int run_stage(kernel_t *K, stage_t *st, int again) {
    if (!again && st->src) take(st->u, K->signals, st->src, st->n_in);
    if (st->kind == STAGE_FMUS) {
        fmus_t *f = st->ctx;
        int k = f->fn(f->members, f->n, K->signals, (double)K->step_t / 1e9, (double)(K->step_end - K->step_t) / 1e9,
                      &K->failed_call, &K->failed_status);
        if (k < 0) return 0;
        K->failed_member = k;
        return K_FAILED;
    }
    if (st->kind == STAGE_BUS) {
        bus_t *b = st->ctx;
        int rc;
        for (;;) {
            rc = b->fn(b->s, b->o, st->u, st->y, K->step_end);
            b->calls++;
            if (rc != 1 || !b->host) break;
            b->host(b->host_ctx, b->resume_t(b->s), b->values, b->results);
            b->result(b->s, b->results);
        }
        if (rc == 0) return 0;
        if (rc == 1) return K_BUS_HOST;
        if (rc == 2) return K_BUS_FULL;
        K->failed_status = rc;
        return K_FAILED;
    }
    return robot_stage(K, st);
}

static int all_finite(const double *v, int64_t n) {
    for (int64_t k = 0; k < n; k++)
        if (!isfinite(v[k])) return 0;
    return 1;
}

/* the start of the step at K->t (-1), or why not (a K_* code) */
static int begin(kernel_t *K, int64_t until) {
    int64_t t = K->t, k = (t - K->t0) / K->h;
    int64_t end = K->t0 + (k + 1) * K->h;
    if (t >= until || end > K->stop) return K_DONE;
    if (t >= K->host_next) return K_HOST;
    K->recording = K->row_t != NULL && k % K->record_every == 0;
    if (K->recording && K->rows_n == K->rows_cap) return K_ROWS;
    K->step_t = t, K->step_end = end, K->phase = 1, K->pos = 0;
    if (K->jacobi) take(K->U, K->signals, K->src_all, K->n_inputs);
    if (K->recording) {
        take(row(K), K->signals, K->rec_y, K->n_rec_y);
        if (K->jacobi) take(row(K) + K->n_rec_y, K->U, K->rec_u, K->n_rec_u);
    }
    return -1;
}

/* Steps while the time is before `until`; goes on where the last call stopped. */
int kernel_run(kernel_t *K, int64_t until) {
    for (;;) {
        if (K->phase == 0) {
            int rc = begin(K, until);
            if (rc >= 0) return rc;
        }
        while (K->phase == 1 && K->pos < K->n_stages) {
            int again = K->again;
            K->again = 0;
            int rc = run_stage(K, &K->stages[K->pos], again);
            if (rc == K_WALLS || rc == K_BUS_HOST || rc == K_BUS_FULL) {
                K->again = 1;         /* the same stage, called again without its gather */
                return rc;
            }
            if (rc == K_FAILED) {
                K->failed_stage = K->pos, K->component_steps++, K->phase = 0;
                return rc;
            }
            K->pos++;
            if (rc == K_INVARIANTS) return rc;
        }
        if (K->phase == 1) {
            if (K->recording) {
                if (!K->jacobi) take(row(K) + K->n_rec_y, K->U, K->rec_u, K->n_rec_u);
                K->row_t[K->rows_n++] = K->step_t;
            }
            K->component_steps++;
            K->phase = 2;
            if (K->check_finite && !all_finite(K->signals, K->n_outputs)) return K_NONFINITE;
        }
        K->t = K->step_end, K->steps++, K->phase = 0;
    }
}

int64_t kernel_size(void) { return (int64_t)sizeof(kernel_t); }
int64_t kernel_stage_size(void) { return (int64_t)sizeof(stage_t); }
int64_t kernel_robot_size(void) { return (int64_t)sizeof(robot_t); }
