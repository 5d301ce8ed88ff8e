/* PyBullet's base state (that of the base *inertial* frame) -> balancectl's base state, shared by
 * sim/_state_kernel.c (from pybullet's tuples) and sim/_bullet_capi.c (from Bullet's client C API).
 * The reference is PyBulletPlant._state_from (balancectl/sim/pybullet_plant.py): the same operations
 * in the same order, so that both C paths give the Python path's bits. */
#ifndef BALANCECTL_STATE_CONVERT_H
#define BALANCECTL_STATE_CONVERT_H

#include <math.h>

/* rows of rotations.quat_to_matrix(q / |q|) (state.quat_rows); 0 for a zero quaternion */
static int quat_rows(const double *q, double R[3][3]) {
    double n = sqrt(q[0] * q[0] + q[1] * q[1] + q[2] * q[2] + q[3] * q[3]);
    if (!(n > 0.0)) return 0;
    double x = q[0] / n, y = q[1] / n, z = q[2] / n, w = q[3] / n;
    R[0][0] = 1 - 2 * (y * y + z * z);
    R[0][1] = 2 * (x * y - z * w);
    R[0][2] = 2 * (x * z + y * w);
    R[1][0] = 2 * (x * y + z * w);
    R[1][1] = 1 - 2 * (x * x + z * z);
    R[1][2] = 2 * (y * z - x * w);
    R[2][0] = 2 * (x * z - y * w);
    R[2][1] = 2 * (y * z + x * w);
    R[2][2] = 1 - 2 * (x * x + y * y);
    return 1;
}

static void unit(double *q) {
    double n = sqrt(q[0] * q[0] + q[1] * q[1] + q[2] * q[2] + q[3] * q[3]);
    for (int i = 0; i < 4; i++) q[i] /= n;
}

/* state.rows_quat: rotations.matrix_to_quat of a rotation given by its rows (w >= 0) */
static void rows_quat(double R[3][3], double *q) {
    double tr = R[0][0] + R[1][1] + R[2][2], s;
    if (tr > 0) {
        s = 2.0 * sqrt(tr + 1.0);
        q[0] = (R[2][1] - R[1][2]) / s, q[1] = (R[0][2] - R[2][0]) / s;
        q[2] = (R[1][0] - R[0][1]) / s, q[3] = s / 4;
    } else if (R[0][0] > R[1][1] && R[0][0] > R[2][2]) {
        s = 2.0 * sqrt(1.0 + R[0][0] - R[1][1] - R[2][2]);
        q[0] = s / 4, q[1] = (R[0][1] + R[1][0]) / s;
        q[2] = (R[0][2] + R[2][0]) / s, q[3] = (R[2][1] - R[1][2]) / s;
    } else if (R[1][1] > R[2][2]) {
        s = 2.0 * sqrt(1.0 + R[1][1] - R[0][0] - R[2][2]);
        q[0] = (R[0][1] + R[1][0]) / s, q[1] = s / 4;
        q[2] = (R[1][2] + R[2][1]) / s, q[3] = (R[0][2] - R[2][0]) / s;
    } else {
        s = 2.0 * sqrt(1.0 + R[2][2] - R[0][0] - R[1][1]);
        q[0] = (R[0][2] + R[2][0]) / s, q[1] = (R[1][2] + R[2][1]) / s;
        q[2] = s / 4, q[3] = (R[1][0] - R[0][1]) / s;
    }
    unit(q);
    if (q[3] < 0)
        for (int i = 0; i < 4; i++) q[i] = -q[i];
}

/* out[0:25] = [p_base (3), quat_world_base (4, xyzw), R_world_base (9, rows), v_base (3),
 * omega_base (3), 0 (3, padding)] from pos, orn (xyzw), lin, ang of the inertial frame and
 * R_B_inertial (9, rows), p_B_inertial (3). Returns 0 (out unspecified) for a non-finite value or
 * a zero quaternion: the caller then takes the numpy path. */
static int convert_base(const double *pos, const double *orn, const double *lin, const double *ang,
                        const double *RBi, const double *pBi, double *out) {
    int finite = 1;
    for (int i = 0; i < 3; i++) finite &= isfinite(pos[i]) && isfinite(lin[i]) && isfinite(ang[i]);
    for (int i = 0; i < 4; i++) finite &= isfinite(orn[i]);
    double Ri[3][3];
    if (!finite || !quat_rows(orn, Ri)) return 0;
    double R[3][3], r[3]; /* R = R_inertial R_B_inertial^T, r = R p_B_inertial */
    for (int a = 0; a < 3; a++)
        for (int c = 0; c < 3; c++)
            R[a][c] = Ri[a][0] * RBi[c * 3] + Ri[a][1] * RBi[c * 3 + 1] + Ri[a][2] * RBi[c * 3 + 2];
    for (int a = 0; a < 3; a++) r[a] = R[a][0] * pBi[0] + R[a][1] * pBi[1] + R[a][2] * pBi[2];
    double *quat = out + 3, Rq[3][3];
    rows_quat(R, quat);
    unit(quat); /* RobotState.from_rotation normalises once more */
    quat_rows(quat, Rq);
    for (int a = 0; a < 3; a++) {
        out[a] = pos[a] - r[a];
        for (int c = 0; c < 3; c++) out[7 + 3 * a + c] = Rq[a][c];
    }
    const double wx = ang[0], wy = ang[1], wz = ang[2];
    out[16] = lin[0] - (wy * r[2] - wz * r[1]); /* v_B = v_inertial - omega x r */
    out[17] = lin[1] - (wz * r[0] - wx * r[2]);
    out[18] = lin[2] - (wx * r[1] - wy * r[0]);
    out[19] = wx, out[20] = wy, out[21] = wz;
    out[22] = out[23] = out[24] = 0.0; /* padding (keeps q_j at an offset of 25) */
    return 1;
}

#endif
