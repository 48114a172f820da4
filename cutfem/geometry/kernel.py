"""Compiled plane-based refinement of the convex pieces of one tetrahedron (numba, nopython).

Pieces are held by planes only (see docs/method.md, "The compiled kernel"). Every plane met
(the tetrahedron's faces, earlier cuts, each polygon's plane, splitting edge planes and prism
planes) is an index into one table; a vertex is three independent planes of it (its
*defining* planes), and each vertex of a piece carries the bit set of the piece's supporting
planes through it. No coordinate is ever made: the side of plane ``s`` at vertex ``(p, q, r)``
is ``sign(det[p; q; r; s]) * sign(det3(normals))``, from float64 with the certified bound of
:mod:`cutfem.geometry.filters` (passed in as ``BND``, so that a test can break it). A sign the
bound does not certify is looked up in ``KN``, the signs computed exactly so far; when it is
not there the query goes to the status array ``QY`` (``QY[FLAG] = NEED_SIGN``, kind and
indices in ``QY[1:6]``), the insertion is abandoned, and the caller computes the sign with
:func:`cutfem.geometry.filters.exact_sign` and runs the kernel again from that insertion.
The predicates, the pieces and the driver loop live in this one module because numba's cache
is invalidated by changes of the file of the compiled entry point only.

Storage is flat (pools the caller owns and enlarges on ``NEED_SPACE``): vertices ``VT``
(defining planes, sign of their normals' determinant), vertex slots ``SV``/``SB`` (vertex id
and plane bit set of each vertex of each piece), facet slots ``FA`` (plane, side, covered,
ring range), rings ``RG`` (the vertex order around each facet, counter-clockwise in the plane's
2D projection up to its start) and piece records ``PR`` (slot range, facet range, input index
or -1, the input piece it was split from). Pieces are immutable once made. The live pieces and
their cells are ``ORD``/``OCELL``. An insertion that needs an exact sign or more room is
abandoned uncommitted, and the caller runs the kernel again from it.

The decisions are those of the pure-Python reference path (:func:`cutfem.cutting.cells.
insert_triangle` and its helpers), each made exactly, and the order of pieces, vertices and
facets is the reference's, so converting the result back gives identical pieces.
"""

from __future__ import annotations

import numpy as np
from numba import njit

_ONE = np.uint64(1)
_ZERO = np.uint64(0)

# --------------------------------------------------------------------------- predicates
#: Layout of the status array ``QY``.
FLAG, QUERY, N_KNOWN, N_FILTERED = 0, 1, 6, 7
#: Status flags: done, a sign to compute exactly (kind, a, b, c, d in QY[1:6]).
OK, NEED_SIGN = 0, 1
#: Kinds of exact query: det of three normals, det of four planes, plane at a point.
DET3, DET4, DOT = 3, 4, 5


@njit(cache=True)
def _known(KN, QY, kind, a, b, c, d):
    """A sign computed exactly earlier, or 0 with the query raised (the insertion is then
    abandoned, so the 0 decides nothing)."""
    for i in range(QY[N_KNOWN]):
        if (KN[i, 0] == kind and KN[i, 1] == a and KN[i, 2] == b and KN[i, 3] == c
                and KN[i, 4] == d):
            return KN[i, 5]
    if QY[FLAG] == OK:
        QY[FLAG] = NEED_SIGN
        QY[1], QY[2], QY[3], QY[4], QY[5] = kind, a, b, c, d
    return 0


@njit(cache=True)
def det3_sign(P, F, BND, KN, QY, p, q, r):
    """Sign of the determinant of the normals of planes p, q, r."""
    if F[p] and F[q] and F[r]:
        a0, a1, a2 = P[p, 0], P[p, 1], P[p, 2]
        b0, b1, b2 = P[q, 0], P[q, 1], P[q, 2]
        c0, c1, c2 = P[r, 0], P[r, 1], P[r, 2]
        det = a0 * (b1 * c2 - b2 * c1) - a1 * (b0 * c2 - b2 * c0) + a2 * (b0 * c1 - b1 * c0)
        perm = (abs(a0) * (abs(b1 * c2) + abs(b2 * c1)) + abs(a1) * (abs(b0 * c2) + abs(b2 * c0))
                + abs(a2) * (abs(b0 * c1) + abs(b1 * c0)))
        if abs(det) > BND[0] * perm + BND[1]:
            QY[N_FILTERED] += 1
            return 1 if det > 0 else -1
    return _known(KN, QY, DET3, p, q, r, -1)


@njit(cache=True)
def det4_sign(P, F, BND, KN, QY, p, q, r, s):
    """Sign of det[p; q; r; s] of four planes."""
    if F[p] and F[q] and F[r] and F[s]:
        a0, a1, a2, a3 = P[p, 0], P[p, 1], P[p, 2], P[p, 3]
        b0, b1, b2, b3 = P[q, 0], P[q, 1], P[q, 2], P[q, 3]
        c0, c1, c2, c3 = P[r, 0], P[r, 1], P[r, 2], P[r, 3]
        d0, d1, d2, d3 = P[s, 0], P[s, 1], P[s, 2], P[s, 3]
        s01, s02, s03 = a0 * b1 - a1 * b0, a0 * b2 - a2 * b0, a0 * b3 - a3 * b0
        s12, s13, s23 = a1 * b2 - a2 * b1, a1 * b3 - a3 * b1, a2 * b3 - a3 * b2
        t01, t02, t03 = c0 * d1 - c1 * d0, c0 * d2 - c2 * d0, c0 * d3 - c3 * d0
        t12, t13, t23 = c1 * d2 - c2 * d1, c1 * d3 - c3 * d1, c2 * d3 - c3 * d2
        det = s01 * t23 - s02 * t13 + s03 * t12 + s12 * t03 - s13 * t02 + s23 * t01
        u01, u02 = abs(a0 * b1) + abs(a1 * b0), abs(a0 * b2) + abs(a2 * b0)
        u03, u12 = abs(a0 * b3) + abs(a3 * b0), abs(a1 * b2) + abs(a2 * b1)
        u13, u23 = abs(a1 * b3) + abs(a3 * b1), abs(a2 * b3) + abs(a3 * b2)
        v01, v02 = abs(c0 * d1) + abs(c1 * d0), abs(c0 * d2) + abs(c2 * d0)
        v03, v12 = abs(c0 * d3) + abs(c3 * d0), abs(c1 * d2) + abs(c2 * d1)
        v13, v23 = abs(c1 * d3) + abs(c3 * d1), abs(c2 * d3) + abs(c3 * d2)
        perm = u01 * v23 + u02 * v13 + u03 * v12 + u12 * v03 + u13 * v02 + u23 * v01
        if abs(det) > BND[0] * perm + BND[1]:
            QY[N_FILTERED] += 1
            return 1 if det > 0 else -1
    return _known(KN, QY, DET4, p, q, r, s)


@njit(cache=True)
def dot_sign(P, F, BND, Q, G, KN, QY, s, k):
    """Sign of plane s at the explicit homogeneous point k (W > 0)."""
    if F[s] and G[k]:
        t0, t1 = P[s, 0] * Q[k, 0], P[s, 1] * Q[k, 1]
        t2, t3 = P[s, 2] * Q[k, 2], P[s, 3] * Q[k, 3]
        val = t0 + t1 + t2 + t3
        if abs(val) > BND[0] * (abs(t0) + abs(t1) + abs(t2) + abs(t3)) + BND[1]:
            QY[N_FILTERED] += 1
            return 1 if val > 0 else -1
    return _known(KN, QY, DOT, s, k, -1, -1)


# ------------------------------------------------------------- supporting-plane bit sets
@njit(cache=True)
def has(row, s):
    """Is plane s in the bit set ``row``?"""
    return (row[s >> 6] >> np.uint64(s & 63)) & _ONE != _ZERO


@njit(cache=True)
def _lowest_bit(x):
    """Index of the lowest set bit of a nonzero uint64 (binary search, six steps)."""
    n = 0
    for width in (32, 16, 8, 4, 2, 1):
        mask = (_ONE << np.uint64(width)) - _ONE
        if x & mask == _ZERO:
            x = x >> np.uint64(width)
            n += width
    return n


@njit(cache=True)
def two_common(a, b):
    """The first two planes of the intersection of bit sets a and b, or (-1, -1) when it holds
    fewer than two (then the two vertices are not joined by an edge)."""
    first = -1
    for w in range(len(a)):
        x = a[w] & b[w]
        while x != _ZERO:
            plane = w * 64 + _lowest_bit(x)
            if first >= 0:
                return first, plane
            first = plane
            x = x & (x - _ONE)
    return -1, -1


#: Status flag: a pool is full (the caller enlarges the pools and runs the kernel again).
NEED_SPACE = 2
#: Layout of the counters ``CNT``: vertices, slots, facets, pieces, live pieces, touched,
#: ring entries.
C_V, C_S, C_F, C_P, C_LIVE, C_TOUCHED, C_R = 0, 1, 2, 3, 4, 5, 6


@njit(cache=True)
def _vsign(P, F, BND, KN, QY, VT, SV, SB, slot, s):
    """Side of plane s at the vertex in ``slot`` (0 when s is one of its supporting planes)."""
    if has(SB[slot], s):
        return 0
    v = SV[slot]
    return det4_sign(P, F, BND, KN, QY, VT[v, 0], VT[v, 1], VT[v, 2], s) * VT[v, 3]


@njit(cache=True)
def _push(arr, n, x):
    """``arr[n] = x``, enlarging the array when full; returns the array."""
    if n >= len(arr):
        big = np.empty(2 * len(arr) + 8, dtype=arr.dtype)
        big[:n] = arr[:n]
        arr = big
    arr[n] = x
    return arr


# --------------------------------------------------------------------------- pieces
@njit(cache=True)
def _facet_index(FA, PR, k, s):
    for f in range(PR[k, 2], PR[k, 3]):
        if FA[f, 0] == s:
            return f
    return -1


@njit(cache=True)
def _new_piece(PR, cur, QY, s0, s1, f0, f1, orig, root):
    if cur[C_P] >= len(PR):
        QY[FLAG] = NEED_SPACE
        return -1
    k = cur[C_P]
    PR[k, 0], PR[k, 1], PR[k, 2], PR[k, 3], PR[k, 4], PR[k, 5] = s0, s1, f0, f1, orig, root
    cur[C_P] += 1
    return k


@njit(cache=True)
def _room(SV, FA, VT, cur, QY, slots, facets, verts):
    """Are there ``slots`` vertex slots, ``facets`` facet slots and ``verts`` vertices left?"""
    if (cur[C_S] + slots > len(SV) or cur[C_F] + facets > len(FA)
            or cur[C_V] + verts > len(VT)):
        QY[FLAG] = NEED_SPACE
        return False
    return True


@njit(cache=True)
def _split(k, s, orient, sg, P, F, BND, KN, QY, VT, SV, SB, FA, RG, PS, PR, cur):
    """The two halves (positive, negative side of the oriented plane ``orient * s``) of piece k,
    which the plane crosses; ``sg`` the oriented signs at its vertices. As
    :meth:`cutfem.geometry.polyhedron.ConvexPiece.split`: new vertices first (in the order of
    the vertex pairs), then the kept ones in order; the parent's facets that keep three
    vertices, in order, then the new one. (-1, -1) when a pool is full.

    Facet rings (vertex order around each facet, counter-clockwise in the plane's 2D
    projection, up to where they start) are walked from the parent's: kept vertices stay in
    order and the new vertex of every crossed ring edge goes between its ends. The new facet's
    ring joins vertices that share another facet, and takes the direction that runs its first
    edge opposite to the neighbouring facet's, both seen from outside the piece.
    """
    a0, a1 = PR[k, 0], PR[k, 1]
    n, nw = a1 - a0, SB.shape[1]
    sword, sbit = s >> 6, _ONE << np.uint64(s & 63)
    newat = np.full((n, n), -1, dtype=np.int64)
    pa = np.empty(n * n, dtype=np.int64)
    pb = np.empty(n * n, dtype=np.int64)
    m0 = 0
    for i in range(n):
        if sg[i] == 0:
            continue
        for j in range(i + 1, n):
            if sg[j] == 0 or sg[j] == sg[i]:
                continue
            a, b = two_common(SB[a0 + i], SB[a0 + j])
            if a >= 0:
                pa[m0], pb[m0] = i, j
                newat[i, j] = newat[j, i] = m0
                m0 += 1
    nf0 = PR[k, 3] - PR[k, 2]
    nring = 0
    for f in range(PR[k, 2], PR[k, 3]):
        nring += FA[f, 4]
    if QY[FLAG] != OK or not _room(SV, FA, VT, cur, QY, 3 * m0 + 2 * n, 2 * (nf0 + 1), m0):
        return -1, -1
    if cur[C_R] + 2 * (nring + m0 + nf0 + n) > len(RG):
        QY[FLAG] = NEED_SPACE
        return -1, -1
    v0, slot0 = cur[C_V], cur[C_S]
    for e in range(m0):
        i, j = pa[e], pb[e]
        a, b = two_common(SB[a0 + i], SB[a0 + j])
        v = v0 + e
        VT[v, 0], VT[v, 1], VT[v, 2] = a, b, s
        VT[v, 3] = det3_sign(P, F, BND, KN, QY, a, b, s)
        SV[slot0 + e] = v
        for w in range(nw):
            SB[slot0 + e, w] = SB[a0 + i, w] & SB[a0 + j, w]
        SB[slot0 + e, sword] |= sbit
    cur[C_V] += m0
    cur[C_S] += m0
    halves = np.empty(2, dtype=np.int64)
    index = np.empty(n, dtype=np.int64)
    for h in range(2):
        sgn = 1 if h == 0 else -1
        start = cur[C_S]
        # the new vertices are shared by both halves: each copies their slots
        for e in range(m0):
            SV[start + e] = SV[slot0 + e]
            SB[start + e] = SB[slot0 + e]
        c = start + m0
        for i in range(n):
            index[i] = -1
            if sg[i] == 0 or sg[i] == sgn:
                index[i] = c - start
                SV[c] = SV[a0 + i]
                SB[c] = SB[a0 + i]
                if sg[i] == 0:
                    SB[c, sword] |= sbit
                c += 1
        cur[C_S] = c
        f0 = cur[C_F]
        g = f0
        for f in range(PR[k, 2], PR[k, 3]):
            q = FA[f, 0]
            cnt = 0
            for x in range(start, c):
                if has(SB[x], q):
                    cnt += 1
                    if cnt >= 3:
                        break
            if cnt < 3:
                continue
            r0, rl = FA[f, 3], FA[f, 4]
            r = cur[C_R]
            for x in range(rl):
                u, w = RG[r0 + x], RG[r0 + (x + 1) % rl]
                if index[u] >= 0:
                    RG[r] = index[u]
                    r += 1
                if sg[u] * sg[w] < 0:
                    RG[r] = newat[u, w]
                    r += 1
            FA[g, 0], FA[g, 1], FA[g, 2], FA[g, 3], FA[g, 4] = q, FA[f, 1], FA[f, 2], cur[C_R], \
                r - cur[C_R]
            cur[C_R] = r
            g += 1
        side = sgn * orient
        FA[g, 0], FA[g, 1], FA[g, 2] = s, side, 0
        _new_ring(g, f0, start, c, s, side, SB, FA, RG, PS, cur)
        g += 1
        cur[C_F] = g
        halves[h] = _new_piece(PR, cur, QY, start, c, f0, g, -1, PR[k, 5])
    return halves[0], halves[1]


@njit(cache=True)
def _outward(FA, PS, f):
    """Does facet f's stored ring (ccw in its plane's projection) run counter-clockwise seen
    from outside the piece? (ccw seen from the plane's positive side when the dropped normal
    component is positive; the outside is the side opposite the piece.)"""
    return (PS[FA[f, 0]] > 0) == (FA[f, 1] < 0)


@njit(cache=True)
def _new_ring(g, f0, start, c, s, side, SB, FA, RG, PS, cur):
    """The ring of the new facet g on plane s of the piece with slots [start, c) and facets
    [f0, g): its vertices are those on s; two are consecutive when they share one of the
    other facets."""
    on = np.empty(c - start, dtype=np.int64)
    m = 0
    for x in range(start, c):
        if has(SB[x], s):
            on[m] = x - start
            m += 1
    r = cur[C_R]
    RG[r] = on[0]
    prev, here = -1, on[0]
    first_facet = -1
    for step in range(1, m):
        nxt = -1
        for y in range(m):
            cand = on[y]
            if cand == here or cand == prev:
                continue
            for f in range(f0, g):
                q = FA[f, 0]
                if has(SB[start + here], q) and has(SB[start + cand], q):
                    nxt = cand
                    if step == 1:
                        first_facet = f
                    break
            if nxt >= 0:
                break
        RG[r + step] = nxt
        prev, here = here, nxt
    # the first edge on[0] -> RG[r + 1] lies on first_facet: seen from outside, the two facets
    # run it in opposite directions
    u, w = RG[r], RG[r + 1]
    q0, ql = FA[first_facet, 3], FA[first_facet, 4]
    forward = False
    for x in range(ql):
        if RG[q0 + x] == u and RG[q0 + (x + 1) % ql] == w:
            forward = True
            break
    q_out_uw = forward == _outward(FA, PS, first_facet)
    stored_outward = (PS[s] > 0) == (side < 0)
    if q_out_uw == stored_outward:
        # the stored ring must run w -> u: reverse all but the first
        lo, hi = r + 1, r + m - 1
        while lo < hi:
            RG[lo], RG[hi] = RG[hi], RG[lo]
            lo += 1
            hi -= 1
    FA[g, 3], FA[g, 4] = r, m
    cur[C_R] = r + m


@njit(cache=True)
def _with_covered(k, f, FA, PR, cur, QY, SV, VT):
    """Piece k with facet slot f marked covered (a new record sharing k's vertex slots)."""
    nf = PR[k, 3] - PR[k, 2]
    if not _room(SV, FA, VT, cur, QY, 0, nf, 0):
        return -1
    g = cur[C_F]
    for x in range(nf):
        FA[g + x] = FA[PR[k, 2] + x]
    FA[g + f - PR[k, 2], 2] = 1
    cur[C_F] += nf
    return _new_piece(PR, cur, QY, PR[k, 0], PR[k, 1], g, g + nf, PR[k, 4], PR[k, 5])


@njit(cache=True)
def _inside_all(k, t, prism, porient, P, F, BND, KN, QY, VT, SV, SB, PR):
    """Is every vertex of piece k on plane t on the closed inner side of every prism plane (its
    facet there lies in the closed polygon)?"""
    for x in range(PR[k, 0], PR[k, 1]):
        if not has(SB[x], t):
            continue
        for j in range(len(prism)):
            if porient[j] * _vsign(P, F, BND, KN, QY, VT, SV, SB, x, prism[j]) < 0:
                return False
    return True


@njit(cache=True)
def _refine_by_edges(k, t, eidx, eori, prism, porient, P, F, BND, KN, QY, VT, SV, SB, FA, RG, PS,
                     PR, cur, out, nout):
    """Split piece k (with a facet on plane t) by the splitting edge planes until that facet
    is wholly inside or outside the polygon; the pieces, the inside ones marked covered, are
    appended to ``out``. Returns (out, nout)."""
    stack = np.empty(8, dtype=np.int64)
    stack[0] = k
    ns = 1
    nxt = np.empty(8, dtype=np.int64)
    for j in range(len(eidx)):
        e = eidx[j]
        if e < 0:
            continue
        o = eori[j]
        nn = 0
        for u in range(ns):
            p = stack[u]
            a0, a1 = PR[p, 0], PR[p, 1]
            pos, neg = False, False
            for x in range(a0, a1):
                if has(SB[x], t):
                    v = o * _vsign(P, F, BND, KN, QY, VT, SV, SB, x, e)
                    pos = pos or v > 0
                    neg = neg or v < 0
            if QY[FLAG] != OK:
                return out, nout
            if pos and neg:
                sg = np.empty(a1 - a0, dtype=np.int64)
                for x in range(a0, a1):
                    sg[x - a0] = o * _vsign(P, F, BND, KN, QY, VT, SV, SB, x, e)
                plus, minus = _split(p, e, o, sg, P, F, BND, KN, QY, VT, SV, SB, FA, RG, PS, PR,
                                     cur)
                if QY[FLAG] != OK:
                    return out, nout
                nxt = _push(nxt, nn, plus)
                nxt = _push(nxt, nn + 1, minus)
                nn += 2
            else:
                nxt = _push(nxt, nn, p)
                nn += 1
        stack, nxt, ns = nxt, stack, nn
    for u in range(ns):
        p = stack[u]
        f = _facet_index(FA, PR, p, t)
        if f >= 0 and FA[f, 2] == 0 and _inside_all(p, t, prism, porient, P, F, BND, KN, QY, VT, SV,
                                                    SB, PR) and QY[FLAG] == OK:
            p = _with_covered(p, f, FA, PR, cur, QY, SV, VT)
        if QY[FLAG] != OK:
            return out, nout
        out = _push(out, nout, p)
        nout += 1
    return out, nout


@njit(cache=True)
def _apart(k, sg, t, prism, porient, tpts, P, F, BND, Q, G, KN, QY, VT, SV, SB, FA, PR):
    """Do the section of piece k by plane t (or its facet there) and the polygon have no
    overlap of positive area? The separating axis test of the reference, over the section's
    vertices (vertices on the plane, crossings of the edges the plane crosses) and the
    polygon's."""
    a0, a1 = PR[k, 0], PR[k, 1]
    for j in range(len(prism)):
        pr, po = prism[j], porient[j]
        sep = True
        for x in range(a0, a1):
            if sg[x - a0] == 0 and po * _vsign(P, F, BND, KN, QY, VT, SV, SB, x, pr) > 0:
                sep = False
                break
        if sep:
            for x in range(a0, a1):
                if sg[x - a0] <= 0:
                    continue
                for y in range(a0, a1):
                    if sg[y - a0] >= 0:
                        continue
                    a, b = two_common(SB[x], SB[y])
                    if a < 0 or pr == a or pr == b or pr == t:
                        continue
                    w = det3_sign(P, F, BND, KN, QY, a, b, t)
                    if po * w * det4_sign(P, F, BND, KN, QY, a, b, t, pr) > 0:
                        sep = False
                        break
                if not sep:
                    break
        if sep:
            return True
    for f in range(PR[k, 2], PR[k, 3]):
        q = FA[f, 0]
        if q == t:
            continue
        sep = True
        for j in range(len(tpts)):
            if FA[f, 1] * dot_sign(P, F, BND, Q, G, KN, QY, q, tpts[j]) > 0:
                sep = False
                break
        if sep:
            return True
    return False


@njit(cache=True)
def _insert(k, t, tori, eidx, eori, prism, porient, tpts, P, F, BND, Q, G, KN, QY, VT, SV, SB, FA,
            RG, PS, PR, cur, out, nout):
    """Refine piece k by one polygon, appending the results to ``out``; as
    :func:`cutfem.cutting.cells.insert_triangle`. Returns (touched, out, nout); not touched when
    the polygon does not meet the piece in 2D."""
    for j in range(len(eidx)):
        e = eidx[j]
        if e >= 0 and e != t:
            f = _facet_index(FA, PR, k, e)
            if f >= 0 and (FA[f, 1] if eori[j] > 0 else -FA[f, 1]) < 0:
                return False, out, nout
    a0, a1 = PR[k, 0], PR[k, 1]
    sg = np.empty(a1 - a0, dtype=np.int64)
    pos, neg = False, False
    for x in range(a0, a1):
        v = tori * _vsign(P, F, BND, KN, QY, VT, SV, SB, x, t)
        sg[x - a0] = v
        pos = pos or v > 0
        neg = neg or v < 0
    if QY[FLAG] != OK:
        return False, out, nout
    crossed = pos and neg
    if not crossed and _facet_index(FA, PR, k, t) < 0:
        return False, out, nout
    if _apart(k, sg, t, prism, porient, tpts, P, F, BND, Q, G, KN, QY, VT, SV, SB, FA, PR):
        return False, out, nout
    if QY[FLAG] != OK:
        return False, out, nout
    if not crossed:
        out, nout = _refine_by_edges(k, t, eidx, eori, prism, porient, P, F, BND, KN, QY, VT, SV,
                                     SB, FA, RG, PS, PR, cur, out, nout)
        return True, out, nout
    plus, minus = _split(k, t, tori, sg, P, F, BND, KN, QY, VT, SV, SB, FA, RG, PS, PR, cur)
    if QY[FLAG] != OK:
        return False, out, nout
    out, nout = _refine_by_edges(plus, t, eidx, eori, prism, porient, P, F, BND, KN, QY, VT, SV, SB,
                                 FA, RG, PS, PR, cur, out, nout)
    if QY[FLAG] != OK:
        return False, out, nout
    out, nout = _refine_by_edges(minus, t, eidx, eori, prism, porient, P, F, BND, KN, QY, VT, SV,
                                 SB, FA, RG, PS, PR, cur, out, nout)
    return True, out, nout


@njit(cache=True)
def refine(m0, P, F, BND, Q, G, PS, KN, QY, VT, SV, SB, FA, RG, PR, CNT, ORD, OCELL, ORD2, OCELL2,
           material,
           ins_plane, ins_orient, ins_cell, e_ptr, e_idx, e_ori, r_ptr, r_idx, r_ori, t_ptr,
           t_pts):
    """Insert polygons ``m0, m0 + 1, ...`` into the live pieces ``ORD[:CNT[C_LIVE]]``.

    Per insertion ``m``: its plane ``ins_plane[m]`` with orientation ``ins_orient[m]`` (the
    oriented plane is orientation times the stored one), the cell it goes into, its splitting
    edge planes (-1: none) and orientations, its prism planes and orientations, and its
    vertices (indices into ``Q``), as CSR ranges. Vertices whose ``VT[v, 3]`` is 0 get the
    sign of their normals' determinant first.

    Returns the insertion to resume from: ``len(ins_plane)`` when all are done, else the one
    abandoned, with ``QY[FLAG]`` saying why. Every insertion before it is committed (``CNT``,
    ``ORD``, ``OCELL``).
    """
    for v in range(CNT[C_V]):
        if VT[v, 3] == 0:
            VT[v, 3] = det3_sign(P, F, BND, KN, QY, VT[v, 0], VT[v, 1], VT[v, 2])
            if QY[FLAG] != OK:
                VT[v, 3] = 0
                return m0
    cur = CNT.copy()
    out = np.empty(16, dtype=np.int64)
    for m in range(m0, len(ins_plane)):
        cell = ins_cell[m]
        if not material[cell]:
            continue
        t, tori = ins_plane[m], ins_orient[m]
        eidx, eori = e_idx[e_ptr[m]:e_ptr[m + 1]], e_ori[e_ptr[m]:e_ptr[m + 1]]
        prism, porient = r_idx[r_ptr[m]:r_ptr[m + 1]], r_ori[r_ptr[m]:r_ptr[m + 1]]
        tpts = t_pts[t_ptr[m]:t_ptr[m + 1]]
        cur[:] = CNT
        n2 = 0
        changed = False
        for i in range(CNT[C_LIVE]):
            k = ORD[i]
            if OCELL[i] == cell:
                touched, out, nout = _insert(k, t, tori, eidx, eori, prism, porient, tpts, P,
                                             F, BND, Q, G, KN, QY, VT, SV, SB, FA, RG, PS, PR, cur,
                                             out, 0)
                if QY[FLAG] != OK:
                    return m
                if touched:
                    changed = True
                    if n2 + nout > len(ORD2):
                        QY[FLAG] = NEED_SPACE
                        return m
                    for x in range(nout):
                        ORD2[n2 + x], OCELL2[n2 + x] = out[x], cell
                    n2 += nout
                    continue
            if n2 >= len(ORD2):
                QY[FLAG] = NEED_SPACE
                return m
            ORD2[n2], OCELL2[n2] = k, OCELL[i]
            n2 += 1
        if changed:
            ORD[:n2] = ORD2[:n2]
            OCELL[:n2] = OCELL2[:n2]
            cur[C_LIVE] = n2
            cur[C_TOUCHED] = 1
        CNT[:] = cur
    return len(ins_plane)
