/* Cell volumes in double-double arithmetic with a certified error bound, correctly rounded.
 *
 * Every quantity is a double-double h + l with a bound e on its distance to the exact value.
 * Plane rows come from the table as double-doubles (each entry within 2^-106 of its scaled
 * integer). A vertex's coordinates are the quotients X / W of the 3x3 minors of its three
 * planes (the scale of the rows cancels); a piece's volume (times 6) is the sum over the fan of
 * its facets from its first vertex of |det(b - a, c - a, d - a)|, as ConvexPiece.volume takes
 * it exactly. Additions and products follow Joldes, Muller and Popescu (2017): relative errors
 * below 3u^2 and 7u^2 (u = 2^-53), bounded here by 2^-100 of the result. The bounds themselves
 * are computed in rounded arithmetic; with fewer than 2^25 operations per cell the computed
 * bound falls short of the exact one by less than a factor 1 - 2^-23, and the final bound is
 * enlarged by 2^-20. Values whose magnitude leaves [2^-300, 2^300] are not handled (the cell
 * then goes to the exact path), so no product underflows or overflows.
 *
 * The float volume of a cell is the exact volume rounded to nearest: the double f nearest the
 * computed value (found by stepping from the twice-rounded quotient) is the answer when the certified interval lies strictly inside f's rounding
 * interval, (f - ulp-/2, f + ulp+/2); otherwise NaN is returned and the caller computes the
 * exact rational. */
#include "ck.h"

typedef struct {
    double h, l, e;
} de;

#define REL 0x1p-100
#define TINY 0x1p-1000
#define LOW 0x1p-300
#define HIGH 0x1p300

static inline void two_sum(double a, double b, double *s, double *t)
{
    double x = a + b, bb = x - a;
    *t = (a - (x - bb)) + (b - bb);
    *s = x;
}

static inline void fast_two_sum(double a, double b, double *s, double *t)
{
    double x = a + b;
    *t = b - (x - a);
    *s = x;
}

static inline void split(double a, double *hi, double *lo)
{
    double t = 134217729.0 * a; /* 2^27 + 1 */
    double h = t - (t - a);
    *hi = h;
    *lo = a - h;
}

static inline void two_prod(double a, double b, double *p, double *e)
{
    double x = a * b, ah, al, bh, bl;
    split(a, &ah, &al);
    split(b, &bh, &bl);
    *e = ((ah * bh - x) + ah * bl + al * bh) + al * bl;
    *p = x;
}

static inline double mag(de x)
{
    return fabs(x.h) + fabs(x.l);
}

static inline de add(de x, de y)
{
    double s, t, u, v;
    two_sum(x.h, y.h, &s, &t);
    two_sum(x.l, y.l, &u, &v);
    t += u;
    fast_two_sum(s, t, &s, &t);
    t += v;
    fast_two_sum(s, t, &s, &t);
    return (de){s, t, x.e + y.e + REL * fabs(s) + TINY};
}

static inline de neg(de x)
{
    return (de){-x.h, -x.l, x.e};
}

static inline de sub(de x, de y)
{
    return add(x, neg(y));
}

static inline de mul(de x, de y)
{
    double p, e;
    two_prod(x.h, y.h, &p, &e);
    e += x.h * y.l + x.l * y.h;
    fast_two_sum(p, e, &p, &e);
    return (de){p, e, mag(x) * y.e + mag(y) * x.e + x.e * y.e + REL * fabs(p) + TINY};
}

static inline int in_range(de x)
{
    double a = fabs(x.h);
    return x.h == 0.0 ? x.l == 0.0 : (a >= LOW && a <= HIGH);
}

/* x / w with a certified bound from the residual: |x/w - q| <= |x - q w| / |w|. */
static inline int divide(de x, de w, de *out)
{
    double q1 = x.h / w.h;
    de r = sub(x, mul((de){q1, 0.0, 0.0}, w));
    double q2 = r.h / w.h, qh, ql;
    fast_two_sum(q1, q2, &qh, &ql);
    de q = {qh, ql, 0.0};
    de res = sub(x, mul(q, w));
    double den = fabs(w.h) - fabs(w.l) - w.e;
    if (!(den > 0.0))
        return -1;
    q.e = (mag(res) + res.e) / den * (1 + 0x1p-50) + TINY;
    *out = q;
    return 0;
}

static inline de entry(const double *row, int j)
{
    double h = row[j];
    return (de){h, row[4 + j], 0x1p-104 * fabs(h) + TINY};
}

/* The coordinates of vertex v (the meeting point of its three planes). */
static int vertex(const Kern *k, i64 v, de *x)
{
    const i64 *t = k->VT + 4 * v;
    const double *P = k->T->D + 8 * k->pl[t[0]], *Q = k->T->D + 8 * k->pl[t[1]],
                 *R = k->T->D + 8 * k->pl[t[2]];
    de p[4], q[4], r[4];
    for (int j = 0; j < 4; j++) {
        p[j] = entry(P, j), q[j] = entry(Q, j), r[j] = entry(R, j);
        if (!in_range(p[j]) || !in_range(q[j]) || !in_range(r[j]))
            return -1;
    }
    de m01 = sub(mul(q[0], r[1]), mul(q[1], r[0])), m02 = sub(mul(q[0], r[2]), mul(q[2], r[0]));
    de m03 = sub(mul(q[0], r[3]), mul(q[3], r[0])), m12 = sub(mul(q[1], r[2]), mul(q[2], r[1]));
    de m13 = sub(mul(q[1], r[3]), mul(q[3], r[1])), m23 = sub(mul(q[2], r[3]), mul(q[3], r[2]));
    de X = neg(add(sub(mul(p[1], m23), mul(p[2], m13)), mul(p[3], m12)));
    de Y = add(sub(mul(p[0], m23), mul(p[2], m03)), mul(p[3], m02));
    de Z = neg(add(sub(mul(p[0], m13), mul(p[1], m03)), mul(p[3], m01)));
    de W = add(sub(mul(p[0], m12), mul(p[1], m02)), mul(p[2], m01));
    if (!in_range(W) || W.h == 0.0)
        return -1;
    if (divide(X, W, &x[0]) < 0 || divide(Y, W, &x[1]) < 0 || divide(Z, W, &x[2]) < 0)
        return -1;
    for (int j = 0; j < 3; j++)
        if (!in_range(x[j]) || !(x[j].e < HIGH))
            return -1;
    return 0;
}

static de det3(const de *u, const de *v, const de *w)
{
    de a = sub(mul(v[1], w[2]), mul(v[2], w[1]));
    de b = sub(mul(v[0], w[2]), mul(v[2], w[0]));
    de c = sub(mul(v[0], w[1]), mul(v[1], w[0]));
    return add(sub(mul(u[0], a), mul(u[1], b)), mul(u[2], c));
}

/* 6 times the volume of piece p, or -1 when a value leaves the handled range. */
static int piece_volume6(const Kern *k, i64 p, de *coords, uint8_t *have, de *out, i64 *ops)
{
    i64 s0 = PRK(p, 0);
    de acc = {0.0, 0.0, 0.0};
    for (i64 x = s0; x < PRK(p, 1); x++) {
        i64 v = k->SV[x];
        if (!have[v]) {
            if (vertex(k, v, coords + 3 * v) < 0)
                return -1;
            have[v] = 1;
            *ops += 80;
        }
    }
    const de *a = coords + 3 * k->SV[s0];
    for (i64 f = PRK(p, 2); f < PRK(p, 3); f++) {
        if (has(k, s0, FAF(f, 0)))
            continue;
        i64 r0 = FAF(f, 3), n = FAF(f, 4);
        de d[3][3];
        const de *b = coords + 3 * k->SV[s0 + k->RG[r0]];
        for (int j = 0; j < 3; j++)
            d[0][j] = sub(b[j], a[j]);
        for (i64 m = 1; m + 1 < n; m++) {
            const de *c = coords + 3 * k->SV[s0 + k->RG[r0 + m]];
            const de *e = coords + 3 * k->SV[s0 + k->RG[r0 + m + 1]];
            for (int j = 0; j < 3; j++) {
                d[1][j] = sub(c[j], a[j]);
                d[2][j] = sub(e[j], a[j]);
            }
            for (int i = 0; i < 3; i++)
                for (int j = 0; j < 3; j++)
                    if (!in_range(d[i][j]))
                        return -1;
            de t = det3(d[0], d[1], d[2]);
            if (t.h < 0)
                t = neg(t);
            acc = add(acc, t);
            *ops += 30;
        }
    }
    *out = acc;
    return 0;
}

/* The exact value 6 V lies within s.e of s.h + s.l: V rounded to nearest, or NaN when the
 * interval reaches a rounding boundary. */
static double rounded_sixth(de s, i64 ops)
{
    if (!(s.h > 0.0) || ops > (1 << 25) || !in_range(s))
        return NAN;
    /* (s.h + s.l) / 6 rounds twice and can miss the nearest double by an ulp: step f to
     * the neighbour on the side of the residual s - 6 f (6 f is exact as p + pe) */
    double f = (s.h + s.l) / 6.0, below = 0.0, above = 0.0;
    de d = {0.0, 0.0, 0.0};
    for (int step = 0; step < 3; step++) {
        if (!(f > 0x1p-900) || !isfinite(f))
            return NAN;
        below = f - nextafter(f, 0.0), above = nextafter(f, INFINITY) - f;
        double p, pe;
        two_prod(6.0, f, &p, &pe);
        d = sub(s, (de){p, pe, 0.0});
        double mid = d.h + d.l;
        if (mid > 3.0 * above)
            f = nextafter(f, INFINITY);
        else if (mid < -3.0 * below)
            f = nextafter(f, 0.0);
        else
            break;
    }
    double err = d.e * (1 + 0x1p-20) + TINY;
    double lo = (d.h + d.l) - err, hi = (d.h + d.l) + err;
    double margin = 1 - 0x1p-30;
    if (lo > -3.0 * below * margin && hi < 3.0 * above * margin)
        return f;
    return NAN;
}

int ck_volumes(Kern *k, const i64 *live, const i64 *labels, i64 nlive, i64 ncell, double *out)
{
    de *coords = malloc(sizeof(de) * (size_t)(3 * k->nv + 1));
    uint8_t *have = calloc((size_t)k->nv + 1, 1);
    de *cell = calloc((size_t)ncell + 1, sizeof(de));
    uint8_t *bad = calloc((size_t)ncell + 1, 1);
    i64 *ops = calloc((size_t)ncell + 1, sizeof(i64));
    int rc = -1;
    if (coords == NULL || have == NULL || cell == NULL || bad == NULL || ops == NULL) {
        ck_fail_nomem(k);
        goto done;
    }
    for (i64 i = 0; i < nlive; i++) {
        i64 c = labels[i];
        if (bad[c])
            continue;
        de v;
        if (piece_volume6(k, live[i], coords, have, &v, &ops[c]) < 0)
            bad[c] = 1;
        else
            cell[c] = add(cell[c], v);
    }
    for (i64 c = 0; c < ncell; c++)
        out[c] = bad[c] ? NAN : rounded_sixth(cell[c], ops[c]);
    rc = 0;
done:
    free(coords), free(have), free(cell), free(bad), free(ops);
    return rc;
}

/* The sign of det[a; b; c; d] of four local planes from the table's double-double rows, with
 * the running bound of this file's arithmetic: +-1 when the bound (times T->dd_bound, enlarged
 * by 2^-20 for its own rounding) separates the value from zero, 0 when it cannot (or a value
 * leaves the handled range, or the stage is off: no rows, dd_bound 0). A second filter for
 * the signs float64 leaves open, e.g. two nearly coincident planes of neighbouring cutting
 * triangles; what it leaves open goes to the exact callback. Tests make dd_bound negative
 * (every computed sign trusted) to see a bound too small caught. */
int ck_det4_dd(const Kern *k, i64 a, i64 b, i64 c, i64 d)
{
    const Table *T = k->T;
    if (T->D == NULL || !(T->dd_bound != 0.0))
        return 0;
    const i64 ids[4] = {a, b, c, d};
    de m[4][4];
    for (int i = 0; i < 4; i++) {
        const double *row = T->D + 8 * k->pl[ids[i]];
        for (int j = 0; j < 4; j++) {
            m[i][j] = entry(row, j);
            if (!in_range(m[i][j]))
                return 0;
        }
    }
    de s[6], t[6];
    static const int I[6] = {0, 0, 0, 1, 1, 2}, J[6] = {1, 2, 3, 2, 3, 3};
    for (int x = 0; x < 6; x++) {
        s[x] = sub(mul(m[0][I[x]], m[1][J[x]]), mul(m[0][J[x]], m[1][I[x]]));
        t[x] = sub(mul(m[2][I[x]], m[3][J[x]]), mul(m[2][J[x]], m[3][I[x]]));
        if (!in_range(s[x]) || !in_range(t[x]))
            return 0;
    }
    /* s01 t23 - s02 t13 + s03 t12 + s12 t03 - s13 t02 + s23 t01 */
    de terms[6] = {mul(s[0], t[5]), neg(mul(s[1], t[4])), mul(s[2], t[3]),
                   mul(s[3], t[2]), neg(mul(s[4], t[1])), mul(s[5], t[0])};
    de det = terms[0];
    for (int x = 0; x < 6; x++)
        if (!in_range(terms[x]))
            return 0;
    for (int x = 1; x < 6; x++)
        det = add(det, terms[x]);
    if (!in_range(det))
        return 0;
    if (T->dd_bound < 0.0)
        return (det.h > 0.0) - (det.h < 0.0);
    double err = det.e * (1 + 0x1p-20) * T->dd_bound + TINY;
    if (fabs(det.h) - fabs(det.l) > err)
        return det.h > 0.0 ? 1 : -1;
    return 0;
}
