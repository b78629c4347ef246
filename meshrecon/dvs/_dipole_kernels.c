/*
 * Direct summation of point dipoles and its exact adjoint, compiled (see meshrecon/dipoles.py).
 *
 *   forward:  o_q  = 1/(4 pi) sum_s <m_s, r> / s^3,                      r = x_s - q
 *   adjoint:  gM_s = 1/(4 pi) sum_q w_q r / s^3
 *             gX_s = 1/(4 pi) sum_q w_q (m_s / s^3 - 3 <r, m_s> r / s^5)
 *
 * with s^2 = |r|^2 + c2: c2 = 0 is the Gauss kernel, c2 > 0 its regularisation with core
 * radius sqrt(c2) (every formula keeps its form with |r|^2 replaced by s^2, so each loop
 * only starts its sum of squares at c2).
 *
 * The same numbers as the dense NumPy reference up to the order of summation. Pairs with
 * r = 0 are skipped (the kernel is singular there). Arrays are structure-of-arrays
 * (x, y, z separately) so the inner loops vectorise; the outer loops are split over
 * POSIX threads (see "threads" below). Called from Python through ctypes; the
 * module init below only makes the shared object a valid (empty) extension module.
 */
#include <Python.h>
#include <math.h>
#include <stddef.h>
#include <stdlib.h>
#include <string.h>
#if defined(__unix__) || defined(__APPLE__)
/* (Python.h defines _GNU_SOURCE on Linux, which sched_getaffinity needs.) */
#include <pthread.h>
#include <unistd.h>
#ifdef __linux__
#include <sched.h>
#endif
#define MR_THREADS 1
#else
#define MR_THREADS 0
#endif
#define MR_MAX_THREADS 64
#define MR_ABI_VERSION 4
#if defined(_MSC_VER) && !defined(restrict)
#define restrict __restrict
#endif

/* On x86-64 with GCC or Clang each inner loop exists three times: AVX-512 (8 doubles a
 * vector), AVX2 + FMA (4) and the portable baseline; each call picks the best the CPU has.
 * (GCC 12's target_clones left the forward loop scalar, hence explicit versions.) */
#if (defined(__GNUC__) || defined(__clang__)) && defined(__x86_64__)
#define MR_DISPATCH 1
#define MR_AVX2 __attribute__((target("avx2,fma")))
#define MR_AVX512 __attribute__((target("avx512f")))
#include <immintrin.h>
#else
#define MR_DISPATCH 0
#endif

#define MR_INV_4PI 0.07957747154594767

/* Queries are processed in blocks of this many, so a block of the adjoint's query arrays
 * (4 doubles each) stays in the L2 cache while every source of a thread runs over it. */
#define MR_BLOCK 2048

#define MR_FORWARD_ONE(NAME, ATTR)                                                                                  \
    ATTR static double NAME(double qx, double qy, double qz, const double *restrict xs, const double *restrict ys, \
                            const double *restrict zs, const double *restrict mx, const double *restrict my,       \
                            const double *restrict mz, ptrdiff_t ns, double c2) {                                  \
        double acc = 0.0;                                                                                           \
        _Pragma("omp simd reduction(+ : acc)") for (ptrdiff_t s = 0; s < ns; ++s) {                                 \
            double rx = xs[s] - qx, ry = ys[s] - qy, rz = zs[s] - qz;                                               \
            double r2 = c2 + rx * rx + ry * ry + rz * rz;                                                                \
            double inv2 = r2 > 0.0 ? 1.0 / r2 : 0.0; /* this form if-converts and vectorises */                     \
            double t = (mx[s] * rx + my[s] * ry + mz[s] * rz) * inv2;                                               \
            acc += t * sqrt(inv2);                                                                                  \
        }                                                                                                           \
        return acc * MR_INV_4PI;                                                                                    \
    }

#define MR_ADJOINT_ONE(NAME, ATTR)                                                                                   \
    ATTR static void NAME(double x, double y, double z, double mx, double my, double mz, const double *restrict qx, \
                          const double *restrict qy, const double *restrict qz, const double *restrict w,           \
                          ptrdiff_t nq, double *acc, double c2) {                                                   \
        double gmx = 0.0, gmy = 0.0, gmz = 0.0, sw3 = 0.0, cx = 0.0, cy = 0.0, cz = 0.0;                            \
        _Pragma("omp simd reduction(+ : gmx, gmy, gmz, sw3, cx, cy, cz)") for (ptrdiff_t q = 0; q < nq; ++q) {     \
            double rx = x - qx[q], ry = y - qy[q], rz = z - qz[q];                                                  \
            double r2 = c2 + rx * rx + ry * ry + rz * rz;                                                                \
            double inv2 = r2 > 0.0 ? 1.0 / r2 : 0.0;                                                                \
            double w3 = w[q] * inv2 * sqrt(inv2); /* w / r^3 */                                                     \
            double w5 = 3.0 * w3 * (mx * rx + my * ry + mz * rz) * inv2;                                            \
            gmx += w3 * rx;                                                                                         \
            gmy += w3 * ry;                                                                                         \
            gmz += w3 * rz;                                                                                         \
            sw3 += w3;                                                                                              \
            cx += w5 * rx;                                                                                          \
            cy += w5 * ry;                                                                                          \
            cz += w5 * rz;                                                                                          \
        }                                                                                                           \
        acc[0] += gmx;                                                                                              \
        acc[1] += gmy;                                                                                              \
        acc[2] += gmz;                                                                                              \
        acc[3] += sw3;                                                                                              \
        acc[4] += cx;                                                                                               \
        acc[5] += cy;                                                                                               \
        acc[6] += cz;                                                                                               \
    }

/* The gradient of o at one query, without the 1/(4 pi): sum_s J(r) m_s with r = x_s - q,
 * J(r) m = m / r^3 - 3 <m, r> r / r^5; d o / d q = -(that) / (4 pi). */
#define MR_FIELD_ONE(NAME, ATTR)                                                                                    \
    ATTR static void NAME(double qx, double qy, double qz, const double *restrict xs, const double *restrict ys,   \
                          const double *restrict zs, const double *restrict mx, const double *restrict my,         \
                          const double *restrict mz, ptrdiff_t ns, double *acc, double c2) {                       \
        double fx = 0.0, fy = 0.0, fz = 0.0;                                                                        \
        _Pragma("omp simd reduction(+ : fx, fy, fz)") for (ptrdiff_t s = 0; s < ns; ++s) {                          \
            double rx = xs[s] - qx, ry = ys[s] - qy, rz = zs[s] - qz;                                               \
            double r2 = c2 + rx * rx + ry * ry + rz * rz;                                                                \
            double inv2 = r2 > 0.0 ? 1.0 / r2 : 0.0;                                                                \
            double i3 = inv2 * sqrt(inv2);                                                                          \
            double t = 3.0 * (mx[s] * rx + my[s] * ry + mz[s] * rz) * inv2 * i3;                                    \
            fx += mx[s] * i3 - t * rx;                                                                              \
            fy += my[s] * i3 - t * ry;                                                                              \
            fz += mz[s] * i3 - t * rz;                                                                              \
        }                                                                                                           \
        acc[0] += fx;                                                                                               \
        acc[1] += fy;                                                                                               \
        acc[2] += fz;                                                                                               \
    }

typedef double (*mr_forward_fn)(double, double, double, const double *, const double *, const double *,
                                const double *, const double *, const double *, ptrdiff_t, double);
typedef void (*mr_adjoint_fn)(double, double, double, double, double, double, const double *, const double *,
                              const double *, const double *, ptrdiff_t, double *, double);
typedef void (*mr_field_fn)(double, double, double, const double *, const double *, const double *, const double *,
                            const double *, const double *, ptrdiff_t, double *, double);

MR_FORWARD_ONE(forward_base, )
MR_ADJOINT_ONE(adjoint_base, )
MR_FIELD_ONE(field_base, )
#if MR_DISPATCH
/* AVX2: 1/sqrt(r^2) from the single-precision estimate (12 bits) refined by three Newton
 * steps in double (error 1e-4 -> 1e-8 -> 1e-16, i.e. to rounding), which costs less than
 * the division and square root of the portable loops. r^2 outside [1e-30, 1e30] mm^2 gives
 * 0 (a pair closer than 1e-15 mm counts as coincident and is skipped, like r = 0). */
MR_AVX2 static inline __m256d rsqrt_pd(__m256d r2) {
    const __m256d half = _mm256_set1_pd(0.5), three_halves = _mm256_set1_pd(1.5);
    __m256d y = _mm256_cvtps_pd(_mm_rsqrt_ps(_mm256_cvtpd_ps(r2)));
    __m256d h = _mm256_mul_pd(half, r2);
    y = _mm256_mul_pd(y, _mm256_fnmadd_pd(h, _mm256_mul_pd(y, y), three_halves));
    y = _mm256_mul_pd(y, _mm256_fnmadd_pd(h, _mm256_mul_pd(y, y), three_halves));
    y = _mm256_mul_pd(y, _mm256_fnmadd_pd(h, _mm256_mul_pd(y, y), three_halves));
    __m256d ok = _mm256_and_pd(_mm256_cmp_pd(r2, _mm256_set1_pd(1e-30), _CMP_GT_OQ),
                               _mm256_cmp_pd(r2, _mm256_set1_pd(1e30), _CMP_LT_OQ));
    return _mm256_and_pd(y, ok);
}

MR_AVX2 static inline double hsum_pd(__m256d v) {
    __m128d lo = _mm256_castpd256_pd128(v), hi = _mm256_extractf128_pd(v, 1);
    lo = _mm_add_pd(lo, hi);
    return _mm_cvtsd_f64(_mm_add_sd(lo, _mm_unpackhi_pd(lo, lo)));
}

/* AVX-512: the 14-bit estimate of 1/sqrt and two Newton steps (1e-4 -> 1e-9 -> 1e-16). */
MR_AVX512 static inline __m512d rsqrt_pd8(__m512d r2) {
    const __m512d half = _mm512_set1_pd(0.5), three_halves = _mm512_set1_pd(1.5);
    __m512d y = _mm512_rsqrt14_pd(r2);
    __m512d h = _mm512_mul_pd(half, r2);
    y = _mm512_mul_pd(y, _mm512_fnmadd_pd(h, _mm512_mul_pd(y, y), three_halves));
    y = _mm512_mul_pd(y, _mm512_fnmadd_pd(h, _mm512_mul_pd(y, y), three_halves));
    __mmask8 ok = _mm512_cmp_pd_mask(r2, _mm512_set1_pd(1e-30), _CMP_GT_OQ) &
                  _mm512_cmp_pd_mask(r2, _mm512_set1_pd(1e30), _CMP_LT_OQ);
    return _mm512_maskz_mov_pd(ok, y);
}

/* The vector loops, written once in _dipole_simd.h against a few macros and instantiated
 * for each width. */
#define MR_V __m256d
#define MR_W 4
#define MR_VATTR MR_AVX2
#define MR_NAME(base) base##_avx2
#define MR_SET1 _mm256_set1_pd
#define MR_ZERO _mm256_setzero_pd
#define MR_LOAD _mm256_loadu_pd
#define MR_ADD _mm256_add_pd
#define MR_SUB _mm256_sub_pd
#define MR_MUL _mm256_mul_pd
#define MR_FMADD _mm256_fmadd_pd
#define MR_RSQRT rsqrt_pd
#define MR_HSUM hsum_pd
#include "_dipole_simd.h"
#undef MR_V
#undef MR_W
#undef MR_VATTR
#undef MR_NAME
#undef MR_SET1
#undef MR_ZERO
#undef MR_LOAD
#undef MR_ADD
#undef MR_SUB
#undef MR_MUL
#undef MR_FMADD
#undef MR_RSQRT
#undef MR_HSUM

#define MR_V __m512d
#define MR_W 8
#define MR_VATTR MR_AVX512
#define MR_NAME(base) base##_avx512
#define MR_SET1 _mm512_set1_pd
#define MR_ZERO _mm512_setzero_pd
#define MR_LOAD _mm512_loadu_pd
#define MR_ADD _mm512_add_pd
#define MR_SUB _mm512_sub_pd
#define MR_MUL _mm512_mul_pd
#define MR_FMADD _mm512_fmadd_pd
#define MR_RSQRT rsqrt_pd8
#define MR_HSUM _mm512_reduce_add_pd
#include "_dipole_simd.h"
#endif

/* Vector width the CPU offers: 8 (AVX-512), 4 (AVX2 + FMA) or 1 (portable loops);
 * MESHRECON_SIMD=1|4|8 caps it (for tests and comparisons). */
int mr_simd_width(void) {
    int width = 1;
#if MR_DISPATCH
    __builtin_cpu_init();
    if (__builtin_cpu_supports("avx2") && __builtin_cpu_supports("fma")) width = 4;
    if (__builtin_cpu_supports("avx512f")) width = 8;
#endif
    const char *cap = getenv("MESHRECON_SIMD");
    if (cap != NULL) {
        int c = atoi(cap);
        if (c >= 1 && c < width) width = c >= 8 ? 8 : (c >= 4 ? 4 : 1);
    }
    return width;
}

static mr_forward_fn pick_forward(void) {
#if MR_DISPATCH
    int width = mr_simd_width();
    if (width == 8) return forward_avx512;
    if (width == 4) return forward_avx2;
#endif
    return forward_base;
}

static mr_field_fn pick_field(void) {
#if MR_DISPATCH
    int width = mr_simd_width();
    if (width == 8) return field_avx512;
    if (width == 4) return field_avx2;
#endif
    return field_base;
}

static mr_adjoint_fn pick_adjoint(void) {
#if MR_DISPATCH
    int width = mr_simd_width();
    if (width == 8) return adjoint_avx512;
    if (width == 4) return adjoint_avx2;
#endif
    return adjoint_base;
}

/* ---- threads ------------------------------------------------------------------------
 * Plain POSIX threads, started and joined inside each call: no pool survives a call, so a
 * process may fork (multiprocessing) after using the sums and the child can use them too.
 * (With OpenMP's GNU runtime a forked child hangs at its first parallel region.) */

/* Threads a call uses: MESHRECON_THREADS, else OMP_NUM_THREADS, else the CPUs this process
 * may run on; 1 where POSIX threads are unavailable. */
int mr_num_threads(void) {
#if MR_THREADS
    const char *names[2] = {"MESHRECON_THREADS", "OMP_NUM_THREADS"};
    for (int i = 0; i < 2; ++i) {
        const char *v = getenv(names[i]);
        if (v != NULL && atoi(v) >= 1) return atoi(v) > MR_MAX_THREADS ? MR_MAX_THREADS : atoi(v);
    }
#ifdef __linux__
    cpu_set_t set;
    if (sched_getaffinity(0, sizeof(set), &set) == 0) {
        int n = CPU_COUNT(&set);
        if (n >= 1) return n > MR_MAX_THREADS ? MR_MAX_THREADS : n;
    }
#endif
    long n = sysconf(_SC_NPROCESSORS_ONLN);
    return n < 1 ? 1 : (n > MR_MAX_THREADS ? MR_MAX_THREADS : (int)n);
#else
    return 1;
#endif
}

typedef struct {
    const double *xs, *ys, *zs, *mx, *my, *mz, *qx, *qy, *qz, *w;
    ptrdiff_t ns, nq, lo, hi; /* this thread's queries (forward) or sources (adjoint) */
    double *out, *acc;
    mr_forward_fn forward;
    mr_adjoint_fn adjoint;
    mr_field_fn field;
    double c2; /* squared core radius (0: the Gauss kernel) */
} mr_job;

static void *forward_range(void *arg) {
    const mr_job *j = (const mr_job *)arg;
    for (ptrdiff_t q = j->lo; q < j->hi; ++q)
        j->out[q] = j->forward(j->qx[q], j->qy[q], j->qz[q], j->xs, j->ys, j->zs, j->mx, j->my, j->mz, j->ns, j->c2);
    return NULL;
}

static void *field_range(void *arg) {
    const mr_job *j = (const mr_job *)arg;
    for (ptrdiff_t q = j->lo; q < j->hi; ++q) {
        double acc[3] = {0.0, 0.0, 0.0};
        if (j->w[q] != 0.0)
            j->field(j->qx[q], j->qy[q], j->qz[q], j->xs, j->ys, j->zs, j->mx, j->my, j->mz, j->ns, acc, j->c2);
        double c = -j->w[q] * MR_INV_4PI;
        j->out[q] = c * acc[0];
        j->out[j->nq + q] = c * acc[1];
        j->out[2 * j->nq + q] = c * acc[2];
    }
    return NULL;
}

/* Query blocks are the outer loop: the thread runs all its sources over one cached block
 * before the next. */
static void *adjoint_range(void *arg) {
    const mr_job *j = (const mr_job *)arg;
    for (ptrdiff_t b = 0; b < j->nq; b += MR_BLOCK) {
        ptrdiff_t n = j->nq - b < MR_BLOCK ? j->nq - b : MR_BLOCK;
        for (ptrdiff_t s = j->lo; s < j->hi; ++s)
            j->adjoint(j->xs[s], j->ys[s], j->zs[s], j->mx[s], j->my[s], j->mz[s], j->qx + b, j->qy + b, j->qz + b,
                       j->w + b, n, j->acc + 7 * s, j->c2);
    }
    return NULL;
}

/* Run fn on each of the nt jobs (an array of records of `size` bytes): jobs 1.. on new threads,
 * job 0 on this one; a job whose thread could not start runs here too. */
static void run_jobs(void *jobs, size_t size, int nt, void *(*fn)(void *)) {
    char *base = (char *)jobs;
#if MR_THREADS
    pthread_t tid[MR_MAX_THREADS];
    int started[MR_MAX_THREADS];
    for (int t = 1; t < nt; ++t) started[t] = pthread_create(&tid[t], NULL, fn, base + t * size) == 0;
    fn(base);
    for (int t = 1; t < nt; ++t) {
        if (started[t])
            pthread_join(tid[t], NULL);
        else
            fn(base + t * size);
    }
#else
    for (int t = 0; t < nt; ++t) fn(base + t * size);
#endif
}

/* Split [0, n) over the threads (one if the work is small) and run fn on each share. */
static void run_split(mr_job base, ptrdiff_t n, ptrdiff_t pairs, void *(*fn)(void *)) {
    int nt = pairs < 4000000 ? 1 : mr_num_threads();
    if (nt > n) nt = n < 1 ? 1 : (int)n;
    mr_job jobs[MR_MAX_THREADS];
    for (int t = 0; t < nt; ++t) {
        jobs[t] = base;
        jobs[t].lo = n * t / nt;
        jobs[t].hi = n * (t + 1) / nt;
    }
    run_jobs(jobs, sizeof jobs[0], nt, fn);
}

/* o[q] for q < nq. */
void mr_dipole_forward(const double *xs, const double *ys, const double *zs, const double *mx, const double *my,
                       const double *mz, ptrdiff_t ns, const double *qx, const double *qy, const double *qz,
                       ptrdiff_t nq, double *out, double c2) {
    mr_job j = {xs, ys, zs, mx, my, mz, qx, qy, qz, NULL, ns, nq, 0, 0, out, NULL, pick_forward(), NULL, NULL, c2};
    run_split(j, nq, ns * nq, forward_range);
}

/* gq = w_q d o(q) / d q for q < nq (3 x nq, structure of arrays): the pull-back to the queries. */
void mr_dipole_points_vjp(const double *xs, const double *ys, const double *zs, const double *mx, const double *my,
                          const double *mz, ptrdiff_t ns, const double *qx, const double *qy, const double *qz,
                          const double *w, ptrdiff_t nq, double *gq, double c2) {
    mr_job j = {xs, ys, zs, mx, my, mz, qx, qy, qz, w, ns, nq, 0, 0, gq, NULL, NULL, NULL, pick_field(), c2};
    run_split(j, nq, ns * nq, field_range);
}

/* gX, gM (3 x ns, structure of arrays: gx[0..ns), gx[ns..2ns), gx[2ns..3ns)); acc is scratch
 * of 7 * ns doubles. */
void mr_dipole_adjoint(const double *xs, const double *ys, const double *zs, const double *mx, const double *my,
                       const double *mz, ptrdiff_t ns, const double *qx, const double *qy, const double *qz,
                       const double *w, ptrdiff_t nq, double *gx, double *gm, double *acc, double c2) {
    for (ptrdiff_t i = 0; i < 7 * ns; ++i) acc[i] = 0.0;
    mr_job j = {xs, ys, zs, mx, my, mz, qx, qy, qz, w, ns, nq, 0, 0, NULL, acc, NULL, pick_adjoint(), NULL, c2};
    run_split(j, ns, ns * nq, adjoint_range);
    for (ptrdiff_t s = 0; s < ns; ++s) {
        const double *a = acc + 7 * s;
        gm[s] = a[0] * MR_INV_4PI;
        gm[ns + s] = a[1] * MR_INV_4PI;
        gm[2 * ns + s] = a[2] * MR_INV_4PI;
        gx[s] = (mx[s] * a[3] - a[4]) * MR_INV_4PI;
        gx[ns + s] = (my[s] * a[3] - a[5]) * MR_INV_4PI;
        gx[2 * ns + s] = (mz[s] * a[3] - a[6]) * MR_INV_4PI;
    }
}

/* The tree code (Barnes-Hut with second-order expansions) and its adjoint. */
#include "_dipole_tree.h"

/* Bumped whenever a signature changes; meshrecon.dvs.dipoles refuses a stale build. */
int mr_abi_version(void) { return MR_ABI_VERSION; }

static struct PyModuleDef mr_module = {PyModuleDef_HEAD_INIT, "_dipole_kernels",
                                       "Compiled dipole sums; used through ctypes by meshrecon.dvs.dipoles.", -1, NULL,
                                       NULL, NULL, NULL, NULL};

PyMODINIT_FUNC PyInit__dipole_kernels(void) { return PyModule_Create(&mr_module); }
