/* Closest points of query points on the pipe network's centre-line and walls: the query
 * of cosim/pipe/walls.py (WallTables.reference_query), point by point, in the same
 * operations in the same order, so that both give the same bits (no fused multiply-add:
 * built with -ffp-contract=off; atan2, cos, sin from libm as Python's math module).
 *
 * Tables (walls.py): solve (23, m) and finish (12, 3m), row-major; window (m, 5) and the
 * per-segment interior flag, largest diameter and joints (m - 1).
 */
#include <math.h>
#include <stddef.h>
#include <stdint.h>

#define WINDOW 5
#define TINY 1e-12

typedef struct {   /* compiled_walls.Tables */
    const double *solve, *finish;
    const int64_t *window;
    const uint8_t *interior;
    const double *dmax, *joints;
    const int64_t *all;   /* 0 .. m-1: the global search's candidates */
    int64_t m;
} tables_t;

typedef struct {   /* the closest point of one curve */
    int64_t j, col;
    double xr, xi, d, uw, bc, ec, es;
} foot_t;

static double clip(double x, double lo, double hi) { return x < lo ? lo : (x > hi ? hi : x); }

/* the three curves' closest points among candidate segments idx[0..k) (walls.py _solve) */
static void solve(const tables_t *t, double px, double py, const int64_t *idx, int64_t k, foot_t out[3]) {
    const double *g = t->solve;
    int64_t m = t->m;
    for (int c = 0; c < 3; c++) out[c].d = NAN, out[c].col = -1;
    for (int64_t col = 0; col < k; col++) {
        int64_t j = idx[col];
#define G(row) g[(row) * m + j]
        double dx = px - G(0), dy = py - G(8);
        double zr = dx * G(1) - dy * G(9), zi = dx * G(9) + dy * G(1);
        double h = G(16);
        double bc = clip(atan2(zi, zr), -h, h), ec = cos(bc), es = sin(bc);
        for (int c = 0; c < 3; c++) {
            double ar = zr - G(2 + c), ai = zi - G(10 + c);
            double qr = ar * G(5 + c) - ai * G(13 + c), qi = ar * G(13 + c) + ai * G(5 + c);
            double uw = clip(qr, 0.0, G(17 + c));
            double xr = qr - (uw + G(20 + c) * ec), xi = qi - G(20 + c) * es;
            double d = sqrt(xr * xr + xi * xi);
            foot_t *f = &out[c];
            /* numpy's argmin: the first minimum, a NaN before anything */
            int better = f->col < 0 || (!isnan(f->d) && (isnan(d) || d < f->d));
            if (better) {
                f->j = j, f->col = col, f->xr = xr, f->xi = xi, f->d = d, f->uw = uw;
                f->bc = bc, f->ec = ec, f->es = es;
            }
        }
#undef G
    }
}

static int64_t guess_row(const tables_t *t, double s) {   /* np.searchsorted(joints, s, side="right") */
    int64_t lo = 0, hi = t->m - 1;
    if (isnan(s)) return hi;
    while (lo < hi) {
        int64_t mid = (lo + hi) / 2;
        if (t->joints[mid] <= s) lo = mid + 1;
        else hi = mid;
    }
    return lo;
}

/* Outputs per point i (n points) in one block of doubles: the left and the right wall as
 * rows of 8 (point, normal, tangent, curvature seen from inside, mu: walls.py ROW_FIELDS),
 * 16 n; the centre-line's point, tangent, normal (x, y pairs), s, offset, distance,
 * curvature, diameter, 11 n; the walls' clearance and s, 4 n; then seg[3] (3 n int64)
 * and fallback (n bytes). */
void walls_query(const tables_t *tp, int64_t n, const double *p, const double *guess, double *out) {
    tables_t t = *tp;
    int64_t m = t.m, *seg = (int64_t *)(out + 31 * n);
    const int64_t *all = t.all;
    const int64_t *window = t.window;
    const uint8_t *interior = t.interior;
    const double *dmax = t.dmax;
    uint8_t *fallback = (uint8_t *)(seg + 3 * n);
    double *rows = out, *foot0 = out + 16 * n, *tangent0 = out + 18 * n, *normal0 = out + 20 * n;
    double *s0 = out + 22 * n, *offset = out + 23 * n, *dist0 = out + 24 * n, *curv = out + 25 * n;
    double *diam = out + 26 * n, *clear = out + 27 * n, *s_wall = out + 29 * n;
    const double *F = t.finish;
    int64_t m3 = 3 * m;
    for (int64_t i = 0; i < n; i++) {
        double px = p[2 * i], py = p[2 * i + 1];
        foot_t f[3];
        int fb;
        if (guess == NULL || m <= WINDOW) {
            solve(&t, px, py, all, m, f);
            fb = guess == NULL;
        } else {
            solve(&t, px, py, window + WINDOW * guess_row(&t, guess[i]), WINDOW, f);
            fb = f[0].d > dmax[f[0].j];
            for (int c = 0; c < 3; c++)   /* an outer window column cannot vouch for its minimum */
                if ((f[c].col == 0 || f[c].col == WINDOW - 1) && interior[f[c].j]) fb = 1;
            if (fb) solve(&t, px, py, all, m, f);
        }
        fallback[i] = (uint8_t)fb;
        for (int c = 0; c < 3; c++) {   /* walls.py _finish */
            int64_t col = c * m + f[c].j, k = c * n + i;
#define H(row) F[(row) * m3 + col]
            double fr = H(0), fi = H(2), mr = H(1), mi = H(3);
            double nr = mr * f[c].ec - mi * f[c].es, ni = mr * f[c].es + mi * f[c].ec;
            double dot = f[c].xr * nr + f[c].xi * ni, side = copysign(1.0, dot);
            double ur = nr, ui = ni;
            if (c > 0 && f[c].d > TINY) {
                double scale = side / f[c].d;
                ur = f[c].xr * scale, ui = f[c].xi * scale;
            }
            double nx = ur * fr - ui * fi, ny = ur * fi + ui * fr, tf = c == 1 ? 1.0 : -1.0;
            double tx = -tf * ny, ty = tf * nx;
            double fx = px - (f[c].xr * fr - f[c].xi * fi), fy = py - (f[c].xr * fi + f[c].xi * fr);
            double u = f[c].uw * H(4) + f[c].bc * H(6) + H(7);
            if (c == 0) {
                foot0[2 * i] = fx, foot0[2 * i + 1] = fy, tangent0[2 * i] = tx, tangent0[2 * i + 1] = ty;
                normal0[2 * i] = nx, normal0[2 * i + 1] = ny;
                s0[i] = H(5) + u, offset[i] = dot, dist0[i] = f[0].d, curv[i] = H(11), diam[i] = H(9) + H(10) * u;
            } else {   /* walls.py side_curvatures from the centre-line's (c = 0 came first) */
                double k0 = curv[i], half = diam[i] / 2, *r = rows + 8 * ((c - 1) * n + i);
                r[0] = fx, r[1] = fy, r[2] = nx, r[3] = ny, r[4] = tx, r[5] = ty;
                r[6] = c == 1 ? -k0 / (1 - k0 * half) : k0 / (1 + k0 * half);
                r[7] = H(8);
                clear[(c - 1) * n + i] = side * f[c].d;
                s_wall[(c - 1) * n + i] = H(5) + u;
            }
            seg[k] = f[c].j;
#undef H
        }
    }
}
