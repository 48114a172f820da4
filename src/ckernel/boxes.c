/* Certified float boxes of vertices, pieces and facets, and the cheap rejections they allow in
 * the refinement (ck_insert) and in the material components (ck_components); see ck.h.
 *
 * The box of a vertex (the meeting point of local planes a, b, c) holds its exact position.
 * Coordinate i is the value at the vertex of the plane e_i (x_i = 0): by Cramer's rule
 * x_i = det[a; b; c; e_i] / det3(a, b, c) exactly (the expansion of the order-4 determinant
 * along its last row has det3 as the cofactor of the constant term, so det4(a, b, c, s) =
 * det3 * s(x) for every plane s). Both determinants are evaluated in float with the kernel's
 * certified bound (cutfem.geometry.filters: |computed - exact| <= rel * perm + abs, for rows
 * that are the correctly rounded scaled planes and the exact unit rows e_i); with e4, e3 those
 * bounds and q the rounded quotient,
 *   |x_i - q| <= (e4 + |q| (1 + u) e3) / (|d3| - e3) + u |q|     (when |d3| > e3),
 * since d4/d3 - D4/D3 = (d4 (D3 - d3) + d3 (d4 - D4)) / (d3 D3) and |D3| >= |d3| - e3. The
 * radius used is larger (|d3| > 2 e3 required, (1 + 4u) for (1 + u), 2u |q| for u |q|, times
 * (1 + 2^-30) for the rounding of the radius itself), and 2u |q| + 2^-1000 more covers the
 * rounding of q -/+ radius. A vertex whose rows the filter may not use, or whose det3 the
 * bound cannot separate from zero, has no box; then nothing is rejected cheaply.
 *
 * The side of a plane over a box is its value at the box corner that minimises (maximises) it
 * (chosen by the signs of the float coefficients, which are those of the exact plane); that
 * corner is an exact float point, and the value is certified as dot_sign certifies a plane at
 * a point. */
#include "ck.h"

static const double U = 0x1p-53;

/* Record i (7 doubles: state 0 unknown, 1 box, 2 none; lo[3], hi[3]) of a cache that grows
 * with zeroed (unknown) records; NULL when out of memory (then: no box). */
static double *record(double **cache, i64 *cap, i64 i)
{
    if (7 * (i + 1) > *cap) {
        i64 old = *cap, c = old > 0 ? old : 7 * 64;
        while (c < 7 * (i + 1))
            c *= 2;
        double *nb = realloc(*cache, sizeof(double) * (size_t)c);
        if (nb == NULL)
            return NULL;
        memset(nb + old, 0, sizeof(double) * (size_t)(c - old));
        *cache = nb;
        *cap = c;
    }
    return *cache + 7 * i;
}

/* The box of vertex v (lo[3], hi[3]), or NULL when it has none. */
static const double *vertex_box(Kern *k, i64 v)
{
    double *b = record(&k->VB, &k->cap_vb, v);
    if (b == NULL)
        return NULL;
    if (b[0] == 1.0)
        return b + 1;
    if (b[0] == 2.0)
        return NULL;
    b[0] = 2.0;
    const i64 *vt = k->VT + 4 * v;
    i64 a = vt[0], bb = vt[1], c = vt[2];
    if (!(k->LF[a] && k->LF[bb] && k->LF[c]))
        return NULL;
    const double rel = k->T->rel, ab = k->T->abs_;
    double p3, d3 = det3_float(k, a, bb, c, &p3);
    double e3 = rel * p3 + ab;
    if (!(fabs(d3) > 2 * e3) || !(rel >= 0 && ab >= 0))
        return NULL;
    static const double E[3][4] = {{1, 0, 0, 0}, {0, 1, 0, 0}, {0, 0, 1, 0}};
    for (int i = 0; i < 3; i++) {
        double p4, d4 = det4_rows(k->LP + 4 * a, k->LP + 4 * bb, k->LP + 4 * c, E[i], &p4);
        double e4 = rel * p4 + ab, q = d4 / d3, aq = fabs(q);
        double r = ((e4 + aq * (1 + 4 * U) * e3) / (fabs(d3) - e3) + 2 * U * aq)
                   * (1 + 0x1p-30) + 2 * U * aq + 0x1p-1000;
        if (!isfinite(q) || !isfinite(r))
            return NULL;
        b[1 + i] = q - r;
        b[4 + i] = q + r;
    }
    b[0] = 1.0;
    return b + 1;
}

/* The box, grown by margin, of the vertices in slots base + idx[x] (base + x when idx is
 * NULL), x < n; 1, or 0 when one of them has no box. */
int ck_slots_box(Kern *k, i64 base, const i64 *idx, i64 n, double margin, double *box)
{
    for (int i = 0; i < 3; i++)
        box[i] = INFINITY, box[3 + i] = -INFINITY;
    for (i64 x = 0; x < n; x++) {
        const double *b = vertex_box(k, k->SV[base + (idx != NULL ? idx[x] : x)]);
        if (b == NULL)
            return 0;
        for (int i = 0; i < 3; i++) {
            box[i] = fmin(box[i], b[i]);
            box[3 + i] = fmax(box[3 + i], b[3 + i]);
        }
    }
    for (int i = 0; i < 3; i++)
        box[i] -= margin, box[3 + i] += margin;
    return n > 0;
}

/* The box of piece p grown by margin (pieces are immutable records: cached); 1, or 0 when it
 * has none. */
static int piece_box(Kern *k, i64 p, double margin, double *box)
{
    double *b = record(&k->PB, &k->cap_pb, p);
    if (b == NULL)
        return 0;
    if (b[0] == 0.0)
        b[0] = ck_slots_box(k, PRK(p, 0), NULL, PRK(p, 1) - PRK(p, 0), 0.0, b + 1) ? 1.0 : 2.0;
    if (b[0] != 1.0)
        return 0;
    for (int i = 0; i < 3; i++)
        box[i] = b[1 + i] - margin, box[3 + i] = b[4 + i] + margin;
    return 1;
}

/* Sign of local plane s over the whole box when certified (+1, -1), else 0. */
int ck_box_side(const Kern *k, i64 s, const double *box)
{
    if (!k->LF[s])
        return 0;
    const double *A = k->LP + 4 * s;
    const double rel = k->T->rel, ab = k->T->abs_;
    for (int turn = 0; turn < 2; turn++) {
        /* turn 0: the corner of the least value; turn 1: of the largest */
        double x[3];
        for (int i = 0; i < 3; i++)
            x[i] = (A[i] >= 0) == (turn == 0) ? box[i] : box[3 + i];
        double t0 = A[0] * x[0], t1 = A[1] * x[1], t2 = A[2] * x[2], t3 = A[3];
        double val = t0 + t1 + t2 + t3;
        double bound = rel * (fabs(t0) + fabs(t1) + fabs(t2) + fabs(t3)) + ab;
        if (turn == 0 && val > bound)
            return 1;
        if (turn == 1 && val < -bound)
            return -1;
    }
    return 0;
}

/* Does ck_insert certainly leave piece p alone? When the piece's box lies strictly on one side
 * of the polygon's plane, every vertex does (so the plane does not cross it and it has no
 * facet there: ck_insert returns 0); when it lies strictly outside a prism plane, so does every
 * point of the piece, in particular every point `apart` tests (vertices on the plane, crossings
 * of edges with it), and `apart` separates (ck_insert returns 0 again). */
int ck_insert_rejects(Kern *k, i64 p, const Poly *y)
{
    double box[6];
    if (!piece_box(k, p, k->T->box_m[0], box))
        return 0;
    if (ck_box_side(k, y->t, box) != 0)
        return 1;
    for (i64 j = 0; j < y->npr; j++)
        if (y->porient[j] * ck_box_side(k, y->prism[j], box) < 0)
            return 1;
    return 0;
}
