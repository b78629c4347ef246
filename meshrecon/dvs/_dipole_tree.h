/*
 * Tree code for the dipole sums of _dipole_kernels.c: a Barnes-Hut approximation with a
 * second-order multipole expansion per source node, its exact adjoint (to the sources, the
 * moments and the queries) and the pull-back to the queries. See meshrecon/dvs/tree.py for
 * the formulas and how the approximation is defined.
 *
 * A plan (mr_tree) is built once from the source and query positions: a binary tree over the
 * sources (median splits along the longest side of each node's box, leaves of at most
 * `source_leaf` sources), the same over the queries, whose leaves are the query groups, and
 * for every group the source nodes it sees through their expansion (far: the group lies
 * farther than radius / theta from the node's centre) and the source leaves it sums directly
 * (near). Every evaluation recomputes the node moments about the plan's node centres (the mean
 * of each node's sources when the plan was built) from the sources it is given, so the
 * approximation with a fixed plan is a smooth function of the sources, moments and queries
 * (polynomial in the offsets from fixed centres), and the adjoint is its exact derivative.
 *
 * Included by _dipole_kernels.c after the direct kernels, whose vector loops (near field) and
 * thread helpers it reuses.
 */

typedef struct {
    double c[3], M0[3], M1[9], M2[18], trM1, v[3], t[3];
} mr_node_moments;

#define MR_TATTR
#define MR_TNAME(base) base##_base
#include "_dipole_far.h"
#undef MR_TATTR
#undef MR_TNAME
#if MR_DISPATCH
#define MR_TATTR MR_AVX2
#define MR_TNAME(base) base##_avx2
#include "_dipole_far.h"
#undef MR_TATTR
#undef MR_TNAME
#define MR_TATTR MR_AVX512
#define MR_TNAME(base) base##_avx512
#include "_dipole_far.h"
#undef MR_TATTR
#undef MR_TNAME
#endif
#undef MR_FAR_GRADIENT
#undef MR_FAR_SETUP

typedef void (*mr_far_forward_fn)(const mr_node_moments *, const double *, const double *, const double *, ptrdiff_t,
                                  double *, double);
typedef void (*mr_far_field_fn)(const mr_node_moments *, const double *, const double *, const double *,
                                const double *, ptrdiff_t, double *, double *, double *, double);
typedef void (*mr_far_adjoint_fn)(const mr_node_moments *, const double *, const double *, const double *,
                                  const double *, ptrdiff_t, double *, double);
typedef void (*mr_near_forward_fn)(const double *, const double *, const double *, const double *, const double *,
                                   const double *, ptrdiff_t, const double *, const double *, const double *, ptrdiff_t,
                                   double *, double);
typedef void (*mr_near_field_fn)(const double *, const double *, const double *, const double *, const double *,
                                 const double *, ptrdiff_t, const double *, const double *, const double *,
                                 const double *, ptrdiff_t, double *, double *, double *, double);

typedef struct {
    mr_near_forward_fn near_forward;
    mr_adjoint_fn adjoint;
    mr_near_field_fn near_field;
    mr_far_forward_fn far_forward;
    mr_far_field_fn far_field;
    mr_far_adjoint_fn far_adjoint;
} mr_tree_kernels;

static mr_tree_kernels pick_tree_kernels(void) {
    mr_tree_kernels k = {near_forward_base, adjoint_base, near_field_base, far_forward_base, far_field_base, far_adjoint_base};
#if MR_DISPATCH
    int width = mr_simd_width();
    if (width == 8) {
        mr_tree_kernels k8 = {near_forward_avx512, adjoint_avx512,   near_field_avx512,
                              far_forward_avx512, far_field_avx512, far_adjoint_avx512};
        k = k8;
    } else if (width == 4) {
        mr_tree_kernels k4 = {near_forward_avx2, adjoint_avx2, near_field_avx2, far_forward_avx2, far_field_avx2, far_adjoint_avx2};
        k = k4;
    }
#endif
    return k;
}

/* ---- building ---------------------------------------------------------------------- */

typedef struct {
    ptrdiff_t n;      /* nodes */
    ptrdiff_t cap;
    ptrdiff_t *lo, *hi; /* the node's range in the permuted order */
    ptrdiff_t *child; /* 2 per node, -1 for a leaf */
    double *centre;   /* 3 per node: the mean of its points at build time */
    double *radius;   /* largest distance of its points from that centre */
} mr_bintree;

typedef struct {
    ptrdiff_t ns, nq;
    double theta;
    mr_bintree src, qry;
    ptrdiff_t *sperm, *qperm; /* permuted position -> original index */
    ptrdiff_t ngroups, *group; /* query-tree leaves, as node indices of qry */
    /* per group (CSR): far source nodes, near source leaves */
    ptrdiff_t *far_ptr, *far_idx, *near_ptr, *near_idx;
    /* per source node (CSR): the groups that see it far / sum it directly */
    ptrdiff_t *farT_ptr, *farT_idx, *nearT_ptr, *nearT_idx;
    ptrdiff_t near_pairs; /* source-query pairs summed directly */
} mr_tree;

static void bintree_free(mr_bintree *t) {
    free(t->lo);
    free(t->hi);
    free(t->child);
    free(t->centre);
    free(t->radius);
}

static int bintree_push(mr_bintree *t, ptrdiff_t lo, ptrdiff_t hi) {
    if (t->n == t->cap) {
        ptrdiff_t cap = t->cap ? 2 * t->cap : 64;
        ptrdiff_t *nlo = realloc(t->lo, cap * sizeof *nlo);
        if (nlo) t->lo = nlo;
        ptrdiff_t *nhi = realloc(t->hi, cap * sizeof *nhi);
        if (nhi) t->hi = nhi;
        ptrdiff_t *nch = realloc(t->child, 2 * cap * sizeof *nch);
        if (nch) t->child = nch;
        double *nce = realloc(t->centre, 3 * cap * sizeof *nce);
        if (nce) t->centre = nce;
        double *nra = realloc(t->radius, cap * sizeof *nra);
        if (nra) t->radius = nra;
        if (!nlo || !nhi || !nch || !nce || !nra) return -1;
        t->cap = cap;
    }
    t->lo[t->n] = lo;
    t->hi[t->n] = hi;
    t->child[2 * t->n] = t->child[2 * t->n + 1] = -1;
    t->n++;
    return 0;
}

typedef struct {
    double p[3];
    ptrdiff_t index;
} mr_point;

/* Reorder pts[lo..hi) so that pts[k] holds the k-th smallest coordinate `axis` (quickselect on
 * the points themselves: sequential access, which is what makes building fast). */
static void select_kth(mr_point *pts, int axis, ptrdiff_t lo, ptrdiff_t hi, ptrdiff_t k) {
    hi -= 1;
    while (hi > lo) {
        double pivot = pts[lo + (hi - lo) / 2].p[axis];
        ptrdiff_t i = lo, j = hi;
        while (i <= j) {
            while (pts[i].p[axis] < pivot) ++i;
            while (pts[j].p[axis] > pivot) --j;
            if (i <= j) {
                mr_point tmp = pts[i];
                pts[i] = pts[j];
                pts[j] = tmp;
                ++i;
                --j;
            }
        }
        if (k <= j)
            hi = j;
        else if (k >= i)
            lo = i;
        else
            return;
    }
}

/* A binary tree over n points (x, y, z); perm receives the permutation. 0, or -1 if out of memory. */
static int bintree_build(mr_bintree *t, const double *x, const double *y, const double *z, ptrdiff_t n,
                         ptrdiff_t leaf, ptrdiff_t *perm) {
    t->n = t->cap = 0;
    t->lo = t->hi = t->child = NULL;
    t->centre = t->radius = NULL;
    mr_point *pts = malloc((n > 0 ? n : 1) * sizeof *pts);
    if (!pts || bintree_push(t, 0, n)) {
        free(pts);
        return -1;
    }
    for (ptrdiff_t i = 0; i < n; ++i) {
        pts[i].p[0] = x[i], pts[i].p[1] = y[i], pts[i].p[2] = z[i];
        pts[i].index = i;
    }
    int ok = 1;
    for (ptrdiff_t node = 0; node < t->n && ok; ++node) { /* breadth first: children follow their parents */
        ptrdiff_t lo = t->lo[node], hi = t->hi[node];
        double mn[3] = {INFINITY, INFINITY, INFINITY}, mx[3] = {-INFINITY, -INFINITY, -INFINITY}, c[3] = {0, 0, 0};
        for (ptrdiff_t i = lo; i < hi; ++i)
            for (int a = 0; a < 3; ++a) {
                double v = pts[i].p[a];
                c[a] += v;
                mn[a] = v < mn[a] ? v : mn[a];
                mx[a] = v > mx[a] ? v : mx[a];
            }
        double r2 = 0.0;
        for (int a = 0; a < 3; ++a) c[a] /= (double)(hi - lo > 0 ? hi - lo : 1);
        for (ptrdiff_t i = lo; i < hi; ++i) {
            double d0 = pts[i].p[0] - c[0], d1 = pts[i].p[1] - c[1], d2 = pts[i].p[2] - c[2];
            double d = d0 * d0 + d1 * d1 + d2 * d2;
            r2 = d > r2 ? d : r2;
        }
        for (int a = 0; a < 3; ++a) t->centre[3 * node + a] = c[a];
        t->radius[node] = sqrt(r2);
        if (hi - lo <= leaf) continue;
        int axis = 0;
        for (int a = 1; a < 3; ++a)
            if (mx[a] - mn[a] > mx[axis] - mn[axis]) axis = a;
        ptrdiff_t mid = lo + (hi - lo) / 2;
        select_kth(pts, axis, lo, hi, mid);
        t->child[2 * node] = t->n;
        t->child[2 * node + 1] = t->n + 1;
        if (bintree_push(t, lo, mid) || bintree_push(t, mid, hi)) ok = 0;
    }
    for (ptrdiff_t i = 0; i < n; ++i) perm[i] = pts[i].index;
    free(pts);
    return ok ? 0 : -1;
}

typedef struct {
    ptrdiff_t n, cap, *v;
} mr_vec;

static int vec_push(mr_vec *a, ptrdiff_t x) {
    if (a->n == a->cap) {
        ptrdiff_t cap = a->cap ? 2 * a->cap : 1024;
        ptrdiff_t *nv = realloc(a->v, cap * sizeof *nv);
        if (!nv) return -1;
        a->v = nv;
        a->cap = cap;
    }
    a->v[a->n++] = x;
    return 0;
}

/* The transpose of a CSR list of m rows over targets < n_cols. 0, or -1 if out of memory. */
static int csr_transpose(const ptrdiff_t *ptr, const ptrdiff_t *idx, ptrdiff_t m, ptrdiff_t n_cols, ptrdiff_t **tptr,
                         ptrdiff_t **tidx) {
    ptrdiff_t nnz = ptr[m];
    *tptr = calloc(n_cols + 1, sizeof **tptr);
    *tidx = malloc((nnz > 0 ? nnz : 1) * sizeof **tidx);
    if (!*tptr || !*tidx) return -1;
    for (ptrdiff_t k = 0; k < nnz; ++k) (*tptr)[idx[k] + 1] += 1;
    for (ptrdiff_t j = 0; j < n_cols; ++j) (*tptr)[j + 1] += (*tptr)[j];
    ptrdiff_t *fill = malloc((n_cols > 0 ? n_cols : 1) * sizeof *fill);
    if (!fill) return -1;
    for (ptrdiff_t j = 0; j < n_cols; ++j) fill[j] = (*tptr)[j];
    for (ptrdiff_t i = 0; i < m; ++i)
        for (ptrdiff_t k = ptr[i]; k < ptr[i + 1]; ++k) (*tidx)[fill[idx[k]]++] = i;
    free(fill);
    return 0;
}

void mr_tree_free(mr_tree *T) {
    if (!T) return;
    bintree_free(&T->src);
    bintree_free(&T->qry);
    free(T->sperm);
    free(T->qperm);
    free(T->group);
    free(T->far_ptr);
    free(T->far_idx);
    free(T->near_ptr);
    free(T->near_idx);
    free(T->farT_ptr);
    free(T->farT_idx);
    free(T->nearT_ptr);
    free(T->nearT_idx);
    free(T);
}

typedef struct {
    mr_tree *T;
    ptrdiff_t lo, hi; /* groups */
    mr_vec far, near;
    ptrdiff_t near_pairs;
    int failed;
} mr_list_job;

/* The far nodes and near leaves of the groups [lo, hi): a walk down the source tree from the
 * root; far_ptr/near_ptr[g + 1] receive the running counts within this job. */
static void *tree_lists_range(void *arg) {
    mr_list_job *j = arg;
    mr_tree *T = j->T;
    ptrdiff_t *stack = malloc((T->src.n + 1) * sizeof *stack);
    if (!stack) {
        j->failed = 1;
        return NULL;
    }
    for (ptrdiff_t g = j->lo; g < j->hi && !j->failed; ++g) {
        ptrdiff_t gi = T->group[g], top = 0;
        const double *cg = T->qry.centre + 3 * gi;
        double rg = T->qry.radius[gi];
        stack[top++] = 0;
        while (top > 0) {
            ptrdiff_t node = stack[--top];
            const double *cn = T->src.centre + 3 * node;
            double d0 = cn[0] - cg[0], d1 = cn[1] - cg[1], d2 = cn[2] - cg[2];
            double gap = sqrt(d0 * d0 + d1 * d1 + d2 * d2) - rg;
            if (gap > 0.0 && gap * T->theta > T->src.radius[node]) {
                if (vec_push(&j->far, node)) j->failed = 1;
            } else if (T->src.child[2 * node] < 0) {
                if (vec_push(&j->near, node)) j->failed = 1;
                j->near_pairs += (T->src.hi[node] - T->src.lo[node]) * (T->qry.hi[gi] - T->qry.lo[gi]);
            } else {
                stack[top++] = T->src.child[2 * node + 1];
                stack[top++] = T->src.child[2 * node];
            }
        }
        T->far_ptr[g + 1] = j->far.n;
        T->near_ptr[g + 1] = j->near.n;
    }
    free(stack);
    return NULL;
}

/* A plan for ns sources and nq queries; NULL if out of memory. A group sees a source node
 * through its expansion when |c_node - c_group| - r_group > r_node / theta. */
mr_tree *mr_tree_build(const double *xs, const double *ys, const double *zs, ptrdiff_t ns, const double *qx,
                       const double *qy, const double *qz, ptrdiff_t nq, double theta, ptrdiff_t source_leaf,
                       ptrdiff_t query_leaf) {
    mr_tree *T = calloc(1, sizeof *T);
    if (!T) return NULL;
    T->ns = ns;
    T->nq = nq;
    T->theta = theta;
    T->sperm = malloc((ns > 0 ? ns : 1) * sizeof *T->sperm);
    T->qperm = malloc((nq > 0 ? nq : 1) * sizeof *T->qperm);
    if (!T->sperm || !T->qperm || bintree_build(&T->src, xs, ys, zs, ns, source_leaf, T->sperm) ||
        bintree_build(&T->qry, qx, qy, qz, nq, query_leaf, T->qperm))
        goto fail;
    T->group = malloc(T->qry.n * sizeof *T->group);
    if (!T->group) goto fail;
    for (ptrdiff_t i = 0; i < T->qry.n; ++i)
        if (T->qry.child[2 * i] < 0) T->group[T->ngroups++] = i;
    T->far_ptr = malloc((T->ngroups + 1) * sizeof *T->far_ptr);
    T->near_ptr = malloc((T->ngroups + 1) * sizeof *T->near_ptr);
    if (!T->far_ptr || !T->near_ptr) goto fail;
    /* the interaction lists, a share of the groups per thread, then joined */
    int nt = nq * ns < 4000000 ? 1 : mr_num_threads();
    if (nt > T->ngroups) nt = T->ngroups < 1 ? 1 : (int)T->ngroups;
    mr_list_job jobs[MR_MAX_THREADS];
    for (int t = 0; t < nt; ++t) {
        mr_list_job jt = {T, T->ngroups * t / nt, T->ngroups * (t + 1) / nt, {0, 0, NULL}, {0, 0, NULL}, 0, 0};
        jobs[t] = jt;
    }
    run_jobs(jobs, sizeof jobs[0], nt, tree_lists_range);
    int failed = 0;
    ptrdiff_t nfar = 0, nnear = 0;
    for (int t = 0; t < nt; ++t) {
        failed |= jobs[t].failed;
        nfar += jobs[t].far.n;
        nnear += jobs[t].near.n;
        T->near_pairs += jobs[t].near_pairs;
    }
    T->far_idx = malloc((nfar > 0 ? nfar : 1) * sizeof *T->far_idx);
    T->near_idx = malloc((nnear > 0 ? nnear : 1) * sizeof *T->near_idx);
    if (!failed && T->far_idx && T->near_idx) {
        ptrdiff_t of = 0, on = 0;
        T->far_ptr[0] = T->near_ptr[0] = 0;
        for (int t = 0; t < nt; ++t) {
            memcpy(T->far_idx + of, jobs[t].far.v, jobs[t].far.n * sizeof(ptrdiff_t));
            memcpy(T->near_idx + on, jobs[t].near.v, jobs[t].near.n * sizeof(ptrdiff_t));
            /* the jobs stored their groups' running counts in far_ptr/near_ptr[g + 1]; offset them */
            for (ptrdiff_t g = jobs[t].lo; g < jobs[t].hi; ++g) T->far_ptr[g + 1] += of, T->near_ptr[g + 1] += on;
            of += jobs[t].far.n;
            on += jobs[t].near.n;
        }
    }
    for (int t = 0; t < nt; ++t) free(jobs[t].far.v), free(jobs[t].near.v);
    if (failed || !T->far_idx || !T->near_idx) goto fail;
    if (csr_transpose(T->far_ptr, T->far_idx, T->ngroups, T->src.n, &T->farT_ptr, &T->farT_idx) ||
        csr_transpose(T->near_ptr, T->near_idx, T->ngroups, T->src.n, &T->nearT_ptr, &T->nearT_idx))
        goto fail;
    return T;
fail:
    mr_tree_free(T);
    return NULL;
}

/* [source nodes, source leaves, query groups, far (group, node) pairs, near source-query pairs] */
void mr_tree_stats(const mr_tree *T, double *out) {
    ptrdiff_t leaves = 0;
    for (ptrdiff_t i = 0; i < T->src.n; ++i) leaves += T->src.child[2 * i] < 0;
    out[0] = (double)T->src.n;
    out[1] = (double)leaves;
    out[2] = (double)T->ngroups;
    out[3] = (double)T->far_ptr[T->ngroups];
    out[4] = (double)T->near_pairs;
}

/* ---- evaluation -------------------------------------------------------------------- */

/* Sources and queries in the plan's order (structure of arrays), and the node moments. */
typedef struct {
    double *x, *y, *z, *mx, *my, *mz; /* sources, permuted */
    double *qx, *qy, *qz, *w;         /* queries, permuted (w: the cotangent, when given) */
    mr_node_moments *K;
} mr_tree_state;

static void tree_state_free(mr_tree_state *S) {
    free(S->x);
    free(S->qx);
    free(S->K);
}

static int tree_state_init(const mr_tree *T, mr_tree_state *S, const double *xs, const double *ys, const double *zs,
                           const double *mx, const double *my, const double *mz, const double *qx, const double *qy,
                           const double *qz, const double *w) {
    ptrdiff_t ns = T->ns, nq = T->nq;
    S->x = malloc(6 * (ns > 0 ? ns : 1) * sizeof(double));
    S->qx = malloc(4 * (nq > 0 ? nq : 1) * sizeof(double));
    S->K = malloc(T->src.n * sizeof *S->K);
    if (!S->x || !S->qx || !S->K) {
        tree_state_free(S);
        return -1;
    }
    S->y = S->x + ns, S->z = S->x + 2 * ns, S->mx = S->x + 3 * ns, S->my = S->x + 4 * ns, S->mz = S->x + 5 * ns;
    S->qy = S->qx + nq, S->qz = S->qx + 2 * nq, S->w = S->qx + 3 * nq;
    for (ptrdiff_t i = 0; i < ns; ++i) {
        ptrdiff_t s = T->sperm[i];
        S->x[i] = xs[s], S->y[i] = ys[s], S->z[i] = zs[s];
        S->mx[i] = mx[s], S->my[i] = my[s], S->mz[i] = mz[s];
    }
    for (ptrdiff_t i = 0; i < nq; ++i) {
        ptrdiff_t q = T->qperm[i];
        S->qx[i] = qx[q], S->qy[i] = qy[q], S->qz[i] = qz[q];
        S->w[i] = w ? w[q] : 0.0;
    }
    /* moments of the sources given now about the plan's fixed node centres */
    for (ptrdiff_t node = 0; node < T->src.n; ++node) {
        mr_node_moments *K = S->K + node;
        memset(K, 0, sizeof *K);
        ptrdiff_t lo = T->src.lo[node], hi = T->src.hi[node];
        if (T->farT_ptr[node + 1] == T->farT_ptr[node]) continue; /* no group sees it far */
        for (int a = 0; a < 3; ++a) K->c[a] = T->src.centre[3 * node + a];
        for (ptrdiff_t i = lo; i < hi; ++i) {
            double m[3] = {S->mx[i], S->my[i], S->mz[i]};
            double d[3] = {S->x[i] - K->c[0], S->y[i] - K->c[1], S->z[i] - K->c[2]};
            double dd[6] = {d[0] * d[0], d[0] * d[1], d[0] * d[2], d[1] * d[1], d[1] * d[2], d[2] * d[2]};
            for (int a = 0; a < 3; ++a) {
                K->M0[a] += m[a];
                for (int b = 0; b < 3; ++b) K->M1[3 * a + b] += m[a] * d[b];
                for (int b = 0; b < 6; ++b) K->M2[6 * a + b] += m[a] * dd[b];
            }
        }
        const double *M1 = K->M1, *M2 = K->M2;
        K->trM1 = M1[0] + M1[4] + M1[8];
        K->v[0] = M2[0] + M2[7] + M2[14];
        K->v[1] = M2[1] + M2[9] + M2[16];
        K->v[2] = M2[2] + M2[10] + M2[17];
        for (int a = 0; a < 3; ++a) K->t[a] = M2[6 * a] + M2[6 * a + 3] + M2[6 * a + 5];
    }
    return 0;
}

typedef struct {
    const mr_tree *T;
    const mr_tree_state *S;
    mr_tree_kernels k;
    ptrdiff_t lo, hi;
    double *out;  /* forward: nq (permuted); field: 3 x nq (permuted); adjoint far: 23 per node; near: 7 per source */
    double *out2;
    double c2; /* squared core radius (0: the Gauss kernel) */
} mr_tree_job;

static void *tree_forward_range(void *arg) {
    const mr_tree_job *j = arg;
    const mr_tree *T = j->T;
    const mr_tree_state *S = j->S;
    for (ptrdiff_t g = j->lo; g < j->hi; ++g) {
        ptrdiff_t gi = T->group[g], q0 = T->qry.lo[gi], n = T->qry.hi[gi] - q0;
        double *out = j->out + q0;
        for (ptrdiff_t k = 0; k < n; ++k) out[k] = 0.0;
        for (ptrdiff_t f = T->far_ptr[g]; f < T->far_ptr[g + 1]; ++f)
            j->k.far_forward(S->K + T->far_idx[f], S->qx + q0, S->qy + q0, S->qz + q0, n, out, j->c2);
        for (ptrdiff_t f = T->near_ptr[g]; f < T->near_ptr[g + 1]; ++f) {
            ptrdiff_t leaf = T->near_idx[f], s0 = T->src.lo[leaf], m = T->src.hi[leaf] - s0;
            j->k.near_forward(S->x + s0, S->y + s0, S->z + s0, S->mx + s0, S->my + s0, S->mz + s0, m, S->qx + q0,
                              S->qy + q0, S->qz + q0, n, out, j->c2);
        }
        for (ptrdiff_t k = 0; k < n; ++k) out[k] *= MR_INV_4PI;
    }
    return NULL;
}

static void *tree_field_range(void *arg) {
    const mr_tree_job *j = arg;
    const mr_tree *T = j->T;
    const mr_tree_state *S = j->S;
    ptrdiff_t nq = T->nq;
    for (ptrdiff_t g = j->lo; g < j->hi; ++g) {
        ptrdiff_t gi = T->group[g], q0 = T->qry.lo[gi], n = T->qry.hi[gi] - q0;
        double *gx = j->out + q0, *gy = j->out + nq + q0, *gz = j->out + 2 * nq + q0;
        for (ptrdiff_t k = 0; k < n; ++k) gx[k] = gy[k] = gz[k] = 0.0;
        for (ptrdiff_t f = T->far_ptr[g]; f < T->far_ptr[g + 1]; ++f)
            j->k.far_field(S->K + T->far_idx[f], S->qx + q0, S->qy + q0, S->qz + q0, S->w + q0, n, gx, gy, gz, j->c2);
        /* near: the direct pull-back, added to the far one (both w dT/dq) */
        for (ptrdiff_t f = T->near_ptr[g]; f < T->near_ptr[g + 1]; ++f) {
            ptrdiff_t leaf = T->near_idx[f], s0 = T->src.lo[leaf], m = T->src.hi[leaf] - s0;
            j->k.near_field(S->x + s0, S->y + s0, S->z + s0, S->mx + s0, S->my + s0, S->mz + s0, m, S->qx + q0,
                            S->qy + q0, S->qz + q0, S->w + q0, n, gx, gy, gz, j->c2);
        }
        for (ptrdiff_t k = 0; k < n; ++k) gx[k] *= MR_INV_4PI, gy[k] *= MR_INV_4PI, gz[k] *= MR_INV_4PI;
    }
    return NULL;
}

/* Per source node in [lo, hi): the far kernel sums over the groups that see it (23 a node),
 * and for leaves the direct adjoint sums of their sources over the near groups (7 a source). */
static void *tree_adjoint_range(void *arg) {
    const mr_tree_job *j = arg;
    const mr_tree *T = j->T;
    const mr_tree_state *S = j->S;
    for (ptrdiff_t node = j->lo; node < j->hi; ++node) {
        double *acc = j->out + 23 * node;
        for (int i = 0; i < 23; ++i) acc[i] = 0.0;
        for (ptrdiff_t f = T->farT_ptr[node]; f < T->farT_ptr[node + 1]; ++f) {
            ptrdiff_t gi = T->group[T->farT_idx[f]], q0 = T->qry.lo[gi], n = T->qry.hi[gi] - q0;
            j->k.far_adjoint(S->K + node, S->qx + q0, S->qy + q0, S->qz + q0, S->w + q0, n, acc, j->c2);
        }
        if (T->src.child[2 * node] >= 0) continue;
        for (ptrdiff_t s = T->src.lo[node]; s < T->src.hi[node]; ++s) {
            double *a7 = j->out2 + 7 * s;
            for (int i = 0; i < 7; ++i) a7[i] = 0.0;
            for (ptrdiff_t f = T->nearT_ptr[node]; f < T->nearT_ptr[node + 1]; ++f) {
                ptrdiff_t gi = T->group[T->nearT_idx[f]], q0 = T->qry.lo[gi], n = T->qry.hi[gi] - q0;
                j->k.adjoint(S->x[s], S->y[s], S->z[s], S->mx[s], S->my[s], S->mz[s], S->qx + q0, S->qy + q0,
                             S->qz + q0, S->w + q0, n, a7, j->c2);
            }
        }
    }
    return NULL;
}

/* Run fn over [0, n) split in nt contiguous shares. */
static void tree_run(mr_tree_job base, ptrdiff_t n, int nt, void *(*fn)(void *)) {
    if (nt > n) nt = n < 1 ? 1 : (int)n;
    mr_tree_job jobs[MR_MAX_THREADS];
    for (int t = 0; t < nt; ++t) {
        jobs[t] = base;
        jobs[t].lo = n * t / nt;
        jobs[t].hi = n * (t + 1) / nt;
    }
    run_jobs(jobs, sizeof jobs[0], nt, fn);
}

static int tree_threads(const mr_tree *T) {
    ptrdiff_t work = T->near_pairs + 30 * T->far_ptr[T->ngroups] * 32;
    return work < 2000000 ? 1 : mr_num_threads();
}

/* o[q] for the nq queries of the plan (original order). 0, or -1 if out of memory. */
int mr_tree_forward(const mr_tree *T, const double *xs, const double *ys, const double *zs, const double *mx,
                    const double *my, const double *mz, const double *qx, const double *qy, const double *qz,
                    double *out, double c2) {
    mr_tree_state S;
    double *tmp = malloc((T->nq > 0 ? T->nq : 1) * sizeof *tmp);
    if (!tmp || tree_state_init(T, &S, xs, ys, zs, mx, my, mz, qx, qy, qz, NULL)) {
        free(tmp);
        return -1;
    }
    mr_tree_job j = {T, &S, pick_tree_kernels(), 0, 0, tmp, NULL, c2};
    tree_run(j, T->ngroups, tree_threads(T), tree_forward_range);
    for (ptrdiff_t i = 0; i < T->nq; ++i) out[T->qperm[i]] = tmp[i];
    free(tmp);
    tree_state_free(&S);
    return 0;
}

/* gq = w_q d o(q) / d q (3 x nq, structure of arrays, original order). 0, or -1 if out of memory. */
int mr_tree_points_vjp(const mr_tree *T, const double *xs, const double *ys, const double *zs, const double *mx,
                       const double *my, const double *mz, const double *qx, const double *qy, const double *qz,
                       const double *w, double *gq, double c2) {
    mr_tree_state S;
    ptrdiff_t nq = T->nq;
    double *tmp = malloc(3 * (nq > 0 ? nq : 1) * sizeof *tmp);
    if (!tmp || tree_state_init(T, &S, xs, ys, zs, mx, my, mz, qx, qy, qz, w)) {
        free(tmp);
        return -1;
    }
    mr_tree_job j = {T, &S, pick_tree_kernels(), 0, 0, tmp, NULL, c2};
    tree_run(j, T->ngroups, tree_threads(T), tree_field_range);
    for (ptrdiff_t i = 0; i < nq; ++i) {
        ptrdiff_t q = T->qperm[i];
        gq[q] = tmp[i], gq[nq + q] = tmp[nq + i], gq[2 * nq + q] = tmp[2 * nq + i];
    }
    free(tmp);
    tree_state_free(&S);
    return 0;
}

/* gX, gM (3 x ns each, structure of arrays, original order): the gradient of <w, o>.
 * 0, or -1 if out of memory. */
int mr_tree_adjoint(const mr_tree *T, const double *xs, const double *ys, const double *zs, const double *mx,
                    const double *my, const double *mz, const double *qx, const double *qy, const double *qz,
                    const double *w, double *gx, double *gm, double c2) {
    mr_tree_state S;
    ptrdiff_t ns = T->ns, nn = T->src.n;
    double *far = malloc(23 * nn * sizeof *far), *near = malloc(7 * (ns > 0 ? ns : 1) * sizeof *near);
    double *g = malloc(6 * (ns > 0 ? ns : 1) * sizeof *g); /* permuted gx (3 ns), gm (3 ns) */
    if (!far || !near || !g || tree_state_init(T, &S, xs, ys, zs, mx, my, mz, qx, qy, qz, w)) {
        free(far), free(near), free(g);
        return -1;
    }
    mr_tree_job j = {T, &S, pick_tree_kernels(), 0, 0, far, near, c2};
    tree_run(j, nn, tree_threads(T), tree_adjoint_range);
    /* near field: the direct adjoint (see mr_dipole_adjoint) */
    for (ptrdiff_t i = 0; i < ns; ++i) {
        const double *a = near + 7 * i;
        g[i] = S.mx[i] * a[3] - a[4];
        g[ns + i] = S.my[i] * a[3] - a[5];
        g[2 * ns + i] = S.mz[i] * a[3] - a[6];
        g[3 * ns + i] = a[0];
        g[4 * ns + i] = a[1];
        g[5 * ns + i] = a[2];
    }
    /* far field: pull each node's kernel sums back to its sources (see tree.py) */
    for (ptrdiff_t node = 0; node < nn; ++node) {
        if (T->farT_ptr[node + 1] == T->farT_ptr[node]) continue;
        const double *A = far + 23 * node;
        const mr_node_moments *K = S.K + node;
        double W3 = A[0];
        const double *U3 = A + 1, *U5 = A + 4, *X = A + 7, *Y = A + 13;
        static const int s2[3][3] = {{0, 1, 2}, {1, 3, 4}, {2, 4, 5}};
        static const int s3[3][3][3] = {{{0, 1, 2}, {1, 3, 4}, {2, 4, 5}},
                                        {{1, 3, 4}, {3, 6, 7}, {4, 7, 8}},
                                        {{2, 4, 5}, {4, 7, 8}, {5, 8, 9}}};
        double S1[3], S2[3][3], S3[3][3][3];
        for (int a = 0; a < 3; ++a) {
            S1[a] = -U3[a];
            for (int b = 0; b < 3; ++b) {
                S2[a][b] = 3.0 * X[s2[a][b]] - (a == b ? W3 : 0.0);
                for (int c = 0; c < 3; ++c)
                    S3[a][b][c] = -15.0 * Y[s3[a][b][c]] + 3.0 * ((a == b ? U5[c] : 0.0) + (a == c ? U5[b] : 0.0) +
                                                                   (b == c ? U5[a] : 0.0));
            }
        }
        ptrdiff_t lo = T->src.lo[node], hi = T->src.hi[node];
        for (ptrdiff_t i = lo; i < hi; ++i) {
            double m[3] = {S.mx[i], S.my[i], S.mz[i]};
            double d[3] = {S.x[i] - K->c[0], S.y[i] - K->c[1], S.z[i] - K->c[2]};
            for (int a = 0; a < 3; ++a) {
                double gma = S1[a], gda = 0.0;
                for (int b = 0; b < 3; ++b) {
                    gma += S2[a][b] * d[b];
                    gda += S2[b][a] * m[b];
                    for (int c = 0; c < 3; ++c) {
                        gma += 0.5 * S3[a][b][c] * d[b] * d[c];
                        gda += S3[b][a][c] * m[b] * d[c];
                    }
                }
                g[(3 + a) * ns + i] -= gma;
                g[a * ns + i] -= gda;
            }
        }
    }
    for (ptrdiff_t i = 0; i < ns; ++i) {
        ptrdiff_t s = T->sperm[i];
        for (int a = 0; a < 3; ++a) {
            gx[a * ns + s] = g[a * ns + i] * MR_INV_4PI;
            gm[a * ns + s] = g[(3 + a) * ns + i] * MR_INV_4PI;
        }
    }
    free(far), free(near), free(g);
    tree_state_free(&S);
    return 0;
}
