/* A task's memory, its local plane numbering and the exact fallback (see ck.h). */
#include "ck.h"

void ck_fail_nomem(Kern *k)
{
    if (!k->err) {
        if (k->threaded) {
            PyGILState_STATE g = PyGILState_Ensure();
            PyErr_NoMemory();
            PyErr_Fetch(&k->exc[0], &k->exc[1], &k->exc[2]);
            PyGILState_Release(g);
        } else {
            PyErr_NoMemory();
        }
    }
    k->err = 1;
}

int ck_grow(void **ptr, i64 *cap, i64 need, size_t item)
{
    if (need <= *cap)
        return 0;
    i64 c = *cap > 0 ? *cap : 64;
    while (c < need)
        c *= 2;
    void *p = realloc(*ptr, (size_t)c * item);
    if (p == NULL)
        return -1;
    *ptr = p;
    *cap = c;
    return 0;
}

int ck_push(Kern *k, ivec *v, i64 x)
{
    if (v->n >= v->cap && ck_grow((void **)&v->d, &v->cap, v->n + 1, sizeof(i64)) < 0) {
        ck_fail_nomem(k);
        return -1;
    }
    v->d[v->n++] = x;
    return 0;
}

/* Room for `slots` vertex slots, `facets` facet slots, `verts` vertices, `rings` ring entries
 * and `pieces` piece records beyond what is used (capacities count int64 items: 4 per vertex,
 * 5 per facet, 6 per piece; the bit sets follow the slots). */
int ck_room(Kern *k, i64 slots, i64 facets, i64 verts, i64 rings, i64 pieces)
{
    i64 cs = k->cap_s;
    if (ck_grow((void **)&k->SV, &cs, k->ns + slots, sizeof(i64)) < 0)
        goto fail;
    if (cs != k->cap_s) {
        void *p = realloc(k->SB, (size_t)(cs * k->nw) * sizeof(u64));
        if (p == NULL)
            goto fail;
        k->SB = p;
        k->cap_s = cs;
    }
    if (ck_grow((void **)&k->FA, &k->cap_f, 5 * (k->nf + facets), sizeof(i64)) < 0 ||
        ck_grow((void **)&k->VT, &k->cap_v, 4 * (k->nv + verts), sizeof(i64)) < 0 ||
        ck_grow((void **)&k->RG, &k->cap_r, k->nr + rings, sizeof(i64)) < 0 ||
        ck_grow((void **)&k->PR, &k->cap_p, 6 * (k->npc + pieces), sizeof(i64)) < 0)
        goto fail;
    return 0;
fail:
    ck_fail_nomem(k);
    return -1;
}

void ck_free(Kern *k)
{
    free(k->VT), free(k->SV), free(k->SB), free(k->FA), free(k->RG), free(k->PR);
    free(k->kn), free(k->pl), free(k->LP), free(k->LF), free(k->LPS), free(k->hmap);
    free(k->VB), free(k->PB);
    k->VB = k->PB = NULL, k->cap_vb = k->cap_pb = 0;
    k->VT = k->SV = k->FA = k->RG = k->PR = k->pl = k->LPS = k->hmap = NULL;
    k->SB = NULL, k->kn = NULL, k->LP = NULL, k->LF = NULL;
}

/* ------------------------------------------------------------------------ local planes */
static i64 hslot(i64 g, i64 cap)
{
    u64 h = (u64)g * 0x9e3779b97f4a7c15ULL;
    return (i64)((h >> 17) & (u64)(cap - 1));
}

static int rehash(Kern *k, i64 cap)
{
    i64 *h = calloc((size_t)cap, sizeof(i64));
    if (h == NULL)
        return -1;
    for (i64 i = 0; i < k->npl; i++) {
        i64 x = hslot(k->pl[i], cap);
        while (h[x])
            x = (x + 1) & (cap - 1);
        h[x] = i + 1;
    }
    free(k->hmap);
    k->hmap = h;
    k->hcap = cap;
    return 0;
}

i64 ck_local(Kern *k, i64 g)
{
    if (g < 0 || g >= k->T->np) {
        if (!k->err) {
            if (k->threaded) {
                PyGILState_STATE s = PyGILState_Ensure();
                PyErr_Format(PyExc_IndexError, "plane %lld is not in the table", (long long)g);
                PyErr_Fetch(&k->exc[0], &k->exc[1], &k->exc[2]);
                PyGILState_Release(s);
            } else {
                PyErr_Format(PyExc_IndexError, "plane %lld is not in the table", (long long)g);
            }
        }
        k->err = 1;
        return -1;
    }
    if (k->hcap && 2 * (k->npl + 1) <= k->hcap) {
        i64 x = hslot(g, k->hcap);
        while (k->hmap[x]) {
            if (k->pl[k->hmap[x] - 1] == g)
                return k->hmap[x] - 1;
            x = (x + 1) & (k->hcap - 1);
        }
    } else {
        if (rehash(k, k->hcap ? 2 * k->hcap : 64) < 0)
            goto nomem;
        return ck_local(k, g);
    }
    i64 cap = k->cap_pl;
    if (ck_grow((void **)&k->pl, &cap, k->npl + 1, sizeof(i64)) < 0)
        goto nomem;
    if (cap != k->cap_pl) {
        void *a = realloc(k->LP, (size_t)cap * 4 * sizeof(double));
        if (a == NULL)
            goto nomem;
        k->LP = a;
        void *b = realloc(k->LF, (size_t)cap);
        if (b == NULL)
            goto nomem;
        k->LF = b;
        void *c = realloc(k->LPS, (size_t)cap * sizeof(i64));
        if (c == NULL)
            goto nomem;
        k->LPS = c;
        k->cap_pl = cap;
    }
    i64 l = k->npl++;
    k->pl[l] = g;
    memcpy(k->LP + 4 * l, k->T->P + 4 * g, 4 * sizeof(double));
    k->LF[l] = k->T->F[g];
    k->LPS[l] = k->T->PS[g];
    i64 x = hslot(g, k->hcap);
    while (k->hmap[x])
        x = (x + 1) & (k->hcap - 1);
    k->hmap[x] = l + 1;
    return l;
nomem:
    ck_fail_nomem(k);
    return -1;
}

int ck_set_width(Kern *k, int nw)
{
    if (nw == k->nw)
        return 0;
    u64 *sb = calloc((size_t)((k->cap_s > 0 ? k->cap_s : 1) * nw), sizeof(u64));
    if (sb == NULL) {
        ck_fail_nomem(k);
        return -1;
    }
    int w = k->nw < nw ? k->nw : nw;
    for (i64 x = 0; x < k->ns; x++)
        memcpy(sb + x * nw, k->SB + x * k->nw, (size_t)w * sizeof(u64));
    free(k->SB);
    k->SB = sb;
    k->nw = nw;
    return 0;
}

/* ------------------------------------------------------------------------ exact fallback */
static u64 hash5(const i64 *key)
{
    u64 h = 1469598103934665603ULL;
    for (int i = 0; i < 5; i++) {
        h ^= (u64)key[i] + 0x9e3779b97f4a7c15ULL + (h << 6) + (h >> 2);
        h *= 1099511628211ULL;
    }
    return h;
}

static void known_insert(Kern *k, const i64 *key, int sign)
{
    if (2 * (k->kn_n + 1) > k->kn_cap) {
        known_t *old = k->kn;
        i64 oc = k->kn_cap, nc = oc ? 2 * oc : 64;
        known_t *kn = calloc((size_t)nc, sizeof(known_t));
        if (kn == NULL)
            return;                     /* not remembered: asked again if needed */
        k->kn = kn, k->kn_cap = nc, k->kn_n = 0;
        for (i64 i = 0; i < oc; i++)
            if (old[i].sign)
                known_insert(k, old[i].key, old[i].sign - 2);
        free(old);
    }
    u64 m = (u64)k->kn_cap - 1, h = hash5(key) & m;
    while (k->kn[h].sign)
        h = (h + 1) & m;
    memcpy(k->kn[h].key, key, sizeof(k->kn[h].key));
    k->kn[h].sign = sign + 2;
    k->kn_n++;
}

/* Call exact(kind, args) (args a tuple of global ids, stolen); the sign, or 0 with k->err. */
static int call_exact(Kern *k, i64 kind, PyObject *args)
{
    PyGILState_STATE g = PyGILState_UNLOCKED;
    if (k->threaded)
        g = PyGILState_Ensure();
    int s = 0;
    PyObject *r = NULL;
    if (args != NULL)
        r = PyObject_CallFunction(k->T->cb, "LO", (long long)kind, args);
    if (r != NULL) {
        long v = PyLong_AsLong(r);
        Py_DECREF(r);
        if (!(v == -1 && PyErr_Occurred()))
            s = (v > 0) - (v < 0);
    }
    Py_XDECREF(args);
    if (PyErr_Occurred()) {
        k->err = 1;
        if (k->threaded && k->exc[0] == NULL)
            PyErr_Fetch(&k->exc[0], &k->exc[1], &k->exc[2]);
    }
    if (k->threaded)
        PyGILState_Release(g);
    k->n_exact++;
    return s;
}

int ck_exact_args(Kern *k, PyObject *args)
{
    if (k->err) {
        Py_XDECREF(args);
        return 0;
    }
    return call_exact(k, Q_CENTROID, args);
}

static int in_sorted(const i64 *x, i64 n, i64 v)
{
    i64 lo = 0, hi = n;
    while (lo < hi) {
        i64 mid = lo + (hi - lo) / 2;
        if (x[mid] < v)
            lo = mid + 1;
        else
            hi = mid;
    }
    return lo < n && x[lo] == v;
}

/* How many points the planes g[i] (i in mask) were all built through, counting to 2 at most. */
static int common_points(const Table *T, const i64 *g, int mask)
{
    int first = -1, found = 0;
    for (int i = 0; i < 4; i++)
        if ((mask >> i) & 1 && (first < 0 || T->IP[g[i] + 1] - T->IP[g[i]]
                                              < T->IP[g[first] + 1] - T->IP[g[first]]))
            first = i;
    for (i64 j = T->IP[g[first]]; j < T->IP[g[first] + 1] && found < 2; j++) {
        int all = 1;
        for (int i = 0; i < 4 && all; i++)
            if ((mask >> i) & 1 && i != first)
                all = in_sorted(T->IX + T->IP[g[i]], T->IP[g[i] + 1] - T->IP[g[i]], T->IX[j]);
        found += all;
    }
    return found;
}

/* Is the sign 0 by construction? Q_DOT: plane a was built through point b. Q_DET4: the four
 * planes were built through one point (a null vector of their matrix), or three of them
 * through two distinct points, i.e. a line L (then the four meet where L meets the fourth, at
 * infinity if parallel: the direction of L is a null vector). */
static int zero_by_construction(const Kern *k, i64 kind, i64 a, i64 b, i64 c, i64 d)
{
    const Table *T = k->T;
    if (T->ni == 0 || (kind != Q_DOT && kind != Q_DET4))
        return 0;
    if (kind == Q_DOT) {
        i64 g = k->pl[a];
        return g < T->ni && in_sorted(T->IX + T->IP[g], T->IP[g + 1] - T->IP[g], b);
    }
    i64 g[4] = {k->pl[a], k->pl[b], k->pl[c], k->pl[d]};
    int known = 0;                         /* planes with incidences */
    for (int i = 0; i < 4; i++)
        if (g[i] < T->ni && T->IP[g[i] + 1] > T->IP[g[i]])
            known |= 1 << i;
    if (known == 15 && common_points(T, g, 15) >= 1)
        return 1;
    for (int skip = 0; skip < 4; skip++) {
        int three = 15 & ~(1 << skip);
        if ((known & three) == three && common_points(T, g, three) >= 2)
            return 1;
    }
    return 0;
}

/* A sign the filter left open (local planes; for Q_DOT, b is a point of the batch): zero by
 * construction, remembered, or computed exactly by the callback. */
int ck_exact(Kern *k, i64 kind, i64 a, i64 b, i64 c, i64 d)
{
    if (k->err)
        return 0;
    if (zero_by_construction(k, kind, a, b, c, d)) {
        k->n_zero++;
        return 0;
    }
    if (kind == Q_DET4) {
        int s = ck_det4_dd(k, a, b, c, d);
        if (s != 0) {
            k->n_filtered++;
            return s;
        }
    }
    i64 key[5] = {kind, a, b, c, d};
    if (k->kn_cap) {
        u64 m = (u64)k->kn_cap - 1, h = hash5(key) & m;
        while (k->kn[h].sign) {
            if (memcmp(k->kn[h].key, key, sizeof(key)) == 0)
                return k->kn[h].sign - 2;
            h = (h + 1) & m;
        }
    }
    PyGILState_STATE g = PyGILState_UNLOCKED;
    if (k->threaded)
        g = PyGILState_Ensure();
    PyObject *args;
    if (kind == Q_DOT)
        args = Py_BuildValue("(LL)", (long long)k->pl[a], (long long)b);
    else if (kind == Q_DET3)
        args = Py_BuildValue("(LLL)", (long long)k->pl[a], (long long)k->pl[b],
                             (long long)k->pl[c]);
    else
        args = Py_BuildValue("(LLLL)", (long long)k->pl[a], (long long)k->pl[b],
                             (long long)k->pl[c], (long long)k->pl[d]);
    if (!ck_args_built(k, args, g))
        return 0;
    int s = call_exact(k, kind, args);
    if (!k->err)
        known_insert(k, key, s);
    return s;
}
