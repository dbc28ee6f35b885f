/* The 3D-SLIP stride map written by hand in C: the reference hopperlab's compiled kernel is
 * timed against in `make bench`.
 *
 * The same algorithm as hopperlab's: DOP853 (the tableau of Hairer's code as scipy stores it,
 * written to tableau.h by c_reference.py), scipy's initial step and step-size controller,
 * error control on the state alone, liftoff (|r| = leg length at touchdown, eq. 5) by Illinois
 * regula falsi on the 7th-order dense output, the ground watched on the interpolant below
 * z = 0.25, closed-form touchdown (eqs. 6, 7) and flight (eqs. 3, 4). With `jac`, the
 * variational equations of the 6x3 sensitivity to (v, d1, d2) run on the same stages, and the
 * Jacobian of the stride is Dflight (Phi dy0 + f dt_lo/dx) with the saltation term dt_lo/dx.
 *
 * One passive leg with its foot at the origin (the virtual foot), stiffness k, gravity g_s in
 * stance (0: the paper's gravity-free stance), g in flight, beta1 = 0.
 */
#include <math.h>
#include "tableau.h" /* NS = 12, NSE = 16, A[16][16], C[16], E3[13], E5[13], D[4][16] */

#define SAFETY 0.9
#define MIN_FACTOR 0.2
#define MAX_FACTOR 10.0
#define MAX_STEPS 100000
#define GROUND_WATCH 0.25
#define GROUND_SAMPLES 8

typedef struct { double k, g_s, rest; } Leg;

static inline void accel(const Leg *L, const double *y, double *dy) {
    double z = sqrt(y[0] * y[0] + y[1] * y[1] + y[2] * y[2]);
    double c = L->k * (L->rest / z - 1.0);
    dy[0] = y[3]; dy[1] = y[4]; dy[2] = y[5];
    dy[3] = c * y[0]; dy[4] = c * y[1]; dy[5] = c * y[2] - L->g_s;
}

/* the state's field and the sensitivity's, sharing the leg geometry */
static inline void accel_var(const Leg *L, const double *y, const double *P, double *dy,
                             double *dP) {
    double q0 = y[0], q1 = y[1], q2 = y[2];
    double z2 = q0 * q0 + q1 * q1 + q2 * q2, z = sqrt(z2);
    double c = L->k * (L->rest / z - 1.0), e = L->k * L->rest / (z2 * z);
    dy[0] = y[3]; dy[1] = y[4]; dy[2] = y[5];
    dy[3] = c * q0; dy[4] = c * q1; dy[5] = c * q2 - L->g_s;
    double jxx = c - e * q0 * q0, jyy = c - e * q1 * q1, jzz = c - e * q2 * q2;
    double jxy = -e * q0 * q1, jxz = -e * q0 * q2, jyz = -e * q1 * q2;
    for (int col = 0; col < 3; col++) {
        double p0 = P[col], p1 = P[3 + col], p2 = P[6 + col];
        dP[col] = P[9 + col]; dP[3 + col] = P[12 + col]; dP[6 + col] = P[15 + col];
        dP[9 + col] = jxx * p0 + jxy * p1 + jxz * p2;
        dP[12 + col] = jxy * p0 + jyy * p1 + jyz * p2;
        dP[15 + col] = jxz * p0 + jyz * p1 + jzz * p2;
    }
}

static inline double event(const Leg *L, const double *r) {
    return sqrt(r[0] * r[0] + r[1] * r[1] + r[2] * r[2]) - L->rest;
}

/* stage s's state out = x + h sum_{m<s} A[s][m] K[m], the DOP853 dense output's coefficients
 * F and its value at a fraction of the step, for a W-component state (6, or the 18 of the
 * sensitivity). The loops are unrolled over the constant tableau, its zeros folded away. */
#define DOP853_PARTS(W)                                                                     \
static inline void combine##W(double K[][W], int s, const double *x, double h, double *out) { \
    for (int j = 0; j < W; j++) out[j] = x[j];                                            \
    _Pragma("GCC unroll 16") for (int m = 0; m < s; m++) {                               \
        double a = h * A[s][m];                                                           \
        for (int j = 0; j < W; j++) out[j] += a * K[m][j];                                \
    }                                                                                     \
}                                                                                         \
static inline void interpolant##W(double F[7][W], double K[][W], const double *x_old,     \
                                  const double *x_new, double h) {                        \
    for (int j = 0; j < W; j++) {                                                         \
        double dy = x_new[j] - x_old[j];                                                  \
        F[0][j] = dy;                                                                     \
        F[1][j] = h * K[0][j] - dy;                                                       \
        F[2][j] = 2.0 * dy - h * (K[NS][j] + K[0][j]);                                    \
        for (int p = 0; p < 4; p++) {                                                     \
            double acc = 0.0;                                                             \
            for (int m = 0; m < NSE; m++) acc += D[p][m] * K[m][j];                       \
            F[3 + p][j] = h * acc;                                                        \
        }                                                                                 \
    }                                                                                     \
}                                                                                         \
static inline void dense##W(double F[7][W], const double *x_old, double x, int n,        \
                            double *out) {                                                \
    for (int j = 0; j < n; j++) {                                                         \
        double y = 0.0;                                                                   \
        for (int i = 0; i < 7; i++) {                                                     \
            y += F[6 - i][j];                                                             \
            y *= (i % 2 == 0) ? x : 1.0 - x;                                              \
        }                                                                                 \
        out[j] = y + x_old[j];                                                            \
    }                                                                                     \
}
DOP853_PARTS(6)
DOP853_PARTS(18)

/* the step fraction where the leg reaches its rest length, bracketed by (0, ha < 0), (1, hb >= 0) */
static double locate(const Leg *L, double F[7][6], const double *y_old, double ha, double hb) {
    double a = 0.0, b = 1.0, fa = ha, fb = hb, x_prev = -1.0, buf[6];
    int side = 0;
    for (int it = 0; it < 100; it++) {
        if (fb == 0.0 || b - a <= 1e-16) break;
        double x = b - fb * (b - a) / (fb - fa);
        if (!(a < x && x < b)) x = 0.5 * (a + b);
        if (fabs(x - x_prev) <= 2e-16) break;
        x_prev = x;
        dense6(F, y_old, x, 3, buf);
        double fx = event(L, buf);
        if (fx >= 0.0) {
            b = x; fb = fx;
            if (side == 1) fa *= 0.5;
            side = 1;
        } else {
            a = x; fa = fx;
            if (side == -1) fb *= 0.5;
            side = -1;
        }
    }
    return b;
}

/* Stance from y (6) with sensitivity P (18, row-major 6x3) if jac; on return y, P and f hold
 * the liftoff state, its sensitivity and the field there. Returns the number of steps, or -1. */
static int stance(const Leg *L, double *y, double *P, double *f, int jac, double rtol,
                  double atol) {
    double Ky[NSE][6], Kp[NSE][18], Fy[7][6], Fp[7][18];
    double y_new[6], tmp[6], buf[6], P_new[18], ptmp[18];
    int nv = jac ? 18 : 0;
    double t = 0.0;
    if (jac) accel_var(L, y, P, Ky[0], Kp[0]); else accel(L, y, Ky[0]);
    /* initial step, as scipy's select_initial_step (order 8) */
    double d0 = 0.0, d1 = 0.0, d2 = 0.0;
    for (int j = 0; j < 6; j++) {
        double sc = atol + fabs(y[j]) * rtol;
        d0 += (y[j] / sc) * (y[j] / sc);
        d1 += (Ky[0][j] / sc) * (Ky[0][j] / sc);
    }
    d0 = sqrt(d0 / 6.0); d1 = sqrt(d1 / 6.0);
    double h0 = (d0 < 1e-5 || d1 < 1e-5) ? 1e-6 : 0.01 * d0 / d1;
    for (int j = 0; j < 6; j++) tmp[j] = y[j] + h0 * Ky[0][j];
    accel(L, tmp, buf);
    for (int j = 0; j < 6; j++) {
        double q = (buf[j] - Ky[0][j]) / (atol + fabs(y[j]) * rtol);
        d2 += q * q;
    }
    d2 = sqrt(d2 / 6.0) / h0;
    double h1 = (d1 <= 1e-15 && d2 <= 1e-15) ? fmax(1e-6, h0 * 1e-3)
                                              : pow(0.01 / fmax(d1, d2), 0.125);
    double h_abs = fmin(100.0 * h0, h1);
    double h_old = -INFINITY; /* armed: a crossing to h >= 0 is a liftoff */

    for (int step = 0; step < MAX_STEPS; step++) {
        int rejected = 0;
        double h, t_new;
        for (;;) {
            if (h_abs < 10.0 * (nextafter(t, INFINITY) - t)) return -1;
            t_new = t + h_abs;
            h = t_new - t;
            _Pragma("GCC unroll 16") for (int s = 1; s <= NS; s++) {
                double *out = s == NS ? y_new : tmp;
                combine6(Ky, s, y, h, out);
                if (jac) {
                    combine18(Kp, s, P, h, s == NS ? P_new : ptmp);
                    accel_var(L, out, s == NS ? P_new : ptmp, Ky[s], Kp[s]);
                } else {
                    accel(L, out, Ky[s]);
                }
            }
            double e5 = 0.0, e3 = 0.0;
            for (int j = 0; j < 6; j++) {
                double sc = atol + fmax(fabs(y[j]), fabs(y_new[j])) * rtol, a5 = 0.0, a3 = 0.0;
                for (int m = 0; m <= NS; m++) {
                    a5 += Ky[m][j] * E5[m];
                    a3 += Ky[m][j] * E3[m];
                }
                e5 += (a5 / sc) * (a5 / sc);
                e3 += (a3 / sc) * (a3 / sc);
            }
            double err = (e5 == 0.0 && e3 == 0.0) ? 0.0 : h * e5 / sqrt((e5 + 0.01 * e3) * 6.0);
            if (!isfinite(err)) return -1;
            if (err < 1.0) {
                double factor = err == 0.0 ? MAX_FACTOR
                                           : fmin(MAX_FACTOR, SAFETY * pow(err, -0.125));
                if (rejected) factor = fmin(1.0, factor);
                h_abs *= factor;
                break;
            }
            h_abs *= fmax(MIN_FACTOR, SAFETY * pow(err, -0.125));
            rejected = 1;
        }
        double h_new = event(L, y_new);
        int crossed = h_new >= 0.0 && h_old < 0.0;
        int near = fmin(y[2], y_new[2]) < GROUND_WATCH;
        if (crossed || near) {
            for (int s = NS + 1; s < NSE; s++) {
                combine6(Ky, s, y, h, tmp);
                if (crossed && jac) {
                    combine18(Kp, s, P, h, ptmp);
                    accel_var(L, tmp, ptmp, Ky[s], Kp[s]);
                } else {
                    accel(L, tmp, Ky[s]);
                }
            }
            interpolant6(Fy, Ky, y, y_new, h);
        }
        double x_stop = 1.0;
        if (crossed) {
            double ha = event(L, y);
            if (ha >= 0.0) ha = -1e-300;
            x_stop = locate(L, Fy, y, ha, h_new);
        }
        if (near)
            for (int j = 1; j <= GROUND_SAMPLES; j++) {
                dense6(Fy, y, x_stop * j / GROUND_SAMPLES, 6, buf);
                if (buf[2] <= 0.0) return -1;
            }
        if (crossed) {
            double y_lo[6];
            dense6(Fy, y, x_stop, 6, y_lo);
            if (jac) {
                interpolant18(Fp, Kp, P, P_new, h);
                dense18(Fp, P, x_stop, 18, ptmp);
                for (int j = 0; j < 18; j++) P[j] = ptmp[j];
            }
            for (int j = 0; j < 6; j++) y[j] = y_lo[j];
            accel(L, y, f);
            return step + 1;
        }
        t = t_new;
        for (int j = 0; j < 6; j++) y[j] = y_new[j];
        for (int j = 0; j < nv; j++) P[j] = P_new[j];
        h_old = h_new;
        if (y[2] <= 0.0) return -1;
        for (int j = 0; j < 6; j++) Ky[0][j] = Ky[NS][j];
        for (int j = 0; j < nv; j++) Kp[0][j] = Kp[NS][j];
    }
    return -1;
}

/* One stride from x = (v, d1, d2). Fills x_next (3) and, with jac, J (3x3 row-major,
 * d x_next / d x). Returns the number of stance steps, or -1 for a failed stride. */
int stride(const double *x, double k, double g, double g_s, double beta2, int jac, double rtol,
           double atol, double *x_next, double *J) {
    double v = x[0], s1 = sin(x[1]), c1 = cos(x[1]), s2 = sin(x[2]), c2 = cos(x[2]);
    double cb2 = cos(beta2), sb2 = sin(beta2);
    double y[6] = {0.0, -cb2, sb2, -v * c2 * s1, v * c2 * c1, -v * s2};
    /* dy0/dx: only the velocity depends on x (beta1 = 0, no foot placement) */
    double P[18] = {0.0};
    P[9] = -c2 * s1;  P[10] = -v * c2 * c1; P[11] = v * s2 * s1;
    P[12] = c2 * c1;  P[13] = -v * c2 * s1; P[14] = -v * s2 * c1;
    P[15] = -s2;      P[16] = 0.0;          P[17] = -v * c2;
    if (y[4] <= 0.0) return -1;
    Leg L = {k, g_s, sqrt(y[0] * y[0] + y[1] * y[1] + y[2] * y[2])};
    if ((y[0] * y[3] + y[1] * y[4] + y[2] * y[5]) / L.rest >= 0.0) return -1; /* never loads */
    double f[6];
    int steps = stance(&L, y, P, f, jac, rtol, atol);
    if (steps < 0 || y[4] <= 0.0) return -1;
    /* flight, eqs. (3), (4) */
    double z = y[2], ux = y[3], uy = y[4], uz = y[5], z_td = sb2;
    double disc = uz * uz + 2.0 * g * (z - z_td);
    if (disc < 0.0 || (z < z_td && uz <= 0.0) || (g == 0.0 && (uz >= 0.0 || z < z_td)))
        return -1;
    double s = sqrt(disc), rho2 = ux * ux + uy * uy, rho = sqrt(rho2), vn = sqrt(rho2 + disc);
    x_next[0] = vn;
    x_next[1] = atan2(-ux, uy);
    x_next[2] = atan2(s, rho);
    if (!jac) return steps;
    double dfl[3][6] = {{0.0}};
    double ds_dz = g / s, ds_duz = uz / s, den = rho2 + s * s;
    dfl[0][3] = ux / vn; dfl[0][4] = uy / vn; dfl[0][2] = s * ds_dz / vn; dfl[0][5] = s * ds_duz / vn;
    dfl[1][3] = -uy / rho2; dfl[1][4] = ux / rho2;
    dfl[2][2] = rho * ds_dz / den; dfl[2][5] = rho * ds_duz / den;
    dfl[2][3] = -s * (ux / rho) / den; dfl[2][4] = -s * (uy / rho) / den;
    /* saltation: dt_lo/dx = -(q^ . dr/dx) / h_dot, h = |r| - rest */
    double zeta = sqrt(y[0] * y[0] + y[1] * y[1] + y[2] * y[2]);
    double qn[3] = {y[0] / zeta, y[1] / zeta, y[2] / zeta};
    double hdot = qn[0] * y[3] + qn[1] * y[4] + qn[2] * y[5];
    if (hdot <= 0.0) return -1;
    for (int b = 0; b < 3; b++) {
        double grad = -(qn[0] * P[b] + qn[1] * P[3 + b] + qn[2] * P[6 + b]) / hdot;
        for (int a = 0; a < 3; a++) {
            double acc = 0.0;
            for (int c = 0; c < 6; c++) acc += dfl[a][c] * (P[3 * c + b] + f[c] * grad);
            J[3 * a + b] = acc;
        }
    }
    return steps;
}

/* n strides (X, x_next: n x 3; J: n x 9); steps[e] as stride() returns */
void strides(int n, const double *X, double k, double g, double g_s, double beta2, int jac,
             double rtol, double atol, double *x_next, double *J, int *steps) {
    for (int e = 0; e < n; e++)
        steps[e] = stride(X + 3 * e, k, g, g_s, beta2, jac, rtol, atol, x_next + 3 * e,
                          J + 9 * e);
}
