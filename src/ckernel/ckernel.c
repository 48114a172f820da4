/* Compiled plane-based refinement of the convex pieces of one tetrahedron (a C extension).
 *
 * Pieces are held by planes only (docs/method.md, "The compiled kernel"). Every plane met (the
 * tetrahedron's faces, earlier cuts, each polygon's plane, splitting edge planes and prism
 * planes) is an index into one table; a vertex is three independent planes of it (its
 * defining planes), and each vertex of a piece carries the bit set of the piece's supporting
 * planes through it. No coordinate is ever made: the side of plane s at vertex (p, q, r) is
 * sign(det[p; q; r; s]) * sign(det3(normals)), from float64 with the certified bound of
 * cutfem.geometry.filters (passed in, so that a test can break it). A sign the bound does not
 * certify is asked of the Python callback, which computes it exactly with integers; answers
 * are remembered for the rest of the call.
 *
 * Storage is flat: vertices VT (defining planes, sign of their normals' determinant), vertex
 * slots SV/SB (vertex id and plane bit set of each vertex of each piece), facet slots FA
 * (plane, side, covered, ring start, ring length), rings RG (the vertex order around each
 * facet, counter-clockwise in the plane's 2D projection up to its start) and piece records PR
 * (slot range, facet range, input index or -1, the input piece it was split from). Pieces are
 * immutable once made; the pools grow as needed.
 *
 * The decisions are those of the pure-Python reference path (cutfem.cutting.cells,
 * insert_triangle and its helpers), each made exactly, and the order of pieces, vertices and
 * facets is the reference's, so converting the result back gives identical pieces.
 *
 * Floating point: the filters assume every operation rounds once to nearest (no contraction
 * into fused multiply-adds, no extended precision); setup.py compiles with -ffp-contract=off.
 */
#define PY_SSIZE_T_CLEAN
#include <Python.h>
#include <math.h>
#include <stdint.h>
#include <stdlib.h>
#include <string.h>

#if defined(__clang__)
#pragma STDC FP_CONTRACT OFF
#elif defined(__GNUC__)
#pragma GCC optimize("fp-contract=off")
#endif

typedef int64_t i64;
typedef uint64_t u64;

enum { DET3 = 3, DET4 = 4, DOT = 5 };

/* ------------------------------------------------------------------------ the kernel state */
typedef struct {
    i64 *d;
    i64 n, cap;
} ivec;

typedef struct {
    i64 key[5];
    int sign;      /* 0: empty slot; else sign + 2 (1, 2, 3) */
} known_t;

typedef struct {
    /* plane table and explicit points (read only) */
    const double *P;
    const uint8_t *F;
    const i64 *PS;
    i64 np;
    const double *Q;
    const uint8_t *G;
    i64 nq;
    double rel, abs_;
    PyObject *cb;
    int err;              /* a Python exception is set: unwind */
    i64 n_filtered, n_exact;
    known_t *kn;
    i64 kn_cap, kn_n;
    /* pools */
    int nw;
    i64 *VT;  i64 nv, cap_v;      /* 4 per vertex */
    i64 *SV;  u64 *SB; i64 ns, cap_s;   /* slot: vertex id; nw words of bits */
    i64 *FA;  i64 nf, cap_f;      /* 5 per facet */
    i64 *RG;  i64 nr, cap_r;
    i64 *PR;  i64 npc, cap_p;     /* 6 per piece */
} Kern;

static int grow(void **ptr, i64 *cap, i64 need, size_t item)
{
    if (need <= *cap)
        return 0;
    i64 c = *cap > 0 ? *cap : 64;
    while (c < need)
        c *= 2;
    void *p = realloc(*ptr, (size_t)c * item);
    if (p == NULL) {
        PyErr_NoMemory();
        return -1;
    }
    *ptr = p;
    *cap = c;
    return 0;
}

static int ivec_push(Kern *k, ivec *v, i64 x)
{
    if (v->n >= v->cap && grow((void **)&v->d, &v->cap, v->n + 1, sizeof(i64)) < 0) {
        k->err = 1;
        return -1;
    }
    v->d[v->n++] = x;
    return 0;
}

/* Room for `slots` vertex slots, `facets` facet slots, `verts` vertices, `rings` ring entries
 * and `pieces` piece records beyond what is used. */
static int room(Kern *k, i64 slots, i64 facets, i64 verts, i64 rings, i64 pieces)
{
    i64 cs = k->cap_s;
    if (grow((void **)&k->SV, &cs, k->ns + slots, sizeof(i64)) < 0)
        goto fail;
    if (cs != k->cap_s) {
        /* the bit sets follow the slots: nw words per slot */
        void *p = realloc(k->SB, (size_t)(cs * k->nw) * sizeof(u64));
        if (p == NULL) {
            PyErr_NoMemory();
            goto fail;
        }
        k->SB = p;
        k->cap_s = cs;
    }
    /* capacities count int64 items: 4 per vertex, 5 per facet, 6 per piece */
    if (grow((void **)&k->FA, &k->cap_f, 5 * (k->nf + facets), sizeof(i64)) < 0 ||
        grow((void **)&k->VT, &k->cap_v, 4 * (k->nv + verts), sizeof(i64)) < 0 ||
        grow((void **)&k->RG, &k->cap_r, k->nr + rings, sizeof(i64)) < 0 ||
        grow((void **)&k->PR, &k->cap_p, 6 * (k->npc + pieces), sizeof(i64)) < 0)
        goto fail;
    return 0;
fail:
    k->err = 1;
    return -1;
}

/* ------------------------------------------------------------------------ predicates */
static u64 hash5(const i64 *key)
{
    u64 h = 1469598103934665603ULL;
    for (int i = 0; i < 5; i++) {
        h ^= (u64)key[i] + 0x9e3779b97f4a7c15ULL + (h << 6) + (h >> 2);
        h *= 1099511628211ULL;
    }
    return h;
}

static int known_insert(Kern *k, const i64 *key, int sign);

static int known_grow(Kern *k)
{
    known_t *old = k->kn;
    i64 oc = k->kn_cap;
    i64 nc = oc ? 2 * oc : 64;
    k->kn = calloc((size_t)nc, sizeof(known_t));
    if (k->kn == NULL) {
        k->kn = old;
        PyErr_NoMemory();
        k->err = 1;
        return -1;
    }
    k->kn_cap = nc;
    k->kn_n = 0;
    for (i64 i = 0; i < oc; i++)
        if (old[i].sign)
            known_insert(k, old[i].key, old[i].sign - 2);
    free(old);
    return 0;
}

static int known_insert(Kern *k, const i64 *key, int sign)
{
    if (2 * (k->kn_n + 1) > k->kn_cap && known_grow(k) < 0)
        return -1;
    u64 m = (u64)k->kn_cap - 1, h = hash5(key) & m;
    while (k->kn[h].sign)
        h = (h + 1) & m;
    memcpy(k->kn[h].key, key, sizeof(k->kn[h].key));
    k->kn[h].sign = sign + 2;
    k->kn_n++;
    return 0;
}

/* A sign the filter left open: remembered, or computed exactly by the callback. */
static int exact(Kern *k, i64 kind, i64 a, i64 b, i64 c, i64 d)
{
    if (k->err)
        return 0;
    i64 key[5] = {kind, a, b, c, d};
    if (k->kn_cap) {
        u64 m = (u64)k->kn_cap - 1, h = hash5(key) & m;
        while (k->kn[h].sign) {
            if (memcmp(k->kn[h].key, key, sizeof(key)) == 0)
                return k->kn[h].sign - 2;
            h = (h + 1) & m;
        }
    }
    PyObject *r = PyObject_CallFunction(k->cb, "LLLLL", (long long)kind, (long long)a,
                                        (long long)b, (long long)c, (long long)d);
    if (r == NULL) {
        k->err = 1;
        return 0;
    }
    long s = PyLong_AsLong(r);
    Py_DECREF(r);
    if (s == -1 && PyErr_Occurred()) {
        k->err = 1;
        return 0;
    }
    s = (s > 0) - (s < 0);
    k->n_exact++;
    known_insert(k, key, (int)s);
    return (int)s;
}

/* Sign of the determinant of the normals of planes p, q, r. */
static int det3_sign(Kern *k, i64 p, i64 q, i64 r)
{
    if (k->F[p] && k->F[q] && k->F[r]) {
        const double *A = k->P + 4 * p, *B = k->P + 4 * q, *C = k->P + 4 * r;
        double a0 = A[0], a1 = A[1], a2 = A[2], b0 = B[0], b1 = B[1], b2 = B[2];
        double c0 = C[0], c1 = C[1], c2 = C[2];
        double det = a0 * (b1 * c2 - b2 * c1) - a1 * (b0 * c2 - b2 * c0)
                     + a2 * (b0 * c1 - b1 * c0);
        double perm = fabs(a0) * (fabs(b1 * c2) + fabs(b2 * c1))
                      + fabs(a1) * (fabs(b0 * c2) + fabs(b2 * c0))
                      + fabs(a2) * (fabs(b0 * c1) + fabs(b1 * c0));
        if (fabs(det) > k->rel * perm + k->abs_) {
            k->n_filtered++;
            return det > 0 ? 1 : -1;
        }
    }
    return exact(k, DET3, p, q, r, -1);
}

/* Sign of det[p; q; r; s] of four planes. */
static int det4_sign(Kern *k, i64 p, i64 q, i64 r, i64 s)
{
    if (k->F[p] && k->F[q] && k->F[r] && k->F[s]) {
        const double *A = k->P + 4 * p, *B = k->P + 4 * q, *C = k->P + 4 * r, *D = k->P + 4 * s;
        double a0 = A[0], a1 = A[1], a2 = A[2], a3 = A[3];
        double b0 = B[0], b1 = B[1], b2 = B[2], b3 = B[3];
        double c0 = C[0], c1 = C[1], c2 = C[2], c3 = C[3];
        double d0 = D[0], d1 = D[1], d2 = D[2], d3 = D[3];
        double s01 = a0 * b1 - a1 * b0, s02 = a0 * b2 - a2 * b0, s03 = a0 * b3 - a3 * b0;
        double s12 = a1 * b2 - a2 * b1, s13 = a1 * b3 - a3 * b1, s23 = a2 * b3 - a3 * b2;
        double t01 = c0 * d1 - c1 * d0, t02 = c0 * d2 - c2 * d0, t03 = c0 * d3 - c3 * d0;
        double t12 = c1 * d2 - c2 * d1, t13 = c1 * d3 - c3 * d1, t23 = c2 * d3 - c3 * d2;
        double det = s01 * t23 - s02 * t13 + s03 * t12 + s12 * t03 - s13 * t02 + s23 * t01;
        double u01 = fabs(a0 * b1) + fabs(a1 * b0), u02 = fabs(a0 * b2) + fabs(a2 * b0);
        double u03 = fabs(a0 * b3) + fabs(a3 * b0), u12 = fabs(a1 * b2) + fabs(a2 * b1);
        double u13 = fabs(a1 * b3) + fabs(a3 * b1), u23 = fabs(a2 * b3) + fabs(a3 * b2);
        double v01 = fabs(c0 * d1) + fabs(c1 * d0), v02 = fabs(c0 * d2) + fabs(c2 * d0);
        double v03 = fabs(c0 * d3) + fabs(c3 * d0), v12 = fabs(c1 * d2) + fabs(c2 * d1);
        double v13 = fabs(c1 * d3) + fabs(c3 * d1), v23 = fabs(c2 * d3) + fabs(c3 * d2);
        double perm = u01 * v23 + u02 * v13 + u03 * v12 + u12 * v03 + u13 * v02 + u23 * v01;
        if (fabs(det) > k->rel * perm + k->abs_) {
            k->n_filtered++;
            return det > 0 ? 1 : -1;
        }
    }
    return exact(k, DET4, p, q, r, s);
}

/* Sign of plane s at the explicit homogeneous point pt (W > 0). */
static int dot_sign(Kern *k, i64 s, i64 pt)
{
    if (k->F[s] && k->G[pt]) {
        const double *A = k->P + 4 * s, *H = k->Q + 4 * pt;
        double t0 = A[0] * H[0], t1 = A[1] * H[1], t2 = A[2] * H[2], t3 = A[3] * H[3];
        double val = t0 + t1 + t2 + t3;
        if (fabs(val) > k->rel * (fabs(t0) + fabs(t1) + fabs(t2) + fabs(t3)) + k->abs_) {
            k->n_filtered++;
            return val > 0 ? 1 : -1;
        }
    }
    return exact(k, DOT, s, pt, -1, -1);
}

/* ------------------------------------------------------------------------ bit sets */
static inline int has(const Kern *k, i64 slot, i64 s)
{
    return (int)((k->SB[slot * k->nw + (s >> 6)] >> (s & 63)) & 1u);
}

static inline void set_bit(Kern *k, i64 slot, i64 s)
{
    k->SB[slot * k->nw + (s >> 6)] |= (u64)1 << (s & 63);
}

static inline int lowest_bit(u64 x)
{
#if defined(__GNUC__) || defined(__clang__)
    return __builtin_ctzll(x);
#else
    int n = 0;
    while (!(x & 1u)) {
        x >>= 1;
        n++;
    }
    return n;
#endif
}

/* The first two planes common to the bit sets of slots x and y, or -1 when fewer than two
 * (then the two vertices are not joined by an edge). */
static void two_common(const Kern *k, i64 x, i64 y, i64 *a, i64 *b)
{
    const u64 *A = k->SB + x * k->nw, *B = k->SB + y * k->nw;
    i64 first = -1;
    for (int w = 0; w < k->nw; w++) {
        u64 m = A[w] & B[w];
        while (m) {
            i64 plane = (i64)w * 64 + lowest_bit(m);
            if (first >= 0) {
                *a = first;
                *b = plane;
                return;
            }
            first = plane;
            m &= m - 1;
        }
    }
    *a = -1;
    *b = -1;
}

/* Side of plane s at the vertex in slot (0 when s is one of its supporting planes). */
static int vsign(Kern *k, i64 slot, i64 s)
{
    if (has(k, slot, s))
        return 0;
    const i64 *v = k->VT + 4 * k->SV[slot];
    return det4_sign(k, v[0], v[1], v[2], s) * (int)v[3];
}

/* ------------------------------------------------------------------------ pieces */
#define PRK(p, j) (k->PR[6 * (p) + (j)])
#define FAF(f, j) (k->FA[5 * (f) + (j)])

static i64 facet_index(const Kern *k, i64 p, i64 s)
{
    for (i64 f = PRK(p, 2); f < PRK(p, 3); f++)
        if (FAF(f, 0) == s)
            return f;
    return -1;
}

static i64 new_piece(Kern *k, i64 s0, i64 s1, i64 f0, i64 f1, i64 orig, i64 root)
{
    if (room(k, 0, 0, 0, 0, 1) < 0)
        return -1;
    i64 p = k->npc++;
    i64 *r = k->PR + 6 * p;
    r[0] = s0, r[1] = s1, r[2] = f0, r[3] = f1, r[4] = orig, r[5] = root;
    return p;
}

static void copy_slot(Kern *k, i64 dst, i64 src)
{
    k->SV[dst] = k->SV[src];
    memcpy(k->SB + dst * k->nw, k->SB + src * k->nw, sizeof(u64) * (size_t)k->nw);
}

/* Does facet f's stored ring (ccw in its plane's projection) run counter-clockwise seen from
 * outside the piece? */
static int outward(const Kern *k, i64 f)
{
    return (k->PS[FAF(f, 0)] > 0) == (FAF(f, 1) < 0);
}

/* The ring of the new facet g on plane s of the piece with slots [start, c) and facets
 * [f0, g): its vertices are those on s; two are consecutive when they share one of the other
 * facets. The direction runs its first edge opposite to the neighbouring facet's, both seen
 * from outside. */
static void new_ring(Kern *k, i64 g, i64 f0, i64 start, i64 c, i64 s, i64 side, i64 *on)
{
    i64 m = 0;
    for (i64 x = start; x < c; x++)
        if (has(k, x, s))
            on[m++] = x - start;
    i64 r = k->nr;
    k->RG[r] = on[0];
    i64 prev = -1, here = on[0], first_facet = -1;
    for (i64 step = 1; step < m; step++) {
        i64 nxt = -1;
        for (i64 y = 0; y < m && nxt < 0; y++) {
            i64 cand = on[y];
            if (cand == here || cand == prev)
                continue;
            for (i64 f = f0; f < g; f++) {
                i64 q = FAF(f, 0);
                if (has(k, start + here, q) && has(k, start + cand, q)) {
                    nxt = cand;
                    if (step == 1)
                        first_facet = f;
                    break;
                }
            }
        }
        k->RG[r + step] = nxt;
        prev = here;
        here = nxt;
    }
    i64 u = k->RG[r], w = k->RG[r + 1];
    i64 q0 = FAF(first_facet, 3), ql = FAF(first_facet, 4);
    int forward = 0;
    for (i64 x = 0; x < ql; x++)
        if (k->RG[q0 + x] == u && k->RG[q0 + (x + 1) % ql] == w) {
            forward = 1;
            break;
        }
    int q_out_uw = forward == outward(k, first_facet);
    int stored_outward = (k->PS[s] > 0) == (side < 0);
    if (q_out_uw == stored_outward) {
        /* the stored ring must run w -> u: reverse all but the first */
        i64 lo = r + 1, hi = r + m - 1;
        while (lo < hi) {
            i64 t = k->RG[lo];
            k->RG[lo] = k->RG[hi];
            k->RG[hi] = t;
            lo++, hi--;
        }
    }
    FAF(g, 3) = r;
    FAF(g, 4) = m;
    k->nr = r + m;
}

/* The two halves (positive, negative side of the oriented plane orient * s) of piece p, which
 * the plane crosses; sg the oriented signs at its vertices. As ConvexPiece.split: new vertices
 * first (in the order of the vertex pairs), then the kept ones in order; the parent's facets
 * that keep three vertices, in order, then the new one. Returns -1 on error. */
static int split(Kern *k, i64 p, i64 s, i64 orient, const i64 *sg, i64 *plus, i64 *minus)
{
    i64 a0 = PRK(p, 0), n = PRK(p, 1) - a0;
    i64 *scratch = malloc(sizeof(i64) * (size_t)(n * n + n + 1));
    if (scratch == NULL) {
        PyErr_NoMemory();
        k->err = 1;
        return -1;
    }
    i64 *newat = scratch, *index = newat + n * n, *pairs = NULL;
    int rc = -1;
    for (i64 x = 0; x < n * n; x++)
        newat[x] = -1;
    /* the new vertices, numbered in the order of the vertex pairs (i < j) they lie between */
    i64 m0 = 0, a, b;
    for (i64 i = 0; i < n; i++) {
        if (sg[i] == 0)
            continue;
        for (i64 j = i + 1; j < n; j++) {
            if (sg[j] == 0 || sg[j] == sg[i])
                continue;
            two_common(k, a0 + i, a0 + j, &a, &b);
            if (a >= 0) {
                newat[i * n + j] = newat[j * n + i] = m0;
                m0++;
            }
        }
    }
    pairs = malloc(sizeof(i64) * (size_t)(3 * m0 + n + 2));
    if (pairs == NULL) {
        PyErr_NoMemory();
        k->err = 1;
        free(scratch);
        return -1;
    }
    i64 *on = pairs + 2 * m0;
    for (i64 i = 0; i < n; i++)
        for (i64 j = i + 1; j < n; j++)
            if (newat[i * n + j] >= 0) {
                pairs[2 * newat[i * n + j]] = i;
                pairs[2 * newat[i * n + j] + 1] = j;
            }
    i64 nf0 = PRK(p, 3) - PRK(p, 2), nring = 0;
    for (i64 f = PRK(p, 2); f < PRK(p, 3); f++)
        nring += FAF(f, 4);
    if (room(k, 3 * m0 + 2 * n, 2 * (nf0 + 1), m0, 2 * (2 * nring + n + m0), 2) < 0)
        goto done;
    i64 v0 = k->nv, slot0 = k->ns;
    for (i64 e = 0; e < m0; e++) {
        i64 i = pairs[2 * e], j = pairs[2 * e + 1];
        two_common(k, a0 + i, a0 + j, &a, &b);
        i64 *v = k->VT + 4 * (v0 + e);
        v[0] = a, v[1] = b, v[2] = s;
        v[3] = det3_sign(k, a, b, s);
        k->SV[slot0 + e] = v0 + e;
        u64 *dst = k->SB + (slot0 + e) * k->nw;
        const u64 *A = k->SB + (a0 + i) * k->nw, *B = k->SB + (a0 + j) * k->nw;
        for (int w = 0; w < k->nw; w++)
            dst[w] = A[w] & B[w];
        set_bit(k, slot0 + e, s);
    }
    if (k->err)
        goto done;
    k->nv += m0;
    k->ns += m0;
    i64 halves[2];
    for (int h = 0; h < 2; h++) {
        i64 sgn = h == 0 ? 1 : -1;
        i64 start = k->ns;
        for (i64 e = 0; e < m0; e++)
            copy_slot(k, start + e, slot0 + e);
        i64 c = start + m0;
        for (i64 i = 0; i < n; i++) {
            index[i] = -1;
            if (sg[i] == 0 || sg[i] == sgn) {
                index[i] = c - start;
                copy_slot(k, c, a0 + i);
                if (sg[i] == 0)
                    set_bit(k, c, s);
                c++;
            }
        }
        k->ns = c;
        i64 f0 = k->nf, g = f0;
        for (i64 f = PRK(p, 2); f < PRK(p, 3); f++) {
            i64 q = FAF(f, 0), cnt = 0;
            for (i64 x = start; x < c && cnt < 3; x++)
                cnt += has(k, x, q);
            if (cnt < 3)
                continue;
            i64 r0 = FAF(f, 3), rl = FAF(f, 4), r = k->nr;
            for (i64 x = 0; x < rl; x++) {
                i64 u = k->RG[r0 + x], w = k->RG[r0 + (x + 1) % rl];
                if (index[u] >= 0)
                    k->RG[r++] = index[u];
                if (sg[u] * sg[w] < 0)
                    k->RG[r++] = newat[u * n + w];
            }
            i64 *fa = k->FA + 5 * g;
            fa[0] = q, fa[1] = FAF(f, 1), fa[2] = FAF(f, 2), fa[3] = k->nr, fa[4] = r - k->nr;
            k->nr = r;
            g++;
        }
        i64 side = sgn * orient;
        FAF(g, 0) = s, FAF(g, 1) = side, FAF(g, 2) = 0;
        new_ring(k, g, f0, start, c, s, side, on);
        g++;
        k->nf = g;
        halves[h] = new_piece(k, start, c, f0, g, -1, PRK(p, 5));
        if (halves[h] < 0)
            goto done;
    }
    *plus = halves[0];
    *minus = halves[1];
    rc = 0;
done:
    free(pairs);
    free(scratch);
    return rc;
}

/* Piece p with facet slot f marked covered (a new record sharing p's vertex slots). */
static i64 with_covered(Kern *k, i64 p, i64 f)
{
    i64 nf = PRK(p, 3) - PRK(p, 2);
    if (room(k, 0, nf, 0, 0, 1) < 0)
        return -1;
    i64 g = k->nf;
    memcpy(k->FA + 5 * g, k->FA + 5 * PRK(p, 2), sizeof(i64) * 5 * (size_t)nf);
    FAF(g + f - PRK(p, 2), 2) = 1;
    k->nf += nf;
    return new_piece(k, PRK(p, 0), PRK(p, 1), g, g + nf, PRK(p, 4), PRK(p, 5));
}

typedef struct {
    i64 t, tori;
    const i64 *eidx, *eori;
    i64 ne;
    const i64 *prism, *porient;
    i64 npr;
    const i64 *tpts;
    i64 ntp;
} Poly;

/* Is every vertex of piece p on plane t on the closed inner side of every prism plane? */
static int inside_all(Kern *k, i64 p, const Poly *y)
{
    for (i64 x = PRK(p, 0); x < PRK(p, 1); x++) {
        if (!has(k, x, y->t))
            continue;
        for (i64 j = 0; j < y->npr; j++) {
            if (y->porient[j] * vsign(k, x, y->prism[j]) < 0)
                return 0;
            if (k->err)
                return 0;
        }
    }
    return 1;
}

/* Split piece p (with a facet on the polygon's plane) by the splitting edge planes until that
 * facet is wholly inside or outside the polygon; the pieces, the inside ones marked covered,
 * are appended to out. */
static int refine_by_edges(Kern *k, i64 p, const Poly *y, ivec *out)
{
    ivec stack = {0}, nxt = {0}, sg = {0};
    int rc = -1;
    if (ivec_push(k, &stack, p) < 0)
        goto done;
    for (i64 j = 0; j < y->ne; j++) {
        i64 e = y->eidx[j];
        if (e < 0)
            continue;
        i64 o = y->eori[j];
        nxt.n = 0;
        for (i64 u = 0; u < stack.n; u++) {
            i64 q = stack.d[u], a0 = PRK(q, 0), a1 = PRK(q, 1);
            int pos = 0, neg = 0;
            for (i64 x = a0; x < a1; x++)
                if (has(k, x, y->t)) {
                    int v = (int)o * vsign(k, x, e);
                    pos |= v > 0;
                    neg |= v < 0;
                }
            if (k->err)
                goto done;
            if (pos && neg) {
                sg.n = 0;
                for (i64 x = a0; x < a1; x++)
                    if (ivec_push(k, &sg, o * vsign(k, x, e)) < 0)
                        goto done;
                i64 plus, minus;
                if (k->err || split(k, q, e, o, sg.d, &plus, &minus) < 0)
                    goto done;
                if (ivec_push(k, &nxt, plus) < 0 || ivec_push(k, &nxt, minus) < 0)
                    goto done;
            } else if (ivec_push(k, &nxt, q) < 0) {
                goto done;
            }
        }
        ivec t = stack;
        stack = nxt;
        nxt = t;
    }
    for (i64 u = 0; u < stack.n; u++) {
        i64 q = stack.d[u];
        i64 f = facet_index(k, q, y->t);
        if (f >= 0 && FAF(f, 2) == 0 && inside_all(k, q, y) && !k->err)
            q = with_covered(k, q, f);
        if (k->err || q < 0 || ivec_push(k, out, q) < 0)
            goto done;
    }
    rc = 0;
done:
    free(stack.d);
    free(nxt.d);
    free(sg.d);
    return rc;
}

/* Do the section of piece p by plane t (or its facet there) and the polygon have no overlap
 * of positive area? The separating axis test of the reference over the section's vertices
 * (vertices on the plane, crossings of the edges the plane crosses) and the polygon's. */
static int apart(Kern *k, i64 p, const i64 *sg, const Poly *y)
{
    i64 a0 = PRK(p, 0), a1 = PRK(p, 1), t = y->t, a, b;
    for (i64 j = 0; j < y->npr; j++) {
        i64 pr = y->prism[j], po = y->porient[j];
        int sep = 1;
        for (i64 x = a0; x < a1 && sep; x++)
            if (sg[x - a0] == 0 && po * vsign(k, x, pr) > 0)
                sep = 0;
        if (sep) {
            for (i64 x = a0; x < a1 && sep; x++) {
                if (sg[x - a0] <= 0)
                    continue;
                for (i64 z = a0; z < a1; z++) {
                    if (sg[z - a0] >= 0)
                        continue;
                    two_common(k, x, z, &a, &b);
                    if (a < 0 || pr == a || pr == b || pr == t)
                        continue;
                    int w = det3_sign(k, a, b, t);
                    if (po * w * det4_sign(k, a, b, t, pr) > 0) {
                        sep = 0;
                        break;
                    }
                }
            }
        }
        if (k->err)
            return 0;
        if (sep)
            return 1;
    }
    for (i64 f = PRK(p, 2); f < PRK(p, 3); f++) {
        i64 q = FAF(f, 0);
        if (q == t)
            continue;
        int sep = 1;
        for (i64 j = 0; j < y->ntp; j++)
            if (FAF(f, 1) * dot_sign(k, q, y->tpts[j]) > 0) {
                sep = 0;
                break;
            }
        if (k->err)
            return 0;
        if (sep)
            return 1;
    }
    return 0;
}

/* Refine piece p by one polygon, appending the results to out; as insert_triangle. Returns 1
 * when touched, 0 when the polygon does not meet the piece in 2D, -1 on error. */
static int insert(Kern *k, i64 p, const Poly *y, ivec *out)
{
    for (i64 j = 0; j < y->ne; j++) {
        i64 e = y->eidx[j];
        if (e >= 0 && e != y->t) {
            i64 f = facet_index(k, p, e);
            if (f >= 0 && (y->eori[j] > 0 ? FAF(f, 1) : -FAF(f, 1)) < 0)
                return 0;
        }
    }
    i64 a0 = PRK(p, 0), a1 = PRK(p, 1);
    i64 *sg = malloc(sizeof(i64) * (size_t)(a1 - a0 + 1));
    if (sg == NULL) {
        PyErr_NoMemory();
        k->err = 1;
        return -1;
    }
    int pos = 0, neg = 0, rc = -1;
    for (i64 x = a0; x < a1; x++) {
        i64 v = y->tori * vsign(k, x, y->t);
        sg[x - a0] = v;
        pos |= v > 0;
        neg |= v < 0;
    }
    if (k->err)
        goto done;
    int crossed = pos && neg;
    if (!crossed && facet_index(k, p, y->t) < 0) {
        rc = 0;
        goto done;
    }
    int ap = apart(k, p, sg, y);
    if (k->err)
        goto done;
    if (ap) {
        rc = 0;
        goto done;
    }
    if (!crossed) {
        rc = refine_by_edges(k, p, y, out) < 0 ? -1 : 1;
        goto done;
    }
    i64 plus, minus;
    if (split(k, p, y->t, y->tori, sg, &plus, &minus) < 0)
        goto done;
    if (refine_by_edges(k, plus, y, out) < 0 || refine_by_edges(k, minus, y, out) < 0)
        goto done;
    rc = 1;
done:
    free(sg);
    return rc;
}

/* ------------------------------------------------------------------------ Python interface */
typedef struct {
    Py_buffer b;
    int held;
} buf_t;

static int get(PyObject *obj, buf_t *out, Py_ssize_t item, int writable, const char *name)
{
    if (PyObject_GetBuffer(obj, &out->b, writable ? PyBUF_WRITABLE | PyBUF_C_CONTIGUOUS
                                                  : PyBUF_C_CONTIGUOUS) < 0)
        return -1;
    out->held = 1;
    if (out->b.len % item != 0) {
        PyErr_Format(PyExc_ValueError, "%s: %zd bytes is not a whole number of items", name,
                     out->b.len);
        return -1;
    }
    return 0;
}

static void release(buf_t *bufs, int n)
{
    for (int i = 0; i < n; i++)
        if (bufs[i].held)
            PyBuffer_Release(&bufs[i].b);
}

static PyObject *as_bytes(const void *p, i64 n, size_t item)
{
    return PyBytes_FromStringAndSize((const char *)p, (Py_ssize_t)((size_t)n * item));
}

static void kern_free(Kern *k)
{
    free(k->VT);
    free(k->SV);
    free(k->SB);
    free(k->FA);
    free(k->RG);
    free(k->PR);
    free(k->kn);
}

/* Load a pool from an input buffer. */
static int load(void **dst, i64 *cap, const buf_t *src, size_t item, i64 *count, i64 width)
{
    i64 n = (i64)(src->b.len / (Py_ssize_t)item);
    if (grow(dst, cap, n > 0 ? n : 1, item) < 0)
        return -1;
    memcpy(*dst, src->b.buf, (size_t)src->b.len);
    *count = n / width;
    return 0;
}

enum {
    A_P, A_F, A_PS, A_Q, A_G, A_BND, A_VT, A_SV, A_SB, A_FA, A_RG, A_PR, A_CELL, A_MAT,
    A_IPL, A_IOR, A_ICE, A_EPT, A_EID, A_EOR, A_RPT, A_RID, A_ROR, A_TPT, A_TPS, N_ARGS
};

static const char *const ARG_NAMES[N_ARGS] = {
    "P", "F", "PS", "Q", "G", "BND", "VT", "SV", "SB", "FA", "RG", "PR", "cells", "material",
    "ins_plane", "ins_orient", "ins_cell", "e_ptr", "e_idx", "e_ori", "r_ptr", "r_idx",
    "r_ori", "t_ptr", "t_pts"};

static const Py_ssize_t ARG_ITEM[N_ARGS] = {
    8, 1, 8, 8, 1, 8, 8, 8, 8, 8, 8, 8, 8, 1, 8, 8, 8, 8, 8, 8, 8, 8, 8, 8, 8};

PyDoc_STRVAR(refine_doc,
"refine(P, F, PS, Q, G, BND, exact_sign, nw, VT, SV, SB, FA, RG, PR, cells, material,\n"
"       ins_plane, ins_orient, ins_cell, e_ptr, e_idx, e_ori, r_ptr, r_idx, r_ori,\n"
"       t_ptr, t_pts)\n"
"\n"
"Insert the polygons into the pieces PR (all live, in order, with their cells).\n"
"\n"
"Per insertion m: its plane ins_plane[m] with orientation ins_orient[m], the cell it goes\n"
"into, its splitting edge planes (-1: none) and orientations, its prism planes and\n"
"orientations and its vertices (rows of Q), as CSR ranges. exact_sign(kind, a, b, c, d) is\n"
"called for every sign the filter cannot certify (kinds 3: det of three normals, 4: det of\n"
"four planes, 5: plane a at point b). Vertices whose VT[v, 3] is 0 get the sign of their\n"
"normals' determinant first.\n"
"\n"
"Returns (touched, VT, SV, SB, FA, RG, PR, ORD, OCELL, n_filtered, n_exact): the pools as\n"
"bytes (int64; SB uint64), the live pieces and their cells.");

static PyObject *py_refine(PyObject *self, PyObject *args)
{
    PyObject *obj[N_ARGS], *cb;
    int nw;
    buf_t B[N_ARGS];
    memset(B, 0, sizeof(B));
    if (!PyArg_ParseTuple(args, "OOOOOOOiOOOOOOOOOOOOOOOOOOO", &obj[A_P], &obj[A_F],
                          &obj[A_PS], &obj[A_Q], &obj[A_G], &obj[A_BND], &cb, &nw, &obj[A_VT],
                          &obj[A_SV], &obj[A_SB], &obj[A_FA], &obj[A_RG], &obj[A_PR],
                          &obj[A_CELL], &obj[A_MAT], &obj[A_IPL], &obj[A_IOR], &obj[A_ICE],
                          &obj[A_EPT], &obj[A_EID], &obj[A_EOR], &obj[A_RPT], &obj[A_RID],
                          &obj[A_ROR], &obj[A_TPT], &obj[A_TPS]))
        return NULL;
    if (!PyCallable_Check(cb) || nw < 1) {
        PyErr_SetString(PyExc_TypeError, "exact_sign must be callable and nw >= 1");
        return NULL;
    }
    for (int i = 0; i < N_ARGS; i++)
        if (get(obj[i], &B[i], ARG_ITEM[i], 0, ARG_NAMES[i]) < 0) {
            release(B, N_ARGS);
            return NULL;
        }
    Kern kk;
    memset(&kk, 0, sizeof(kk));
    Kern *k = &kk;
    PyObject *result = NULL;
    ivec ord = {0}, ocell = {0}, ord2 = {0}, ocell2 = {0}, out = {0};
    const double *bnd = B[A_BND].b.buf;
    k->P = B[A_P].b.buf, k->F = B[A_F].b.buf, k->PS = B[A_PS].b.buf;
    k->np = (i64)B[A_F].b.len;
    k->Q = B[A_Q].b.buf, k->G = B[A_G].b.buf, k->nq = (i64)B[A_G].b.len;
    k->rel = bnd[0], k->abs_ = bnd[1], k->cb = cb, k->nw = nw;
    if (load((void **)&k->VT, &k->cap_v, &B[A_VT], 8, &k->nv, 4) < 0 ||
        load((void **)&k->SV, &k->cap_s, &B[A_SV], 8, &k->ns, 1) < 0 ||
        load((void **)&k->FA, &k->cap_f, &B[A_FA], 8, &k->nf, 5) < 0 ||
        load((void **)&k->RG, &k->cap_r, &B[A_RG], 8, &k->nr, 1) < 0 ||
        load((void **)&k->PR, &k->cap_p, &B[A_PR], 8, &k->npc, 6) < 0)
        goto fail;
    if (B[A_SB].b.len != (Py_ssize_t)(8 * k->ns * nw)) {
        PyErr_SetString(PyExc_ValueError, "SB must hold nw words per vertex slot");
        goto fail;
    }
    k->SB = malloc((size_t)(k->cap_s * nw) * sizeof(u64));
    if (k->SB == NULL) {
        PyErr_NoMemory();
        goto fail;
    }
    memcpy(k->SB, B[A_SB].b.buf, (size_t)B[A_SB].b.len);
    i64 nins = (i64)(B[A_IPL].b.len / 8);
    const i64 *ipl = B[A_IPL].b.buf, *ior = B[A_IOR].b.buf, *ice = B[A_ICE].b.buf;
    const i64 *ept = B[A_EPT].b.buf, *eid = B[A_EID].b.buf, *eor = B[A_EOR].b.buf;
    const i64 *rpt = B[A_RPT].b.buf, *rid = B[A_RID].b.buf, *ror = B[A_ROR].b.buf;
    const i64 *tpt = B[A_TPT].b.buf, *tps = B[A_TPS].b.buf;
    const i64 *cells = B[A_CELL].b.buf;
    const uint8_t *material = B[A_MAT].b.buf;
    i64 nmat = (i64)B[A_MAT].b.len;
    for (i64 v = 0; v < k->nv; v++)
        if (k->VT[4 * v + 3] == 0) {
            k->VT[4 * v + 3] = det3_sign(k, k->VT[4 * v], k->VT[4 * v + 1], k->VT[4 * v + 2]);
            if (k->err)
                goto fail;
        }
    for (i64 p = 0; p < k->npc; p++)
        if (ivec_push(k, &ord, p) < 0 || ivec_push(k, &ocell, cells[p]) < 0)
            goto fail;
    int touched = 0;
    for (i64 m = 0; m < nins; m++) {
        i64 cell = ice[m];
        if (cell < 0 || cell >= nmat || !material[cell])
            continue;
        Poly y = {ipl[m], ior[m], eid + ept[m], eor + ept[m], ept[m + 1] - ept[m],
                  rid + rpt[m], ror + rpt[m], rpt[m + 1] - rpt[m], tps + tpt[m],
                  tpt[m + 1] - tpt[m]};
        ord2.n = ocell2.n = 0;
        int changed = 0;
        for (i64 i = 0; i < ord.n; i++) {
            i64 p = ord.d[i];
            if (ocell.d[i] == cell) {
                out.n = 0;
                int got = insert(k, p, &y, &out);
                if (got < 0 || k->err)
                    goto fail;
                if (got) {
                    changed = 1;
                    for (i64 x = 0; x < out.n; x++)
                        if (ivec_push(k, &ord2, out.d[x]) < 0 || ivec_push(k, &ocell2, cell) < 0)
                            goto fail;
                    continue;
                }
            }
            if (ivec_push(k, &ord2, p) < 0 || ivec_push(k, &ocell2, ocell.d[i]) < 0)
                goto fail;
        }
        if (changed) {
            ivec t = ord;
            ord = ord2, ord2 = t;
            t = ocell, ocell = ocell2, ocell2 = t;
            touched = 1;
        }
    }
    result = Py_BuildValue("(iNNNNNNNNLL)", touched, as_bytes(k->VT, 4 * k->nv, 8),
                           as_bytes(k->SV, k->ns, 8), as_bytes(k->SB, k->ns * nw, 8),
                           as_bytes(k->FA, 5 * k->nf, 8), as_bytes(k->RG, k->nr, 8),
                           as_bytes(k->PR, 6 * k->npc, 8), as_bytes(ord.d, ord.n, 8),
                           as_bytes(ocell.d, ocell.n, 8), (long long)k->n_filtered,
                           (long long)k->n_exact);
fail:
    free(ord.d), free(ocell.d), free(ord2.d), free(ocell2.d), free(out.d);
    kern_free(k);
    release(B, N_ARGS);
    if (result == NULL && !PyErr_Occurred())
        PyErr_SetString(PyExc_RuntimeError, "ckernel.refine failed");
    return result;
}

PyDoc_STRVAR(sign_doc,
"sign(P, F, Q, G, BND, exact_sign, kind, a, b, c, d) -> (sign, decided_in_float)\n"
"\n"
"One predicate of the kernel (kinds 3: det of the normals of planes a, b, c; 4: det of\n"
"planes a, b, c, d; 5: plane a at point b), as the kernel decides it: by the float filter\n"
"when its bound certifies the sign, else by exact_sign(kind, a, b, c, d).");

static PyObject *py_sign(PyObject *self, PyObject *args)
{
    PyObject *obj[5], *cb;
    long long kind, a, b, c, d;
    buf_t B[5];
    memset(B, 0, sizeof(B));
    if (!PyArg_ParseTuple(args, "OOOOOOLLLLL", &obj[0], &obj[1], &obj[2], &obj[3], &obj[4],
                          &cb, &kind, &a, &b, &c, &d))
        return NULL;
    static const Py_ssize_t item[5] = {8, 1, 8, 1, 8};
    static const char *const name[5] = {"P", "F", "Q", "G", "BND"};
    for (int i = 0; i < 5; i++)
        if (get(obj[i], &B[i], item[i], 0, name[i]) < 0) {
            release(B, 5);
            return NULL;
        }
    Kern kk;
    memset(&kk, 0, sizeof(kk));
    const double *bnd = B[4].b.buf;
    kk.P = B[0].b.buf, kk.F = B[1].b.buf, kk.np = (i64)B[1].b.len;
    kk.Q = B[2].b.buf, kk.G = B[3].b.buf, kk.nq = (i64)B[3].b.len;
    kk.rel = bnd[0], kk.abs_ = bnd[1], kk.cb = cb;
    int ok = a >= 0 && a < kk.np && (kind == DOT ? b >= 0 && b < kk.nq
                                                 : b >= 0 && b < kk.np && c >= 0 && c < kk.np
                                                   && (kind == DET3 || (d >= 0 && d < kk.np)));
    int sg = 0;
    if (!ok || (kind != DET3 && kind != DET4 && kind != DOT))
        PyErr_SetString(PyExc_ValueError, "sign: bad kind or index");
    else if (kind == DET3)
        sg = det3_sign(&kk, a, b, c);
    else if (kind == DET4)
        sg = det4_sign(&kk, a, b, c, d);
    else
        sg = dot_sign(&kk, a, b);
    free(kk.kn);
    release(B, 5);
    if (PyErr_Occurred())
        return NULL;
    return Py_BuildValue("(iO)", sg, kk.n_filtered ? Py_True : Py_False);
}

static PyMethodDef methods[] = {
    {"refine", py_refine, METH_VARARGS, refine_doc},
    {"sign", py_sign, METH_VARARGS, sign_doc},
    {NULL, NULL, 0, NULL},
};

static struct PyModuleDef module = {
    PyModuleDef_HEAD_INIT, "ckernel",
    "The compiled plane-based refinement kernel of cutfem (see ckernel.c).", -1, methods,
};

PyMODINIT_FUNC PyInit_ckernel(void)
{
    return PyModule_Create(&module);
}
