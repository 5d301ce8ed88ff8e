/* The per-tick linear algebra of the momentum controller (Nava et al. 2016) in C.
 *
 * balancectl/controllers/momentum.py is the reference: this file computes, from Pinocchio's raw
 * outputs at one state, exactly what its Python path computes with numpy (bar_quantities,
 * lambda_and_pinv, the postural term of eq. 15c or eq. 23, tau_c of the torque map, the QP's cost),
 * in one call instead of ~80 numpy calls of 1-4 us each. tests/test_momentum_kernel.py checks the
 * two paths against each other on random states. Row-major (C-contiguous) float64 buffers.
 * target, qp_rows, qp_check and post (at the end of the file) are the rest of the tick around
 * the QP, for MomentumController._evaluate_fast (the reference: MomentumController._evaluate).
 *
 * core(vidx, M_pin, x, Ag, R, p_com, p_base, k, J0, J1, acc0, acc1, T0, T1, wrench_target,
 *      e, de, gp, gd, mass, corrected, reg,                              -- inputs
 *      tau_c, T_f, G, h_u, P, qv, r_feet,                                -- outputs, written
 *      a0)                                                               -- input
 *
 *   vidx (n,) int64      Pinocchio velocity index of each balancectl joint
 *   M_pin (nv, nv)       pinocchio.crba's output (only its upper triangle is read)
 *   x (nv,)              pinocchio's nonlinear effects h_pin = rnea(q, v, 0) (computeAllTerms)
 *   Ag (6, nv)           pinocchio's centroidal momentum matrix (base columns in the base frame)
 *   R (3, 3)             R_world_base
 *   J0, J1 (6, nv)       sole Jacobians, LOCAL_WORLD_ALIGNED (J1 unused when k = 1)
 *   acc0, acc1 (6,)      their classical accelerations at Pinocchio's acceleration 0
 *   T0, T1 (4, 4)        sole poses world <- sole (homogeneous): only the position p_sole
 *                        [m], T[0:3, 3], is read
 *   wrench_target (6,)   Hdot* + m g e_3 (eq. 10 / 16c)
 *   e, de (n,)           q_j - q_j^d and qdot_j - qdot_j^d
 *   gp, gd (n,)          classical: K_p^j, K_d^j; corrected: Kbar_p, Kbar_d (eq. 23)
 *   tau_c (n,)           tau = tau_c - J_bar_j^T f on G f = wrench_target
 *   T_f (n, 6k)          -J_bar_j^T
 *   G (6, 6k)            J_bar_b^T
 *   h_u (n,)             h_bar_j - u_0 (tau_0 = h_u - J_bar_j^T f, eq. 15c)
 *   P (6k, 6k), qv (6k,) the QP cost T_f^T T_f + reg 1 and T_f^T tau_c
 *   r_feet (k, 3)        p_sole - p_com
 *   a0 (3,)              S_dot nu: Pinocchio's acceleration at nu_dot = 0 (only its 3 linear base
 *                        components are nonzero: -R^T (omega x v_B)); the mixed-coordinate bias is
 *                        h_pin + M_pin a0 and J_dot nu = acc + J a0 (the classical acceleration is
 *                        affine in the acceleration with slope J)
 *
 * Returns 0, or 1 when Lambda Lambda^T needed the damped fallback (a singular stance). Raises
 * TypeError on a wrong argument count or dtype (float64 / int64 in this machine's byte order),
 * ValueError on a wrong size or index, RuntimeError when M_bar_j is not positive definite (the
 * Python path raises numpy.linalg.LinAlgError there).
 */
#define PY_SSIZE_T_CLEAN
#include <Python.h>
#include <math.h>
#include <string.h>

#include "../_buffers.h"

#define NMAX 64 /* joints */
#define KMAX 2  /* feet */
#define RMAX (6 * KMAX)
#define NARGS 30
#define PINV_FALLBACK_DAMPING 1e-6 /* as momentum.PINV_FALLBACK_DAMPING */

typedef struct {
    Py_buffer view[NARGS];
    int held[NARGS];
} Buffers;

static void release(Buffers *b) {
    for (int i = 0; i < NARGS; i++)
        if (b->held[i]) PyBuffer_Release(&b->view[i]);
}

/* A C-contiguous buffer of `count` items of `itemsize` bytes (count < 0: any). */
static int get(Buffers *b, PyObject *const *args, int i, Py_ssize_t count, Py_ssize_t itemsize,
               int writable) {
    int flags = PyBUF_C_CONTIGUOUS | PyBUF_FORMAT | (writable ? PyBUF_WRITABLE : 0);
    if (PyObject_GetBuffer(args[i], &b->view[i], flags) != 0) return -1;
    b->held[i] = 1;
    Py_buffer *v = &b->view[i];
    const char *fmt = v->format ? v->format : "B";
    int ok = i == 0 ? (native_format(fmt, 'q') || native_format(fmt, 'l')) : native_format(fmt, 'd');
    if (!ok) {
        PyErr_Format(PyExc_TypeError, "argument %d: expected %s, got format '%s'", i,
                     i == 0 ? "int64" : "float64", fmt);
        return -1;
    }
    if (v->itemsize != itemsize || (count >= 0 && v->len != count * itemsize)) {
        PyErr_Format(PyExc_ValueError, "argument %d: expected %zd items of %zd bytes, got %zd bytes",
                     i, count, itemsize, v->len);
        return -1;
    }
    return 0;
}

/* In-place lower Cholesky factor of the n x n SPD matrix a (row-major, leading dimension ld). */
static int cholesky(double *a, int n, int ld) {
    for (int j = 0; j < n; j++) {
        double d = a[j * ld + j];
        for (int p = 0; p < j; p++) d -= a[j * ld + p] * a[j * ld + p];
        if (!(d > 0.0)) return -1;
        d = sqrt(d);
        a[j * ld + j] = d;
        for (int i = j + 1; i < n; i++) {
            double s = a[i * ld + j];
            for (int p = 0; p < j; p++) s -= a[i * ld + p] * a[j * ld + p];
            a[i * ld + j] = s / d;
        }
    }
    return 0;
}

/* X <- (L L^T)^-1 X for the lower factor L (n x n, leading dimension ld) and r right-hand sides
 * stored as the rows of X (n x r, leading dimension ldx): one pass over L for all of them. */
static void chol_solve_rows(const double *L, int n, int ld, double *X, int ldx, int r) {
    double inv[NMAX > RMAX ? NMAX : RMAX];
    for (int i = 0; i < n; i++) inv[i] = 1.0 / L[i * ld + i];
    for (int i = 0; i < n; i++) {
        double *xi = X + i * ldx;
        for (int p = 0; p < i; p++) {
            const double l = L[i * ld + p], *xp = X + p * ldx;
            for (int c = 0; c < r; c++) xi[c] -= l * xp[c];
        }
        for (int c = 0; c < r; c++) xi[c] *= inv[i];
    }
    for (int i = n - 1; i >= 0; i--) {
        double *xi = X + i * ldx;
        for (int p = i + 1; p < n; p++) {
            const double l = L[p * ld + i], *xp = X + p * ldx;
            for (int c = 0; c < r; c++) xi[c] -= l * xp[c];
        }
        for (int c = 0; c < r; c++) xi[c] *= inv[i];
    }
}

static PyObject *core(PyObject *self, PyObject *const *args, Py_ssize_t nargs) {
    (void)self;
    if (nargs != NARGS) { /* (checked before any buffer is taken) */
        PyErr_Format(PyExc_TypeError, "core() takes %d arguments (%zd given)", NARGS, nargs);
        return NULL;
    }
    Buffers b;
    memset(&b, 0, sizeof b);
    PyObject *result = NULL;
    int k = (int)PyLong_AsLong(args[7]);
    double mass = PyFloat_AsDouble(args[19]);
    int corrected = PyObject_IsTrue(args[20]);
    double reg = PyFloat_AsDouble(args[21]);
    if (PyErr_Occurred()) return NULL;
    if (k < 1 || k > KMAX) {
        PyErr_SetString(PyExc_ValueError, "k (feet) must be 1 or 2");
        return NULL;
    }
    if (get(&b, args, 0, -1, 8, 0) < 0) goto done;
    const int n = (int)(b.view[0].len / 8);
    if (n < 1 || n > NMAX) {
        PyErr_Format(PyExc_ValueError, "%d joints: 1 to %d supported", n, NMAX);
        goto done;
    }
    if (get(&b, args, 2, -1, 8, 0) < 0) goto done;
    const int nv = (int)(b.view[2].len / 8);
    const int r = 6 * k;
    const Py_ssize_t sizes[NARGS] = {n,  nv * nv, nv, 6 * nv, 9, 3, 3, 0, 6 * nv, 6 * nv,
                                     6,  6,       16, 16,     6, n, n, n, n,      0,  0,
                                     0,  n,       n * r,      6 * r, n, r * r, r, 3 * k, 3};
    for (int i = 1; i < NARGS; i++) {
        if (i == 2 || i == 7 || (i >= 19 && i <= 21)) continue;
        if (get(&b, args, i, sizes[i], 8, i >= 22 && i <= 28) < 0) goto done;
    }
    const long long *vidx = (const long long *)b.view[0].buf;
    for (int i = 0; i < n; i++)
        if (vidx[i] < 6 || vidx[i] >= nv) {
            PyErr_SetString(PyExc_ValueError, "vidx: a joint index outside 6..nv-1");
            goto done;
        }
    const double *M_pin = b.view[1].buf, *nle = b.view[2].buf, *Ag = b.view[3].buf;
    const double *a0 = b.view[29].buf;
    const double *R = b.view[4].buf, *p_com = b.view[5].buf, *p_base = b.view[6].buf;
    const double *Jf[KMAX] = {b.view[8].buf, b.view[9].buf};
    const double *accf[KMAX] = {b.view[10].buf, b.view[11].buf};
    const double *Tsole[KMAX] = {b.view[12].buf, b.view[13].buf}; /* p_sole = T[0:3, 3] */
    const double *wt = b.view[14].buf, *e = b.view[15].buf, *de = b.view[16].buf;
    const double *gp = b.view[17].buf, *gd = b.view[18].buf;
    double *tau_c = b.view[22].buf, *T_f = b.view[23].buf, *G = b.view[24].buf;
    double *h_u = b.view[25].buf, *P = b.view[26].buf, *qv = b.view[27].buf;
    double *r_feet = b.view[28].buf;

    /* -- Lemma 1 (bar_quantities) ---------------------------------------------------------- */
    double A_j[6][NMAX], MbinvA[6][NMAX];
    for (int a = 0; a < 6; a++)
        for (int i = 0; i < n; i++) A_j[a][i] = Ag[a * nv + vidx[i]];
    double I[3][3]; /* I_com = Ag[3:6, 3:6] R^T */
    for (int a = 0; a < 3; a++)
        for (int c = 0; c < 3; c++) {
            double s = 0.0;
            for (int d = 0; d < 3; d++) s += Ag[(3 + a) * nv + 3 + d] * R[c * 3 + d];
            I[a][c] = s;
        }
    double Ii[3][3];
    {
        double A0 = I[1][1] * I[2][2] - I[1][2] * I[2][1], B0 = I[1][2] * I[2][0] - I[1][0] * I[2][2];
        double C0 = I[1][0] * I[2][1] - I[1][1] * I[2][0];
        double det = I[0][0] * A0 + I[0][1] * B0 + I[0][2] * C0;
        double kd = 1.0 / det;
        Ii[0][0] = A0 * kd;
        Ii[0][1] = (I[0][2] * I[2][1] - I[0][1] * I[2][2]) * kd;
        Ii[0][2] = (I[0][1] * I[1][2] - I[0][2] * I[1][1]) * kd;
        Ii[1][0] = B0 * kd;
        Ii[1][1] = (I[0][0] * I[2][2] - I[0][2] * I[2][0]) * kd;
        Ii[1][2] = (I[0][2] * I[1][0] - I[0][0] * I[1][2]) * kd;
        Ii[2][0] = C0 * kd;
        Ii[2][1] = (I[0][1] * I[2][0] - I[0][0] * I[2][1]) * kd;
        Ii[2][2] = (I[0][0] * I[1][1] - I[0][1] * I[1][0]) * kd;
    }
    double x[6]; /* the base rows of h_pin + M_pin a0 (joint rows below) */
    for (int i = 0; i < 6; i++) {
        double s = nle[i];
        for (int c = 0; c < 3; c++) s += (c <= i ? M_pin[c * nv + i] : M_pin[i * nv + c]) * a0[c];
        x[i] = s;
    }
    double hl[3], ha[3], h_j[NMAX]; /* h = S^T x: base rows rotated to the world */
    for (int a = 0; a < 3; a++) {
        hl[a] = R[a * 3] * x[0] + R[a * 3 + 1] * x[1] + R[a * 3 + 2] * x[2];
        ha[a] = R[a * 3] * x[3] + R[a * 3 + 1] * x[4] + R[a * 3 + 2] * x[5];
    }
    for (int i = 0; i < n; i++) {
        long long p = vidx[i];
        double s = nle[p];
        for (int c = 0; c < 3; c++) s += M_pin[c * nv + p] * a0[c]; /* c < 6 <= p: upper */
        h_j[i] = s;
    }
    const double rx = p_com[0] - p_base[0], ry = p_com[1] - p_base[1], rz = p_com[2] - p_base[2];
    double w_b[6] = {hl[0], hl[1], hl[2], ha[0] - (ry * hl[2] - rz * hl[1]),
                     ha[1] - (rz * hl[0] - rx * hl[2]), ha[2] - (rx * hl[1] - ry * hl[0])};
    for (int i = 0; i < n; i++) {
        for (int a = 0; a < 3; a++) MbinvA[a][i] = A_j[a][i] / mass;
        for (int a = 0; a < 3; a++)
            MbinvA[3 + a][i] = Ii[a][0] * A_j[3][i] + Ii[a][1] * A_j[4][i] + Ii[a][2] * A_j[5][i];
    }
    double Mbinv_wb[6];
    {
        double wa[3] = {w_b[3] - wt[3], w_b[4] - wt[4], w_b[5] - wt[5]};
        for (int a = 0; a < 3; a++) {
            Mbinv_wb[a] = (w_b[a] - wt[a]) / mass;
            Mbinv_wb[3 + a] = Ii[a][0] * wa[0] + Ii[a][1] * wa[1] + Ii[a][2] * wa[2];
        }
    }
    static __thread double Mb[NMAX * NMAX], L[NMAX * NMAX];
    /* the Cholesky below reads the lower triangle and the diagonal only; the upper one is formed
     * for eq. (23) (corrected), which multiplies by the whole M_bar_j (each entry by the same
     * formula either way: the same bits) */
    for (int i = 0; i < n; i++)
        for (int j = 0; j < (corrected ? n : i + 1); j++) {
            long long p = vidx[i], q = vidx[j];
            double s = p <= q ? M_pin[p * nv + q] : M_pin[q * nv + p];
            for (int a = 0; a < 6; a++) s -= A_j[a][i] * MbinvA[a][j];
            Mb[i * n + j] = s;
        }
    double hbar[NMAX];
    for (int i = 0; i < n; i++) {
        double s = h_j[i];
        for (int a = 0; a < 6; a++) s -= MbinvA[a][i] * w_b[a];
        hbar[i] = s;
    }
    double Jbar[RMAX][NMAX], a_drift[RMAX];
    for (int f = 0; f < k; f++) {
        const double *T = Tsole[f];
        double fx = T[3] - p_com[0], fy = T[7] - p_com[1], fz = T[11] - p_com[2];
        r_feet[3 * f] = fx;
        r_feet[3 * f + 1] = fy;
        r_feet[3 * f + 2] = fz;
        double Jb[6][6];
        memset(Jb, 0, sizeof Jb);
        for (int a = 0; a < 6; a++) Jb[a][a] = 1.0;
        /* -S(r) in the upper right block */
        Jb[0][4] = fz;
        Jb[0][5] = -fy;
        Jb[1][3] = -fz;
        Jb[1][5] = fx;
        Jb[2][3] = fy;
        Jb[2][4] = -fx;
        for (int row = 0; row < 6; row++) {
            const int R6 = 6 * f + row;
            for (int i = 0; i < n; i++) {
                double s = Jf[f][row * nv + vidx[i]];
                for (int c = 0; c < 6; c++) s -= Jb[row][c] * MbinvA[c][i];
                Jbar[R6][i] = s;
            }
            double s = -(accf[f][row] + Jf[f][row * nv] * a0[0] + Jf[f][row * nv + 1] * a0[1] +
                         Jf[f][row * nv + 2] * a0[2]);
            for (int c = 0; c < 6; c++) s += Jb[row][c] * Mbinv_wb[c];
            a_drift[R6] = s;
            for (int c = 0; c < 6; c++) G[c * r + R6] = Jb[row][c];
        }
    }

    /* -- Lambda = J_bar_j M_bar_j^-1 and its right pseudo-inverse (lambda_and_pinv) ------------ */
    memcpy(L, Mb, sizeof(double) * n * n);
    if (cholesky(L, n, n) != 0) {
        PyErr_SetString(PyExc_RuntimeError, "M_bar_j is not positive definite (Cholesky failed)");
        goto done;
    }
    double LamT[NMAX][RMAX]; /* M_bar_j^-1 J_bar_j^T */
    for (int i = 0; i < n; i++)
        for (int c = 0; c < r; c++) LamT[i][c] = Jbar[c][i];
    chol_solve_rows(L, n, n, &LamT[0][0], RMAX, r);
    double LLt[RMAX * RMAX]; /* Lambda Lambda^T = J_bar_j M_bar_j^-2 J_bar_j^T (symmetric) */
    for (int a = 0; a < r; a++)
        for (int c = a; c < r; c++) {
            double s = 0.0;
            for (int i = 0; i < n; i++) s += LamT[i][a] * LamT[i][c];
            LLt[a * r + c] = LLt[c * r + a] = s;
        }
    int status = 0;
    double Lc[RMAX * RMAX];
    memcpy(Lc, LLt, sizeof(double) * r * r);
    if (cholesky(Lc, r, r) != 0) {
        double tr = 0.0;
        for (int a = 0; a < r; a++) tr += LLt[a * r + a];
        memcpy(Lc, LLt, sizeof(double) * r * r);
        for (int a = 0; a < r; a++) Lc[a * r + a] += PINV_FALLBACK_DAMPING * tr / r;
        if (cholesky(Lc, r, r) != 0) {
            PyErr_SetString(PyExc_RuntimeError, "Lambda Lambda^T is singular even when damped");
            goto done;
        }
        status = 1;
    }
    double Lp[NMAX][RMAX]; /* Lambda^+ = Lambda^T (Lambda Lambda^T)^-1 */
    {
        double Z[RMAX][NMAX]; /* (Lambda Lambda^T)^-1 Lambda, then transposed */
        for (int c = 0; c < r; c++)
            for (int i = 0; i < n; i++) Z[c][i] = LamT[i][c];
        chol_solve_rows(Lc, r, r, &Z[0][0], NMAX, n);
        for (int i = 0; i < n; i++)
            for (int c = 0; c < r; c++) Lp[i][c] = Z[c][i];
    }

    /* -- postural term u_0: eq. (15c) or, corrected, eq. (23) ------------------------------ */
    double u0[NMAX];
    if (corrected) { /* Kbar N_Lambda M_bar_j [e, de] */
        double Y[2][NMAX];
        for (int i = 0; i < n; i++) {
            double s0 = 0.0, s1 = 0.0;
            for (int j = 0; j < n; j++) {
                s0 += Mb[i * n + j] * e[j];
                s1 += Mb[i * n + j] * de[j];
            }
            Y[0][i] = s0;
            Y[1][i] = s1;
        }
        for (int w = 0; w < 2; w++) {
            double z[RMAX];
            for (int c = 0; c < r; c++) {
                double s = 0.0;
                for (int i = 0; i < n; i++) s += LamT[i][c] * Y[w][i];
                z[c] = s;
            }
            for (int i = 0; i < n; i++) {
                double s = 0.0;
                for (int c = 0; c < r; c++) s += Lp[i][c] * z[c];
                Y[w][i] -= s;
            }
        }
        for (int i = 0; i < n; i++) u0[i] = gp[i] * Y[0][i] + gd[i] * Y[1][i];
    } else {
        for (int i = 0; i < n; i++) u0[i] = gp[i] * e[i] + gd[i] * de[i];
    }

    /* -- tau_c = h_bar_j - u_0 + Lambda^+ (Lambda u_0 + a_drift) and the QP's cost ---------- */
    double Lu[RMAX];
    for (int c = 0; c < r; c++) {
        double s = a_drift[c];
        for (int i = 0; i < n; i++) s += LamT[i][c] * u0[i];
        Lu[c] = s;
    }
    for (int i = 0; i < n; i++) {
        h_u[i] = hbar[i] - u0[i];
        double s = h_u[i];
        for (int c = 0; c < r; c++) s += Lp[i][c] * Lu[c];
        tau_c[i] = s;
        for (int c = 0; c < r; c++) T_f[i * r + c] = -Jbar[c][i];
    }
    for (int a = 0; a < r; a++) {
        double s = 0.0;
        for (int i = 0; i < n; i++) s -= Jbar[a][i] * tau_c[i];
        qv[a] = s;
        for (int c = a; c < r; c++) {
            double t = 0.0;
            for (int i = 0; i < n; i++) t += Jbar[a][i] * Jbar[c][i];
            P[a * r + c] = t + (a == c ? reg : 0.0);
            P[c * r + a] = P[a * r + c];
        }
    }
    result = PyLong_FromLong(status);
done:
    release(&b);
    return result;
}

/* matvec(A, x, out): out = A x for a C-contiguous (m, n) A (numpy's gemv costs ~6 us at 6 x 29). */
static PyObject *matvec(PyObject *self, PyObject *const *args, Py_ssize_t nargs) {
    (void)self;
    if (nargs != 3) {
        PyErr_SetString(PyExc_TypeError, "matvec() takes 3 arguments (A, x, out)");
        return NULL;
    }
    Py_buffer A, x, out;
    int flags = PyBUF_C_CONTIGUOUS | PyBUF_FORMAT;
    if (PyObject_GetBuffer(args[0], &A, flags | PyBUF_ND) != 0) return NULL;
    if (PyObject_GetBuffer(args[1], &x, flags) != 0) {
        PyBuffer_Release(&A);
        return NULL;
    }
    if (PyObject_GetBuffer(args[2], &out, flags | PyBUF_WRITABLE) != 0) {
        PyBuffer_Release(&A);
        PyBuffer_Release(&x);
        return NULL;
    }
    PyObject *result = NULL;
    const Py_ssize_t n = x.len / 8, m = out.len / 8;
    if (A.ndim != 2 || !native_format(A.format, 'd') || !native_format(x.format, 'd') ||
        !native_format(out.format, 'd') || A.shape[0] != m || A.shape[1] != n) {
        PyErr_SetString(PyExc_ValueError, "matvec: expected float64 A (m, n), x (n,), out (m,)");
        goto done;
    }
    const double *a = A.buf, *xv = x.buf;
    double *o = out.buf;
    for (Py_ssize_t i = 0; i < m; i++) {
        double s = 0.0;
        for (Py_ssize_t j = 0; j < n; j++) s += a[i * n + j] * xv[j];
        o[i] = s;
    }
    Py_INCREF(Py_None);
    result = Py_None;
done:
    PyBuffer_Release(&A);
    PyBuffer_Release(&x);
    PyBuffer_Release(&out);
    return result;
}

/* -- the tick around the QP (MomentumController._evaluate_fast; the reference is evaluate) ----- */

_Static_assert(KMAX == 2, "qp_rows reads the poses T0, T1 of at most two feet");

/* A C-contiguous float64 buffer of `count` items (count < 0: any), for the small functions below;
 * `i` is the argument's position in the Python call (for the message). */
static int getd(Py_buffer *v, PyObject *obj, Py_ssize_t count, int writable, int i) {
    int flags = PyBUF_C_CONTIGUOUS | PyBUF_FORMAT | (writable ? PyBUF_WRITABLE : 0);
    if (PyObject_GetBuffer(obj, v, flags) != 0) return -1;
    if (!native_format(v->format ? v->format : "B", 'd') || v->itemsize != 8 ||
        (count >= 0 && v->len != count * 8)) {
        if (count >= 0)
            PyErr_Format(PyExc_ValueError, "argument %d: expected %zd float64 items, got %zd bytes",
                         i, count, v->len);
        else
            PyErr_Format(PyExc_ValueError, "argument %d: expected float64 items", i);
        PyBuffer_Release(v);
        return -1;
    }
    return 0;
}

/* Is buffer v a 2-D (rows, cols) array? (The counts alone would let a transposed matrix pass.) */
static int shape2(const Py_buffer *v, Py_ssize_t rows, Py_ssize_t cols) {
    return v->ndim == 2 && v->shape[0] == rows && v->shape[1] == cols;
}

/* Gets nb buffers args[0..nb) with the given counts (-1: any) and writable flags; on failure
 * releases those taken and returns -1. `first`: the position of args[0] in the Python call. */
static int getall(Py_buffer *v, PyObject *const *args, int nb, const Py_ssize_t *count,
                  const int *writable, int first) {
    for (int i = 0; i < nb; i++) {
        if (getd(&v[i], args[i], count[i], writable[i], first + i) != 0) {
            for (int j = 0; j < i; j++) PyBuffer_Release(&v[j]);
            return -1;
        }
    }
    return 0;
}

static void releaseall(Py_buffer *v, int nb) {
    for (int i = 0; i < nb; i++) PyBuffer_Release(&v[i]);
}

/* target(m, H, p_com, ref_p, ref_v, ref_a, I_w, K_p, K_i, gravity_wrench, out)
 *
 * Eq. (11a) of Nava et al. with Hdot^d = [m xddot^d; 0] and eq. (10)'s right-hand side, on the
 * momentum error H~ = H - H^d, H^d = [m xdot^d; 0], and I_H~ = [m (x_com - x_com^d); I_w]:
 *   out[0:6]   H^d
 *   out[6:12]  H~
 *   out[12:18] I_H~
 *   out[18:24] Hdot* = -K_p H~ - K_i I_H~ + [m xddot^d; 0]
 *   out[24:30] Hdot* + m g e_3 (the wrench target of (16c))
 * The operations and their order are evaluate's, elementwise (no contraction: setup.py builds
 * with -ffp-contract=off, no FMA), so the same bits. m is a Python float. */
static PyObject *target(PyObject *self, PyObject *const *args, Py_ssize_t nargs) {
    (void)self;
    if (nargs != 11) {
        PyErr_SetString(PyExc_TypeError, "target() takes 11 arguments");
        return NULL;
    }
    const double m = PyFloat_AsDouble(args[0]);
    if (m == -1.0 && PyErr_Occurred()) return NULL;
    Py_buffer v[10];
    static const Py_ssize_t count[10] = {6, 3, 3, 3, 3, 3, 6, 6, 6, 30};
    static const int writable[10] = {0, 0, 0, 0, 0, 0, 0, 0, 0, 1};
    if (getall(v, args + 1, 10, count, writable, 1) != 0) return NULL;
    const double *H = v[0].buf, *pc = v[1].buf, *rp = v[2].buf, *rv = v[3].buf, *ra = v[4].buf,
                 *Iw = v[5].buf, *Kp = v[6].buf, *Ki = v[7].buf, *gw = v[8].buf;
    double *o = v[9].buf;
    double *Hd = o, *Ht = o + 6, *IH = o + 12, *Hs = o + 18, *w = o + 24;
    for (int i = 0; i < 3; i++) {
        Hd[i] = m * rv[i];
        Hd[i + 3] = 0.0;
    }
    for (int i = 0; i < 6; i++) Ht[i] = H[i] - Hd[i];
    for (int i = 0; i < 3; i++) {
        IH[i] = (pc[i] - rp[i]) * m;
        IH[i + 3] = Iw[i];
    }
    for (int i = 0; i < 6; i++) Hs[i] = (-Kp[i]) * Ht[i] - Ki[i] * IH[i];
    for (int i = 0; i < 3; i++) Hs[i] += m * ra[i];
    for (int i = 0; i < 6; i++) w[i] = Hs[i] + gw[i];
    releaseall(v, 10);
    Py_RETURN_NONE;
}

/* qp_rows(C_sole, T0, T1, d, tau_max, tau_c, T_f, wrench_target, rows, rhs)
 *
 * The rows and right-hand sides of the QP (16)-(19) as WrenchQPBuilder.build lays them out,
 * rows = [C; T_f; -T_f; G], rhs = [d; tau_max - tau_c; tau_max + tau_c; wrench_target]:
 *   C (nc, 6k)     the contact rows of every foot for world-aligned wrenches, C_sole's block of
 *                  foot i times blkdiag(R_i^T, R_i^T) (wrench_qp.world_constraints), R_i the
 *                  rotation world <- sole, the top-left 3x3 of T_i (4, 4) (T1 unused when k = 1);
 *                  C_sole (nc, 6k) is block diagonal, nc_i rows per foot
 *   T_f (n, 6k)    copied unless it is already those rows (the kernel's core writes them there)
 * G (the last 6 rows) is the core's, written in place, and is not touched. */
static PyObject *qp_rows(PyObject *self, PyObject *const *args, Py_ssize_t nargs) {
    (void)self;
    if (nargs != 10) {
        PyErr_SetString(PyExc_TypeError, "qp_rows() takes 10 arguments");
        return NULL;
    }
    Py_buffer v[10];
    static const Py_ssize_t count[10] = {-1, 16, 16, -1, -1, -1, -1, 6, -1, -1};
    static const int writable[10] = {0, 0, 0, 0, 0, 0, 0, 0, 1, 1};
    if (getall(v, args, 10, count, writable, 0) != 0) return NULL;
    PyObject *result = NULL;
    const Py_ssize_t n = v[4].len / 8, nc = v[3].len / 8, nrhs = v[9].len / 8;
    const Py_ssize_t r = nc > 0 ? (v[0].len / 8) / nc : 0, k = r / 6, m = nrhs - 6;
    if (nc <= 0 || !shape2(&v[0], nc, r) || k < 1 || k > KMAX || r != 6 * k ||
        !shape2(&v[1], 4, 4) || !shape2(&v[2], 4, 4) || v[5].len != n * 8 || !shape2(&v[6], n, r) ||
        m != nc + 2 * n || !shape2(&v[8], nrhs, r)) {
        PyErr_SetString(PyExc_ValueError, "qp_rows: inconsistent sizes");
        goto done;
    }
    const double *Cs = v[0].buf, *d = v[3].buf, *tmax = v[4].buf, *tc = v[5].buf, *Tf = v[6].buf,
                 *wt = v[7].buf;
    const double *Ts[2] = {v[1].buf, v[2].buf};
    double *rows = v[8].buf, *rhs = v[9].buf;
    for (Py_ssize_t a = 0; a < nc; a++) {
        double *row = rows + a * r;
        const double *cs = Cs + a * r;
        for (Py_ssize_t i = 0; i < k; i++) {
            const double *T = Ts[i];
            for (int h = 0; h < 2; h++) /* force, then moment: (c^T R^T)_j = sum_l c_l R_jl */
                for (int j = 0; j < 3; j++) {
                    const double *c = cs + 6 * i + 3 * h;
                    row[6 * i + 3 * h + j] = c[0] * T[4 * j] + c[1] * T[4 * j + 1] + c[2] * T[4 * j + 2];
                }
        }
        rhs[a] = d[a];
    }
    double *Tpos = rows + nc * r, *Tneg = rows + (nc + n) * r;
    if (Tpos != Tf) memmove(Tpos, Tf, sizeof(double) * n * r);
    for (Py_ssize_t i = 0; i < n * r; i++) Tneg[i] = -Tf[i];
    for (Py_ssize_t i = 0; i < n; i++) {
        rhs[nc + i] = tmax[i] - tc[i];
        rhs[nc + n + i] = tmax[i] + tc[i];
    }
    for (int i = 0; i < 6; i++) rhs[m + i] = wt[i];
    Py_INCREF(Py_None);
    result = Py_None;
done:
    releaseall(v, 10);
    return result;
}

/* qp_check(rows, rhs, x, m, check_tolerance) -> (accepted, |A x - b|_inf, max(G x - h))
 *
 * solve_wrench_qp's acceptance of a solution x: wrench_qp._check of the stacked residual
 * rows x - rhs (m inequality rows first, then the equality rows of (16c), whose right-hand side is
 * the wrench target), against tol = check_tolerance * max(1, |wrench target|_inf). A non-finite x
 * is not accepted (its residuals are NaN). */
static PyObject *qp_check(PyObject *self, PyObject *const *args, Py_ssize_t nargs) {
    (void)self;
    if (nargs != 5) {
        PyErr_SetString(PyExc_TypeError, "qp_check() takes 5 arguments");
        return NULL;
    }
    Py_buffer v[3];
    static const Py_ssize_t count[3] = {-1, -1, -1};
    static const int writable[3] = {0, 0, 0};
    const Py_ssize_t m = PyLong_AsSsize_t(args[3]);
    if (m == -1 && PyErr_Occurred()) return NULL;
    const double check_tolerance = PyFloat_AsDouble(args[4]);
    if (check_tolerance == -1.0 && PyErr_Occurred()) return NULL;
    if (getall(v, args, 3, count, writable, 0) != 0) return NULL;
    PyObject *result = NULL;
    const Py_ssize_t nr = v[1].len / 8, r = v[2].len / 8;
    if (!shape2(&v[0], nr, r) || m < 0 || m > nr) {
        PyErr_SetString(PyExc_ValueError, "qp_check: inconsistent sizes");
        goto done;
    }
    const double *rows = v[0].buf, *rhs = v[1].buf, *x = v[2].buf;
    double scale = 1.0;
    for (Py_ssize_t a = m; a < nr; a++)
        if (fabs(rhs[a]) > scale) scale = fabs(rhs[a]);
    const double tol = check_tolerance * scale;
    double sx = 0.0;
    for (Py_ssize_t c = 0; c < r; c++) sx += x[c];
    if (!isfinite(sx)) {
        result = Py_BuildValue("(Odd)", Py_False, NAN, NAN);
        goto done;
    }
    double ineq = -INFINITY, eq = 0.0;
    int nan = 0;
    for (Py_ssize_t a = 0; a < nr; a++) {
        double s = 0.0;
        for (Py_ssize_t c = 0; c < r; c++) s += rows[a * r + c] * x[c];
        s -= rhs[a];
        if (isnan(s)) nan = 1;
        if (a < m) {
            if (s > ineq) ineq = s;
        } else if (fabs(s) > eq) {
            eq = fabs(s);
        }
    }
    if (nan) ineq = eq = NAN;
    result = Py_BuildValue("(Odd)", (eq <= tol && ineq <= tol) ? Py_True : Py_False, eq, ineq);
done:
    releaseall(v, 3);
    return result;
}

/* post(T_f, f, tau_c, h_u, G, gravity_wrench, Hdot_star, tau_max, tau, tau_0, Hdot_residual)
 *     -> the number of joints with |tau| > tau_max
 *
 * The torques of an accepted QP (on (16c), G f = wrench_target): with J_bar_j^T f = -T_f f,
 *   tau = tau_c - J_bar_j^T f (eq. 15a), tau_0 = h_u - J_bar_j^T f (eq. 15c),
 *   Hdot_residual = G f - m g e_3 - Hdot* (what (16c) misses). */
static PyObject *post(PyObject *self, PyObject *const *args, Py_ssize_t nargs) {
    (void)self;
    if (nargs != 11) {
        PyErr_SetString(PyExc_TypeError, "post() takes 11 arguments");
        return NULL;
    }
    Py_buffer v[11];
    static const Py_ssize_t count[11] = {-1, -1, -1, -1, -1, 6, 6, -1, -1, -1, 6};
    static const int writable[11] = {0, 0, 0, 0, 0, 0, 0, 0, 1, 1, 1};
    if (getall(v, args, 11, count, writable, 0) != 0) return NULL;
    PyObject *result = NULL;
    const Py_ssize_t r = v[1].len / 8, n = v[2].len / 8;
    if (r < 1 || !shape2(&v[0], n, r) || v[3].len != n * 8 || !shape2(&v[4], 6, r) ||
        v[7].len != n * 8 || v[8].len != n * 8 || v[9].len != n * 8) {
        PyErr_SetString(PyExc_ValueError, "post: inconsistent sizes");
        goto done;
    }
    const double *Tf = v[0].buf, *f = v[1].buf, *tc = v[2].buf, *hu = v[3].buf, *G = v[4].buf,
                 *gw = v[5].buf, *Hs = v[6].buf, *tmax = v[7].buf;
    double *tau = v[8].buf, *tau0 = v[9].buf, *res = v[10].buf;
    long saturated = 0;
    for (Py_ssize_t i = 0; i < n; i++) {
        double s = 0.0;
        for (Py_ssize_t c = 0; c < r; c++) s += Tf[i * r + c] * f[c];
        const double Jf = -s; /* J_bar_j^T f */
        tau[i] = tc[i] - Jf;
        tau0[i] = hu[i] - Jf;
        if (fabs(tau[i]) > tmax[i]) saturated++;
    }
    for (int a = 0; a < 6; a++) {
        double s = 0.0;
        for (Py_ssize_t c = 0; c < r; c++) s += G[a * r + c] * f[c];
        res[a] = s - gw[a] - Hs[a];
    }
    result = PyLong_FromLong(saturated);
done:
    releaseall(v, 11);
    return result;
}

static PyMethodDef methods[] = {
    {"matvec", (PyCFunction)(void (*)(void))matvec, METH_FASTCALL, "out = A x (float64)."},
    {"core", (PyCFunction)(void (*)(void))core, METH_FASTCALL,
     "The momentum controller's per-tick linear algebra (see the module source)."},
    {"target", (PyCFunction)(void (*)(void))target, METH_FASTCALL,
     "Eq. (11a) and the wrench target of (16c) (see the module source)."},
    {"qp_rows", (PyCFunction)(void (*)(void))qp_rows, METH_FASTCALL,
     "The QP's rows and right-hand sides in place (see the module source)."},
    {"qp_check", (PyCFunction)(void (*)(void))qp_check, METH_FASTCALL,
     "(accepted, |Ax-b|_inf, max(Gx-h)) of a QP solution (see the module source)."},
    {"post", (PyCFunction)(void (*)(void))post, METH_FASTCALL,
     "tau, tau_0 and the momentum residual of an accepted QP (see the module source)."},
    {NULL, NULL, 0, NULL},
};

static struct PyModuleDef module = {
    PyModuleDef_HEAD_INIT, "_momentum_kernel",
    "C kernel of balancectl.controllers.momentum (the reference is its Python path).", -1, methods,
};

/* NMAX and KMAX are exported: momentum.py takes the Python path for a robot above them. */
PyMODINIT_FUNC PyInit__momentum_kernel(void) {
    PyObject *m = PyModule_Create(&module);
    if (m == NULL) return NULL;
    if (PyModule_AddIntConstant(m, "NMAX", NMAX) < 0 || PyModule_AddIntConstant(m, "KMAX", KMAX) < 0) {
        Py_DECREF(m);
        return NULL;
    }
    return m;
}
