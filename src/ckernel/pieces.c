/* The refinement of one piece by one polygon: the split by a plane, the edge refinement, the
 * overlap test; the decisions of cutfem.cutting.cells.insert_triangle, made exactly, in the
 * reference's order (see ck.h). */
#include "ck.h"

/* ------------------------------------------------------------------------ pieces */

i64 ck_facet_index(const Kern *k, i64 p, i64 s)
{
    for (i64 f = PRK(p, 2); f < PRK(p, 3); f++)
        if (FAF(f, 0) == s)
            return f;
    return -1;
}

static i64 new_piece(Kern *k, i64 s0, i64 s1, i64 f0, i64 f1, i64 orig, i64 root)
{
    if (ck_room(k, 0, 0, 0, 0, 1) < 0)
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
    return (k->LPS[FAF(f, 0)] > 0) == (FAF(f, 1) < 0);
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
    int stored_outward = (k->LPS[s] > 0) == (side < 0);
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
        ck_fail_nomem(k);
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
        ck_fail_nomem(k);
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
    if (ck_room(k, 3 * m0 + 2 * n, 2 * (nf0 + 1), m0, 2 * (2 * nring + n + m0), 2) < 0)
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
i64 ck_with_covered(Kern *k, i64 p, i64 f)
{
    i64 nf = PRK(p, 3) - PRK(p, 2);
    if (ck_room(k, 0, nf, 0, 0, 1) < 0)
        return -1;
    i64 g = k->nf;
    memcpy(k->FA + 5 * g, k->FA + 5 * PRK(p, 2), sizeof(i64) * 5 * (size_t)nf);
    FAF(g + f - PRK(p, 2), 2) = 1;
    k->nf += nf;
    return new_piece(k, PRK(p, 0), PRK(p, 1), g, g + nf, PRK(p, 4), PRK(p, 5));
}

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
    if (ck_push(k, &stack, p) < 0)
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
                    if (ck_push(k, &sg, o * vsign(k, x, e)) < 0)
                        goto done;
                i64 plus, minus;
                if (k->err || split(k, q, e, o, sg.d, &plus, &minus) < 0)
                    goto done;
                if (ck_push(k, &nxt, plus) < 0 || ck_push(k, &nxt, minus) < 0)
                    goto done;
            } else if (ck_push(k, &nxt, q) < 0) {
                goto done;
            }
        }
        ivec t = stack;
        stack = nxt;
        nxt = t;
    }
    for (i64 u = 0; u < stack.n; u++) {
        i64 q = stack.d[u];
        i64 f = ck_facet_index(k, q, y->t);
        if (f >= 0 && FAF(f, 2) == 0 && inside_all(k, q, y) && !k->err)
            q = ck_with_covered(k, q, f);
        if (k->err || q < 0 || ck_push(k, out, q) < 0)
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
int ck_insert(Kern *k, i64 p, const Poly *y, ivec *out)
{
    if (ck_insert_rejects(k, p, y))
        return 0;
    for (i64 j = 0; j < y->ne; j++) {
        i64 e = y->eidx[j];
        if (e >= 0 && e != y->t) {
            i64 f = ck_facet_index(k, p, e);
            if (f >= 0 && (y->eori[j] > 0 ? FAF(f, 1) : -FAF(f, 1)) < 0)
                return 0;
        }
    }
    i64 a0 = PRK(p, 0), a1 = PRK(p, 1);
    i64 *sg = malloc(sizeof(i64) * (size_t)(a1 - a0 + 1));
    if (sg == NULL) {
        ck_fail_nomem(k);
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
    if (!crossed && ck_facet_index(k, p, y->t) < 0) {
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

