/* A tetrahedron's cells after its refinement: the initial tetrahedron, the coverage of facets
 * by the union of a batch's coplanar polygons, and the material components. The decisions of
 * cutfem.cutting.cells._mark_covered and cutfem.cutting.components.material_cells, made
 * exactly on plane-based pieces (see ck.h). */
#include "ck.h"

/* The uncut tetrahedron: vertex i is the meeting point of the faces other than i (global plane
 * ids `faces`, oriented inside-positive by `sides`), facets in face order. `sigma` is the sign
 * of the tetrahedron's orientation det[x1 - x0, x2 - x0, x3 - x0]: the ring of face f, which
 * must run counter-clockwise in its plane's projection, follows from it (the projection keeps
 * the orientation of the triangle exactly when sigma, the side and the sign of the dropped
 * normal component agree, with the parity of the permutation that puts f last). */
int ck_initial(Kern *k, const i64 *faces, const i64 *sides, int sigma)
{
    i64 l[4];
    for (int f = 0; f < 4; f++) {
        l[f] = ck_local(k, faces[f]);
        if (l[f] < 0)
            return -1;
    }
    if (k->nw < 1)
        k->nw = 1;
    if (ck_room(k, 4, 4, 4, 12, 1) < 0)
        return -1;
    for (int i = 0; i < 4; i++) {
        i64 *v = k->VT + 4 * i, n = 0;
        for (int f = 0; f < 4; f++)
            if (f != i)
                v[n++] = l[f];
        v[3] = det3_sign(k, v[0], v[1], v[2]);
        k->SV[i] = i;
        memset(k->SB + i * k->nw, 0, sizeof(u64) * (size_t)k->nw);
        for (int f = 0; f < 4; f++)
            if (f != i)
                set_bit(k, i, l[f]);
    }
    if (k->err)
        return -1;
    for (int f = 0; f < 4; f++) {
        i64 ring[3], n = 0;
        for (int i = 0; i < 4; i++)
            if (i != f)
                ring[n++] = i;
        int parity = (3 - f) % 2 ? -1 : 1;
        if (parity * sigma * sides[f] * k->LPS[l[f]] < 0) {
            i64 t = ring[1];
            ring[1] = ring[2];
            ring[2] = t;
        }
        i64 *fa = k->FA + 5 * f;
        fa[0] = l[f], fa[1] = sides[f], fa[2] = 0, fa[3] = 3 * f, fa[4] = 3;
        memcpy(k->RG + 3 * f, ring, sizeof(ring));
    }
    i64 *pr = k->PR;
    pr[0] = 0, pr[1] = 4, pr[2] = 0, pr[3] = 4, pr[4] = 0, pr[5] = 0;
    k->nv = 4, k->ns = 4, k->nf = 4, k->nr = 12, k->npc = 1;
    return 0;
}

/* ------------------------------------------------------------------------ coverage */
/* The sign of sum_v s(x_v) over the vertices (slots) of a facet, with s = orient * plane s:
 * the side of s at the facet's centroid (times the number of vertices). From the signs alone
 * when they agree; else from float quotients det4 / det3 with a certified error bound; else
 * exactly by the callback. */
static int centroid_side(Kern *k, const i64 *slots, i64 n, i64 s, i64 orient)
{
    int pos = 0, neg = 0;
    for (i64 x = 0; x < n; x++) {
        int v = (int)orient * vsign(k, slots[x], s);
        pos |= v > 0;
        neg |= v < 0;
    }
    if (k->err)
        return 0;
    if (!neg)
        return pos ? 1 : 0;
    if (!pos)
        return -1;
    const double u = 0x1p-53;
    double sum = 0.0, mag = 0.0, err = 0.0;
    int ok = k->LF[s];
    for (i64 x = 0; x < n && ok; x++) {
        if (has(k, slots[x], s))
            continue;
        const i64 *v = k->VT + 4 * k->SV[slots[x]];
        ok = k->LF[v[0]] && k->LF[v[1]] && k->LF[v[2]];
        if (!ok)
            break;
        double p4, p3;
        double d4 = det4_float(k, v[0], v[1], v[2], s, &p4);
        double d3 = det3_float(k, v[0], v[1], v[2], &p3);
        double e4 = k->T->rel * p4 + k->T->abs_, e3 = k->T->rel * p3 + k->T->abs_;
        if (!(fabs(d3) > 2 * e3)) {
            ok = 0;
            break;
        }
        double q = d4 / d3;
        /* |d4/d3 - q| <= (e4 + |q| e3) / (|d3| - e3) + u |q| */
        err += (e4 + fabs(q) * (1 + 4 * u) * e3) / (fabs(d3) - e3) + 2 * u * fabs(q);
        sum += orient * q;
        mag += fabs(q);
    }
    if (ok) {
        err = (err + 2 * (double)n * u * mag) * (1 + 0x1p-30) + 0x1p-1000;
        if (fabs(sum) > err && isfinite(sum))
            return sum > 0 ? 1 : -1;
    }
    /* the exact sign: (plane, orientation, the defining planes of each vertex), global ids */
    PyGILState_STATE g = PyGILState_UNLOCKED;
    if (k->threaded)
        g = PyGILState_Ensure();
    PyObject *args = PyTuple_New(2 + 3 * n);
    if (args != NULL) {
        PyTuple_SET_ITEM(args, 0, PyLong_FromLongLong(k->pl[s]));
        PyTuple_SET_ITEM(args, 1, PyLong_FromLongLong(orient));
        for (i64 x = 0; x < n; x++) {
            const i64 *v = k->VT + 4 * k->SV[slots[x]];
            for (int j = 0; j < 3; j++)
                PyTuple_SET_ITEM(args, 2 + 3 * x + j, PyLong_FromLongLong(k->pl[v[j]]));
        }
    }
    if (!ck_args_built(k, args, g))
        return 0;
    return ck_exact_args(k, args);
}

/* Is the centroid of facet f of piece p inside the closed polygon y (on the closed inner side
 * of every prism plane)? */
static int centroid_inside(Kern *k, i64 p, i64 f, const Poly *y, i64 *slots)
{
    i64 r0 = FAF(f, 3), n = FAF(f, 4);
    for (i64 x = 0; x < n; x++)
        slots[x] = PRK(p, 0) + k->RG[r0 + x];
    for (i64 j = 0; j < y->npr; j++) {
        if (centroid_side(k, slots, n, y->prism[j], y->porient[j]) < 0)
            return 0;
        if (k->err)
            return 0;
    }
    return 1;
}

/* Mark the facets lying inside the union of the batch's polygons on their plane (for planes
 * holding several polygons of one cell, or one with an edge left unsplit): a facet is covered
 * when its centroid is in one of them. The live pieces are replaced in place. */
int ck_mark_covered(Kern *k, i64 *live, const i64 *cells, i64 nlive, const Poly *ys, i64 nins)
{
    /* the polygons that take part: their (plane, cell) holds several, or one loose one */
    int *part = calloc((size_t)(nins + 1), sizeof(int));
    i64 *slots = NULL, cap = 0;
    int rc = -1, any = 0;
    if (part == NULL) {
        ck_fail_nomem(k);
        return -1;
    }
    for (i64 m = 0; m < nins; m++) {
        i64 count = 0, first = -1;
        for (i64 j = 0; j < nins; j++)
            if (ys[j].t == ys[m].t && ys[j].cell == ys[m].cell) {
                count++;
                if (first < 0)
                    first = j;
            }
        part[m] = count > 1 || ys[first].loose;
        any |= part[m];
    }
    if (!any) {
        free(part);
        return 0;
    }
    for (i64 i = 0; i < nlive; i++) {
        i64 p = live[i];
        for (i64 f = PRK(p, 2); f < PRK(p, 3); f++) {
            if (FAF(f, 2))
                continue;
            i64 t = FAF(f, 0);
            for (i64 m = 0; m < nins; m++) {
                if (!part[m] || ys[m].t != t || ys[m].cell != cells[i])
                    continue;
                if (ck_grow((void **)&slots, &cap, FAF(f, 4), sizeof(i64)) < 0) {
                    ck_fail_nomem(k);
                    goto done;
                }
                int in = centroid_inside(k, p, f, &ys[m], slots);
                if (k->err)
                    goto done;
                if (in) {
                    i64 off = f - PRK(p, 2);
                    p = ck_with_covered(k, p, f);
                    if (p < 0)
                        goto done;
                    f = PRK(p, 2) + off;
                    break;
                }
            }
        }
        live[i] = p;
    }
    rc = 0;
done:
    free(part);
    free(slots);
    return rc;
}

/* ------------------------------------------------------------------------ components */
static i64 find(i64 *parent, i64 i)
{
    while (parent[i] != i) {
        parent[i] = parent[parent[i]];
        i = parent[i];
    }
    return i;
}

/* Do the facets fa of piece a and fb of piece b, both on plane t, overlap with positive area?
 * The separating axis test over the edge lines of both: the edge between ring vertices u and
 * w of a facet is the trace of the piece's other facet through both, and it separates when
 * every vertex of the other facet lies on its closed outer side. */
static int facets_overlap(Kern *k, i64 a, i64 fa, i64 b, i64 fb, i64 t)
{
    for (int turn = 0; turn < 2; turn++) {
        i64 A = turn ? b : a, FA_ = turn ? fb : fa, B = turn ? a : b, FB = turn ? fa : fb;
        i64 r0 = FAF(FA_, 3), rl = FAF(FA_, 4), q0 = FAF(FB, 3), ql = FAF(FB, 4);
        for (i64 x = 0; x < rl; x++) {
            i64 u = PRK(A, 0) + k->RG[r0 + x], w = PRK(A, 0) + k->RG[r0 + (x + 1) % rl];
            i64 side = 0, q = edge_trace(k, A, u, w, t, &side);
            if (q < 0)
                continue;
            int sep = 1;
            for (i64 z = 0; z < ql && sep; z++)
                if (side * vsign(k, PRK(B, 0) + k->RG[q0 + z], q) > 0)
                    sep = 0;
            if (k->err)
                return 0;
            if (sep)
                return 0;
        }
    }
    return 1;
}

/* Are two facet boxes (has a box, lo[3], hi[3]) both known and strictly apart? */
static int boxes_apart(const double *a, const double *b)
{
    if (a[0] == 0 || b[0] == 0)
        return 0;
    for (int i = 1; i <= 3; i++)
        if (a[3 + i] < b[i] || b[3 + i] < a[i])
            return 1;
    return 0;
}

typedef struct {
    i64 plane, cell, piece, facet;
} entry_t;

static int entry_cmp(const void *x, const void *y)
{
    const entry_t *a = x, *b = y;
    if (a->plane != b->plane)
        return a->plane < b->plane ? -1 : 1;
    if (a->cell != b->cell)
        return a->cell < b->cell ? -1 : 1;
    if (a->piece != b->piece)
        return a->piece < b->piece ? -1 : 1;
    return (a->facet > b->facet) - (a->facet < b->facet);
}

/* Label the live pieces by connected material cell: two pieces of the same old cell are
 * connected when they lie on opposite sides of a common plane and their uncovered facets
 * there overlap with positive area. New cells are numbered in order of first piece; origin
 * gets the old cell of each. */
int ck_components(Kern *k, const i64 *live, const i64 *cells, i64 nlive, i64 *labels,
                  i64 *origin, i64 *ncell)
{
    i64 ne = 0;
    for (i64 i = 0; i < nlive; i++)
        ne += PRK(live[i], 3) - PRK(live[i], 2);
    i64 *parent = malloc(sizeof(i64) * (size_t)(2 * nlive + 1));
    entry_t *e = malloc(sizeof(entry_t) * (size_t)(ne + 1));
    double *fbox = NULL;
    int rc = -1;
    if (parent == NULL || e == NULL) {
        ck_fail_nomem(k);
        goto done;
    }
    i64 *seen = parent + nlive;
    ne = 0;
    for (i64 i = 0; i < nlive; i++) {
        parent[i] = i;
        i64 p = live[i];
        for (i64 f = PRK(p, 2); f < PRK(p, 3); f++)
            if (!FAF(f, 2))
                e[ne++] = (entry_t){FAF(f, 0), cells[i], i, f};
    }
    qsort(e, (size_t)ne, sizeof(entry_t), entry_cmp);
    /* certified boxes of the facets (fbox[7 x]: has a box, lo[3], hi[3]): two facets on one
     * plane with disjoint boxes are disjoint convex polygons, which the separating axis test
     * of facets_overlap always separates (one of them has an edge whose line leaves the other
     * on its closed outer side) */
    fbox = malloc(sizeof(double) * (size_t)(7 * ne + 1));
    if (fbox == NULL) {
        ck_fail_nomem(k);
        goto done;
    }
    for (i64 x = 0; x < ne; x++) {
        i64 p = live[e[x].piece], f = e[x].facet;
        fbox[7 * x] = ck_slots_box(k, PRK(p, 0), k->RG + FAF(f, 3), FAF(f, 4),
                                   k->T->box_m[1], fbox + 7 * x + 1);
    }
    for (i64 g0 = 0; g0 < ne;) {
        i64 g1 = g0;
        while (g1 < ne && e[g1].plane == e[g0].plane && e[g1].cell == e[g0].cell)
            g1++;
        for (i64 x = g0; x < g1; x++) {
            if (FAF(e[x].facet, 1) <= 0)
                continue;
            for (i64 y = g0; y < g1; y++) {
                if (FAF(e[y].facet, 1) >= 0)
                    continue;
                i64 ra = find(parent, e[x].piece), rb = find(parent, e[y].piece);
                if (ra == rb || boxes_apart(fbox + 7 * x, fbox + 7 * y))
                    continue;
                int ov = facets_overlap(k, live[e[x].piece], e[x].facet, live[e[y].piece],
                                        e[y].facet, e[x].plane);
                if (k->err)
                    goto done;
                if (ov)
                    parent[ra] = rb;
            }
        }
        g0 = g1;
    }
    for (i64 i = 0; i < nlive; i++)
        seen[i] = -1;
    i64 n = 0;
    for (i64 i = 0; i < nlive; i++) {
        i64 r = find(parent, i);
        if (seen[r] < 0) {
            seen[r] = n;
            origin[n++] = cells[i];
        }
        labels[i] = seen[r];
    }
    *ncell = n;
    rc = 0;
done:
    free(parent);
    free(e);
    free(fbox);
    return rc;
}
