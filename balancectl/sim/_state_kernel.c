/* PyBulletPlant.read_state's conversion of PyBullet's raw state to balancectl's conventions, in C.
 *
 * balancectl/sim/pybullet_plant.py (PyBulletPlant._state_from) is the reference: PyBullet reports the base's
 * inertial frame; balancectl's base frame B sits at p_B_inertial, R_B_inertial from it. This does,
 * on the tuples PyBullet returns, what the Python path does with numpy (tests/test_state_kernel.py checks
 * both on random states), in ~3 us instead of ~35.
 *
 * state(pos, orn, lin, ang, joint_states, R_B_inertial, p_B_inertial, out) -> bool
 *   pos, lin, ang: 3 floats; orn: 4 floats (x, y, z, w): getBasePositionAndOrientation and
 *   getBaseVelocity of the inertial frame; joint_states: getJointStates (each item starts with
 *   position, velocity); R_B_inertial (3, 3) and p_B_inertial (3,) float64; out (25 + 2n,)
 *   float64, written with [p_base (3), quat_world_base (4, xyzw), R_world_base (9, rows),
 *   v_base (3), omega_base (3), q_j (n), dq_j (n)].
 *   Returns False (out unspecified) when a value is not finite or the quaternion is zero: the
 *   caller then takes the numpy path, which propagates NaN as numpy does.
 *
 * mujoco_state(qpos, qvel, qa, va, idx_q, idx_v, out) -> bool
 *   MuJoCoPlant.read_state's conversion (its reference: MuJoCoPlant._read_state_python, which
 *   tests/test_mujoco_plant.py checks this against, bit for bit): qpos, qvel float64, MjData's
 *   own arrays; qa, va the free joint's addresses in them; idx_q, idx_v (n,) int64 the joints'
 *   addresses; out (25 + 2n,) as for state(), but for omega_B: quat = unit(qpos[qa+3:qa+7] as
 *   xyzw), R its rows; out[19:22] is left as it was, for the caller's numpy R @ qvel[va+3:va+6]
 *   (the reference's product: BLAS sums in its own order, measured to differ from the plain sum
 *   in the last bit). Returns False (out unspecified) for a non-finite value in qpos/qvel's used entries or a zero
 *   quaternion: the caller takes the Python path.
 */
#define PY_SSIZE_T_CLEAN
#include <Python.h>
#include <math.h>
#include <string.h>

#include "../_buffers.h"
#include "_state_convert.h"

static int doubles(PyObject *seq, double *out, Py_ssize_t n, const char *what) {
    PyObject *fast = PySequence_Fast(seq, what);
    if (fast == NULL) return -1;
    if (PySequence_Fast_GET_SIZE(fast) != n) {
        PyErr_Format(PyExc_ValueError, "%s: expected %zd values", what, n);
        Py_DECREF(fast);
        return -1;
    }
    PyObject **items = PySequence_Fast_ITEMS(fast);
    for (Py_ssize_t i = 0; i < n; i++) {
        out[i] = PyFloat_AsDouble(items[i]);
        if (out[i] == -1.0 && PyErr_Occurred()) {
            Py_DECREF(fast);
            return -1;
        }
    }
    Py_DECREF(fast);
    return 0;
}

static PyObject *state(PyObject *self, PyObject *const *args, Py_ssize_t nargs) {
    (void)self;
    if (nargs != 8) {
        PyErr_SetString(PyExc_TypeError, "state() takes 8 arguments");
        return NULL;
    }
    double pos[3], orn[4], lin[3], ang[3];
    if (doubles(args[0], pos, 3, "pos") < 0 || doubles(args[1], orn, 4, "orn") < 0 ||
        doubles(args[2], lin, 3, "lin") < 0 || doubles(args[3], ang, 3, "ang") < 0)
        return NULL;
    PyObject *js = PySequence_Fast(args[4], "joint_states");
    if (js == NULL) return NULL;
    const Py_ssize_t n = PySequence_Fast_GET_SIZE(js);
    Py_buffer Rb, pb, ob;
    int flags = PyBUF_C_CONTIGUOUS | PyBUF_FORMAT;
    int got = 0;
    PyObject *result = NULL;
    if (PyObject_GetBuffer(args[5], &Rb, flags) != 0) goto fail;
    got = 1;
    if (PyObject_GetBuffer(args[6], &pb, flags) != 0) goto fail;
    got = 2;
    if (PyObject_GetBuffer(args[7], &ob, flags | PyBUF_WRITABLE) != 0) goto fail;
    got = 3;
    if (Rb.len != 9 * 8 || pb.len != 3 * 8 || ob.len != (25 + 2 * n) * 8 ||
        !native_format(Rb.format, 'd') || !native_format(pb.format, 'd') ||
        !native_format(ob.format, 'd')) {
        PyErr_SetString(PyExc_ValueError,
                        "state: expected float64 R_B_inertial (3, 3), p_B_inertial (3,), out (25 + 2n,)");
        goto fail;
    }
    double *out = ob.buf;
    const double *RBi = Rb.buf, *pBi = pb.buf;
    PyObject **items = PySequence_Fast_ITEMS(js);
    int finite = 1;
    for (Py_ssize_t i = 0; i < n; i++) {
        PyObject *item = items[i];
        if (!PyTuple_Check(item) || PyTuple_GET_SIZE(item) < 2) {
            PyErr_SetString(PyExc_ValueError, "joint_states: each item must be a tuple (pos, vel, ...)");
            goto fail;
        }
        double q = PyFloat_AsDouble(PyTuple_GET_ITEM(item, 0));
        double dq = PyFloat_AsDouble(PyTuple_GET_ITEM(item, 1));
        if (PyErr_Occurred()) goto fail;
        out[25 + i] = q;
        out[25 + n + i] = dq;
        finite &= isfinite(q) && isfinite(dq);
    }
    if (!finite || !convert_base(pos, orn, lin, ang, RBi, pBi, out)) {
        result = Py_False;
        Py_INCREF(result);
        goto fail; /* (releases; returns result) */
    }
    result = Py_True;
    Py_INCREF(result);
fail:
    if (got >= 3) PyBuffer_Release(&ob);
    if (got >= 2) PyBuffer_Release(&pb);
    if (got >= 1) PyBuffer_Release(&Rb);
    Py_DECREF(js);
    return result;
}

static PyObject *mujoco_state(PyObject *self, PyObject *const *args, Py_ssize_t nargs) {
    (void)self;
    if (nargs != 7) {
        PyErr_SetString(PyExc_TypeError, "mujoco_state() takes 7 arguments");
        return NULL;
    }
    const Py_ssize_t qa = PyLong_AsSsize_t(args[2]), va = PyLong_AsSsize_t(args[3]);
    if (PyErr_Occurred()) return NULL;
    Py_buffer v[5];
    PyObject *const bufs[5] = {args[0], args[1], args[4], args[5], args[6]};
    int got = 0;
    PyObject *result = NULL;
    for (; got < 5; got++) {
        int flags = PyBUF_C_CONTIGUOUS | PyBUF_FORMAT | (got == 4 ? PyBUF_WRITABLE : 0);
        if (PyObject_GetBuffer(bufs[got], &v[got], flags) != 0) goto done;
        const char *fmt = v[got].format ? v[got].format : "B";
        int ok = (got == 2 || got == 3) ? (native_format(fmt, 'q') || native_format(fmt, 'l'))
                                        : native_format(fmt, 'd');
        if (!ok || v[got].itemsize != 8) {
            got++;
            PyErr_SetString(PyExc_TypeError,
                            "mujoco_state: float64 qpos, qvel, out and int64 idx_q, idx_v expected");
            goto done;
        }
    }
    const Py_ssize_t nq = v[0].len / 8, nv = v[1].len / 8, n = v[2].len / 8;
    if (v[3].len != v[2].len || v[4].len != (25 + 2 * n) * 8 || qa < 0 || qa + 7 > nq || va < 0 ||
        va + 6 > nv) {
        PyErr_SetString(PyExc_ValueError, "mujoco_state: inconsistent sizes or addresses");
        goto done;
    }
    const double *qpos = v[0].buf, *qvel = v[1].buf;
    const long long *iq = v[2].buf, *iv = v[3].buf;
    double *out = v[4].buf;
    for (Py_ssize_t i = 0; i < n; i++)
        if (iq[i] < 0 || iq[i] >= nq || iv[i] < 0 || iv[i] >= nv) {
            PyErr_SetString(PyExc_ValueError, "mujoco_state: a joint address out of range");
            goto done;
        }
    int finite = 1;
    for (int i = 0; i < 7; i++) finite &= isfinite(qpos[qa + i]) != 0;
    for (int i = 0; i < 6; i++) finite &= isfinite(qvel[va + i]) != 0;
    for (Py_ssize_t i = 0; i < n; i++) {
        const double q = qpos[iq[i]], dq = qvel[iv[i]];
        out[25 + i] = q;
        out[25 + n + i] = dq;
        finite &= isfinite(q) && isfinite(dq);
    }
    /* MuJoCo's quaternion is [w, x, y, z]; balancectl's [x, y, z, w] */
    double *quat = out + 3, R[3][3];
    quat[0] = qpos[qa + 4], quat[1] = qpos[qa + 5], quat[2] = qpos[qa + 6], quat[3] = qpos[qa + 3];
    if (!finite || quat[0] * quat[0] + quat[1] * quat[1] + quat[2] * quat[2] + quat[3] * quat[3] == 0.0) {
        result = Py_False;
        goto done;
    }
    unit(quat);
    quat_rows(quat, R); /* (normalises once more, as state.quat_rows) */
    for (int a = 0; a < 3; a++) {
        out[a] = qpos[qa + a];
        for (int c = 0; c < 3; c++) out[7 + 3 * a + c] = R[a][c];
        out[16 + a] = qvel[va + a];
        out[22 + a] = 0.0; /* padding */
    }
    result = Py_True;
done:
    Py_XINCREF(result);
    for (int i = 0; i < got; i++) PyBuffer_Release(&v[i]);
    return result;
}

/* Two float64 C-contiguous buffers of one size (both held on success, none on failure). */
static int get_pair(PyObject *a, PyObject *b, Py_buffer *va, Py_buffer *vb, const char *what) {
    const int flags = PyBUF_C_CONTIGUOUS | PyBUF_FORMAT;
    if (PyObject_GetBuffer(a, va, flags) != 0) return -1;
    if (PyObject_GetBuffer(b, vb, flags) != 0) {
        PyBuffer_Release(va);
        return -1;
    }
    if (va->len != vb->len || !native_format(va->format, 'd') || !native_format(vb->format, 'd')) {
        PyBuffer_Release(va);
        PyBuffer_Release(vb);
        PyErr_SetString(PyExc_ValueError, what);
        return -1;
    }
    return 0;
}

/* scan(arrays, tau, tau_max, q_j, q_d) -> (finite, ratio, err): the runner's stop checks in one
 * pass. finite: every value of the float64 arrays in the tuple ``arrays`` and of tau is finite;
 * ratio = max |tau_i| / tau_max_i (tau None: 0); err = |q_j - q_d| (Euclidean). With a non-finite
 * value ratio and err are NaN: the caller (Simulation.check_stop) then takes its numpy path, whose
 * NaN rules decide. */
static PyObject *scan(PyObject *self, PyObject *const *args, Py_ssize_t nargs) {
    (void)self;
    if (nargs != 5 || !PyTuple_Check(args[0])) {
        PyErr_SetString(PyExc_TypeError, "scan(arrays: tuple, tau, tau_max, q_j, q_d)");
        return NULL;
    }
    int finite = 1;
    const int flags = PyBUF_C_CONTIGUOUS | PyBUF_FORMAT;
    Py_buffer v;
    for (Py_ssize_t k = 0; k < PyTuple_GET_SIZE(args[0]); k++) {
        if (PyObject_GetBuffer(PyTuple_GET_ITEM(args[0], k), &v, flags) != 0) return NULL;
        if (!native_format(v.format, 'd')) {
            PyBuffer_Release(&v);
            PyErr_SetString(PyExc_TypeError, "scan: float64 arrays expected");
            return NULL;
        }
        const double *x = v.buf;
        for (Py_ssize_t i = 0; i < v.len / 8; i++) finite &= isfinite(x[i]) != 0;
        PyBuffer_Release(&v);
    }
    double ratio = 0.0, err = 0.0;
    Py_buffer t, tm, q, qd;
    if (args[1] != Py_None) {
        if (get_pair(args[1], args[2], &t, &tm, "scan: tau and tau_max: float64 of one size") < 0)
            return NULL;
        const double *x = t.buf, *lim = tm.buf;
        for (Py_ssize_t i = 0; i < t.len / 8; i++) {
            finite &= isfinite(x[i]) != 0;
            double r = fabs(x[i]) / lim[i];
            if (r > ratio) ratio = r;
        }
        PyBuffer_Release(&t);
        PyBuffer_Release(&tm);
    }
    if (get_pair(args[3], args[4], &q, &qd, "scan: q_j and q_d: float64 of one size") < 0)
        return NULL;
    const double *a = q.buf, *b = qd.buf;
    for (Py_ssize_t i = 0; i < q.len / 8; i++) err += (a[i] - b[i]) * (a[i] - b[i]);
    PyBuffer_Release(&q);
    PyBuffer_Release(&qd);
    if (!finite) ratio = err = NAN;
    return Py_BuildValue("(Odd)", finite ? Py_True : Py_False, ratio, sqrt(err));
}

static PyMethodDef methods[] = {
    {"scan", (PyCFunction)(void (*)(void))scan, METH_FASTCALL,
     "The runner's stop checks: (finite, max |tau|/tau_max, |q_j - q_d|) (see the source)."},
    {"mujoco_state", (PyCFunction)(void (*)(void))mujoco_state, METH_FASTCALL,
     "MuJoCo's qpos, qvel -> balancectl's state (see the source)."},
    {"state", (PyCFunction)(void (*)(void))state, METH_FASTCALL,
     "PyBullet's base (inertial frame) and joint states -> balancectl's state (see the source)."},
    {NULL, NULL, 0, NULL},
};

static struct PyModuleDef module = {
    PyModuleDef_HEAD_INIT, "_state_kernel", "C paths of PyBulletPlant.read_state, MuJoCoPlant.read_state and the stop checks.", -1,
    methods, NULL, NULL, NULL, NULL,
};

PyMODINIT_FUNC PyInit__state_kernel(void) { return PyModule_Create(&module); }
