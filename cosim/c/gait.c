/* The host's gait (cosim/gait.py, Gait.__call__) in C, for the stepping kernel to call
 * at every control cycle: the track speed command (ramp, stop after a distance), the roll
 * alignment and the folds that follow the wall circles, from the robot's arc length and
 * roll angles as the host received them. The same operations as the Python gait in the
 * same order, built without fused multiply-add: the same bits (tests/test_gait.py). */
#include <math.h>
#include <stdint.h>

typedef struct {
    /* the command */
    double speed, ramp, t_start, stop_after, r;
    int has_stop;
    double roll, roll_at, roll_start;
    /* the chain: hinges (offset behind M1's leading end, wall side, module), modules */
    int64_t n_drives, n_rolls, n_seas;
    const int64_t *drive_module, *sea_module;
    const double *offsets, *sides;
    double l_sub, half_gap;
    const double *module_places, *module_sides;
    double half_module;
    /* the pipe: per segment its start, heading, curvature, diameter and slope */
    int64_t m;
    const double *bounds, *s0, *th0, *kap, *d0, *dsl;
    double total;
    /* where the inputs are in the host's values */
    int64_t slot_s;
    const int64_t *slot_phi;       /* per module */
    /* state (Gait.s0, stopped_at, v_at_stop) */
    int has_s0, stopped;
    double s_first, stopped_at, v_at_stop;
} gait_t;

/* numpy's clip: min(max(x, lo), hi), a NaN kept */
static double clip(double x, double lo, double hi) {
    double y = isnan(x) ? x : (x > lo ? x : lo);
    return isnan(y) ? y : (y < hi ? y : hi);
}

/* numpy's searchsorted(bounds[:-1], s, side="right") (a NaN past the end) */
static int64_t segment(const gait_t *g, double s) {
    int64_t j = 0;
    while (j < g->m - 1 && !(g->bounds[j] > s)) j++;
    return j;
}

static double heading(const gait_t *g, double s) {
    int64_t j = segment(g, s);
    return g->th0[j] + g->kap[j] * (s - g->s0[j]);
}

static double diameter(const gait_t *g, double s) {
    int64_t j = segment(g, s);
    return g->d0[j] + g->dsl[j] * (s - g->s0[j]);
}

/* folds.mean_curvature over [a, b] */
static double mean_curvature(const gait_t *g, double a, double b) {
    double span = b - a, turn = heading(g, b) - heading(g, a);
    return span > 1e-12 ? turn / span : 0.0;
}

static double sign(double x) { return x > 0.0 ? 1.0 : (x < 0.0 ? -1.0 : x); }

/* folds.wall_fold of one hinge */
static double wall_fold(const gait_t *g, double c, double side) {
    if (!(fabs(c) > 1e-9)) return 0.0;
    double radius = 1.0 / fabs(c) - sign(c) * side * g->half_gap;
    double x = g->l_sub / (2.0 * radius);
    return -sign(c) * 2.0 * asin(x < 1.0 || isnan(x) ? x : 1.0);
}

static double ramped(const gait_t *g, double t) {
    if (t < g->t_start) return 0.0;
    if (g->ramp <= 0) return g->speed;
    double f = (t - g->t_start) / g->ramp;
    return g->speed * (f < 1.0 ? f : 1.0);       /* Python's min(1.0, f) */
}

/* Gait.command */
static double command(gait_t *g, double t, double s) {
    if (!g->has_s0) g->has_s0 = 1, g->s_first = s;
    if (g->has_stop && !g->stopped && fabs(s - g->s_first) >= g->stop_after)
        g->stopped = 1, g->stopped_at = t, g->v_at_stop = ramped(g, t);
    if (g->stopped) {
        double frac = 0.0;
        if (!(g->ramp <= 0)) {
            double x = 1.0 - (t - g->stopped_at) / g->ramp;
            frac = x > 0.0 ? x : 0.0;            /* Python's max(0.0, x) */
        }
        return g->v_at_stop * frac;
    }
    return ramped(g, t);
}

/* Gait.__call__: out = drive speeds (rad/s), roll angles, hinge folds (rad) */
void gait_run(gait_t *g, int64_t t_ns, const double *values, double *out) {
    double t = (double)t_ns * 1e-9, s = values[g->slot_s];
    double v = command(g, t, s);
    double roll = t >= g->roll_at ? g->roll : g->roll_start;
    double w = v / g->r;
    for (int64_t k = 0; k < g->n_drives; k++) {
        int64_t i = g->drive_module[k];
        double s_m = s - g->module_places[i];
        double a = clip(s_m + -g->half_module, 0.0, g->total), b = clip(s_m + g->half_module, 0.0, g->total);
        double half_d = diameter(g, clip(s_m, 0.0, g->total)) / 2;
        out[k] = w * (1.0 - mean_curvature(g, a, b) * g->module_sides[i] * half_d);
    }
    for (int64_t k = 0; k < g->n_rolls; k++) out[g->n_drives + k] = roll;
    for (int64_t k = 0; k < g->n_seas; k++) {
        double s_h = s - g->offsets[k];
        double a = clip(s_h + -g->l_sub / 2, 0.0, g->total), b = clip(s_h + g->l_sub / 2, 0.0, g->total);
        double q = wall_fold(g, mean_curvature(g, a, b), g->sides[k]);
        out[g->n_drives + g->n_rolls + k] = q * cos(values[g->slot_phi[g->sea_module[k]]]);
    }
}

int64_t gait_size(void) { return (int64_t)sizeof(gait_t); }
