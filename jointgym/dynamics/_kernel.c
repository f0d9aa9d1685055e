/* The fixed-step joint solver of jointgym.dynamics.fixed_step, compiled: one call advances a
 * batch of environments by `substeps` solver steps with the normal-force command held.
 *
 * Each solver step is ZOHStepper.step followed by JointCore's bookkeeping, term for term:
 * exact zero-order hold of the linear part (Phi = e^{A h}, Gamma = Psi B), the pulse terms of
 * ZOHStepper.forcing, implicit set-valued friction M_f = clip(-w / g_M, -mu r N, mu r N) on the
 * free end-of-step slip rate w, the locked propagator (Eq. 31) while the joint sticks and its
 * holding moment stays within mu r N, the passive joint's normal force and Sgn(theta) moment
 * (Eqs. 6-7), the first-order actuator lag, the trapezoidal energy integral and the friction
 * work. The numpy ZOHStepper.step is the readable reference; tests hold the two equal to
 * round-off. Everything here is plain loops over one environment at a time, so an environment's
 * result does not depend on the batch it is in.
 *
 * Layouts (all C-contiguous):
 *   consts  float64  header (HEADER doubles) then Phi (s*s), D2 Phi (s), Phi_locked (s*s),
 *                    hold_row Phi_locked (s), Gamma (s), D1 (s), D2 (s), hold_row (s), P (s*s),
 *                    output rows (n_out*s)
 *   state   float64  (E, s + 3): x, mu, applied normal force, stored energy
 *   stuck   bool     (E,)
 *   steps   int64    (E,)  solver steps since reset
 *   forcing float64  (E, 4 s + 3): full, partial, full_locked, partial_locked, hold, steps_on, tail
 *   command float64  (E,)  commanded normal force [N], >= 0
 *   out     float64  (E, 4 + n_out): int E dt, friction work, last friction moment, stuck steps,
 *                    outputs (output rows . x at the end)
 */
#define PY_SSIZE_T_CLEAN
#include <Python.h>
#include <math.h>
#include <stdint.h>
#include <string.h>

enum {
    H_S, H_NOUT, H_H, H_R, H_LAG, H_GM, H_NEG_INV_GM, H_PASSIVE, H_PK0, H_PK1, H_CONS, HEADER = 16
};
#define MAX_S 64

typedef struct {
    const double *Phi, *D2Phi, *PhiL, *holdPhiL, *Gamma, *D1, *D2, *hold_row, *P, *Out;
} Matrices;

static inline double dot(const double *a, const double *b, int n) {
    double acc = 0.0;
    for (int i = 0; i < n; i++) acc += a[i] * b[i];
    return acc;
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

static inline __attribute__((always_inline)) void advance_block(
    const int s, const int BS, const int n_out, const double *c, const Matrices *M, double *state, uint8_t *stuck_p,
    int64_t *steps_p, const double *forcing, const double *command, double *out, const int nb,
    const int substeps) {
    const double h = c[H_H], r = c[H_R], lag = c[H_LAG], g_M = c[H_GM], neg_inv_g_M = c[H_NEG_INV_GM];
    const int passive = c[H_PASSIVE] != 0.0;
    const double pk0 = c[H_PK0], pk1 = c[H_PK1], cons_gain = c[H_CONS];
    const int S = s + 3, F = 4 * s + 3, O = 4 + n_out;
    double x[MAX_S][BLOCK], xf[MAX_S][BLOCK], xl[MAX_S][BLOCK], force[MAX_S][BLOCK], fl[MAX_S][BLOCK];
    double full[MAX_S][BLOCK], partial[MAX_S][BLOCK], full_l[MAX_S][BLOCK], partial_l[MAX_S][BLOCK];
    double f_hold[BLOCK], tail[BLOCK], mu_r[BLOCK], applied[BLOCK], energy[BLOCK], cmd[BLOCK];
    double theta[BLOCK], cons[BLOCK], bound[BLOCK], rate[BLOCK], moment[BLOCK], holding[BLOCK];
    double integral[BLOCK], work_sum[BLOCK], stuck_steps[BLOCK], tmp[BLOCK];
    int64_t k[BLOCK], steps_on[BLOCK];
    int stuck[BLOCK], stuck_new[BLOCK], on[BLOCK], on_full[BLOCK], pulse_left = 0;
    int b;
    for (b = 0; b < BS; b++) {
        const int e = b < nb ? b : nb - 1;  /* pad a short block with copies of its last row */
        const double *st = state + e * S, *fe = forcing + e * F;
        for (int i = 0; i < s; i++) {
            x[i][b] = st[i];
            full[i][b] = fe[i];
            partial[i][b] = fe[s + i];
            full_l[i][b] = fe[2 * s + i];
            partial_l[i][b] = fe[3 * s + i];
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
        integral[b] = work_sum[b] = stuck_steps[b] = 0.0;
        moment[b] = 0.0;
        pulse_left |= k[b] <= steps_on[b];
    }
    for (int j = 0; j < substeps; j++) {
        for (b = 0; b < BS; b++) {
            double acc = 0.0;
            for (int i = 0; i < s; i++) acc += M->D1[i] * x[i][b];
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
                for (int q = 0; q < s; q++) acc += M->Phi[i * s + q] * x[q][b];
                xf[i][b] = acc;
            }
        for (b = 0; b < BS; b++) {
            double acc = 0.0;
            for (int q = 0; q < s; q++) acc += M->D2Phi[q] * x[q][b];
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
                    force[i][b] = on_full[b] ? full[i][b] : (on[b] ? partial[i][b] : 0.0);
                    fl[i][b] = on_full[b] ? full_l[i][b] : (on[b] ? partial_l[i][b] : 0.0);
                    xf[i][b] += force[i][b];
                }
            for (b = 0; b < BS; b++) {
                double acc = 0.0;
                for (int q = 0; q < s; q++) acc += force[q][b] * M->D2[q];
                rate[b] += acc;
            }
        }
        if (passive) {
            for (int i = 0; i < s; i++)
                for (b = 0; b < BS; b++) xf[i][b] += M->Gamma[i] * cons[b];
            for (b = 0; b < BS; b++) rate[b] += g_M * cons[b];
        }
        for (b = 0; b < BS; b++) {
            const double sticking = rate[b] * neg_inv_g_M;
            moment[b] = fmin(fmax(sticking, -bound[b]), bound[b]);
            stuck_new[b] = fabs(sticking) <= bound[b] && bound[b] > 0.0;
        }
        for (int i = 0; i < s; i++)
            for (b = 0; b < BS; b++) xf[i][b] += M->Gamma[i] * moment[b];
        int any_stuck = 0;
        for (b = 0; b < BS; b++) any_stuck |= stuck[b];
        if (any_stuck) {
            for (b = 0; b < BS; b++) {
                double acc = 0.0;
                for (int q = 0; q < s; q++) acc += M->holdPhiL[q] * x[q][b];
                holding[b] = acc;
            }
            for (int i = 0; i < s; i++)
                for (b = 0; b < BS; b++) {
                    double acc = 0.0;
                    for (int q = 0; q < s; q++) acc += M->PhiL[i * s + q] * x[q][b];
                    xl[i][b] = acc;
                }
            if (pulse_now) {
                for (int i = 0; i < s; i++)
                    for (b = 0; b < BS; b++) xl[i][b] += fl[i][b];
                for (b = 0; b < BS; b++) {
                    double acc = 0.0;
                    for (int q = 0; q < s; q++) acc += fl[q][b] * M->hold_row[q];
                    holding[b] += acc;
                    holding[b] += f_hold[b] * (double)((k[b] + 1) < steps_on[b] + (tail[b] > 0.0));
                }
            }
            if (passive)
                for (b = 0; b < BS; b++) holding[b] -= cons[b];
            for (b = 0; b < BS; b++) {
                const int hold = stuck[b] && fabs(holding[b]) <= bound[b];
                for (int i = 0; i < s; i++) xf[i][b] = hold ? xl[i][b] : xf[i][b];
                moment[b] = hold ? holding[b] : moment[b];
                stuck_new[b] |= hold;
            }
        }
        for (b = 0; b < BS; b++) {
            double acc = 0.0;
            for (int i = 0; i < s; i++) acc += M->D1[i] * xf[i][b];
            tmp[b] = acc; /* theta at the end of the step */
        }
        for (b = 0; b < BS; b++) {
            double acc = 0.0;
            for (int i = 0; i < s; i++) {
                double row = 0.0;
                for (int q = 0; q < s; q++) row += M->P[i * s + q] * xf[q][b];
                acc += xf[i][b] * row;
            }
            double energy_new = 0.5 * acc;
            if (passive) energy_new += cons_gain * fabs(tmp[b]);
            integral[b] += 0.5 * h * (energy[b] + energy_new);
            work_sum[b] += moment[b] * (tmp[b] - theta[b]);
            stuck_steps[b] += stuck_new[b];
            energy[b] = energy_new;
            stuck[b] = stuck_new[b];
            k[b]++;
        }
        for (int i = 0; i < s; i++)
            for (b = 0; b < BS; b++) x[i][b] = xf[i][b];
        if (pulse_now)
            for (b = 0, pulse_left = 0; b < BS; b++) pulse_left |= k[b] <= steps_on[b];
    }
    for (b = 0; b < nb; b++) {
        double *st = state + b * S, *o = out + b * O;
        for (int i = 0; i < s; i++) st[i] = x[i][b];
        st[s + 1] = applied[b];
        st[s + 2] = energy[b];
        stuck_p[b] = (uint8_t)stuck[b];
        steps_p[b] = k[b];
        o[0] = integral[b];
        o[1] = work_sum[b];
        o[2] = moment[b];
        o[3] = stuck_steps[b];
        for (int i = 0; i < n_out; i++) {
            double acc = 0.0;
            for (int q = 0; q < s; q++) acc += M->Out[i * s + q] * x[q][b];
            o[4 + i] = acc;
        }
    }
}

static int get_buffer(PyObject *obj, Py_buffer *view, int writable, Py_ssize_t itemsize,
                      Py_ssize_t count, const char *name) {
    if (PyObject_GetBuffer(obj, view, writable ? PyBUF_WRITABLE : PyBUF_SIMPLE) < 0) {
        PyErr_Format(PyExc_ValueError, "%s must be a C-contiguous%s array", name,
                     writable ? " writable" : "");
        return -1;
    }
    if (view->len != itemsize * count) {
        PyErr_Format(PyExc_ValueError, "%s holds %zd bytes, expected %zd", name, view->len,
                     itemsize * count);
        PyBuffer_Release(view);
        return -1;
    }
    return 0;
}

static PyObject *advance(PyObject *self, PyObject *const *args, Py_ssize_t nargs) {
    (void)self;
    if (nargs != 8) {
        PyErr_SetString(PyExc_TypeError,
                        "advance(consts, state, stuck, steps, forcing, command, out, substeps)");
        return NULL;
    }
    const int substeps = PyLong_AsLong(args[7]);
    if (substeps == -1 && PyErr_Occurred()) return NULL;
    Py_buffer vc, vstate, vstuck, vsteps, vforce, vcmd, vout;
    if (PyObject_GetBuffer(args[0], &vc, PyBUF_SIMPLE) < 0) return NULL;
    const double *c = (const double *)vc.buf;
    if (vc.len < (Py_ssize_t)(HEADER * sizeof(double))) {
        PyBuffer_Release(&vc);
        PyErr_SetString(PyExc_ValueError, "consts is too short");
        return NULL;
    }
    const int s = (int)c[H_S], n_out = (int)c[H_NOUT];
    if (s < 1 || s > MAX_S || n_out < 0 ||
        vc.len != (Py_ssize_t)sizeof(double) * (HEADER + 3 * s * s + 6 * s + n_out * s)) {
        PyBuffer_Release(&vc);
        PyErr_SetString(PyExc_ValueError, "consts does not match its header");
        return NULL;
    }
    if (PyObject_GetBuffer(args[5], &vcmd, PyBUF_SIMPLE) < 0) {
        PyBuffer_Release(&vc);
        return NULL;
    }
    const Py_ssize_t E = vcmd.len / (Py_ssize_t)sizeof(double);
    int ok = get_buffer(args[1], &vstate, 1, sizeof(double), E * (s + 3), "state") == 0;
    if (ok && get_buffer(args[2], &vstuck, 1, 1, E, "stuck") < 0) {
        PyBuffer_Release(&vstate);
        ok = 0;
    }
    if (ok && get_buffer(args[3], &vsteps, 1, sizeof(int64_t), E, "steps") < 0) {
        PyBuffer_Release(&vstate);
        PyBuffer_Release(&vstuck);
        ok = 0;
    }
    if (ok && get_buffer(args[4], &vforce, 0, sizeof(double), E * (4 * s + 3), "forcing") < 0) {
        PyBuffer_Release(&vstate);
        PyBuffer_Release(&vstuck);
        PyBuffer_Release(&vsteps);
        ok = 0;
    }
    if (ok && get_buffer(args[6], &vout, 1, sizeof(double), E * (4 + n_out), "out") < 0) {
        PyBuffer_Release(&vstate);
        PyBuffer_Release(&vstuck);
        PyBuffer_Release(&vsteps);
        PyBuffer_Release(&vforce);
        ok = 0;
    }
    if (!ok) {
        PyBuffer_Release(&vc);
        PyBuffer_Release(&vcmd);
        return NULL;
    }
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
    M.P = p; p += s * s;
    M.Out = p;
    double *state = (double *)vstate.buf, *out = (double *)vout.buf;
    uint8_t *stuck = (uint8_t *)vstuck.buf;
    int64_t *steps = (int64_t *)vsteps.buf;
    const double *forcing = (const double *)vforce.buf, *command = (const double *)vcmd.buf;
    const int S = s + 3, F = 4 * s + 3, O = 4 + n_out;
    for (Py_ssize_t e = 0; e < E; e += BLOCK) {
        const int nb = E - e < BLOCK ? (int)(E - e) : BLOCK;
        double *st = state + e * S, *oe = out + e * O;
        const double *fe = forcing + e * F, *ce = command + e;
        uint8_t *sk = stuck + e;
        int64_t *sp = steps + e;
        /* a lone environment (the single env) runs in a block of one */
        if (nb == 1 && s == 4)
            advance_block(4, 1, n_out, c, &M, st, sk, sp, fe, ce, oe, nb, substeps);
        else if (nb == 1 && s == 2)
            advance_block(2, 1, n_out, c, &M, st, sk, sp, fe, ce, oe, nb, substeps);
        else if (nb == 1)
            advance_block(s, 1, n_out, c, &M, st, sk, sp, fe, ce, oe, nb, substeps);
        else if (s == 4)
            advance_block(4, BLOCK, n_out, c, &M, st, sk, sp, fe, ce, oe, nb, substeps);
        else if (s == 2)
            advance_block(2, BLOCK, n_out, c, &M, st, sk, sp, fe, ce, oe, nb, substeps);
        else
            advance_block(s, BLOCK, n_out, c, &M, st, sk, sp, fe, ce, oe, nb, substeps);
    }
    PyBuffer_Release(&vc);
    PyBuffer_Release(&vstate);
    PyBuffer_Release(&vstuck);
    PyBuffer_Release(&vsteps);
    PyBuffer_Release(&vforce);
    PyBuffer_Release(&vcmd);
    PyBuffer_Release(&vout);
    Py_RETURN_NONE;
}

static PyMethodDef methods[] = {
    {"advance", (PyCFunction)(void (*)(void))advance, METH_FASTCALL,
     "advance(consts, state, stuck, steps, forcing, command, out, substeps): advance every "
     "environment by `substeps` solver steps in place (see jointgym.dynamics.core)."},
    {NULL, NULL, 0, NULL},
};

static struct PyModuleDef module = {PyModuleDef_HEAD_INIT, "_kernel",
                                    "Compiled fixed-step joint solver (jointgym.dynamics.core).",
                                    -1, methods};

PyMODINIT_FUNC PyInit__kernel(void) { return PyModule_Create(&module); }
