/* PyBulletPlant's per-tick plant I/O in C, through Bullet's client C API on the plant's own pybullet
 * connection (balancectl/sim/bullet_capi.py finds it, verifies it and documents the fragility).
 *
 * pybullet's Python functions are thin wrappers over the b3* functions of Bullet's client C API
 * (examples/SharedMemory/PhysicsClientC_API.h), which the pybullet extension exports. Each
 * function here makes the calls pybullet's own wrapper makes (examples/pybullet/pybullet.c), minus
 * the Python objects: the same commands to the same server, so the same bits.
 *
 *   bind(path, off_init, off_submit, off_clients) -> int
 *       Resolve the b3* functions in the already loaded pybullet extension at ``path`` (dlopen
 *       RTLD_NOLOAD: never a second copy) and return the address of pybullet's static array
 *       sPhysicsClients1 (load base + off_clients). The load base is checked twice: dladdr's
 *       base of PyInit_pybullet and b3SubmitClientCommandAndWaitStatus must equal their runtime
 *       addresses minus their symbol-table offsets off_init, off_submit. 0 when anything fails.
 *   client(clients, physics_client_id) -> int
 *       pybullet's b3PhysicsClientHandle of a connection (0 if none or it cannot take a command).
 *   (h below: the connection's physicsClientId; each call reads its handle from sPhysicsClients1,
 *   as pybullet does, so that a closed connection raises RuntimeError)
 *   read_state(h, body, q_index, u_index, R_B_inertial, p_B_inertial, raw, out) -> bool
 *       One actual-state request (pybullet makes three: getBasePositionAndOrientation,
 *       getBaseVelocity, getJointStates). raw (13 + 2n,) <- [pos (3), orn (4, xyzw), lin (3),
 *       ang (3) of the base inertial frame, q (n), dq (n)]: actualStateQ[0:7], actualStateQdot[0:6],
 *       actualStateQ[q_index[i]], actualStateQdot[u_index[i]] (what b3GetJointState reads);
 *       out (25 + 2n,) <- _state_kernel.c's layout. False (out unspecified, raw filled) for a
 *       non-finite value or a zero quaternion: the caller takes the numpy path on raw.
 *   apply_torques(h, body, u_index, tau) -> None
 *       setJointMotorControlArray(TORQUE_CONTROL): one command, b3JointControlSetDesiredForceTorque
 *       at each joint's u index (pybullet looks it up with b3GetJointInfo per joint and call).
 *   step(h) -> None
 *       stepSimulation (its status ignored, as pybullet does without solver analytics).
 *   contacts(h, body_a, body_b, points, links) -> int
 *       getContactPoints(bodyA=body_a, bodyB=body_b): the number of points n, and the first
 *       min(n, capacity) written in Bullet's order: links (cap,) int32 <- linkIndexA; points
 *       (cap, 15) float64 <- [positionOnB (3), contactNormalOnB (3), normalForce,
 *       lateralFriction1, lateralFrictionDir1 (3), lateralFriction2, lateralFrictionDir2 (3)].
 *       Raises RuntimeError when the request fails (pybullet returns None then).
 *   foot_wrench(points, links, n, link, p_sole, out) -> int
 *       PyBulletPlant.foot_contact's sums over the points of one link, the same operations in the
 *       same order (compiled without floating-point contraction: the same bits). out (6,) <-
 *       [f (3), m (3)] at p_sole; returns the number of points summed.
 *
 * The handle is only valid while the connection is: PyBulletPlant drops it before disconnecting.
 */
#define PY_SSIZE_T_CLEAN
#include <Python.h>
#include <dlfcn.h>
#include <math.h>
#include <stdint.h>
#include <string.h>

#include "../_buffers.h"
#include "_state_convert.h"

/* Bullet's SharedMemoryPublic.h at SHARED_MEMORY_MAGIC_NUMBER 202010061 (pybullet.getAPIVersion();
 * bullet_capi.py refuses any other): status types and the torque control mode. */
enum {
    B3_CMD_ACTUAL_STATE_UPDATE_COMPLETED = 21,
    B3_CMD_DESIRED_STATE_RECEIVED_COMPLETED = 25,
    B3_CMD_CONTACT_POINT_INFORMATION_COMPLETED = 39,
    B3_CONTROL_MODE_TORQUE = 1,
    B3_MAX_PHYSICS_CLIENTS = 1024, /* pybullet.c: sPhysicsClients1[MAX_PHYSICS_CLIENTS] */
    B3_MAX_DEGREE_OF_FREEDOM = 128, /* SharedMemoryPublic.h: actualStateQ capacity */
};

/* struct b3ContactPointData and b3ContactInformation of SharedMemoryPublic.h (unchanged since
 * 2017; sizes checked below and, at run time, against getContactPoints by bullet_capi.py). */
struct contact_point {
    int flags, body_a, body_b, link_a, link_b;
    double position_on_a[3], position_on_b[3], normal_on_b[3], distance, normal_force;
    double friction1, friction2, friction_dir1[3], friction_dir2[3];
};
struct contact_information {
    int n;
    struct contact_point *points;
};
_Static_assert(sizeof(struct contact_point) == 176, "b3ContactPointData is 176 bytes");
_Static_assert(sizeof(struct contact_information) == 16, "b3ContactInformation is 16 bytes");

typedef void *b3Client, *b3Command, *b3Status;
struct functions {
    int (*can_submit)(b3Client);
    b3Status (*submit)(b3Client, b3Command);
    int (*status_type)(b3Status);
    b3Command (*actual_state_init)(b3Client, int);
    int (*actual_state)(b3Status, int *, int *, int *, const double **, const double **,
                        const double **, const double **);
    b3Command (*contact_init)(b3Client);
    void (*filter_a)(b3Command, int);
    void (*filter_b)(b3Command, int);
    void (*contact_information)(b3Client, struct contact_information *);
    b3Command (*joint_control_init)(b3Client, int, int);
    int (*set_torque)(b3Command, int, double);
    b3Command (*step_init)(b3Client);
    b3Client *clients; /* pybullet's sPhysicsClients1 */
    int ready;
};
static struct functions B; /* bound by a successful bind() only */

static void *resolve(void *lib, const char *name, int *ok) {
    void *f = dlsym(lib, name);
    if (f == NULL) *ok = 0;
    return f;
}

/* The load base of the object holding ``address`` (dladdr), or 0. */
static uintptr_t base_of(void *address) {
    Dl_info info;
    if (address == NULL || dladdr(address, &info) == 0) return 0;
    return (uintptr_t)info.dli_fbase;
}

static PyObject *bind(PyObject *self, PyObject *args) {
    (void)self;
    const char *path;
    unsigned long long off_init, off_submit, off_clients;
    if (!PyArg_ParseTuple(args, "sKKK", &path, &off_init, &off_submit, &off_clients)) return NULL;
    void *lib = dlopen(path, RTLD_NOW | RTLD_NOLOAD);
    if (lib == NULL) return PyLong_FromLong(0);
    struct functions F = {0};
    int ok = 1;
    void *init = resolve(lib, "PyInit_pybullet", &ok);
    F.submit = (b3Status(*)(b3Client, b3Command))resolve(lib, "b3SubmitClientCommandAndWaitStatus", &ok);
    F.can_submit = (int (*)(b3Client))resolve(lib, "b3CanSubmitCommand", &ok);
    F.status_type = (int (*)(b3Status))resolve(lib, "b3GetStatusType", &ok);
    F.actual_state_init = (b3Command(*)(b3Client, int))resolve(lib, "b3RequestActualStateCommandInit", &ok);
    F.actual_state = (int (*)(b3Status, int *, int *, int *, const double **, const double **,
                              const double **, const double **))resolve(lib, "b3GetStatusActualState", &ok);
    F.contact_init = (b3Command(*)(b3Client))resolve(lib, "b3InitRequestContactPointInformation", &ok);
    F.filter_a = (void (*)(b3Command, int))resolve(lib, "b3SetContactFilterBodyA", &ok);
    F.filter_b = (void (*)(b3Command, int))resolve(lib, "b3SetContactFilterBodyB", &ok);
    F.contact_information =
        (void (*)(b3Client, struct contact_information *))resolve(lib, "b3GetContactPointInformation", &ok);
    F.joint_control_init = (b3Command(*)(b3Client, int, int))resolve(lib, "b3JointControlCommandInit2", &ok);
    F.set_torque = (int (*)(b3Command, int, double))resolve(lib, "b3JointControlSetDesiredForceTorque", &ok);
    F.step_init = (b3Command(*)(b3Client))resolve(lib, "b3InitStepSimulationCommand", &ok);
    dlclose(lib); /* RTLD_NOLOAD took a reference; pybullet's own keeps it loaded */
    uintptr_t base = base_of(init);
    if (!ok || base == 0 || (uintptr_t)init - base != off_init ||
        base_of((void *)F.submit) != base || (uintptr_t)F.submit - base != off_submit) {
        return PyLong_FromLong(0); /* B unchanged: a failed bind leaves an earlier one */
    }
    F.clients = (b3Client *)(base + off_clients);
    F.ready = 1;
    B = F;
    return PyLong_FromUnsignedLongLong((unsigned long long)(base + off_clients));
}

static PyObject *client(PyObject *self, PyObject *args) {
    (void)self;
    unsigned long long clients;
    int id;
    if (!PyArg_ParseTuple(args, "Ki", &clients, &id)) return NULL;
    if (!B.ready || clients == 0 || id < 0 || id >= B3_MAX_PHYSICS_CLIENTS) return PyLong_FromLong(0);
    b3Client h = ((b3Client *)(uintptr_t)clients)[id];
    if (h == NULL || !B.can_submit(h)) return PyLong_FromLong(0);
    return PyLong_FromVoidPtr(h);
}

/* The client handle of the connection args[0] (pybullet's physicsClientId), read from
 * sPhysicsClients1 at every call as pybullet's own functions read it: a connection closed by
 * anyone (pybullet.disconnect zeroes its slot) raises here instead of reaching a freed client. NULL
 * with an exception when there is none. */
static b3Client handle_of(PyObject *arg) {
    if (!B.ready) {
        PyErr_SetString(PyExc_RuntimeError, "_bullet_capi: bind() has not succeeded");
        return NULL;
    }
    long id = PyLong_AsLong(arg);
    if (id == -1 && PyErr_Occurred()) return NULL;
    if (id < 0 || id >= B3_MAX_PHYSICS_CLIENTS) {
        PyErr_Format(PyExc_ValueError, "_bullet_capi: physics client id %ld out of range", id);
        return NULL;
    }
    b3Client h = B.clients[id];
    if (h == NULL) {
        PyErr_Format(PyExc_RuntimeError, "_bullet_capi: physics client %ld is not connected", id);
        return NULL;
    }
    if (!B.can_submit(h)) {
        PyErr_SetString(PyExc_RuntimeError, "_bullet_capi: the client cannot take a command");
        return NULL;
    }
    return h;
}

/* n buffers of the given item codes ('d' float64, 'i' int32), C-contiguous (writable if asked):
 * all held on success, none on failure. */
static int get_buffers(PyObject *const *objs, Py_buffer *views, const char *codes, const int *writable,
                       int n) {
    for (int k = 0; k < n; k++) {
        int flags = PyBUF_C_CONTIGUOUS | PyBUF_FORMAT | (writable[k] ? PyBUF_WRITABLE : 0);
        int bad = PyObject_GetBuffer(objs[k], &views[k], flags) != 0;
        if (!bad && (!native_format(views[k].format, codes[k]) || views[k].itemsize != (codes[k] == 'd' ? 8 : 4))) {
            PyBuffer_Release(&views[k]);
            PyErr_Format(PyExc_TypeError, "_bullet_capi: argument %d: expected a C-contiguous %s array", k,
                         codes[k] == 'd' ? "float64" : "int32");
            bad = 1;
        }
        if (bad) {
            while (k-- > 0) PyBuffer_Release(&views[k]);
            return -1;
        }
    }
    return 0;
}

static void release(Py_buffer *views, int n) {
    for (int k = 0; k < n; k++) PyBuffer_Release(&views[k]);
}

static PyObject *read_state(PyObject *self, PyObject *const *args, Py_ssize_t nargs) {
    (void)self;
    if (nargs != 8) {
        PyErr_SetString(PyExc_TypeError, "read_state(h, body, q_index, u_index, R_B_inertial, p_B_inertial, raw, out)");
        return NULL;
    }
    b3Client h = handle_of(args[0]);
    if (h == NULL) return NULL;
    int body = (int)PyLong_AsLong(args[1]);
    if (body == -1 && PyErr_Occurred()) return NULL;
    Py_buffer v[6];
    static const int writable[6] = {0, 0, 0, 0, 1, 1};
    if (get_buffers(args + 2, v, "iiddd" "d", writable, 6) < 0) return NULL;
    const Py_ssize_t n = v[0].len / 4;
    if (v[1].len != v[0].len || v[2].len != 9 * 8 || v[3].len != 3 * 8 || v[4].len != (13 + 2 * n) * 8 ||
        v[5].len != (25 + 2 * n) * 8) {
        release(v, 6);
        PyErr_SetString(PyExc_ValueError,
                        "read_state: expected q_index, u_index (n,), R_B_inertial (3, 3), p_B_inertial (3,), "
                        "raw (13 + 2n,), out (25 + 2n,)");
        return NULL;
    }
    b3Status st = B.submit(h, B.actual_state_init(h, body));
    const double *Q = NULL, *U = NULL;
    int nq = 0, nu = 0;
    if (B.status_type(st) != B3_CMD_ACTUAL_STATE_UPDATE_COMPLETED ||
        !B.actual_state(st, NULL, &nq, &nu, NULL, &Q, &U, NULL) || Q == NULL || U == NULL) {
        release(v, 6);
        PyErr_SetString(PyExc_RuntimeError, "read_state: Bullet's actual-state request failed");
        return NULL;
    }
    const int *qi = v[0].buf, *ui = v[1].buf;
    double *raw = v[4].buf, *out = v[5].buf;
    int finite = 1;
    memcpy(raw, Q, 7 * sizeof(double));
    memcpy(raw + 7, U, 6 * sizeof(double));
    for (Py_ssize_t i = 0; i < n; i++) {
        if (qi[i] < 7 || qi[i] >= nq || ui[i] < 6 || ui[i] >= nu || qi[i] >= B3_MAX_DEGREE_OF_FREEDOM ||
            ui[i] >= B3_MAX_DEGREE_OF_FREEDOM) {
            release(v, 6);
            PyErr_SetString(PyExc_ValueError, "read_state: a joint's q or u index is out of the body's range");
            return NULL;
        }
        const double q = Q[qi[i]], dq = U[ui[i]];
        raw[13 + i] = q, raw[13 + n + i] = dq;
        out[25 + i] = q, out[25 + n + i] = dq;
        finite &= isfinite(q) && isfinite(dq);
    }
    finite = finite && convert_base(raw, raw + 3, raw + 7, raw + 10, v[2].buf, v[3].buf, out);
    release(v, 6);
    return PyBool_FromLong(finite);
}

static PyObject *apply_torques(PyObject *self, PyObject *const *args, Py_ssize_t nargs) {
    (void)self;
    if (nargs != 4) {
        PyErr_SetString(PyExc_TypeError, "apply_torques(h, body, u_index, tau)");
        return NULL;
    }
    b3Client h = handle_of(args[0]);
    if (h == NULL) return NULL;
    int body = (int)PyLong_AsLong(args[1]);
    if (body == -1 && PyErr_Occurred()) return NULL;
    Py_buffer v[2];
    static const int writable[2] = {0, 0};
    if (get_buffers(args + 2, v, "id", writable, 2) < 0) return NULL;
    const Py_ssize_t n = v[0].len / 4;
    if (v[1].len != n * 8) {
        release(v, 2);
        PyErr_SetString(PyExc_ValueError, "apply_torques: u_index and tau: one value per joint");
        return NULL;
    }
    const int *ui = v[0].buf;
    const double *tau = v[1].buf;
    b3Command cmd = B.joint_control_init(h, body, B3_CONTROL_MODE_TORQUE);
    for (Py_ssize_t i = 0; i < n; i++) B.set_torque(cmd, ui[i], tau[i]);
    release(v, 2);
    b3Status st = B.submit(h, cmd);
    if (B.status_type(st) != B3_CMD_DESIRED_STATE_RECEIVED_COMPLETED) {
        PyErr_SetString(PyExc_RuntimeError, "apply_torques: Bullet did not take the torque command");
        return NULL;
    }
    Py_RETURN_NONE;
}

static PyObject *step(PyObject *self, PyObject *arg) {
    (void)self;
    b3Client h = handle_of(arg);
    if (h == NULL) return NULL;
    B.status_type(B.submit(h, B.step_init(h)));
    Py_RETURN_NONE;
}

static PyObject *contacts(PyObject *self, PyObject *const *args, Py_ssize_t nargs) {
    (void)self;
    if (nargs != 5) {
        PyErr_SetString(PyExc_TypeError, "contacts(h, body_a, body_b, points, links)");
        return NULL;
    }
    b3Client h = handle_of(args[0]);
    if (h == NULL) return NULL;
    int body_a = (int)PyLong_AsLong(args[1]), body_b = (int)PyLong_AsLong(args[2]);
    if (PyErr_Occurred()) return NULL;
    Py_buffer v[2];
    static const int writable[2] = {1, 1};
    if (get_buffers(args + 3, v, "di", writable, 2) < 0) return NULL;
    const Py_ssize_t cap = v[1].len / 4;
    if (v[0].len != cap * 15 * 8) {
        release(v, 2);
        PyErr_SetString(PyExc_ValueError, "contacts: expected points (cap, 15) and links (cap,)");
        return NULL;
    }
    b3Command cmd = B.contact_init(h);
    if (body_a >= 0) B.filter_a(cmd, body_a);
    if (body_b >= 0) B.filter_b(cmd, body_b);
    b3Status st = B.submit(h, cmd);
    if (B.status_type(st) != B3_CMD_CONTACT_POINT_INFORMATION_COMPLETED) {
        release(v, 2);
        PyErr_SetString(PyExc_RuntimeError, "contacts: Bullet's contact point request failed");
        return NULL;
    }
    struct contact_information info = {0, NULL};
    B.contact_information(h, &info);
    double *out = v[0].buf;
    int *links = v[1].buf;
    for (Py_ssize_t i = 0; i < info.n && i < cap; i++) {
        const struct contact_point *c = &info.points[i];
        double *o = out + 15 * i;
        links[i] = c->link_a;
        memcpy(o, c->position_on_b, 3 * sizeof(double));
        memcpy(o + 3, c->normal_on_b, 3 * sizeof(double));
        o[6] = c->normal_force;
        o[7] = c->friction1;
        memcpy(o + 8, c->friction_dir1, 3 * sizeof(double));
        o[11] = c->friction2;
        memcpy(o + 12, c->friction_dir2, 3 * sizeof(double));
    }
    release(v, 2);
    return PyLong_FromLong(info.n);
}

static PyObject *foot_wrench(PyObject *self, PyObject *const *args, Py_ssize_t nargs) {
    (void)self;
    if (nargs != 6) {
        PyErr_SetString(PyExc_TypeError, "foot_wrench(points, links, n, link, p_sole, out)");
        return NULL;
    }
    Py_ssize_t n = PyLong_AsSsize_t(args[2]);
    long link = PyLong_AsLong(args[3]);
    if (PyErr_Occurred()) return NULL;
    PyObject *objs[4] = {args[0], args[1], args[4], args[5]};
    Py_buffer v[4];
    static const int writable[4] = {0, 0, 0, 1};
    if (get_buffers(objs, v, "didd", writable, 4) < 0) return NULL;
    const Py_ssize_t cap = v[1].len / 4;
    if (v[0].len != cap * 15 * 8 || n < 0 || n > cap || v[2].len != 3 * 8 || v[3].len != 6 * 8) {
        release(v, 4);
        PyErr_SetString(PyExc_ValueError, "foot_wrench: expected points (cap, 15), links (cap,), n <= cap, p_sole (3,), out (6,)");
        return NULL;
    }
    const double *pts = v[0].buf, *ps = v[2].buf;
    const int *links = v[1].buf;
    const double sx = ps[0], sy = ps[1], sz = ps[2];
    double fx = 0.0, fy = 0.0, fz = 0.0, mx = 0.0, my = 0.0, mz = 0.0;
    long count = 0;
    for (Py_ssize_t i = 0; i < n; i++) {
        if (links[i] != link) continue;
        const double *c = pts + 15 * i;
        const double *pc = c, *nrm = c + 3, *l1 = c + 8, *l2 = c + 12;
        const double a = c[6], b = c[7], d = c[11];
        const double gx = a * nrm[0] + b * l1[0] + d * l2[0];
        const double gy = a * nrm[1] + b * l1[1] + d * l2[1];
        const double gz = a * nrm[2] + b * l1[2] + d * l2[2];
        const double rx = pc[0] - sx, ry = pc[1] - sy, rz = pc[2] - sz;
        fx = fx + gx, fy = fy + gy, fz = fz + gz;
        mx = mx + (ry * gz - rz * gy);
        my = my + (rz * gx - rx * gz);
        mz = mz + (rx * gy - ry * gx);
        count++;
    }
    double *o = v[3].buf;
    o[0] = fx, o[1] = fy, o[2] = fz, o[3] = mx, o[4] = my, o[5] = mz;
    release(v, 4);
    return PyLong_FromLong(count);
}

static PyMethodDef methods[] = {
    {"bind", bind, METH_VARARGS, "Resolve the b3* functions in the loaded pybullet (see the source)."},
    {"client", client, METH_VARARGS, "pybullet's client handle of a physicsClientId, or 0."},
    {"read_state", (PyCFunction)(void (*)(void))read_state, METH_FASTCALL,
     "One actual-state request -> raw and balancectl's state (see the source)."},
    {"apply_torques", (PyCFunction)(void (*)(void))apply_torques, METH_FASTCALL,
     "Joint torques in one TORQUE_CONTROL command."},
    {"step", step, METH_O, "stepSimulation."},
    {"contacts", (PyCFunction)(void (*)(void))contacts, METH_FASTCALL,
     "getContactPoints(bodyA, bodyB) into buffers; returns the number of points."},
    {"foot_wrench", (PyCFunction)(void (*)(void))foot_wrench, METH_FASTCALL,
     "foot_contact's wrench sums over one link's points."},
    {NULL, NULL, 0, NULL},
};

static struct PyModuleDef module = {
    PyModuleDef_HEAD_INIT, "_bullet_capi",
    "PyBulletPlant's plant I/O through Bullet's client C API (balancectl/sim/bullet_capi.py).", -1,
    methods, NULL, NULL, NULL, NULL,
};

PyMODINIT_FUNC PyInit__bullet_capi(void) { return PyModule_Create(&module); }
