/* The fixed-step joint solver of jointgym.dynamics.fixed_step, compiled: one call advances a
 * batch of environments by `substeps` solver steps with the normal-force command held.
 *
 * Each solver step is the scheme of fixed_step's docstring: exact zero-order hold of the
 * linear part (Phi = e^{A h}, Gamma = Psi B), the pulse terms of ZOHStepper.forcing, implicit
 * set-valued friction M_f = clip(-w / g_M, -mu r N, mu r N) on the free end-of-step slip rate w,
 * the passivity projection of the held moment (passive_window; a projected stick ends with a
 * plastic impulse), the locked propagator (Eq. 31) while the joint sticks and its holding moment
 * stays within mu r N, the passive joint's normal force and Sgn(theta) moment (Eqs. 6-7), the
 * first-order actuator lag, the trapezoidal energy integral and the friction work.
 * lcp_step.LCPCore on the system's OneJointStructure (numpy) is the readable reference; tests
 * hold the two equal to round-off. Every environment gets its own arithmetic in a fixed order (alone, or as one lane of
 * a block of BLOCK environments stepped together), so its result does not depend on the batch.
 *
 * Layouts (all C-contiguous):
 *   consts  float64  header (HEADER doubles) then Phi (s*s), D2 Phi (s), Phi_locked (s*s),
 *                    hold_row Phi_locked (s), Gamma (s), D1 (s), D2 (s), hold_row (s), B (s), P (s*s),
 *                    output rows (n_out*s), observation rows (n_obs*s), their divisors (n_obs)
 *   state   float64  (E, s + 3): x, mu, applied normal force, stored energy
 *   stuck   bool     (E,)
 *   steps   int64    (E,)  solver steps since reset
 *   forcing float64  (E, 4 s + 3): full, partial, full_locked, partial_locked, hold, steps_on, tail
 *   command float64  (E,)  commanded normal force [N], >= 0
 *   out     float64  (7 + n_out, E), one row per quantity: int E dt, friction work, last friction
 *                    moment, stuck steps, stored energy, applied normal force, the sum of the
 *                    solver steps' friction moments (their mean times substeps), then the output
 *                    rows' values (row . x at the end)
 *   obs     float32  (E, n_obs): (obs row . x) / divisor at the end (the observation), or empty
 *                    for none
 *   tables  float64  the composed maps for `substeps` = m (layout at `Tables`), or empty
 *
 * Composed substeps. With the pulse over and the command held, a run of solver steps in which
 * every friction decision comes out as in the first is one affine map of the state: while the
 * joint slips with sign sigma the implicit law returns sigma mu r N_k each step, while it sticks
 * the locked propagator applies. For each environment the kernel predicts, one step ahead at a
 * time, the quantity the next step's decision uses (the free sticking moment, or the holding
 * moment) as a linear function of the state at the start of the run, until a decision would
 * change; it takes that run with one matrix product, the step where the decision changes as a
 * plain step, and repeats. The maps are the products of the plain step's matrices
 * (jointgym.dynamics.core.composed_tables), so a run equals its steps to round-off.
 */
#define PY_SSIZE_T_CLEAN
#include <Python.h>
#include <math.h>
#include <stdint.h>
#include <string.h>

enum {
    H_S, H_NOUT, H_H, H_R, H_LAG, H_GM, H_NEG_INV_GM, H_PASSIVE, H_PK0, H_PK1, H_CONS, H_NOBS,
    H_OBS_IDENTITY, H_A, H_INV_SLIP, HEADER = 16
};
#define MAX_S 128 /* the largest state: 32 modes per beam */
#define OUT_PER_ENV 5 /* per-environment results of a block: integral, work, moment, stuck steps, moment sum */
#define OUT_QUANTITIES 7 /* rows of out before the output rows (OUT_* in core.py) */

typedef struct {
    const double *Phi, *D2Phi, *PhiL, *holdPhiL, *Gamma, *D1, *D2, *hold_row, *B, *P, *Out, *ObsRows, *ObsDiv;
    int obs_identity;
} Matrices;

/* clamp of a finite value (fmin/fmax are library calls here, for their NaN rules) */
static inline double clamp(const double v, const double lo, const double hi) {
    return v < lo ? lo : (v > hi ? hi : v);
}

static inline double dot(const double *a, const double *b, int n) {
    double acc = 0.0;
    for (int i = 0; i < n; i++) acc += a[i] * b[i];
    return acc;
}

/* The interval [lo, hi] of step displacements over which the held joint moment adds no energy
 * (step 3 of fixed_step's docstring). Held moment u: delta = d_free - a u, balance
 * Pi = u delta - c (|theta + delta| - |theta|), concave in delta and 0 at delta = 0. Written for
 * theta >= 0 and mirrored: without a zero crossing Pi = delta (d_free - a c - delta) / a, with one
 * (delta < -theta) Pi = -(delta^2 - (d_free + a c) delta - 2 a c theta) / a, whose negative root
 * is taken. */
static inline void passive_window(const double theta, const double d_free, const double a, const double c,
                                  double *lo, double *hi) {
    const double sign = theta < 0.0 ? -1.0 : 1.0;
    const double t = sign * theta, d = sign * d_free, ac = a * c;
    const double no_cross = d - ac;
    const double up = no_cross > 0.0 ? no_cross : 0.0;
    double down;
    if (no_cross > -t) {
        down = no_cross < 0.0 ? no_cross : 0.0;
    } else {
        const double b = d + ac, root = sqrt(b * b + 8.0 * ac * t);
        down = b <= 0.0 ? 0.5 * (b - root) : -4.0 * ac * t / (b + root);
    }
    *lo = sign > 0.0 ? down : -up;
    *hi = sign > 0.0 ? up : -down;
}

/* The passivity projection of the held moment u_c + *moment (step 3 of fixed_step): returns
 * whether it moved the moment (then the joint is not stuck at the end of the step). */
static inline int project_passive(const double theta, const double theta_free, const double a, const double c,
                                  const double u_c, double *moment) {
    double lo, hi;
    const double d_free = theta_free - theta;
    const double delta = d_free - a * (u_c + *moment);
    passive_window(theta, d_free, a, c, &lo, &hi);
    if (!(delta < lo || delta > hi)) return 0;
    *moment = (d_free - clamp(delta, lo, hi)) / a - u_c;
    return 1;
}

static inline double energy_of(const double *P, const double *x, int s) {
    double acc = 0.0;
    for (int i = 0; i < s; i++) acc += x[i] * dot(P + i * s, x, s);
    return 0.5 * acc;
}

/* Environments are advanced in blocks of BLOCK, substep by substep, in a structure-of-arrays
 * layout: each operation is a loop over the block's environments, which the compiler turns
 * into vector instructions, and the environments' independent chains of dependent operations
 * overlap. Every environment still sees exactly its own arithmetic, in the same order. */
#define BLOCK 16
#define SCRATCH_ARRAYS 9
#define MAX_SUBSTEPS (1 << 20)
#define MAX_ROWS (1 << 20)

static inline __attribute__((always_inline)) void advance_block(
    const int s, const int BS, const double *c, const Matrices *M, double *state, uint8_t *stuck_p,
    int64_t *steps_p, const double *forcing, const double *command, double *out4, const int nb,
    const int substeps, double *scratch) {
    const double h = c[H_H], r = c[H_R], lag = c[H_LAG], g_M = c[H_GM], neg_inv_g_M = c[H_NEG_INV_GM];
    const double a = c[H_A], inv_slip = c[H_INV_SLIP];
    const int passive = c[H_PASSIVE] != 0.0;
    const double pk0 = c[H_PK0], pk1 = c[H_PK1], cons_gain = c[H_CONS];
    const int S = s + 3, F = 4 * s + 3;
    /* (s, BS) arrays in `scratch` (SCRATCH_ARRAYS * s * BLOCK doubles), element (i, b) at i * BS + b */
    double *x = scratch, *xf = x + s * BS, *xl = xf + s * BS, *force = xl + s * BS, *fl = force + s * BS;
    double *full = fl + s * BS, *partial = full + s * BS, *full_l = partial + s * BS;
    double *partial_l = full_l + s * BS;
    double f_hold[BLOCK], tail[BLOCK], mu_r[BLOCK], applied[BLOCK], energy[BLOCK], cmd[BLOCK];
    double theta[BLOCK], theta_free[BLOCK], impulse[BLOCK], cons[BLOCK], bound[BLOCK], rate[BLOCK], moment[BLOCK], holding[BLOCK];
    double integral[BLOCK], work_sum[BLOCK], stuck_steps[BLOCK], moment_sum[BLOCK], tmp[BLOCK];
    int64_t k[BLOCK], steps_on[BLOCK];
    int stuck[BLOCK], stuck_new[BLOCK], kicked[BLOCK], on[BLOCK], on_full[BLOCK], pulse_left = 0;
    int b;
    for (b = 0; b < BS; b++) {
        const int e = b < nb ? b : nb - 1;  /* pad a short block with copies of its last row */
        const double *st = state + e * S, *fe = forcing + e * F;
        for (int i = 0; i < s; i++) {
            x[(i) * BS + b] = st[i];
            full[(i) * BS + b] = fe[i];
            partial[(i) * BS + b] = fe[s + i];
            full_l[(i) * BS + b] = fe[2 * s + i];
            partial_l[(i) * BS + b] = fe[3 * s + i];
        }
        mu_r[b] = st[s] * r;
        applied[b] = st[s + 1];
        energy[b] = st[s + 2];
        f_hold[b] = fe[4 * s];
        steps_on[b] = (int64_t)fe[4 * s + 1];
        tail[b] = fe[4 * s + 2];
        stuck[b] = stuck_p[e];
        k[b] = steps_p[e];
        cmd[b] = command[e];
        integral[b] = work_sum[b] = stuck_steps[b] = moment_sum[b] = 0.0;
        moment[b] = cons[b] = 0.0; /* cons stays 0 for an active joint (cons_gain = 0 too) */
        pulse_left |= k[b] <= steps_on[b];
    }
    for (int j = 0; j < substeps; j++) {
        for (b = 0; b < BS; b++) {
            double acc = 0.0;
            for (int i = 0; i < s; i++) acc += M->D1[i] * x[(i) * BS + b];
            theta[b] = acc;
        }
        if (passive) {
            for (b = 0; b < BS; b++) {
                applied[b] = pk0 + pk1 * fabs(theta[b]);
                cons[b] = cons_gain * (double)((theta[b] > 0.0) - (theta[b] < 0.0));
            }
        } else if (lag != 0.0) {
            for (b = 0; b < BS; b++) applied[b] = cmd[b] + (applied[b] - cmd[b]) * lag;
        } else {
            for (b = 0; b < BS; b++) applied[b] = cmd[b];
        }
        /* mu r N, as (mu r) N: the reference multiplies mu * r * N left to right */
        for (b = 0; b < BS; b++) bound[b] = mu_r[b] * applied[b];
        for (int i = 0; i < s; i++)
            for (b = 0; b < BS; b++) {
                double acc = 0.0;
                for (int q = 0; q < s; q++) acc += M->Phi[i * s + q] * x[(q) * BS + b];
                xf[(i) * BS + b] = acc;
            }
        for (b = 0; b < BS; b++) {
            double acc = 0.0;
            for (int q = 0; q < s; q++) acc += M->D2Phi[q] * x[(q) * BS + b];
            rate[b] = acc;
        }
        const int pulse_now = pulse_left; /* some environment of the block is in its pulse */
        if (pulse_now) {
            for (b = 0; b < BS; b++) {
                on[b] = k[b] <= steps_on[b];
                on_full[b] = k[b] < steps_on[b];
            }
            for (int i = 0; i < s; i++)
                for (b = 0; b < BS; b++) {
                    force[(i) * BS + b] = on_full[b] ? full[(i) * BS + b] : (on[b] ? partial[(i) * BS + b] : 0.0);
                    fl[(i) * BS + b] = on_full[b] ? full_l[(i) * BS + b] : (on[b] ? partial_l[(i) * BS + b] : 0.0);
                    xf[(i) * BS + b] += force[(i) * BS + b];
                }
            for (b = 0; b < BS; b++) {
                double acc = 0.0;
                for (int q = 0; q < s; q++) acc += force[(q) * BS + b] * M->D2[q];
                rate[b] += acc;
            }
        }
        for (b = 0; b < BS; b++) {
            double acc = 0.0;
            for (int i = 0; i < s; i++) acc += M->D1[i] * xf[(i) * BS + b];
            theta_free[b] = acc;
        }
        if (passive) {
            for (int i = 0; i < s; i++)
                for (b = 0; b < BS; b++) xf[(i) * BS + b] += M->Gamma[i] * cons[b];
            for (b = 0; b < BS; b++) rate[b] += g_M * cons[b];
        }
        for (b = 0; b < BS; b++) {
            const double sticking = rate[b] * neg_inv_g_M;
            moment[b] = clamp(sticking, -bound[b], bound[b]);
            stuck_new[b] = fabs(sticking) <= bound[b] && bound[b] > 0.0;
            kicked[b] = project_passive(theta[b], theta_free[b], a, cons_gain, cons[b], &moment[b]) && stuck_new[b];
        }
        for (int i = 0; i < s; i++)
            for (b = 0; b < BS; b++) xf[(i) * BS + b] += M->Gamma[i] * moment[b];
        int any_stuck = 0;
        for (b = 0; b < BS; b++) any_stuck |= stuck[b];
        if (any_stuck) {
            for (b = 0; b < BS; b++) {
                double acc = 0.0;
                for (int q = 0; q < s; q++) acc += M->holdPhiL[q] * x[(q) * BS + b];
                holding[b] = acc;
            }
            for (int i = 0; i < s; i++)
                for (b = 0; b < BS; b++) {
                    double acc = 0.0;
                    for (int q = 0; q < s; q++) acc += M->PhiL[i * s + q] * x[(q) * BS + b];
                    xl[(i) * BS + b] = acc;
                }
            if (pulse_now) {
                for (int i = 0; i < s; i++)
                    for (b = 0; b < BS; b++) xl[(i) * BS + b] += fl[(i) * BS + b];
                for (b = 0; b < BS; b++) {
                    double acc = 0.0;
                    for (int q = 0; q < s; q++) acc += fl[(q) * BS + b] * M->hold_row[q];
                    holding[b] += acc;
                    holding[b] += f_hold[b] * (double)((k[b] + 1) < steps_on[b] + (tail[b] > 0.0));
                }
            }
            if (passive)
                for (b = 0; b < BS; b++) holding[b] -= cons[b];
            for (b = 0; b < BS; b++) {
                const int hold = stuck[b] && fabs(holding[b]) <= bound[b];
                for (int i = 0; i < s; i++) xf[(i) * BS + b] = hold ? xl[(i) * BS + b] : xf[(i) * BS + b];
                moment[b] = hold ? holding[b] : moment[b];
                stuck_new[b] |= hold;
                kicked[b] &= !hold;
            }
        }
        for (b = 0; b < BS; b++) { /* the end-of-step impulse of a projected stick (fixed_step step 3) */
            impulse[b] = 0.0;
            if (kicked[b]) {
                double rate_end = 0.0;
                for (int i = 0; i < s; i++) rate_end += M->D2[i] * xf[(i) * BS + b];
                for (int i = 0; i < s; i++) xf[(i) * BS + b] -= M->B[i] * (rate_end * inv_slip);
                impulse[b] = -0.5 * rate_end * rate_end * inv_slip;
            }
        }
        for (b = 0; b < BS; b++) {
            double acc = 0.0;
            for (int i = 0; i < s; i++) acc += M->D1[i] * xf[(i) * BS + b];
            tmp[b] = acc; /* theta at the end of the step */
        }
        for (b = 0; b < BS; b++) {
            double acc = 0.0;
            for (int i = 0; i < s; i++) {
                double row = 0.0;
                for (int q = 0; q < s; q++) row += M->P[i * s + q] * xf[(q) * BS + b];
                acc += xf[(i) * BS + b] * row;
            }
            double energy_new = 0.5 * acc;
            if (passive) energy_new += cons_gain * fabs(tmp[b]);
            integral[b] += 0.5 * h * (energy[b] + energy_new);
            work_sum[b] += moment[b] * (tmp[b] - theta[b]) + impulse[b];
            moment_sum[b] += moment[b];
            stuck_steps[b] += stuck_new[b];
            energy[b] = energy_new;
            stuck[b] = stuck_new[b];
            k[b]++;
        }
        for (int i = 0; i < s; i++)
            for (b = 0; b < BS; b++) x[(i) * BS + b] = xf[(i) * BS + b];
        if (pulse_now)
            for (b = 0, pulse_left = 0; b < BS; b++) pulse_left |= k[b] <= steps_on[b];
    }
    for (b = 0; b < nb; b++) {
        double *st = state + b * S, *o = out4 + OUT_PER_ENV * b;
        for (int i = 0; i < s; i++) st[i] = x[(i) * BS + b];
        st[s + 1] = applied[b];
        st[s + 2] = energy[b];
        stuck_p[b] = (uint8_t)stuck[b];
        steps_p[b] = k[b];
        o[0] = integral[b];
        o[1] = work_sum[b];
        o[2] = moment[b];
        o[3] = stuck_steps[b];
        o[4] = moment_sum[b];
    }
}


/* Composed maps for runs of i = 1..m solver steps (built by jointgym.dynamics.core.composed_tables).
 * n = s + 2 and z = [x, sigma mu r N_c, sigma mu r (N_0 - N_c)] (slip moment of step l of a run:
 * z_c + z_d lam^l, with lam the actuator lag per step):
 *   header (3)   s, m, actuator lag per step
 *   W    (m, n)  sticking moment of step l of a slip run: W[l-1] . z
 *   H    (m, s)  holding moment of step l of a locked run: H[l-1] . x
 *   lam  (m + 1) lag^l (lam[0] = 1; 0 for l >= 1 without lag)
 *   Hmax (s)     max over l of |H[l][q]|: |holding moment of any step| <= Hmax . |x|
 *   Hcum (m, s)  sum of the holding moments of the first l steps of a locked run: Hcum[l-1] . x
 *   lamcum (m + 1) sum_{l=1..i} lam^l
 *   DT   (m, n)  theta_l - theta_{l-1} of step l of a slip run: DT[l-1] . z (the run holds while
 *                sigma DT[l-1] . z >= 0: its friction then takes energy out, fixed_step step 3)
 *   then per run length i: LS (s, n) state after a slip run, QS (n, n) h sum_{l<i} E_l of it,
 *   KS (n) sum_l lam^l (theta_l - theta_{l-1}) of it, LL (s, s) state after a locked run,
 *   QL (s, s) h sum_{l<i} E_l of it. */
#define TABLES_HEADER 3 /* s, m, lag: checked against the call */
typedef struct {
    const double *W, *H, *lam, *Hmax, *Hcum, *lamcum, *DT, *per_run;
    int m, n, run_size;
} Tables;

static inline Py_ssize_t tables_size(Py_ssize_t s, Py_ssize_t m) {
    const Py_ssize_t n = s + 2;
    return TABLES_HEADER + m * n + m * s + (m + 1) + s + m * s + (m + 1) + m * n +
           m * (s * n + n * n + n + 2 * s * s);
}

/* One plain solver step of one environment through the block code (a block of one, no outputs);
 * returns its integral, work, friction moment and stuck flag in acc (added / set). */
static inline void plain_step(
    const int s, const double *c, const Matrices *M, double *st, uint8_t *stuck_p, int64_t *steps_p,
    const double *fe, const double *cmd, double *acc, double *scratch) {
    double o[OUT_PER_ENV];
    advance_block(s, 1, c, M, st, stuck_p, steps_p, fe, cmd, o, 1, 1, scratch);
    acc[0] += o[0];
    acc[1] += o[1];
    acc[2] = o[2];
    acc[3] += o[3];
    acc[4] += o[4];
}

/* plain_step for an active joint after its pulse: the same operations as the block code's step
 * without the pulse and passive terms, on the environment's row directly. */
static inline __attribute__((always_inline)) void plain_step_free(
    const int s, const double *c, const Matrices *M, double *st, uint8_t *stuck_p, int64_t *steps_p,
    const double cmd, double *acc) {
    const double h = c[H_H], lag = c[H_LAG], neg_inv_g_M = c[H_NEG_INV_GM];
    double xf[MAX_S], xl[MAX_S];
    const double *x = st;
    const double theta = dot(M->D1, x, s);
    const double applied = lag != 0.0 ? cmd + (st[s + 1] - cmd) * lag : cmd;
    const double bound = st[s] * c[H_R] * applied;
    for (int i = 0; i < s; i++) xf[i] = dot(M->Phi + i * s, x, s);
    const double theta_free = dot(M->D1, xf, s);
    const double sticking = dot(M->D2Phi, x, s) * neg_inv_g_M;
    double moment = clamp(sticking, -bound, bound);
    int stuck_new = fabs(sticking) <= bound && bound > 0.0;
    int kicked = project_passive(theta, theta_free, c[H_A], 0.0, 0.0, &moment) && stuck_new;
    for (int i = 0; i < s; i++) xf[i] += M->Gamma[i] * moment;
    if (*stuck_p) {
        const double holding = dot(M->holdPhiL, x, s);
        if (fabs(holding) <= bound) {
            for (int i = 0; i < s; i++) xl[i] = dot(M->PhiL + i * s, x, s);
            memcpy(xf, xl, sizeof(double) * s);
            moment = holding;
            stuck_new = 1;
            kicked = 0;
        }
    }
    double impulse = 0.0;
    if (kicked) {
        const double rate_end = dot(M->D2, xf, s), inv_slip = c[H_INV_SLIP];
        for (int i = 0; i < s; i++) xf[i] -= M->B[i] * (rate_end * inv_slip);
        impulse = -0.5 * rate_end * rate_end * inv_slip;
    }
    const double theta_new = dot(M->D1, xf, s);
    const double energy_new = energy_of(M->P, xf, s);
    acc[0] += 0.5 * h * (st[s + 2] + energy_new);
    acc[1] += moment * (theta_new - theta) + impulse;
    acc[2] = moment;
    acc[3] += stuck_new;
    acc[4] += moment;
    memcpy(st, xf, sizeof(double) * s);
    st[s + 1] = applied;
    st[s + 2] = energy_new;
    *stuck_p = (uint8_t)stuck_new;
    *steps_p += 1;
}

static inline __attribute__((always_inline)) void advance_composed(
    const int s, const double *c, const Matrices *M, const Tables *T, double *st, uint8_t *stuck_p,
    int64_t *steps_p, const double *fe, const double *cmd, double *o, double *scratch) {
    const int m = T->m, n = s + 2;
    const double h = c[H_H], r = c[H_R];
    const int64_t steps_on = (int64_t)fe[4 * s + 1];
    double acc[OUT_PER_ENV] = {0.0, 0.0, 0.0, 0.0, 0.0};
    double z[MAX_S + 2], x_new[MAX_S];
    int j = 0;
    while (j < m) {
        if (*steps_p <= steps_on) { /* the pulse acts in this step */
            plain_step(s, c, M, st, stuck_p, steps_p, fe, cmd, acc, scratch);
            j++;
            continue;
        }
        const int R = m - j;
        const double mu_r = st[s] * r, a0 = st[s + 1];
        const double bc = mu_r * cmd[0], bd = mu_r * (a0 - cmd[0]);
        const double *x = st;
        int run = 0;
        double last = 0.0; /* the last prediction that held */
        if (*stuck_p) {
            /* if even the largest holding moment the run could need stays within the smallest
             * bound, every step holds (with a margin for the predictions' round-off) */
            double reach = 0.0;
            for (int q = 0; q < s; q++) reach += T->Hmax[q] * fabs(x[q]);
            if (reach * (1.0 + 1e-12) <= bc + (bd < 0.0 ? bd : 0.0) * T->lam[1]) {
                run = R;
                last = dot(T->H + (R - 1) * s, x, s);
            }
            /* else predictions one step at a time, stopping at the first that fails */
            for (; run < R; run++) {
                const double holding = dot(T->H + run * s, x, s);
                if (!(fabs(holding) <= bc + bd * T->lam[run + 1])) break;
                last = holding;
            }
            if (run) {
                const double *LL = T->per_run + (run - 1) * T->run_size + s * n + n * n + n;
                const double *QL = LL + s * s;
                double quad = 0.0;
                for (int i = 0; i < s; i++) {
                    double row = 0.0, q2 = 0.0;
                    for (int q = 0; q < s; q++) {
                        row += LL[i * s + q] * x[q];
                        q2 += QL[i * s + q] * x[q];
                    }
                    x_new[i] = row;
                    quad += x[i] * q2;
                }
                acc[2] = last; /* a locked run does no work: theta is held (Eq. 31) */
                acc[3] += run;
                acc[4] += dot(T->Hcum + (run - 1) * s, x, s);
                const double energy_new = energy_of(M->P, x_new, s);
                acc[0] += 0.5 * h * st[s + 2] + quad + 0.5 * h * energy_new;
                memcpy(st, x_new, sizeof(double) * s);
                st[s + 2] = energy_new;
            }
        } else {
            /* the first step's sticking moment does not depend on the slip moment (W[0][s:] = 0) */
            const double first = dot(T->W, x, s);
            const int no_friction = bc == 0.0 && bd == 0.0;
            const double sigma = first > 0.0 ? 1.0 : -1.0;
            memcpy(z, x, sizeof(double) * s);
            z[s] = no_friction ? 0.0 : sigma * bc;
            z[s + 1] = no_friction ? 0.0 : sigma * bd;
            if (no_friction)
                run = R;
            else
                for (; run < R; run++)
                    if (!(sigma * dot(T->W + run * n, z, n) > bc + bd * T->lam[run + 1]) ||
                        !(sigma * dot(T->DT + run * n, z, n) >= 0.0))
                        break;
            if (run) {
                const double *LS = T->per_run + (run - 1) * T->run_size;
                const double *QS = LS + s * n, *KS = QS + n * n;
                double quad = 0.0, lag_work = 0.0;
                for (int i = 0; i < s; i++) {
                    double row = 0.0;
                    for (int q = 0; q < n; q++) row += LS[i * n + q] * z[q];
                    x_new[i] = row;
                }
                for (int i = 0; i < n; i++) {
                    double q2 = 0.0;
                    for (int q = 0; q < n; q++) q2 += QS[i * n + q] * z[q];
                    quad += z[i] * q2;
                    lag_work += KS[i] * z[i];
                }
                const double theta0 = dot(M->D1, x, s), theta_new = dot(M->D1, x_new, s);
                acc[1] += z[s] * (theta_new - theta0) + z[s + 1] * lag_work;
                acc[2] = z[s] + z[s + 1] * T->lam[run];
                acc[4] += run * z[s] + z[s + 1] * T->lamcum[run];
                const double energy_new = energy_of(M->P, x_new, s);
                acc[0] += 0.5 * h * st[s + 2] + quad + 0.5 * h * energy_new;
                memcpy(st, x_new, sizeof(double) * s);
                st[s + 2] = energy_new;
                *stuck_p = 0;
            }
        }
        if (run) {
            st[s + 1] = cmd[0] + (a0 - cmd[0]) * T->lam[run];
            *steps_p += run;
            j += run;
        }
        if (j < m) { /* the step in which a decision changes */
            plain_step_free(s, c, M, st, stuck_p, steps_p, cmd[0], acc);
            j++;
        }
    }
    o[0] = acc[0];
    o[1] = acc[1];
    o[2] = acc[2];
    o[3] = acc[3];
    o[4] = acc[4];
}

/* An environment's results, column-major: out[k * E + e] for quantity k (OUT_* in core.py), and
 * its observation, obs[e * n_obs + i] = (float)((row_i . x) / divisor_i). */
static inline __attribute__((always_inline)) void write_results(
    const int s, const int n_out, const int n_obs, const Matrices *M, const double *st, const double *o4,
    double *out, float *obs, const Py_ssize_t e, const Py_ssize_t E) {
    out[e] = o4[0];
    out[E + e] = o4[1];
    out[2 * E + e] = o4[2];
    out[3 * E + e] = o4[3];
    out[4 * E + e] = st[s + 2];
    out[5 * E + e] = st[s + 1];
    out[6 * E + e] = o4[4];
    for (int i = 0; i < n_out; i++) out[(7 + i) * E + e] = dot(M->Out + i * s, st, s);
    if (M->obs_identity) /* the rows are the identity: row_i . x is x_i exactly (n_obs = s) */
        for (int i = 0; i < s; i++) obs[e * s + i] = (float)(st[i] / M->ObsDiv[i]);
    else
        for (int i = 0; i < n_obs; i++)
            obs[e * n_obs + i] = (float)(dot(M->ObsRows + i * s, st, s) / M->ObsDiv[i]);
}


/* The loop over environments. */
static int run_all(const int s, const int n_out, const int n_obs, const int m, const double *c,
                    const Matrices *Mp, const double *tables, double *state, uint8_t *stuck,
                    int64_t *steps, const double *forcing, const double *command, double *out,
                    float *obs, const Py_ssize_t E) {
    const Matrices M = *Mp;
    const int S = s + 3, F = 4 * s + 3;
    double o4[OUT_PER_ENV * BLOCK];
    double *scratch = (double *)PyMem_Malloc(sizeof(double) * SCRATCH_ARRAYS * s * BLOCK);
    if (scratch == NULL) return -1;
    if (tables != NULL) {
        Tables T;
        const int n = s + 2;
        T.m = m;
        T.n = n;
        T.W = tables + TABLES_HEADER;
        T.H = T.W + m * n;
        T.lam = T.H + m * s;
        T.Hmax = T.lam + m + 1;
        T.Hcum = T.Hmax + s;
        T.lamcum = T.Hcum + m * s;
        T.DT = T.lamcum + m + 1;
        T.per_run = T.DT + m * n;
        T.run_size = s * n + n * n + n + 2 * s * s;
        for (Py_ssize_t e = 0; e < E; e++) {
            double *st = state + e * S;
            const double *fe = forcing + e * F, *ce = command + e;
            if (s == 4)
                advance_composed(4, c, &M, &T, st, stuck + e, steps + e, fe, ce, o4, scratch);
            else if (s == 2)
                advance_composed(2, c, &M, &T, st, stuck + e, steps + e, fe, ce, o4, scratch);
            else
                advance_composed(s, c, &M, &T, st, stuck + e, steps + e, fe, ce, o4, scratch);
            if (s == 4)
                write_results(4, n_out, n_obs, &M, st, o4, out, obs, e, E);
            else
                write_results(s, n_out, n_obs, &M, st, o4, out, obs, e, E);
        }
        PyMem_Free(scratch);
        return 0;
    }
    for (Py_ssize_t e = 0; e < E; e += BLOCK) {
        const int nb = E - e < BLOCK ? (int)(E - e) : BLOCK;
        double *st = state + e * S;
        const double *fe = forcing + e * F, *ce = command + e;
        uint8_t *sk = stuck + e;
        int64_t *sp = steps + e;
        /* a lone environment (the single env) runs in a block of one */
        if (nb == 1 && s == 4)
            advance_block(4, 1, c, &M, st, sk, sp, fe, ce, o4, nb, m, scratch);
        else if (nb == 1 && s == 2)
            advance_block(2, 1, c, &M, st, sk, sp, fe, ce, o4, nb, m, scratch);
        else if (nb == 1)
            advance_block(s, 1, c, &M, st, sk, sp, fe, ce, o4, nb, m, scratch);
        else if (s == 4)
            advance_block(4, BLOCK, c, &M, st, sk, sp, fe, ce, o4, nb, m, scratch);
        else if (s == 2)
            advance_block(2, BLOCK, c, &M, st, sk, sp, fe, ce, o4, nb, m, scratch);
        else
            advance_block(s, BLOCK, c, &M, st, sk, sp, fe, ce, o4, nb, m, scratch);
        for (int b = 0; b < nb; b++)
            write_results(s, n_out, n_obs, &M, st + b * S, o4 + OUT_PER_ENV * b, out, obs, e + b, E);
    }
    PyMem_Free(scratch);
    return 0;
}

/* The buffers of advance, in argument order: name, writable, accepted struct formats, item size.
 * The first two (consts, tables) have their own layouts; the others hold E rows each. */
enum { B_CONSTS, B_TABLES, B_STATE, B_STUCK, B_STEPS, B_FORCING, B_COMMAND, B_OUT, B_OBS, N_BUFFERS };
typedef struct {
    const char *name;
    int writable;
    const char *formats, *type;
    Py_ssize_t itemsize;
} BufferSpec;
static const BufferSpec BUFFERS[N_BUFFERS] = {
    {"consts", 0, "d", "float64", 8}, {"tables", 0, "d", "float64", 8}, {"state", 1, "d", "float64", 8},
    {"stuck", 1, "?Bb", "bool", 1},   {"steps", 1, "ql", "int64", 8},   {"forcing", 0, "d", "float64", 8},
    {"command", 0, "d", "float64", 8}, {"out", 1, "d", "float64", 8},   {"obs", 1, "f", "float32", 4},
};

static PyObject *advance(PyObject *self, PyObject *const *args, Py_ssize_t nargs) {
    (void)self;
    if (nargs != N_BUFFERS + 1) {
        PyErr_SetString(PyExc_TypeError,
                        "advance(consts, tables, state, stuck, steps, forcing, command, out, obs, substeps)");
        return NULL;
    }
    const long substeps = PyLong_AsLong(args[N_BUFFERS]);
    if (substeps == -1 && PyErr_Occurred()) return NULL;
    if (substeps < 1 || substeps > MAX_SUBSTEPS) {
        PyErr_Format(PyExc_ValueError, "substeps must be in [1, %d], got %ld", MAX_SUBSTEPS, substeps);
        return NULL;
    }
    Py_buffer v[N_BUFFERS];
    int held = 0, ok = 1;
    for (; held < N_BUFFERS; held++) {
        const BufferSpec *spec = &BUFFERS[held];
        const int flags = (spec->writable ? PyBUF_WRITABLE : PyBUF_SIMPLE) | PyBUF_FORMAT;
        if (PyObject_GetBuffer(args[held], &v[held], flags) < 0) {
            PyErr_Clear();
            PyErr_Format(PyExc_ValueError, "%s must be a C-contiguous%s array", spec->name,
                         spec->writable ? " writable" : "");
            ok = 0;
            break;
        }
        const char *f = v[held].format ? v[held].format : "B";
        if (f[0] == '<' || f[0] == '=' || f[0] == '@') f++;
        if (!(strchr(spec->formats, f[0]) != NULL && f[0] != '\0' && f[1] == '\0' &&
              v[held].itemsize == spec->itemsize)) {
            PyErr_Format(PyExc_ValueError, "%s must hold %s, got format '%s'", spec->name, spec->type, f);
            held++;
            ok = 0;
            break;
        }
    }
    int s = 0, n_out = 0, n_obs = 0;
    Py_ssize_t E = 0;
    if (ok) {
        const double *c = (const double *)v[B_CONSTS].buf;
        if (v[B_CONSTS].len < (Py_ssize_t)(HEADER * sizeof(double))) {
            PyErr_SetString(PyExc_ValueError, "consts is too short");
            ok = 0;
        } else {
            const int counts_ok = c[H_S] >= 1 && c[H_S] <= MAX_S && c[H_S] == floor(c[H_S]) &&
                                  c[H_NOUT] >= 0 && c[H_NOUT] <= MAX_ROWS && c[H_NOUT] == floor(c[H_NOUT]) &&
                                  c[H_NOBS] >= 0 && c[H_NOBS] <= MAX_ROWS && c[H_NOBS] == floor(c[H_NOBS]);
            s = counts_ok ? (int)c[H_S] : 0;
            n_out = counts_ok ? (int)c[H_NOUT] : 0;
            n_obs = counts_ok ? (int)c[H_NOBS] : 0;
            const Py_ssize_t S_ = s, no = n_out, nb = n_obs;
            if (!counts_ok ||
                v[B_CONSTS].len != (Py_ssize_t)sizeof(double) * (HEADER + 3 * S_ * S_ + 7 * S_ + no * S_ + nb * (S_ + 1))) {
                PyErr_SetString(PyExc_ValueError, "consts does not match its header");
                ok = 0;
            }
        }
    }
    if (ok) {
        E = v[B_COMMAND].len / (Py_ssize_t)sizeof(double);
        if (v[B_OBS].len == 0) n_obs = 0; /* no observation wanted */
        /* entries per environment of the per-environment buffers */
        Py_ssize_t per_env[N_BUFFERS] = {0};
        per_env[B_STATE] = s + 3;
        per_env[B_STUCK] = per_env[B_STEPS] = per_env[B_COMMAND] = 1;
        per_env[B_FORCING] = 4 * s + 3;
        per_env[B_OUT] = OUT_QUANTITIES + n_out;
        per_env[B_OBS] = n_obs;
        for (int i = B_STATE; i < N_BUFFERS && ok; i++) {
            const Py_ssize_t want = BUFFERS[i].itemsize * E * per_env[i];
            if (v[i].len != want) {
                PyErr_Format(PyExc_ValueError, "%s holds %zd bytes, expected %zd", BUFFERS[i].name, v[i].len,
                             want);
                ok = 0;
            }
        }
        if (ok && v[B_TABLES].len != 0) {
            const double *t = (const double *)v[B_TABLES].buf;
            const double *c = (const double *)v[B_CONSTS].buf;
            if (v[B_TABLES].len != (Py_ssize_t)sizeof(double) * tables_size(s, substeps) || t[0] != s ||
                t[1] != (double)substeps || t[2] != c[H_LAG] || c[H_PASSIVE] != 0.0) {
                PyErr_SetString(PyExc_ValueError,
                                "tables do not match the constants and substeps (or the joint is passive)");
                ok = 0;
            }
        }
        for (Py_ssize_t e = 0; ok && e < E; e++) {
            const double f = ((const double *)v[B_COMMAND].buf)[e];
            if (!(f >= 0.0) || !isfinite(f)) {
                PyErr_Format(PyExc_ValueError,
                             "command must be finite and >= 0 (normal force [N]); entry %zd is not", e);
                ok = 0;
            }
        }
    }
    if (ok) {
        const double *c = (const double *)v[B_CONSTS].buf;
        Matrices M;
        const double *p = c + HEADER;
        M.Phi = p; p += s * s;
        M.D2Phi = p; p += s;
        M.PhiL = p; p += s * s;
        M.holdPhiL = p; p += s;
        M.Gamma = p; p += s;
        M.D1 = p; p += s;
        M.D2 = p; p += s;
        M.hold_row = p; p += s;
        M.B = p; p += s;
        M.P = p; p += s * s;
        M.Out = p; p += n_out * s;
        M.ObsRows = p; p += n_obs * s;
        M.ObsDiv = p;
        M.obs_identity = c[H_OBS_IDENTITY] != 0.0 && n_obs == s;
        double *state = (double *)v[B_STATE].buf, *out = (double *)v[B_OUT].buf;
        uint8_t *stuck = (uint8_t *)v[B_STUCK].buf;
        int64_t *steps = (int64_t *)v[B_STEPS].buf;
        const double *forcing = (const double *)v[B_FORCING].buf, *command = (const double *)v[B_COMMAND].buf;
        const double *tables = v[B_TABLES].len ? (const double *)v[B_TABLES].buf : NULL;
        if (run_all(s, n_out, n_obs, (int)substeps, c, &M, tables, state, stuck, steps, forcing, command,
                    out, (float *)v[B_OBS].buf, E) < 0) {
            PyErr_NoMemory();
            ok = 0;
        }
    }
    for (int i = 0; i < held; i++) PyBuffer_Release(&v[i]);
    if (!ok) return NULL;
    Py_RETURN_NONE;
}


/* ---------------------------------------------------------------------------------------------
 * Several joints: jointgym.dynamics.lcp_step's solver (LCPKernelCore).
 *
 * The several-joint fixed-step solver of jointgym.dynamics.lcp_step, compiled: one call advances
 * a batch of structures by `substeps` solver steps with the active joints' commands held.
 *
 * Each solver step is lcp_step.LCPCore's, step for step: the stuck set's exact zero-order hold
 * (Phi, Gamma of the constrained dynamics), the pulse terms, the box LCP of the implicit friction
 * (projected Gauss-Seidel, an exact solve on its active set checked against the complementarity
 * conditions, enumeration of the 3^n patterns if the check fails), the passivity projection along
 * delta -> 0 (bisection, then the exact root of the quadratic piece) with the plastic impulse of a
 * projected stick, the holding-moment check of the stuck joints and their release, the passive
 * joints' normal force and Sgn(theta) moment (Eqs. 6-7), the first-order actuator lag, the
 * trapezoidal energy integral and the friction work. LCPCore (numpy) is the readable reference;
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
enum { C_S, C_NF, C_NA, C_NJ, C_M, C_NL, C_NSETS, C_H, C_LAG, C_R, C_VERTEX, C_RUN, C_HEADER = 12 };
#define MAXF 6
#define MAXJ 8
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
    int nnz, Prow[MAX_S * MAX_S], Pcol[MAX_S * MAX_S]; /* the nonzero entries of P */
    double Pval[MAX_S * MAX_S];
    Set sets[64];
} Model;

static double sgn(double x) { return (x > 0.0) - (x < 0.0); }

/* a . b with four partial sums (independent chains of additions: not bound by the add latency) */
static double dot4(const double *restrict a, const double *restrict b, int n) {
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
    return dot4(x + md->lo[j], md->D1F + j * md->s + md->lo[j], md->hi[j] - md->lo[j]);
}

/* sum_i |d_ji x_i|: the rounding scale of theta_j (lcp_step.theta_scales) */
static double theta_scale_of(const Model *md, const double *x, int j) {
    const double *row = md->D1F + j * md->s;
    double t = 0.0;
    for (int i = md->lo[j]; i < md->hi[j]; i++) t += fabs(row[i] * x[i]);
    return t;
}

static double rate_of(const Model *md, const double *x, int j) {
    const int m = md->m;
    return dot4(x + m + md->lo[j], md->D2F + j * md->s + m + md->lo[j], md->hi[j] - md->lo[j]);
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

/* the exact solve on one pattern (free joints, signs of the sliding ones); when it meets the
 * complementarity conditions, M and interior take it and 1 is returned */
static int accept_pattern(const double *G, const double *w, const double *b, const double *sign,
                          const int *free_, int n, double *exact, double *M, int *interior) {
    solve_pattern(G, w, b, sign, free_, n, exact);
    if (!kkt_ok(G, w, b, exact, free_, n)) return 0;
    for (int j = 0; j < n; j++) {
        M[j] = clamp(exact[j], -b[j], b[j]);
        interior[j] = free_[j];
    }
    return 1;
}

/* the box LCP of lcp_step.box_lcp for one environment */
static void box_lcp(const double *G, const double *w, const double *b, int n, double *M, int *interior) {
    if (n == 1) {
        const double sticking = w[0] * (1.0 / G[0]);
        M[0] = clamp(sticking, -b[0], b[0]);
        interior[0] = fabs(sticking) <= b[0];
        return;
    }
    double inv_diag[MAXF], sign[MAXF], exact[MAXF];
    int free_[MAXF];
    for (int j = 0; j < n; j++) {
        inv_diag[j] = 1.0 / G[j * n + j];
        M[j] = clamp(w[j] * inv_diag[j], -b[j], b[j]);
    }
    for (int round = 0; round <= PGS_ROUNDS; round++) {
        for (int sweep = 0; sweep < (round ? PGS_SWEEPS : 0); sweep++) /* round 0: the clipped guess */
            for (int j = 0; j < n; j++) {
                double rest = w[j] - dot4(M, G + j * n, n) + G[j * n + j] * M[j];
                M[j] = clamp(rest * inv_diag[j], -b[j], b[j]);
            }
        for (int j = 0; j < n; j++) {
            free_[j] = fabs(M[j]) < b[j];
            sign[j] = sgn(M[j]);
        }
        if (accept_pattern(G, w, b, sign, free_, n, exact, M, interior)) return;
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
        if (accept_pattern(G, w, b, sign, free_, n, exact, M, interior)) return;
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

/* lcp_step.passivity_scale for one environment */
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
    return clamp(good ? t : lo, 0.0, 1.0);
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
    static const double zeros[MAX_S];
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
                rate[a] = dot4(x_new + m, da, m);
                for (int bb = 0; bb < nU; bb++) DDt[a * nU + bb] = dot4(da, md->D + (Py_ssize_t)U[bb] * m, m);
            }
            if (solve(DDt, rate, lam, nU)) {
                const double before = 0.5 * dot4(x_new + m, x_new + m, m);
                for (int i = 0; i < m; i++) {
                    double add = 0.0;
                    for (int a = 0; a < nU; a++) add += lam[a] * md->D[(Py_ssize_t)U[a] * m + i];
                    x_new[m + i] -= add;
                }
                *work += before - 0.5 * dot4(x_new + m, x_new + m, m);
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
            double holding = dot4(x_new, st->hold_x + q * s, s) - cons[j];
            if (nR) holding += dot4(u, st->hold_u + q * MAXF, nR);
            if (ends_in_pulse) holding += dot4(AG, st->hold_g + q * s, s);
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
    if (s < 2 || s > MAX_S || nF < 0 || nF > MAXF || nJ < 1 || nJ > MAXJ || 2 * m != s || nL < 0 ||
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

enum { J_CONSTS, J_STATE, J_STUCK, J_STEPS, J_FORCING, J_COMMAND, J_OUT, J_BUFFERS };

static PyObject *advance_joints(PyObject *self, PyObject *const *args, Py_ssize_t nargs) {
    (void)self;
    if (nargs != J_BUFFERS + 1) {
        PyErr_SetString(PyExc_TypeError, "advance_joints(consts, state, stuck, steps, forcing, command, out, substeps)");
        return NULL;
    }
    const long substeps = PyLong_AsLong(args[J_BUFFERS]);
    if (substeps == -1 && PyErr_Occurred()) return NULL;
    if (substeps < 1) {
        PyErr_SetString(PyExc_ValueError, "substeps must be >= 1");
        return NULL;
    }
    Py_buffer v[J_BUFFERS];
    int held = 0;
    for (; held < J_BUFFERS; held++) {
        const int writable = held != J_CONSTS && held != J_FORCING && held != J_COMMAND;
        if (PyObject_GetBuffer(args[held], &v[held], writable ? PyBUF_WRITABLE | PyBUF_C_CONTIGUOUS
                                                              : PyBUF_C_CONTIGUOUS) < 0) {
            for (int i = 0; i < held; i++) PyBuffer_Release(&v[i]);
            return NULL;
        }
    }
    static Model md; /* large; the GIL serialises calls */
    PyObject *result = NULL;
    if (!read_model((const double *)v[J_CONSTS].buf, v[J_CONSTS].len / (Py_ssize_t)sizeof(double), &md)) {
        PyErr_SetString(PyExc_ValueError, "consts does not match its header");
        goto done;
    }
    const int s = md.s, nF = md.nF, nA = md.nA;
    const Py_ssize_t E = v[J_STEPS].len / (Py_ssize_t)sizeof(int64_t);
    const Py_ssize_t state_w = s + nF + nA + 1, forcing_w = 2 * (Py_ssize_t)md.nsets * s + s + 2,
                     out_w = 2 + 3 * nF;
    if (v[J_STATE].len != E * state_w * 8 || v[J_STUCK].len != E * nF || v[J_FORCING].len != E * forcing_w * 8 ||
        v[J_COMMAND].len != E * nA * 8 || v[J_OUT].len != E * out_w * 8) {
        PyErr_SetString(PyExc_ValueError, "a buffer's size does not match the batch");
        goto done;
    }
    double *state = (double *)v[J_STATE].buf;
    uint8_t *stuck = (uint8_t *)v[J_STUCK].buf;
    int64_t *steps = (int64_t *)v[J_STEPS].buf;
    const double *forcing = (const double *)v[J_FORCING].buf;
    const double *command = (const double *)v[J_COMMAND].buf;
    double *out = (double *)v[J_OUT].buf;
    for (Py_ssize_t e = 0; e < E; e++) {
        double *x = state + e * state_w, *mu = x + s, *applied = mu + nF, *energy = applied + nA;
        uint8_t *st = stuck + e * nF;
        const double *cmd = command + e * nA, *fc = forcing + e * forcing_w;
        double *o = out + e * out_w;
        memset(o, 0, sizeof(double) * out_w);
        double x_new[MAX_S], moment[MAXF], bound[MAXF], trial_x[MAX_S], trial_moment[MAXF];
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
                        hold_l[j] = dot4(rows + j * s, x, s) - cons0[j];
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
                    for (int i = 0; i < s; i++) quad += x[i] * dot4(Q + i * s, x, s);
                    static const double zeros[MAX_S];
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
    for (int i = 0; i < J_BUFFERS; i++) PyBuffer_Release(&v[i]);
    return result;
}

static PyMethodDef methods[] = {
    {"advance", (PyCFunction)(void (*)(void))advance, METH_FASTCALL,
     "advance(consts, tables, state, stuck, steps, forcing, command, out, obs, substeps): advance "
     "every environment by `substeps` solver steps in place (see jointgym.dynamics.core)."},
    {"advance_joints", (PyCFunction)(void (*)(void))advance_joints, METH_FASTCALL,
     "advance_joints(consts, state, stuck, steps, forcing, command, out, substeps): advance every "
     "structure of several joints by `substeps` solver steps in place (see jointgym.dynamics.lcp_step)."},
    {NULL, NULL, 0, NULL},
};

static struct PyModuleDef module = {PyModuleDef_HEAD_INIT, "_kernel",
                                    "Compiled fixed-step joint solver (jointgym.dynamics.core).",
                                    -1, methods};

/* The constants Python reads by name: the header slots (core.kernel_constants fills the header
 * with them), its length, the largest state and the number of quantity rows of out. */
static const struct {
    const char *name;
    int value;
} CONSTANTS[] = {
    {"H_S", H_S}, {"H_NOUT", H_NOUT}, {"H_H", H_H}, {"H_R", H_R}, {"H_LAG", H_LAG}, {"H_GM", H_GM},
    {"H_NEG_INV_GM", H_NEG_INV_GM}, {"H_PASSIVE", H_PASSIVE}, {"H_PK0", H_PK0}, {"H_PK1", H_PK1},
    {"H_CONS", H_CONS}, {"H_NOBS", H_NOBS}, {"H_OBS_IDENTITY", H_OBS_IDENTITY}, {"H_A", H_A},
    {"H_INV_SLIP", H_INV_SLIP}, {"HEADER", HEADER}, {"MAX_STATE", MAX_S}, {"OUT_QUANTITIES", OUT_QUANTITIES},
    {"JOINTS_HEADER", C_HEADER}, {"MAX_FRICTION", MAXF},
};

PyMODINIT_FUNC PyInit__kernel(void) {
    PyObject *mod = PyModule_Create(&module);
    if (mod == NULL) return NULL;
    for (size_t i = 0; i < sizeof(CONSTANTS) / sizeof(CONSTANTS[0]); i++)
        if (PyModule_AddIntConstant(mod, CONSTANTS[i].name, CONSTANTS[i].value) < 0) {
            Py_DECREF(mod);
            return NULL;
        }
    return mod;
}
