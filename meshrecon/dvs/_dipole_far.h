/*
 * The far-field loops of the tree code (_dipole_tree.h), written once and compiled once per
 * vector width: included with MR_TATTR (target attribute, or nothing) and MR_TNAME(base) (the
 * function name) defined. Each loop runs over the queries of one group (contiguous after the
 * tree's permutation) against one source node's second-order expansion; "omp simd" makes the
 * compiler vectorise over the queries.
 *
 * Notation (see the derivation in meshrecon/dvs/tree.py): u = c - q (node centre minus query),
 * r = |u|, and per node the moments M0_a = sum m_a, M1_ab = sum m_a d_b, M2_abc = sum m_a d_b d_c
 * with d = x - c; trM1 = M1_aa, v_b = M2_aab, t_a = M2_abb. Without the 1/(4 pi), and with r^2
 * read as |u|^2 + c2 for a regularised kernel (the expansion keeps its form; see _dipole_kernels.c):
 *
 *   T    = A0/r^3 + trM1/r^3 - 3 B/r^5 - 1.5 (2 v.u + t.u)/r^5 + 7.5 C/r^7
 *   A0 = M0.u, B = u.M1.u, P_e = M2_e(u, u), C = u.P, Q_e = sum_ac u_a M2_aec u_c
 *   dT/du_e = -[3 A0 u_e/r^5 - M0_e/r^3
 *               - 15 B u_e/r^7 + 3 (trM1 u_e + (M1 u)_e + (M1^T u)_e)/r^5
 *               + 52.5 C u_e/r^9 - 7.5 ((2 v.u + t.u) u_e + P_e + 2 Q_e)/r^7 + 1.5 (2 v_e + t_e)/r^5]
 */

/* out[k] += T for the queries k < n of a group. */
MR_TATTR static void MR_TNAME(far_forward)(const mr_node_moments *restrict K, const double *restrict qx,
                                           const double *restrict qy, const double *restrict qz, ptrdiff_t n,
                                           double *restrict out, double c2) {
    const double cx = K->c[0], cy = K->c[1], cz = K->c[2];
    const double *M0 = K->M0, *M1 = K->M1, *M2 = K->M2;
    const double trM1 = K->trM1, v0 = K->v[0], v1 = K->v[1], v2 = K->v[2], t0 = K->t[0], t1 = K->t[1], t2 = K->t[2];
    _Pragma("omp simd") for (ptrdiff_t k = 0; k < n; ++k) {
        double u0 = cx - qx[k], u1 = cy - qy[k], u2 = cz - qz[k];
        double ir2 = 1.0 / (c2 + u0 * u0 + u1 * u1 + u2 * u2), ir = sqrt(ir2);
        double ir3 = ir * ir2, ir5 = ir3 * ir2, ir7 = ir5 * ir2;
        double A0 = M0[0] * u0 + M0[1] * u1 + M0[2] * u2;
        double m1u0 = M1[0] * u0 + M1[1] * u1 + M1[2] * u2;
        double m1u1 = M1[3] * u0 + M1[4] * u1 + M1[5] * u2;
        double m1u2 = M1[6] * u0 + M1[7] * u1 + M1[8] * u2;
        double B = u0 * m1u0 + u1 * m1u1 + u2 * m1u2;
        double uu00 = u0 * u0, uu01 = 2.0 * u0 * u1, uu02 = 2.0 * u0 * u2, uu11 = u1 * u1, uu12 = 2.0 * u1 * u2,
               uu22 = u2 * u2;
        double P0 = M2[0] * uu00 + M2[1] * uu01 + M2[2] * uu02 + M2[3] * uu11 + M2[4] * uu12 + M2[5] * uu22;
        double P1 = M2[6] * uu00 + M2[7] * uu01 + M2[8] * uu02 + M2[9] * uu11 + M2[10] * uu12 + M2[11] * uu22;
        double P2 = M2[12] * uu00 + M2[13] * uu01 + M2[14] * uu02 + M2[15] * uu11 + M2[16] * uu12 + M2[17] * uu22;
        double C = u0 * P0 + u1 * P1 + u2 * P2;
        double vt = 2.0 * (v0 * u0 + v1 * u1 + v2 * u2) + (t0 * u0 + t1 * u1 + t2 * u2);
        out[k] += (A0 + trM1) * ir3 - (3.0 * B + 1.5 * vt) * ir5 + 7.5 * C * ir7;
    }
}

/* The gradient dT/du of one query (see the notes above); used by the two loops below. */
#define MR_FAR_GRADIENT                                                                                          \
    double m1u0 = M1[0] * u0 + M1[1] * u1 + M1[2] * u2;                                                          \
    double m1u1 = M1[3] * u0 + M1[4] * u1 + M1[5] * u2;                                                          \
    double m1u2 = M1[6] * u0 + M1[7] * u1 + M1[8] * u2;                                                          \
    double m1tu0 = M1[0] * u0 + M1[3] * u1 + M1[6] * u2;                                                         \
    double m1tu1 = M1[1] * u0 + M1[4] * u1 + M1[7] * u2;                                                         \
    double m1tu2 = M1[2] * u0 + M1[5] * u1 + M1[8] * u2;                                                         \
    double A0 = M0[0] * u0 + M0[1] * u1 + M0[2] * u2;                                                            \
    double B = u0 * m1u0 + u1 * m1u1 + u2 * m1u2;                                                                \
    double uu00 = u0 * u0, uu01 = 2.0 * u0 * u1, uu02 = 2.0 * u0 * u2, uu11 = u1 * u1, uu12 = 2.0 * u1 * u2,     \
           uu22 = u2 * u2;                                                                                       \
    double P0 = M2[0] * uu00 + M2[1] * uu01 + M2[2] * uu02 + M2[3] * uu11 + M2[4] * uu12 + M2[5] * uu22;         \
    double P1 = M2[6] * uu00 + M2[7] * uu01 + M2[8] * uu02 + M2[9] * uu11 + M2[10] * uu12 + M2[11] * uu22;       \
    double P2 = M2[12] * uu00 + M2[13] * uu01 + M2[14] * uu02 + M2[15] * uu11 + M2[16] * uu12 + M2[17] * uu22;   \
    double C = u0 * P0 + u1 * P1 + u2 * P2;                                                                      \
    /* (M2_a u)_e = sum_c M2_aec u_c for a = 0, 1, 2; Q_e = sum_a u_a (M2_a u)_e */                              \
    double Q0 = u0 * (M2[0] * u0 + M2[1] * u1 + M2[2] * u2) + u1 * (M2[6] * u0 + M2[7] * u1 + M2[8] * u2) +      \
                u2 * (M2[12] * u0 + M2[13] * u1 + M2[14] * u2);                                                  \
    double Q1 = u0 * (M2[1] * u0 + M2[3] * u1 + M2[4] * u2) + u1 * (M2[7] * u0 + M2[9] * u1 + M2[10] * u2) +     \
                u2 * (M2[13] * u0 + M2[15] * u1 + M2[16] * u2);                                                  \
    double Q2 = u0 * (M2[2] * u0 + M2[4] * u1 + M2[5] * u2) + u1 * (M2[8] * u0 + M2[10] * u1 + M2[11] * u2) +    \
                u2 * (M2[14] * u0 + M2[16] * u1 + M2[17] * u2);                                                  \
    double vt = 2.0 * (v0 * u0 + v1 * u1 + v2 * u2) + (t0 * u0 + t1 * u1 + t2 * u2);                             \
    double su = 3.0 * A0 * ir5 - 15.0 * B * ir7 + 3.0 * trM1 * ir5 + 52.5 * C * ir9 - 7.5 * vt * ir7;            \
    double s3 = 3.0 * ir5, s7 = 7.5 * ir7;                                                                       \
    double g0 = -(su * u0 - M0[0] * ir3 + s3 * (m1u0 + m1tu0) - s7 * (P0 + 2.0 * Q0) + 1.5 * (2.0 * v0 + t0) * ir5); \
    double g1 = -(su * u1 - M0[1] * ir3 + s3 * (m1u1 + m1tu1) - s7 * (P1 + 2.0 * Q1) + 1.5 * (2.0 * v1 + t1) * ir5); \
    double g2 = -(su * u2 - M0[2] * ir3 + s3 * (m1u2 + m1tu2) - s7 * (P2 + 2.0 * Q2) + 1.5 * (2.0 * v2 + t2) * ir5);

#define MR_FAR_SETUP                                                                                              \
    const double cx = K->c[0], cy = K->c[1], cz = K->c[2];                                                        \
    const double *M0 = K->M0, *M1 = K->M1, *M2 = K->M2;                                                           \
    const double trM1 = K->trM1, v0 = K->v[0], v1 = K->v[1], v2 = K->v[2], t0 = K->t[0], t1 = K->t[1],           \
                 t2 = K->t[2];

/* gq[k] -= w_k dT/du (= w_k dT/dq) for the queries k < n of a group; gq is 3 x stride. */
MR_TATTR static void MR_TNAME(far_field)(const mr_node_moments *restrict K, const double *restrict qx,
                                         const double *restrict qy, const double *restrict qz,
                                         const double *restrict w, ptrdiff_t n, double *restrict gx,
                                         double *restrict gy, double *restrict gz, double c2) {
    MR_FAR_SETUP
    _Pragma("omp simd") for (ptrdiff_t k = 0; k < n; ++k) {
        double u0 = cx - qx[k], u1 = cy - qy[k], u2 = cz - qz[k];
        double ir2 = 1.0 / (c2 + u0 * u0 + u1 * u1 + u2 * u2), ir = sqrt(ir2);
        double ir3 = ir * ir2, ir5 = ir3 * ir2, ir7 = ir5 * ir2, ir9 = ir7 * ir2;
        MR_FAR_GRADIENT
        gx[k] -= w[k] * g0;
        gy[k] -= w[k] * g1;
        gz[k] -= w[k] * g2;
    }
}

/* acc[0..23) += the weighted kernel sums of one node over a group's queries:
 * [W3, U3 (3), U5 (3), UU5 (6: 00 01 02 11 12 22), UUU7 (10: 000 001 002 011 012 022 111 112 122 222)]. */
MR_TATTR static void MR_TNAME(far_adjoint)(const mr_node_moments *restrict K, const double *restrict qx,
                                           const double *restrict qy, const double *restrict qz,
                                           const double *restrict w, ptrdiff_t n, double *restrict acc,
                                           double c2) {
    const double cx = K->c[0], cy = K->c[1], cz = K->c[2];
    double W3 = 0, U30 = 0, U31 = 0, U32 = 0, U50 = 0, U51 = 0, U52 = 0;
    double X00 = 0, X01 = 0, X02 = 0, X11 = 0, X12 = 0, X22 = 0;
    double Y000 = 0, Y001 = 0, Y002 = 0, Y011 = 0, Y012 = 0, Y022 = 0, Y111 = 0, Y112 = 0, Y122 = 0, Y222 = 0;
    _Pragma("omp simd reduction(+ : W3, U30, U31, U32, U50, U51, U52, X00, X01, X02, X11, X12, X22, Y000, Y001, \
                                    Y002, Y011, Y012, Y022, Y111, Y112, Y122, Y222)") for (ptrdiff_t k = 0; k < n;
                                                                                            ++k) {
        double u0 = cx - qx[k], u1 = cy - qy[k], u2 = cz - qz[k];
        double ir2 = 1.0 / (c2 + u0 * u0 + u1 * u1 + u2 * u2), ir = sqrt(ir2);
        double w3 = w[k] * ir * ir2, w5 = w3 * ir2, w7 = w5 * ir2;
        W3 += w3;
        U30 += w3 * u0;
        U31 += w3 * u1;
        U32 += w3 * u2;
        double a0 = w5 * u0, a1 = w5 * u1, a2 = w5 * u2;
        U50 += a0;
        U51 += a1;
        U52 += a2;
        X00 += a0 * u0;
        X01 += a0 * u1;
        X02 += a0 * u2;
        X11 += a1 * u1;
        X12 += a1 * u2;
        X22 += a2 * u2;
        double b00 = w7 * u0 * u0, b01 = w7 * u0 * u1, b02 = w7 * u0 * u2, b11 = w7 * u1 * u1, b12 = w7 * u1 * u2,
               b22 = w7 * u2 * u2;
        Y000 += b00 * u0;
        Y001 += b00 * u1;
        Y002 += b00 * u2;
        Y011 += b01 * u1;
        Y012 += b01 * u2;
        Y022 += b02 * u2;
        Y111 += b11 * u1;
        Y112 += b11 * u2;
        Y122 += b12 * u2;
        Y222 += b22 * u2;
    }
    double s[23] = {W3,   U30,  U31,  U32,  U50,  U51,  U52,  X00,  X01,  X02,  X11,  X12,
                    X22,  Y000, Y001, Y002, Y011, Y012, Y022, Y111, Y112, Y122, Y222};
    for (int i = 0; i < 23; ++i) acc[i] += s[i];
}

/* Near field, vectorised over the queries of a group: out[k] += sum_s <m_s, r> / r^3 (no 1/(4 pi)),
 * r = x_s - q_k, for the ns sources of a leaf; coincident pairs (r = 0) are skipped. */
MR_TATTR static void MR_TNAME(near_forward)(const double *restrict xs, const double *restrict ys,
                                            const double *restrict zs, const double *restrict mx,
                                            const double *restrict my, const double *restrict mz, ptrdiff_t ns,
                                            const double *restrict qx, const double *restrict qy,
                                            const double *restrict qz, ptrdiff_t n, double *restrict out,
                                            double c2) {
    for (ptrdiff_t s = 0; s < ns; ++s) {
        const double x = xs[s], y = ys[s], z = zs[s], a = mx[s], b = my[s], c = mz[s];
        _Pragma("omp simd") for (ptrdiff_t k = 0; k < n; ++k) {
            double rx = x - qx[k], ry = y - qy[k], rz = z - qz[k];
            double r2 = c2 + rx * rx + ry * ry + rz * rz;
            double inv2 = r2 > 0.0 ? 1.0 / r2 : 0.0;
            out[k] += (a * rx + b * ry + c * rz) * inv2 * sqrt(inv2);
        }
    }
}

/* Near field of the query pull-back: g[k] -= w_k sum_s J(r) m_s, i.e. += w_k dT/dq (no 1/(4 pi); see MR_FIELD_ONE). */
MR_TATTR static void MR_TNAME(near_field)(const double *restrict xs, const double *restrict ys,
                                          const double *restrict zs, const double *restrict mx,
                                          const double *restrict my, const double *restrict mz, ptrdiff_t ns,
                                          const double *restrict qx, const double *restrict qy,
                                          const double *restrict qz, const double *restrict w, ptrdiff_t n,
                                          double *restrict gx, double *restrict gy, double *restrict gz,
                                          double c2) {
    for (ptrdiff_t s = 0; s < ns; ++s) {
        const double x = xs[s], y = ys[s], z = zs[s], a = mx[s], b = my[s], c = mz[s];
        _Pragma("omp simd") for (ptrdiff_t k = 0; k < n; ++k) {
            double rx = x - qx[k], ry = y - qy[k], rz = z - qz[k];
            double r2 = c2 + rx * rx + ry * ry + rz * rz;
            double inv2 = r2 > 0.0 ? 1.0 / r2 : 0.0;
            double i3 = inv2 * sqrt(inv2), wk = w[k];
            double t = 3.0 * (a * rx + b * ry + c * rz) * inv2 * i3;
            gx[k] -= wk * (a * i3 - t * rx);
            gy[k] -= wk * (b * i3 - t * ry);
            gz[k] -= wk * (c * i3 - t * rz);
        }
    }
}
