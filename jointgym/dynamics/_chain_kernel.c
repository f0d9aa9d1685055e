/* The several-joint fixed-step solver of jointgym.dynamics.chain_step, compiled: one call advances
 * a batch of chains by `substeps` solver steps with the active joints' commands held.
 *
 * Each solver step is chain_step.ChainCore's, step for step: the stuck set's exact zero-order hold
 * (Phi, Gamma of the constrained dynamics), the pulse terms, the box LCP of the implicit friction
 * (projected Gauss-Seidel, an exact solve on its active set checked against the complementarity
 * conditions, enumeration of the 3^n patterns if the check fails), the passivity projection along
 * delta -> 0 (bisection, then the exact root of the quadratic piece) with the plastic impulse of a
 * projected stick, the holding-moment check of the stuck joints and their release, the passive
 * joints' normal force and Sgn(theta) moment (Eqs. 6-7), the first-order actuator lag, the
 * trapezoidal energy integral and the friction work. ChainCore (numpy) is the readable reference;
 * tests hold the two equal to round-off. Every environment is stepped on its own.
 *
 * Layouts (all C-contiguous float64 unless said):
 *   consts   header (C_HEADER) then D1F (nF*s), D2F (nF*s), c (nF), P (s*s), D (nJ*m), friction
 *            joints (nF), locked joints (nL), passive flag (nF), passive k0 (nF), passive
 *            k1 tan(alpha) r (nF), then n_sets blocks of set_size(s) (layout at `Set`)
 *   state    (E, s + nF + nA + 1): x, mu (nF), applied normal force (nA), stored energy
 *   stuck    bool (E, nF)
 *   steps    int64 (E,)
 *   forcing  (E, 2 n_sets s + s + 2): full (n_sets * s), partial (n_sets * s), amp G (s), steps_on, tail
 *   command  (E, nA)
 *   out      (E, 2 + 3 nF): int E dt, friction work, last moments (nF), moment sums (nF), stuck steps (nF)
 */
#define PY_SSIZE_T_CLEAN
#include <Python.h>
#include <math.h>
#include <stdint.h>
#include <string.h>

enum { C_S, C_NF, C_NA, C_NJ, C_M, C_NL, C_NSETS, C_H, C_LAG, C_R, C_VERTEX, C_RUN, C_HEADER = 12 };
#define MAXF 6
#define MAXJ 8
#define MAXS 128
#define MAXU 16
#define LCP_TOLERANCE 1e-10
#define PGS_SWEEPS 6
#define PGS_ROUNDS 4

static Py_ssize_t set_size(int s) { return 14 + (Py_ssize_t)s * s + 6 * s + 4 * 36 + 12 * s; }

typedef struct {
    int nR, nS, R[MAXF], S[MAXF];
    const double *PhiT, *Gamma, *G, *Adisp, *Adisp_inv, *hold_x, *hold_u, *hold_g;
} Set;

typedef struct Model_ {
    int s, nF, nA, nJ, m, nL, nsets;
    int lo[MAXF], hi[MAXF]; /* the q entries of friction joint j's row: [lo, hi) */
    int run; /* composed runs of the all-stuck set: tables for 1..run steps (0: none) */
    const double *runs; /* per run length k: (Phi^k)^T (s*s), hold_x Phi^k (6*s), Q_k (s*s) */
    double h, lag, r, vertex;
    const double *D1F, *D2F, *c, *P, *D, *passive, *pk0, *pk1;
    int friction[MAXF], locked[MAXJ];
    int nnz, Prow[MAXS * MAXS], Pcol[MAXS * MAXS]; /* the nonzero entries of P */
    double Pval[MAXS * MAXS];
    Set sets[64];
} Model;

static double clampd(double x, double lo, double hi) { return x < lo ? lo : (x > hi ? hi : x); }
static double sgn(double x) { return (x > 0.0) - (x < 0.0); }

/* a . b with four partial sums (independent chains of additions: not bound by the add latency) */
static double dot(const double *restrict a, const double *restrict b, int n) {
    double t0 = 0.0, t1 = 0.0, t2 = 0.0, t3 = 0.0;
    int i = 0;
    for (; i + 4 <= n; i += 4) {
        t0 += a[i] * b[i];
        t1 += a[i + 1] * b[i + 1];
        t2 += a[i + 2] * b[i + 2];
        t3 += a[i + 3] * b[i + 3];
    }
    for (; i < n; i++) t0 += a[i] * b[i];
    return (t0 + t1) + (t2 + t3);
}

/* y = M x + f for M given by its transpose MT (s x s, row j = column j of M): axpy by columns */
static void matvec_t(const double *restrict MT, const double *restrict x, const double *restrict f,
                     double *restrict y, int s) {
    for (int i = 0; i < s; i++) y[i] = 0.0;
    for (int j = 0; j < s; j++) {
        const double xj = x[j];
        const double *col = MT + (Py_ssize_t)j * s;
        for (int i = 0; i < s; i++) y[i] += col[i] * xj;
    }
    for (int i = 0; i < s; i++) y[i] += f[i];
}

/* theta_j (row D1F) and theta_dot_j (row D2F) over the entries of the two spans joint j couples */
static double theta_of(const Model *md, const double *x, int j) {
    return dot(x + md->lo[j], md->D1F + j * md->s + md->lo[j], md->hi[j] - md->lo[j]);
}

/* sum_i |d_ji x_i|: the rounding scale of theta_j (chain_step.theta_scales) */
static double theta_scale_of(const Model *md, const double *x, int j) {
    const double *row = md->D1F + j * md->s;
    double t = 0.0;
    for (int i = md->lo[j]; i < md->hi[j]; i++) t += fabs(row[i] * x[i]);
    return t;
}

static double rate_of(const Model *md, const double *x, int j) {
    const int m = md->m;
    return dot(x + m + md->lo[j], md->D2F + j * md->s + m + md->lo[j], md->hi[j] - md->lo[j]);
}

/* solve A x = b (n x n, row-major, copied) by Gaussian elimination with partial pivoting */
static int solve(const double *A_in, const double *b_in, double *x, int n) {
    double A[MAXU * MAXU], b[MAXU];
    memcpy(A, A_in, sizeof(double) * n * n);
    memcpy(b, b_in, sizeof(double) * n);
    for (int k = 0; k < n; k++) {
        int p = k;
        for (int i = k + 1; i < n; i++)
            if (fabs(A[i * n + k]) > fabs(A[p * n + k])) p = i;
        if (A[p * n + k] == 0.0) return 0;
        if (p != k) {
            for (int j = 0; j < n; j++) {
                double t = A[k * n + j];
                A[k * n + j] = A[p * n + j];
                A[p * n + j] = t;
            }
            double t = b[k];
            b[k] = b[p];
            b[p] = t;
        }
        for (int i = k + 1; i < n; i++) {
            double f = A[i * n + k] / A[k * n + k];
            for (int j = k; j < n; j++) A[i * n + j] -= f * A[k * n + j];
            b[i] -= f * b[k];
        }
    }
    for (int i = n - 1; i >= 0; i--) {
        double t = b[i];
        for (int j = i + 1; j < n; j++) t -= A[i * n + j] * x[j];
        x[i] = t / A[i * n + i];
    }
    return 1;
}

/* M with M_j = sign_j b_j off `free` and theta_dot_j = 0 on it */
static void solve_pattern(const double *G, const double *w, const double *b, const double *sign,
                          const int *free_, int n, double *M) {
    double A[MAXF * MAXF], rhs[MAXF];
    int n_free = 0;
    for (int i = 0; i < n; i++) n_free += free_[i];
    if (n_free == 0) { /* every joint at a bound: nothing to solve */
        for (int i = 0; i < n; i++) M[i] = sign[i] * b[i];
        return;
    }
    for (int i = 0; i < n; i++) {
        for (int j = 0; j < n; j++) A[i * n + j] = free_[i] ? G[i * n + j] : (i == j ? 1.0 : 0.0);
        rhs[i] = free_[i] ? w[i] : sign[i] * b[i];
    }
    if (!solve(A, rhs, M, n))
        for (int i = 0; i < n; i++) M[i] = NAN;
}

static int kkt_ok(const double *G, const double *w, const double *b, const double *M, const int *free_, int n) {
    double wmax = 0.0, mmax = 0.0, gmax = 0.0;
    for (int i = 0; i < n; i++) {
        if (fabs(w[i]) > wmax) wmax = fabs(w[i]);
        if (fabs(M[i]) > mmax) mmax = fabs(M[i]);
        for (int j = 0; j < n; j++)
            if (fabs(G[i * n + j]) > gmax) gmax = fabs(G[i * n + j]);
    }
    const double tol = LCP_TOLERANCE * (wmax + mmax * gmax) + 1e-300;
    for (int i = 0; i < n; i++) {
        if (!(M[i] == M[i])) return 0;
        double rate = w[i];
        for (int j = 0; j < n; j++) rate -= M[j] * G[i * n + j];
        const int inside = fabs(M[i]) <= b[i] * (1.0 + LCP_TOLERANCE) + tol / gmax;
        if (free_[i]) {
            if (!(inside && fabs(rate) <= tol)) return 0;
        } else if (!(inside && rate * sgn(M[i]) >= -tol)) {
            return 0;
        }
    }
    return 1;
}

/* the box LCP of chain_step.box_lcp for one environment */
static void box_lcp(const double *G, const double *w, const double *b, int n, double *M, int *interior) {
    if (n == 1) {
        const double sticking = w[0] * (1.0 / G[0]);
        M[0] = clampd(sticking, -b[0], b[0]);
        interior[0] = fabs(sticking) <= b[0];
        return;
    }
    double inv_diag[MAXF], sign[MAXF], exact[MAXF];
    int free_[MAXF];
    for (int j = 0; j < n; j++) {
        inv_diag[j] = 1.0 / G[j * n + j];
        M[j] = clampd(w[j] * inv_diag[j], -b[j], b[j]);
    }
    for (int round = 0; round <= PGS_ROUNDS; round++) {
        for (int sweep = 0; sweep < (round ? PGS_SWEEPS : 0); sweep++) /* round 0: the clipped guess */
            for (int j = 0; j < n; j++) {
                double rest = w[j] - dot(M, G + j * n, n) + G[j * n + j] * M[j];
                M[j] = clampd(rest * inv_diag[j], -b[j], b[j]);
            }
        for (int j = 0; j < n; j++) {
            free_[j] = fabs(M[j]) < b[j];
            sign[j] = sgn(M[j]);
        }
        solve_pattern(G, w, b, sign, free_, n, exact);
        if (kkt_ok(G, w, b, exact, free_, n)) {
            for (int j = 0; j < n; j++) {
                M[j] = clampd(exact[j], -b[j], b[j]);
                interior[j] = free_[j];
            }
            return;
        }
    }
    int total = 1;
    for (int j = 0; j < n; j++) total *= 3;
    for (int code = 0; code < total; code++) {
        int rest = code;
        for (int j = n - 1; j >= 0; j--) { /* itertools.product((0, 1, -1)) order */
            const int digit = rest % 3;
            rest /= 3;
            free_[j] = digit == 0;
            sign[j] = digit == 1 ? 1.0 : (digit == 2 ? -1.0 : 0.0);
        }
        solve_pattern(G, w, b, sign, free_, n, exact);
        if (kkt_ok(G, w, b, exact, free_, n)) {
            for (int j = 0; j < n; j++) {
                M[j] = clampd(exact[j], -b[j], b[j]);
                interior[j] = free_[j];
            }
            return;
        }
    }
    for (int j = 0; j < n; j++) interior[j] = fabs(M[j]) < b[j]; /* the last PGS iterate */
}

static double energy_balance(double t, const double *u0, const double *us, const double *ds,
                             const double *theta, const double *c, int n) {
    double total = 0.0;
    for (int i = 0; i < n; i++) {
        const double u = (1.0 - t) * u0[i] + t * us[i];
        total += u * t * ds[i] - c[i] * (fabs(theta[i] + t * ds[i]) - fabs(theta[i]));
    }
    return total;
}

/* chain_step.passivity_scale for one environment */
static double passivity_scale(const double *u0, const double *us, const double *ds, const double *theta,
                              const double *c, int n) {
    double lo = 0.0, hi = 1.0;
    for (int it = 0; it < 64; it++) {
        const double mid = 0.5 * (lo + hi);
        if (energy_balance(mid, u0, us, ds, theta, c, n) >= 0.0) lo = mid;
        else hi = mid;
    }
    const double at = 0.5 * (lo + hi);
    double q = 0.0, alpha = 0.0, gamma = 0.0;
    for (int i = 0; i < n; i++) {
        const double sigma = sgn(theta[i] + at * ds[i]);
        q += (u0[i] - us[i]) * ds[i];
        alpha += u0[i] * ds[i] - c[i] * sigma * ds[i];
        gamma -= c[i] * (sigma * theta[i] - fabs(theta[i]));
    }
    double disc = alpha * alpha + 4.0 * q * gamma;
    const double root = sqrt(disc > 0.0 ? disc : 0.0);
    const double t = alpha >= 0.0 ? (alpha + root) / (2.0 * q) : -2.0 * gamma / (alpha - root);
    const double width = 1e-9;
    const int good = isfinite(t) && t >= lo - width && t <= hi + width && q > 0.0;
    return clampd(good ? t : lo, 0.0, 1.0);
}

/* one solver step of one environment with the stuck set `mask` (steps 1-3 and the check of 4);
 * returns the bits of the stuck joints whose holding moment exceeds its bound */
static int step_set(const Model *md, int mask, const double *x, const double *bound, long k,
                    const double *forcing, double *x_new, int *stuck_new, double *moment, double *work) {
    const int s = md->s, nF = md->nF, m = md->m;
    const Set *st = &md->sets[mask];
    const int nR = st->nR, nS = st->nS;
    const double *full = forcing + (Py_ssize_t)mask * s;
    const double *partial = forcing + (Py_ssize_t)(md->nsets + mask) * s;
    const double *AG = forcing + 2 * (Py_ssize_t)md->nsets * s;
    const double steps_on = forcing[2 * md->nsets * s + s], tail = forcing[2 * md->nsets * s + s + 1];
    const int on_full = (double)k < steps_on, on = (double)k <= steps_on;
    double theta[MAXF], cons[MAXF];
    for (int j = 0; j < nF; j++) {
        theta[j] = theta_of(md, x, j);
        cons[j] = md->c[j] != 0.0 && fabs(theta[j]) > md->vertex * theta_scale_of(md, x, j)
                      ? md->c[j] * sgn(theta[j]) : 0.0;
        moment[j] = 0.0;
        stuck_new[j] = 0;
    }
    *work = 0.0;
    static const double zeros[MAXS];
    matvec_t(st->PhiT, x, on_full ? full : (on ? partial : zeros), x_new, s);
    double u[MAXF];
    if (nR) {
        double theta_R[MAXF], theta_free[MAXF], cons_R[MAXF], w[MAXF], b[MAXF], M[MAXF], c_R[MAXF];
        int interior[MAXF], stuck_R[MAXF];
        for (int r = 0; r < nR; r++) {
            const int j = st->R[r];
            theta_R[r] = theta[j];
            theta_free[r] = theta_of(md, x_new, j);
            cons_R[r] = cons[j];
            b[r] = bound[j];
            c_R[r] = md->c[j];
        }
        int any_cons = 0;
        for (int r = 0; r < nR; r++) any_cons |= cons_R[r] != 0.0;
        for (int i = 0; i < s && any_cons; i++) {
            double add = 0.0;
            for (int r = 0; r < nR; r++) add += cons_R[r] * st->Gamma[i * MAXF + r];
            x_new[i] += add;
        }
        for (int r = 0; r < nR; r++) w[r] = rate_of(md, x_new, st->R[r]);
        box_lcp(st->G, w, b, nR, M, interior);
        int any_stuck = 0;
        double d_free[MAXF], us[MAXF], delta[MAXF], balance = 0.0;
        for (int r = 0; r < nR; r++) {
            stuck_R[r] = interior[r] && b[r] > 0.0;
            any_stuck |= stuck_R[r];
            d_free[r] = theta_free[r] - theta_R[r];
            us[r] = cons_R[r] + M[r];
        }
        for (int r = 0; r < nR; r++) {
            double a = 0.0;
            for (int q = 0; q < nR; q++) a += us[q] * st->Adisp[r * MAXF + q];
            delta[r] = d_free[r] - a;
        }
        for (int r = 0; r < nR; r++)
            balance += us[r] * delta[r] - c_R[r] * (fabs(theta_R[r] + delta[r]) - fabs(theta_R[r]));
        const int projected = balance < 0.0;
        if (projected) {
            double u0[MAXF];
            for (int r = 0; r < nR; r++) {
                double a = 0.0;
                for (int q = 0; q < nR; q++) a += d_free[q] * st->Adisp_inv[r * MAXF + q];
                u0[r] = a;
            }
            const double t = passivity_scale(u0, us, delta, theta_R, c_R, nR);
            for (int r = 0; r < nR; r++) M[r] = (1.0 - t) * u0[r] + t * us[r] - cons_R[r];
        }
        for (int i = 0; i < s; i++) {
            double add = 0.0;
            for (int r = 0; r < nR; r++) add += M[r] * st->Gamma[i * MAXF + r];
            x_new[i] += add;
        }
        if (projected && any_stuck) { /* plastic impulse on locked + stuck + newly stuck joints */
            int U[MAXU], nU = 0;
            for (int l = 0; l < md->nL; l++) U[nU++] = md->locked[l];
            for (int q = 0; q < nS; q++) U[nU++] = md->friction[st->S[q]];
            for (int r = 0; r < nR; r++)
                if (stuck_R[r]) U[nU++] = md->friction[st->R[r]];
            double DDt[MAXU * MAXU], rate[MAXU], lam[MAXU];
            for (int a = 0; a < nU; a++) {
                const double *da = md->D + (Py_ssize_t)U[a] * m;
                rate[a] = dot(x_new + m, da, m);
                for (int bb = 0; bb < nU; bb++) DDt[a * nU + bb] = dot(da, md->D + (Py_ssize_t)U[bb] * m, m);
            }
            if (solve(DDt, rate, lam, nU)) {
                const double before = 0.5 * dot(x_new + m, x_new + m, m);
                for (int i = 0; i < m; i++) {
                    double add = 0.0;
                    for (int a = 0; a < nU; a++) add += lam[a] * md->D[(Py_ssize_t)U[a] * m + i];
                    x_new[m + i] -= add;
                }
                *work += before - 0.5 * dot(x_new + m, x_new + m, m);
            }
        }
        double slip_work = 0.0;
        for (int r = 0; r < nR; r++) {
            const int j = st->R[r];
            u[r] = cons_R[r] + M[r];
            moment[j] = M[r];
            stuck_new[j] = stuck_R[r];
            slip_work += M[r] * (theta_of(md, x_new, j) - theta_R[r]);
        }
        *work += slip_work;
    }
    int violated = 0;
    if (nS) {
        const int ends_in_pulse = (double)(k + 1) < steps_on + (tail > 0.0);
        for (int q = 0; q < nS; q++) {
            const int j = st->S[q];
            double holding = dot(x_new, st->hold_x + q * s, s) - cons[j];
            if (nR) holding += dot(u, st->hold_u + q * MAXF, nR);
            if (ends_in_pulse) holding += dot(AG, st->hold_g + q * s, s);
            const double vertex = cons[j] == 0.0 ? md->c[j] : 0.0; /* the set-valued contour there */
            if (fabs(holding) > bound[j] + vertex) violated |= 1 << j;
            moment[j] = holding;
            stuck_new[j] = 1;
        }
    }
    return violated;
}

static double stored_energy(const Model *md, const double *x) {
    const int s = md->s;
    double quad = 0.0;
    for (int k = 0; k < md->nnz; k++) quad += md->Pval[k] * x[md->Prow[k]] * x[md->Pcol[k]];
    double e = 0.5 * quad, pot = 0.0;
    for (int j = 0; j < md->nF; j++)
        if (md->c[j] != 0.0) pot += fabs(theta_of(md, x, j)) * md->c[j];
    return e + pot;
}

static int read_model(const double *c, Py_ssize_t len, Model *md) {
    if (len < C_HEADER) return 0;
    md->s = (int)c[C_S];
    md->nF = (int)c[C_NF];
    md->nA = (int)c[C_NA];
    md->nJ = (int)c[C_NJ];
    md->m = (int)c[C_M];
    md->nL = (int)c[C_NL];
    md->nsets = (int)c[C_NSETS];
    md->h = c[C_H];
    md->lag = c[C_LAG];
    md->r = c[C_R];
    md->vertex = c[C_VERTEX];
    const int s = md->s, nF = md->nF, nJ = md->nJ, m = md->m, nL = md->nL;
    if (s < 2 || s > MAXS || nF < 0 || nF > MAXF || nJ < 1 || nJ > MAXJ || 2 * m != s || nL < 0 ||
        nL > nJ || md->nsets != (1 << nF) || md->nA > nF || nL + nF > MAXU)
        return 0;
    Py_ssize_t at = C_HEADER;
    md->D1F = c + at; at += nF * s;
    md->D2F = c + at; at += nF * s;
    for (int j = 0; j < nF; j++) {
        int lo = m, hi = 0;
        for (int i = 0; i < m; i++)
            if (md->D1F[j * s + i] != 0.0 || md->D2F[j * s + m + i] != 0.0) {
                if (i < lo) lo = i;
                hi = i + 1;
            }
        md->lo[j] = lo < hi ? lo : 0;
        md->hi[j] = lo < hi ? hi : 0;
    }
    md->c = c + at; at += nF;
    md->P = c + at; at += s * s;
    md->nnz = 0;
    for (int i = 0; i < s; i++)
        for (int j = 0; j < s; j++)
            if (md->P[i * s + j] != 0.0) {
                md->Prow[md->nnz] = i;
                md->Pcol[md->nnz] = j;
                md->Pval[md->nnz++] = md->P[i * s + j];
            }
    md->D = c + at; at += nJ * m;
    for (int j = 0; j < nF; j++) md->friction[j] = (int)c[at + j];
    at += nF;
    for (int j = 0; j < nL; j++) md->locked[j] = (int)c[at + j];
    at += nL;
    md->passive = c + at; at += nF;
    md->pk0 = c + at; at += nF;
    md->pk1 = c + at; at += nF;
    md->run = (int)c[C_RUN];
    md->runs = c + at + md->nsets * set_size(s);
    if (md->run < 0 || len != at + md->nsets * set_size(s) + (Py_ssize_t)md->run * (2 * s * s + 6 * s)) return 0;
    for (int k = 0; k < md->nsets; k++) {
        const double *b = c + at + k * set_size(s);
        Set *st = &md->sets[k];
        st->nR = (int)b[0];
        st->nS = (int)b[1];
        if (st->nR + st->nS != nF) return 0;
        for (int j = 0; j < MAXF; j++) {
            st->R[j] = (int)b[2 + j];
            st->S[j] = (int)b[8 + j];
        }
        const double *p = b + 14;
        st->PhiT = p; p += s * s;
        st->Gamma = p; p += 6 * s;
        st->G = p; p += 36;
        st->Adisp = p; p += 36;
        st->Adisp_inv = p; p += 36;
        st->hold_x = p; p += 6 * s;
        st->hold_u = p; p += 36;
        st->hold_g = p;
    }
    return 1;
}

enum { B_CONSTS, B_STATE, B_STUCK, B_STEPS, B_FORCING, B_COMMAND, B_OUT, N_BUFFERS };

static PyObject *advance(PyObject *self, PyObject *const *args, Py_ssize_t nargs) {
    (void)self;
    if (nargs != N_BUFFERS + 1) {
        PyErr_SetString(PyExc_TypeError, "advance(consts, state, stuck, steps, forcing, command, out, substeps)");
        return NULL;
    }
    const long substeps = PyLong_AsLong(args[N_BUFFERS]);
    if (substeps == -1 && PyErr_Occurred()) return NULL;
    if (substeps < 1) {
        PyErr_SetString(PyExc_ValueError, "substeps must be >= 1");
        return NULL;
    }
    Py_buffer v[N_BUFFERS];
    int held = 0;
    for (; held < N_BUFFERS; held++) {
        const int writable = held != B_CONSTS && held != B_FORCING && held != B_COMMAND;
        if (PyObject_GetBuffer(args[held], &v[held], writable ? PyBUF_WRITABLE | PyBUF_C_CONTIGUOUS
                                                              : PyBUF_C_CONTIGUOUS) < 0) {
            for (int i = 0; i < held; i++) PyBuffer_Release(&v[i]);
            return NULL;
        }
    }
    static Model md; /* large; the GIL serialises calls */
    PyObject *result = NULL;
    if (!read_model((const double *)v[B_CONSTS].buf, v[B_CONSTS].len / (Py_ssize_t)sizeof(double), &md)) {
        PyErr_SetString(PyExc_ValueError, "consts does not match its header");
        goto done;
    }
    const int s = md.s, nF = md.nF, nA = md.nA;
    const Py_ssize_t E = v[B_STEPS].len / (Py_ssize_t)sizeof(int64_t);
    const Py_ssize_t state_w = s + nF + nA + 1, forcing_w = 2 * (Py_ssize_t)md.nsets * s + s + 2,
                     out_w = 2 + 3 * nF;
    if (v[B_STATE].len != E * state_w * 8 || v[B_STUCK].len != E * nF || v[B_FORCING].len != E * forcing_w * 8 ||
        v[B_COMMAND].len != E * nA * 8 || v[B_OUT].len != E * out_w * 8) {
        PyErr_SetString(PyExc_ValueError, "a buffer's size does not match the batch");
        goto done;
    }
    double *state = (double *)v[B_STATE].buf;
    uint8_t *stuck = (uint8_t *)v[B_STUCK].buf;
    int64_t *steps = (int64_t *)v[B_STEPS].buf;
    const double *forcing = (const double *)v[B_FORCING].buf;
    const double *command = (const double *)v[B_COMMAND].buf;
    double *out = (double *)v[B_OUT].buf;
    for (Py_ssize_t e = 0; e < E; e++) {
        double *x = state + e * state_w, *mu = x + s, *applied = mu + nF, *energy = applied + nA;
        uint8_t *st = stuck + e * nF;
        const double *cmd = command + e * nA, *fc = forcing + e * forcing_w;
        double *o = out + e * out_w;
        memset(o, 0, sizeof(double) * out_w);
        double x_new[MAXS], moment[MAXF], bound[MAXF], trial_x[MAXS], trial_moment[MAXF];
        int stuck_new[MAXF], trial_stuck[MAXF];
        int try_run = 1;
        for (long sub = 0; sub < substeps; sub++) {
            int all_stuck = nF > 0;
            for (int j = 0; j < nF; j++) all_stuck &= st[j] != 0;
            const double steps_on = fc[2 * md.nsets * s + s];
            if (try_run && all_stuck && md.run > 0 && (double)steps[e] > steps_on) {
                /* a run of steps in which every joint stays stuck, the pulse over: one composed map */
                const long most = substeps - sub < md.run ? substeps - sub : md.run;
                const Py_ssize_t per = 2 * (Py_ssize_t)s * s + 6 * s;
                double theta0[MAXF], cons0[MAXF], applied_k[MAXF], hold[MAXF], hold_sum[MAXF], pot = 0.0;
                for (int j = 0; j < nF; j++) {
                    theta0[j] = theta_of(&md, x, j);
                    cons0[j] = md.c[j] != 0.0 && fabs(theta0[j]) > md.vertex * theta_scale_of(&md, x, j)
                                   ? md.c[j] * sgn(theta0[j]) : 0.0;
                    if (md.c[j] != 0.0) pot += fabs(theta0[j]) * md.c[j];
                    hold_sum[j] = 0.0;
                }
                for (int a = 0; a < nA; a++) applied_k[a] = applied[a];
                long r = 0;
                for (long l = 1; l <= most; l++) {
                    double next_applied[MAXF], hold_l[MAXF];
                    int ok = 1;
                    for (int a = 0; a < nA; a++)
                        next_applied[a] = md.lag ? cmd[a] + (applied_k[a] - cmd[a]) * md.lag : cmd[a];
                    const double *rows = md.runs + (l - 1) * per + (Py_ssize_t)s * s;
                    for (int j = 0; j < nF && ok; j++) {
                        const double N = md.passive[j] != 0.0 ? md.pk0[j] + md.pk1[j] * fabs(theta0[j])
                                                              : next_applied[j];
                        hold_l[j] = dot(rows + j * s, x, s) - cons0[j];
                        ok = fabs(hold_l[j]) <= mu[j] * md.r * N + (cons0[j] == 0.0 ? md.c[j] : 0.0);
                    }
                    if (!ok) break;
                    for (int a = 0; a < nA; a++) applied_k[a] = next_applied[a];
                    for (int j = 0; j < nF; j++) {
                        hold[j] = hold_l[j];
                        hold_sum[j] += hold_l[j];
                    }
                    r = l;
                }
                if (r > 0) {
                    const double *PhiT = md.runs + (r - 1) * per, *Q = PhiT + s * s + 6 * s;
                    double quad = 0.0;
                    for (int i = 0; i < s; i++) quad += x[i] * dot(Q + i * s, x, s);
                    static const double zeros[MAXS];
                    matvec_t(PhiT, x, zeros, x_new, s);
                    memcpy(x, x_new, sizeof(double) * s);
                    o[0] += quad + md.h * (double)r * pot;
                    for (int j = 0; j < nF; j++) {
                        o[2 + j] = hold[j];
                        o[2 + nF + j] += hold_sum[j];
                        o[2 + 2 * nF + j] += (double)r;
                    }
                    for (int a = 0; a < nA; a++) applied[a] = applied_k[a];
                    *energy = stored_energy(&md, x);
                    steps[e] += r;
                    sub += r - 1;
                    try_run = r == most; /* a joint releases next: take that step plainly */
                    continue;
                }
                try_run = 0;
            }
            try_run = 1;
            for (int a = 0; a < nA; a++) applied[a] = md.lag ? cmd[a] + (applied[a] - cmd[a]) * md.lag : cmd[a];
            for (int j = 0; j < nF; j++) {
                double N;
                if (md.passive[j] != 0.0) N = md.pk0[j] + md.pk1[j] * fabs(theta_of(&md, x, j));
                else N = applied[j];
                bound[j] = mu[j] * md.r * N;
            }
            int mask = 0;
            for (int j = 0; j < nF; j++) mask |= st[j] ? 1 << j : 0;
            double work = 0.0;
            for (;;) {
                const int violated = step_set(&md, mask, x, bound, (long)steps[e], fc, trial_x, trial_stuck,
                                              trial_moment, &work);
                if (!violated) break;
                mask &= ~violated;
            }
            memcpy(x_new, trial_x, sizeof(double) * s);
            memcpy(moment, trial_moment, sizeof(double) * nF);
            memcpy(stuck_new, trial_stuck, sizeof(int) * nF);
            const double e_new = stored_energy(&md, x_new);
            o[0] += 0.5 * md.h * (*energy + e_new);
            o[1] += work;
            for (int j = 0; j < nF; j++) {
                o[2 + j] = moment[j];
                o[2 + nF + j] += moment[j];
                o[2 + 2 * nF + j] += stuck_new[j];
                st[j] = (uint8_t)stuck_new[j];
            }
            memcpy(x, x_new, sizeof(double) * s);
            *energy = e_new;
            steps[e] += 1;
        }
    }
    result = Py_None;
    Py_INCREF(result);
done:
    for (int i = 0; i < N_BUFFERS; i++) PyBuffer_Release(&v[i]);
    return result;
}

static PyMethodDef methods[] = {
    {"advance", (PyCFunction)(void (*)(void))advance, METH_FASTCALL,
     "advance(consts, state, stuck, steps, forcing, command, out, substeps): the chain solver's steps"},
    {NULL, NULL, 0, NULL},
};

static struct PyModuleDef module = {PyModuleDef_HEAD_INIT, "_chain_kernel", NULL, -1, methods, NULL, NULL, NULL, NULL};

PyMODINIT_FUNC PyInit__chain_kernel(void) {
    PyObject *mod = PyModule_Create(&module);
    if (mod == NULL) return NULL;
    PyModule_AddIntConstant(mod, "HEADER", C_HEADER);
    PyModule_AddIntConstant(mod, "MAX_STATE", MAXS);
    PyModule_AddIntConstant(mod, "MAX_FRICTION", MAXF);
    return mod;
}
