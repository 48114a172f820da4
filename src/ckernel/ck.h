/* The compiled plane-based cutting kernel of cutfem: shared types and the certified predicates.
 *
 * See docs/method.md, "The compiled kernel". Every plane a tetrahedron's refinement meets is an
 * index into the mesh's global plane table (cutfem.geometry.plane_table); a task (one
 * tetrahedron) numbers the planes it uses locally, and a vertex is three independent local
 * planes. Every decision is the sign of a small determinant of plane rows, decided in float64
 * when a certified bound allows and by the exact Python callback otherwise.
 *
 * Floating point: the bounds assume every operation rounds once to nearest (no contraction
 * into fused multiply-adds, no extended precision); setup.py compiles with -ffp-contract=off.
 */
#ifndef CUTFEM_CK_H
#define CUTFEM_CK_H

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
typedef int32_t i32;
typedef uint64_t u64;

/* Kinds of exact query (the callback's first argument). */
enum { Q_DET3 = 3, Q_DET4 = 4, Q_DOT = 5, Q_CENTROID = 6 };

typedef struct {
    i64 *d;
    i64 n, cap;
} ivec;

typedef struct {
    i64 key[5];
    int sign; /* 0: empty slot; else the sign + 2 */
} known_t;

/* The read-only inputs shared by every task of a batch. */
typedef struct {
    const double *P;   /* global plane rows, scaled (n, 4) */
    const uint8_t *F;  /* may the filter use the row? */
    const i64 *PS;     /* sign of the normal component the plane's 2D projection drops */
    const double *D;   /* double-double rows (n, 8): hi[4], lo[4] (volumes) */
    i64 np;
    const double *Q;   /* explicit points of the batch's polygons (nq, 4), W > 0 */
    const uint8_t *G;
    i64 nq;
    double rel, abs_;  /* the filter's bound */
    PyObject *cb;      /* exact(kind, args) -> sign, with global plane ids */
    double box_m[2];   /* added to the certified box radii (refinement, facets): 0; tests
                        * make them negative to check that a box too small is caught */
    /* Incidences by construction: for global plane g < ni, IX[IP[g]:IP[g+1]] are the batch
     * points (sorted) that g was built through. Planes sharing such a point meet there
     * exactly, so a determinant of four of them, or one of them at that point, is 0 with no
     * arithmetic (closed soups ask this for every shared vertex). ni = 0: none known. */
    const i64 *IP, *IX;
    i64 ni;
    double dd_bound;   /* multiplier of the double-double det4 stage's bound (volume.c): 1;
                        * 0: the stage is off (no double-double rows); tests make it < 0 */
} Table;

/* One task: the refinement of one tetrahedron's pieces. */
typedef struct {
    const Table *T;
    int threaded;      /* take the GIL around the callback */
    int err;           /* an error is pending: unwind */
    PyObject *exc[3];  /* the error, fetched when it happened in a worker thread */
    i64 n_filtered, n_exact, n_zero;   /* signs: by the filter, by the callback, 0 by
                                         * construction */
    known_t *kn;
    i64 kn_cap, kn_n;
    /* local planes: global ids, gathered rows, and the map back */
    i64 *pl;
    i64 npl, cap_pl;
    double *LP;
    uint8_t *LF;
    i64 *LPS;
    i64 *hmap;         /* open addressing: global id -> local id + 1 (0: empty) */
    i64 hcap;
    /* pools */
    int nw;
    i64 *VT;  i64 nv, cap_v;              /* 4 per vertex: defining planes, sign of det3 */
    i64 *SV;  u64 *SB;  i64 ns, cap_s;    /* slot: vertex id; nw words of plane bits */
    i64 *FA;  i64 nf, cap_f;              /* 5 per facet: plane, side, covered, ring, length */
    i64 *RG;  i64 nr, cap_r;
    i64 *PR;  i64 npc, cap_p;             /* 6 per piece: slots, facets, input index, root */
    double *VB; i64 cap_vb;               /* 7 per vertex: state (0 unknown, 1 box, 2 none),
                                           * then a certified box lo[3], hi[3] (boxes.c) */
    double *PB; i64 cap_pb;               /* 7 per piece: the same, of its vertices */
} Kern;

/* ------------------------------------------------------------------------ memory */
int ck_grow(void **ptr, i64 *cap, i64 need, size_t item);
int ck_push(Kern *k, ivec *v, i64 x);
int ck_room(Kern *k, i64 slots, i64 facets, i64 verts, i64 rings, i64 pieces);
void ck_fail_nomem(Kern *k);
void ck_free(Kern *k);

/* ------------------------------------------------------------------------ local planes */
i64 ck_local(Kern *k, i64 g);          /* local id of global plane g, added when new */
int ck_set_width(Kern *k, int nw);     /* re-pack the bit sets to nw words per slot */

/* ------------------------------------------------------------------------ exact fallback */
int ck_exact(Kern *k, i64 kind, i64 a, i64 b, i64 c, i64 d);
int ck_exact_args(Kern *k, PyObject *args);   /* steals args */

/* ------------------------------------------------------------------------ predicates */
/* Sign of the determinant of the normals of local planes p, q, r. */
static inline int det3_sign(Kern *k, i64 p, i64 q, i64 r)
{
    if (k->LF[p] && k->LF[q] && k->LF[r]) {
        const double *A = k->LP + 4 * p, *B = k->LP + 4 * q, *C = k->LP + 4 * r;
        double a0 = A[0], a1 = A[1], a2 = A[2], b0 = B[0], b1 = B[1], b2 = B[2];
        double c0 = C[0], c1 = C[1], c2 = C[2];
        double det = a0 * (b1 * c2 - b2 * c1) - a1 * (b0 * c2 - b2 * c0)
                     + a2 * (b0 * c1 - b1 * c0);
        double perm = fabs(a0) * (fabs(b1 * c2) + fabs(b2 * c1))
                      + fabs(a1) * (fabs(b0 * c2) + fabs(b2 * c0))
                      + fabs(a2) * (fabs(b0 * c1) + fabs(b1 * c0));
        if (fabs(det) > k->T->rel * perm + k->T->abs_) {
            k->n_filtered++;
            return det > 0 ? 1 : -1;
        }
    }
    return ck_exact(k, Q_DET3, p, q, r, -1);
}

/* det[A; B; C; D] of four rows in float, with its permanent (the error scale). */
static inline double det4_rows(const double *A, const double *B, const double *C,
                               const double *D, double *perm_out)
{
    double a0 = A[0], a1 = A[1], a2 = A[2], a3 = A[3];
    double b0 = B[0], b1 = B[1], b2 = B[2], b3 = B[3];
    double c0 = C[0], c1 = C[1], c2 = C[2], c3 = C[3];
    double d0 = D[0], d1 = D[1], d2 = D[2], d3 = D[3];
    double s01 = a0 * b1 - a1 * b0, s02 = a0 * b2 - a2 * b0, s03 = a0 * b3 - a3 * b0;
    double s12 = a1 * b2 - a2 * b1, s13 = a1 * b3 - a3 * b1, s23 = a2 * b3 - a3 * b2;
    double t01 = c0 * d1 - c1 * d0, t02 = c0 * d2 - c2 * d0, t03 = c0 * d3 - c3 * d0;
    double t12 = c1 * d2 - c2 * d1, t13 = c1 * d3 - c3 * d1, t23 = c2 * d3 - c3 * d2;
    double u01 = fabs(a0 * b1) + fabs(a1 * b0), u02 = fabs(a0 * b2) + fabs(a2 * b0);
    double u03 = fabs(a0 * b3) + fabs(a3 * b0), u12 = fabs(a1 * b2) + fabs(a2 * b1);
    double u13 = fabs(a1 * b3) + fabs(a3 * b1), u23 = fabs(a2 * b3) + fabs(a3 * b2);
    double v01 = fabs(c0 * d1) + fabs(c1 * d0), v02 = fabs(c0 * d2) + fabs(c2 * d0);
    double v03 = fabs(c0 * d3) + fabs(c3 * d0), v12 = fabs(c1 * d2) + fabs(c2 * d1);
    double v13 = fabs(c1 * d3) + fabs(c3 * d1), v23 = fabs(c2 * d3) + fabs(c3 * d2);
    *perm_out = u01 * v23 + u02 * v13 + u03 * v12 + u12 * v03 + u13 * v02 + u23 * v01;
    return s01 * t23 - s02 * t13 + s03 * t12 + s12 * t03 - s13 * t02 + s23 * t01;
}

/* det[p; q; r; s] of four local planes in float, with its permanent (the error scale). */
static inline double det4_float(const Kern *k, i64 p, i64 q, i64 r, i64 s, double *perm_out)
{
    return det4_rows(k->LP + 4 * p, k->LP + 4 * q, k->LP + 4 * r, k->LP + 4 * s, perm_out);
}

/* det3 of the normals of local planes p, q, r in float, with its permanent. */
static inline double det3_float(const Kern *k, i64 p, i64 q, i64 r, double *perm_out)
{
    const double *A = k->LP + 4 * p, *B = k->LP + 4 * q, *C = k->LP + 4 * r;
    double a0 = A[0], a1 = A[1], a2 = A[2], b0 = B[0], b1 = B[1], b2 = B[2];
    double c0 = C[0], c1 = C[1], c2 = C[2];
    *perm_out = fabs(a0) * (fabs(b1 * c2) + fabs(b2 * c1))
                + fabs(a1) * (fabs(b0 * c2) + fabs(b2 * c0))
                + fabs(a2) * (fabs(b0 * c1) + fabs(b1 * c0));
    return a0 * (b1 * c2 - b2 * c1) - a1 * (b0 * c2 - b2 * c0) + a2 * (b0 * c1 - b1 * c0);
}

/* Sign of det[p; q; r; s] of four local planes. */
static inline int det4_sign(Kern *k, i64 p, i64 q, i64 r, i64 s)
{
    if (k->LF[p] && k->LF[q] && k->LF[r] && k->LF[s]) {
        double perm, det = det4_float(k, p, q, r, s, &perm);
        if (fabs(det) > k->T->rel * perm + k->T->abs_) {
            k->n_filtered++;
            return det > 0 ? 1 : -1;
        }
    }
    return ck_exact(k, Q_DET4, p, q, r, s);
}

/* Sign of local plane s at explicit point pt of the batch (W > 0). */
static inline int dot_sign(Kern *k, i64 s, i64 pt)
{
    const Table *T = k->T;
    if (k->LF[s] && T->G[pt]) {
        const double *A = k->LP + 4 * s, *H = T->Q + 4 * pt;
        double t0 = A[0] * H[0], t1 = A[1] * H[1], t2 = A[2] * H[2], t3 = A[3] * H[3];
        double val = t0 + t1 + t2 + t3;
        if (fabs(val) > T->rel * (fabs(t0) + fabs(t1) + fabs(t2) + fabs(t3)) + T->abs_) {
            k->n_filtered++;
            return val > 0 ? 1 : -1;
        }
    }
    return ck_exact(k, Q_DOT, s, pt, -1, -1);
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
static inline void two_common(const Kern *k, i64 x, i64 y, i64 *a, i64 *b)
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

/* Side of local plane s at the vertex in slot (0 when s is one of its supporting planes). */
static inline int vsign(Kern *k, i64 slot, i64 s)
{
    if (has(k, slot, s))
        return 0;
    const i64 *v = k->VT + 4 * k->SV[slot];
    return det4_sign(k, v[0], v[1], v[2], s) * (int)v[3];
}

/* After the arguments of an exact call are built (under the GIL a threaded kernel took in g):
 * keep a failure's exception for the calling thread and release the GIL; 0 on failure, with
 * err set. */
static inline int ck_args_built(Kern *k, PyObject *args, PyGILState_STATE g)
{
    if (args == NULL && k->threaded && k->exc[0] == NULL)
        PyErr_Fetch(&k->exc[0], &k->exc[1], &k->exc[2]);
    if (k->threaded)
        PyGILState_Release(g);
    if (args == NULL)
        k->err = 1;
    return args != NULL;
}

#define PRK(p, j) (k->PR[6 * (p) + (j)])
#define FAF(f, j) (k->FA[5 * (f) + (j)])

/* The edge line through ring vertices u and w of a facet of piece p on plane t is the trace of
 * p's other facet that holds both: its plane, with that facet's side in *side; -1 if none. */
static inline i64 edge_trace(const Kern *k, i64 p, i64 u, i64 w, i64 t, i64 *side)
{
    for (i64 g = PRK(p, 2); g < PRK(p, 3); g++) {
        i64 pl = FAF(g, 0);
        if (pl != t && has(k, u, pl) && has(k, w, pl)) {
            *side = FAF(g, 1);
            return pl;
        }
    }
    return -1;
}

/* ------------------------------------------------------------------------ refinement */
typedef struct {
    i64 t, tori;                /* local plane, orientation */
    const i64 *eidx, *eori;     /* splitting edge planes (local, -1: none) */
    i64 ne;
    const i64 *prism, *porient; /* prism planes (local) */
    i64 npr;
    const i64 *tpts;            /* vertices: points of the batch */
    i64 ntp;
    i64 cell;
    int loose;                  /* an edge without a splitting plane */
} Poly;

i64 ck_facet_index(const Kern *k, i64 p, i64 s);
i64 ck_with_covered(Kern *k, i64 p, i64 f);
int ck_insert(Kern *k, i64 p, const Poly *y, ivec *out);

/* ------------------------------------------------------------------------ boxes */
/* Certified float boxes (boxes.c): each holds the exact point set it stands for. */
int ck_slots_box(Kern *k, i64 base, const i64 *idx, i64 n, double margin, double *box);
int ck_box_side(const Kern *k, i64 s, const double *box);
int ck_insert_rejects(Kern *k, i64 p, const Poly *y);

/* ------------------------------------------------------------------------ cells */
int ck_initial(Kern *k, const i64 *faces, const i64 *sides, int sigma);
int ck_mark_covered(Kern *k, i64 *live, const i64 *cells, i64 nlive, const Poly *ys,
                    i64 nins);
int ck_components(Kern *k, const i64 *live, const i64 *cells, i64 nlive, i64 *labels,
                  i64 *origin, i64 *ncell);
int ck_det4_dd(const Kern *k, i64 a, i64 b, i64 c, i64 d);
int ck_volumes(Kern *k, const i64 *live, const i64 *labels, i64 nlive, i64 ncell, double *out);

#endif
