/*
 * The vector loops of _dipole_kernels.c, written once for any vector width. Included once per
 * width with these macros defined: MR_V (vector type), MR_W (doubles a vector), MR_VATTR
 * (target attribute), MR_NAME(base) (the function name), MR_SET1, MR_ZERO, MR_LOAD, MR_ADD,
 * MR_SUB, MR_MUL, MR_FMADD (intrinsics), MR_RSQRT (1/sqrt to full precision, 0 outside its
 * range) and MR_HSUM (sum of the lanes). Tails shorter than a vector go to the portable loops.
 * c2 is the squared core radius (0: the Gauss kernel; see _dipole_kernels.c).
 */

/* o(q) = 1/(4 pi) sum_s <m_s, x_s - q> / |x_s - q|^3 */
MR_VATTR static double MR_NAME(forward)(double qx, double qy, double qz, const double *restrict xs,
                                       const double *restrict ys, const double *restrict zs,
                                       const double *restrict mx, const double *restrict my,
                                       const double *restrict mz, ptrdiff_t ns, double c2) {
    const MR_V px = MR_SET1(qx), py = MR_SET1(qy), pz = MR_SET1(qz), core = MR_SET1(c2);
    MR_V acc = MR_ZERO();
    ptrdiff_t s = 0;
    for (; s + MR_W <= ns; s += MR_W) {
        MR_V rx = MR_SUB(MR_LOAD(xs + s), px);
        MR_V ry = MR_SUB(MR_LOAD(ys + s), py);
        MR_V rz = MR_SUB(MR_LOAD(zs + s), pz);
        MR_V r2 = MR_FMADD(rz, rz, MR_FMADD(ry, ry, MR_FMADD(rx, rx, core)));
        MR_V y = MR_RSQRT(r2);
        MR_V u = MR_FMADD(MR_LOAD(mz + s), rz, MR_FMADD(MR_LOAD(my + s), ry, MR_MUL(MR_LOAD(mx + s), rx)));
        acc = MR_FMADD(u, MR_MUL(y, MR_MUL(y, y)), acc);
    }
    double tail = s < ns ? forward_base(qx, qy, qz, xs + s, ys + s, zs + s, mx + s, my + s, mz + s, ns - s, c2) : 0.0;
    return MR_HSUM(acc) * MR_INV_4PI + tail;
}

/* acc += sum_q [w r/r^3 (3), w/r^3, 3 w <r, m> r / r^5 (3)] for one source, r = x - q */
MR_VATTR static void MR_NAME(adjoint)(double x, double y0, double z, double mx, double my, double mz,
                                     const double *restrict qx, const double *restrict qy,
                                     const double *restrict qz, const double *restrict w, ptrdiff_t nq,
                                     double *acc, double c2) {
    const MR_V sx = MR_SET1(x), sy = MR_SET1(y0), sz = MR_SET1(z);
    const MR_V vx = MR_SET1(mx), vy = MR_SET1(my), vz = MR_SET1(mz), three = MR_SET1(3.0), core = MR_SET1(c2);
    MR_V gmx = MR_ZERO(), gmy = gmx, gmz = gmx, sw3 = gmx, cx = gmx, cy = gmx, cz = gmx;
    ptrdiff_t q = 0;
    for (; q + MR_W <= nq; q += MR_W) {
        MR_V rx = MR_SUB(sx, MR_LOAD(qx + q));
        MR_V ry = MR_SUB(sy, MR_LOAD(qy + q));
        MR_V rz = MR_SUB(sz, MR_LOAD(qz + q));
        MR_V r2 = MR_FMADD(rz, rz, MR_FMADD(ry, ry, MR_FMADD(rx, rx, core)));
        MR_V y = MR_RSQRT(r2), y2 = MR_MUL(y, y);
        MR_V w3 = MR_MUL(MR_LOAD(w + q), MR_MUL(y2, y));
        MR_V u = MR_FMADD(vz, rz, MR_FMADD(vy, ry, MR_MUL(vx, rx)));
        MR_V w5 = MR_MUL(MR_MUL(three, w3), MR_MUL(u, y2));
        gmx = MR_FMADD(w3, rx, gmx);
        gmy = MR_FMADD(w3, ry, gmy);
        gmz = MR_FMADD(w3, rz, gmz);
        sw3 = MR_ADD(sw3, w3);
        cx = MR_FMADD(w5, rx, cx);
        cy = MR_FMADD(w5, ry, cy);
        cz = MR_FMADD(w5, rz, cz);
    }
    acc[0] += MR_HSUM(gmx);
    acc[1] += MR_HSUM(gmy);
    acc[2] += MR_HSUM(gmz);
    acc[3] += MR_HSUM(sw3);
    acc[4] += MR_HSUM(cx);
    acc[5] += MR_HSUM(cy);
    acc[6] += MR_HSUM(cz);
    if (q < nq) adjoint_base(x, y0, z, mx, my, mz, qx + q, qy + q, qz + q, w + q, nq - q, acc, c2);
}

/* acc += sum_s J(x_s - q) m_s for one query (see MR_FIELD_ONE) */
MR_VATTR static void MR_NAME(field)(double qx, double qy, double qz, const double *restrict xs,
                                   const double *restrict ys, const double *restrict zs,
                                   const double *restrict mx, const double *restrict my,
                                   const double *restrict mz, ptrdiff_t ns, double *acc, double c2) {
    const MR_V px = MR_SET1(qx), py = MR_SET1(qy), pz = MR_SET1(qz), three = MR_SET1(3.0), core = MR_SET1(c2);
    MR_V fx = MR_ZERO(), fy = fx, fz = fx;
    ptrdiff_t s = 0;
    for (; s + MR_W <= ns; s += MR_W) {
        MR_V rx = MR_SUB(MR_LOAD(xs + s), px);
        MR_V ry = MR_SUB(MR_LOAD(ys + s), py);
        MR_V rz = MR_SUB(MR_LOAD(zs + s), pz);
        MR_V r2 = MR_FMADD(rz, rz, MR_FMADD(ry, ry, MR_FMADD(rx, rx, core)));
        MR_V y = MR_RSQRT(r2), y2 = MR_MUL(y, y), i3 = MR_MUL(y2, y);
        MR_V vx = MR_LOAD(mx + s), vy = MR_LOAD(my + s), vz = MR_LOAD(mz + s);
        MR_V u = MR_FMADD(vz, rz, MR_FMADD(vy, ry, MR_MUL(vx, rx)));
        MR_V t = MR_MUL(MR_MUL(three, u), MR_MUL(y2, i3));
        fx = MR_ADD(fx, MR_SUB(MR_MUL(vx, i3), MR_MUL(t, rx)));
        fy = MR_ADD(fy, MR_SUB(MR_MUL(vy, i3), MR_MUL(t, ry)));
        fz = MR_ADD(fz, MR_SUB(MR_MUL(vz, i3), MR_MUL(t, rz)));
    }
    acc[0] += MR_HSUM(fx);
    acc[1] += MR_HSUM(fy);
    acc[2] += MR_HSUM(fz);
    if (s < ns) field_base(qx, qy, qz, xs + s, ys + s, zs + s, mx + s, my + s, mz + s, ns - s, acc, c2);
}
