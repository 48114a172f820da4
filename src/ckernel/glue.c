/* Material contiguity across one tetrahedron face, on flat states (paper section 3.4).
 *
 * The face is a plane of the mesh's table. On each side the facets of the pieces on that plane
 * are read from the state; two material cells, one on each side, are glued when an uncovered
 * facet of one and an uncovered facet of the other overlap with positive area. Two facets
 * with the same vertices (the same sets of defining plane triples) overlap; otherwise the
 * separating axis test over the edge lines of both decides, each sign certified by the float
 * filter or exact (ck.h): an edge of a facet is the trace of the piece's other facet through
 * its two ring vertices, and it separates when every vertex of the other facet lies on its
 * closed outer side. Both sides' states live in their own tasks; a vertex of one side is
 * tested against a plane of the other in the task of the plane (its three defining planes
 * numbered there too). */
#include "ck.h"

int ck_load(Kern *k, const char *buf, Py_ssize_t len, i64 **cells);

typedef struct {
    Kern k;
    i64 *cells;        /* cell of every piece */
    i64 npl0;          /* planes of the state itself (the bit sets cover these) */
    const uint8_t *mat;
    i64 nmat;
    i64 t;             /* local id of the face plane, -1: none */
    const i64 *traces; /* pairs of planes with the same trace on the face (global ids) */
    i64 ntr;
} side_t;

typedef struct {
    i64 piece, facet, cell;
    i64 *trip;         /* sorted defining triples (global ids) of the ring's vertices */
    i64 n;
    i64 *other;        /* the ring vertices' defining planes in the other side's task */
} open_t;

/* The local id of global plane g among the state's own planes, or -1. */
static i64 own_local(const side_t *s, i64 g)
{
    for (i64 i = 0; i < s->npl0; i++)
        if (s->k.pl[i] == g)
            return i;
    return -1;
}

static int trip_cmp(const void *x, const void *y)
{
    const i64 *a = x, *b = y;
    for (int j = 0; j < 3; j++)
        if (a[j] != b[j])
            return a[j] < b[j] ? -1 : 1;
    return 0;
}

/* The defining triples of a facet's ring vertices, each sorted, in sorted order. */
static i64 *facet_triples(const side_t *s, i64 p, i64 f)
{
    const Kern *k = &s->k;
    i64 r0 = FAF(f, 3), rl = FAF(f, 4);
    i64 *out = malloc(sizeof(i64) * (size_t)(3 * rl + 1));
    if (out == NULL)
        return NULL;
    for (i64 x = 0; x < rl; x++) {
        const i64 *v = k->VT + 4 * k->SV[PRK(p, 0) + k->RG[r0 + x]];
        i64 a = k->pl[v[0]], b = k->pl[v[1]], c = k->pl[v[2]], t;
        if (a > b)
            t = a, a = b, b = t;
        if (b > c)
            t = b, b = c, c = t;
        if (a > b)
            t = a, a = b, b = t;
        out[3 * x] = a, out[3 * x + 1] = b, out[3 * x + 2] = c;
    }
    qsort(out, (size_t)rl, 3 * sizeof(i64), trip_cmp);
    return out;
}

/* Side of plane q (local to task `kp`) at the vertex in slot x of side `sv`, whose defining
 * planes are l[0..2] in kp. */
static int cross_sign(side_t *sv, i64 x, Kern *kp, i64 q, const i64 *l)
{
    Kern *kv = &sv->k;
    i64 g = kp->pl[q], own = own_local(sv, g);
    if (own >= 0 && has(kv, x, own))
        return 0;
    /* a vertex on the face and on a plane with the same trace there lies on this one (the
     * common case: a vertex on an edge of the face, the planes the two tetrahedra's faces
     * through that edge) */
    for (i64 j = 0; j < 2 * sv->ntr && sv->t >= 0 && has(kv, x, sv->t); j++)
        if (sv->traces[j] == g) {
            i64 other = own_local(sv, sv->traces[j ^ 1]);
            if (other >= 0 && has(kv, x, other))
                return 0;
        }
    return det4_sign(kp, l[0], l[1], l[2], q) * (int)kv->VT[4 * kv->SV[x] + 3];
}

/* The defining planes of a facet's ring vertices (side sv) numbered in task kp; 0 or -1. */
static int map_ring(side_t *sv, open_t *o, Kern *kp)
{
    Kern *kv = &sv->k;
    i64 r0 = kv->FA[5 * o->facet + 3], rl = o->n, base = kv->PR[6 * o->piece];
    o->other = malloc(sizeof(i64) * (size_t)(3 * rl + 1));
    if (o->other == NULL) {
        PyErr_NoMemory();
        return -1;
    }
    for (i64 z = 0; z < rl; z++) {
        const i64 *v = kv->VT + 4 * kv->SV[base + kv->RG[r0 + z]];
        for (int j = 0; j < 3; j++)
            o->other[3 * z + j] = ck_local(kp, kv->pl[v[j]]);
    }
    return kp->err ? -1 : 0;
}

/* Is facet `fb` of side b clear of facet `fa` of side a, on the closed outer side of one of
 * fa's edge lines? */
static int separated_by(side_t *a, const open_t *fa, side_t *b, const open_t *fb)
{
    Kern *k = &a->k;
    i64 A = fa->piece, r0 = FAF(fa->facet, 3), rl = FAF(fa->facet, 4);
    const Kern *kb = &b->k;
    i64 q0 = kb->FA[5 * fb->facet + 3], ql = kb->FA[5 * fb->facet + 4];
    i64 base_b = kb->PR[6 * fb->piece];
    for (i64 x = 0; x < rl; x++) {
        i64 u = PRK(A, 0) + k->RG[r0 + x], w = PRK(A, 0) + k->RG[r0 + (x + 1) % rl];
        i64 side = 0, q = edge_trace(k, A, u, w, a->t, &side);
        if (q < 0)
            continue;
        int sep = 1;
        for (i64 z = 0; z < ql && sep; z++)
            if (side * cross_sign(b, base_b + kb->RG[q0 + z], k, q, fb->other + 3 * z) > 0)
                sep = 0;
        if (k->err)
            return 0;
        if (sep)
            return 1;
    }
    return 0;
}

/* The uncovered material facets of a side on its face plane; returns the count, or -1 on error. `single` gets the one material cell covering
 * the whole face when every facet is uncovered and material and all are of one cell (else
 * -1). */
static i64 face_facets(side_t *s, open_t **out, i64 *single)
{
    Kern *k = &s->k;
    *out = NULL;
    *single = -1;
    if (s->t < 0)
        return 0;
    i64 n = 0, cell = -1;
    int one = 1;
    open_t *o = malloc(sizeof(open_t) * (size_t)(k->npc + 1));
    if (o == NULL) {
        PyErr_NoMemory();
        return -1;
    }
    for (i64 p = 0; p < k->npc; p++)
        for (i64 f = PRK(p, 2); f < PRK(p, 3); f++) {
            if (FAF(f, 0) != s->t)
                continue;
            i64 c = s->cells[p];
            int material = c >= 0 && c < s->nmat && s->mat[c];
            int covered = (int)FAF(f, 2);
            if (covered || !material || (cell >= 0 && c != cell))
                one = 0;
            cell = c;
            if (material && !covered)
                o[n++] = (open_t){p, f, c, NULL, FAF(f, 4), NULL};
        }
    if (one && cell >= 0)
        *single = cell;
    *out = o;
    return n;
}

static void side_free(side_t *s)
{
    free(s->cells);
    ck_free(&s->k);
}

static int side_init(side_t *s, const Table *T, PyObject *blob, i64 face, PyObject *mat)
{
    memset(s, 0, sizeof(*s));
    s->k.T = T;
    s->k.nw = 1;
    s->t = -1;
    if (!PyBytes_Check(blob) || !PyBytes_Check(mat)) {
        PyErr_SetString(PyExc_TypeError, "face_pairs: states and material flags must be bytes");
        return -1;
    }
    if (ck_load(&s->k, PyBytes_AS_STRING(blob), PyBytes_GET_SIZE(blob), &s->cells) < 0)
        return -1;
    s->npl0 = s->k.npl;
    s->t = own_local(s, face);
    s->mat = (const uint8_t *)PyBytes_AS_STRING(mat);
    s->nmat = PyBytes_GET_SIZE(mat);
    return 0;
}

static int add_pair(PyObject *set, i64 a, i64 b)
{
    PyObject *t = Py_BuildValue("(LL)", (long long)a, (long long)b);
    if (t == NULL)
        return -1;
    int rc = PySet_Add(set, t);
    Py_DECREF(t);
    return rc;
}

/* The glued cell pairs of two sides (a set of (cell a, cell b)); NULL on error. */
static PyObject *pairs_of(side_t *a, side_t *b)
{
    open_t *oa = NULL, *ob = NULL;
    i64 sa, sb;
    PyObject *set = PySet_New(NULL);
    if (set == NULL)
        return NULL;
    i64 na = face_facets(a, &oa, &sa), nb = face_facets(b, &ob, &sb);
    if (na < 0 || nb < 0)
        goto fail;
    if (sa >= 0 && sb >= 0) {
        /* the pieces of each side tile the face: they overlap */
        if (add_pair(set, sa, sb) < 0)
            goto fail;
        goto done;
    }
    for (i64 y = 0; y < nb; y++)
        if ((ob[y].trip = facet_triples(b, ob[y].piece, ob[y].facet)) == NULL)
            goto nomem;
    for (i64 x = 0; x < na; x++) {
        open_t *fx = &oa[x];
        if ((fx->trip = facet_triples(a, fx->piece, fx->facet)) == NULL)
            goto nomem;
        /* an identical facet overlaps, and no other: the facets of one side have disjoint
         * interiors */
        int same = 0;
        for (i64 y = 0; y < nb; y++)
            if (ob[y].n == fx->n
                && memcmp(ob[y].trip, fx->trip, sizeof(i64) * (size_t)(3 * fx->n)) == 0) {
                same = 1;
                if (add_pair(set, fx->cell, ob[y].cell) < 0)
                    goto fail;
            }
        if (same)
            continue;
        if (fx->other == NULL && map_ring(a, fx, &b->k) < 0)
            goto fail;
        for (i64 y = 0; y < nb; y++) {
            if (ob[y].other == NULL && map_ring(b, &ob[y], &a->k) < 0)
                goto fail;
            PyObject *key = Py_BuildValue("(LL)", (long long)fx->cell, (long long)ob[y].cell);
            if (key == NULL)
                goto fail;
            int in = PySet_Contains(set, key);
            Py_DECREF(key);
            if (in < 0)
                goto fail;
            if (in)
                continue;
            int apart = separated_by(a, fx, b, &ob[y]);
            if (!a->k.err && !apart)
                apart = separated_by(b, &ob[y], a, fx);
            if (a->k.err || b->k.err)
                goto fail;
            if (!apart && add_pair(set, fx->cell, ob[y].cell) < 0)
                goto fail;
        }
    }
    goto done;
nomem:
    PyErr_NoMemory();
fail:
    Py_CLEAR(set);
done:
    for (i64 x = 0; oa != NULL && x < na; x++)
        free(oa[x].trip), free(oa[x].other);
    for (i64 y = 0; ob != NULL && y < nb; y++)
        free(ob[y].trip), free(ob[y].other);
    free(oa);
    free(ob);
    return set;
}

/* The material cells of one side with an uncovered facet on the face (a set of cells). */
static PyObject *open_cells(side_t *s)
{
    open_t *o = NULL;
    i64 single;
    i64 n = face_facets(s, &o, &single);
    PyObject *set = n < 0 ? NULL : PySet_New(NULL);
    for (i64 x = 0; set != NULL && x < n; x++) {
        PyObject *c = PyLong_FromLongLong((long long)o[x].cell);
        if (c == NULL || PySet_Add(set, c) < 0)
            Py_CLEAR(set);
        Py_XDECREF(c);
    }
    free(o);
    return set;
}

/* The pairs (or open cells) across one face; NULL on error. */
static PyObject *one_face(const Table *T, PyObject *blob_a, PyObject *blob_b, i64 face,
                          PyObject *mat_a, PyObject *mat_b, const i64 *traces, i64 ntr,
                          i64 *nfil, i64 *nex)
{
    side_t a, b;
    PyObject *result = NULL;
    int have_a = blob_a != Py_None, have_b = blob_b != Py_None;
    memset(&a, 0, sizeof(a));
    memset(&b, 0, sizeof(b));
    if (!have_a && !have_b) {
        PyErr_SetString(PyExc_ValueError, "face_pairs: no state on either side");
        return NULL;
    }
    if ((have_a && side_init(&a, T, blob_a, face, mat_a) < 0)
        || (have_b && side_init(&b, T, blob_b, face, mat_b) < 0)) {
        if (!PyErr_Occurred())
            PyErr_SetString(PyExc_ValueError, "face_pairs: not a flat cutfem state");
        goto done;
    }
    a.traces = b.traces = traces;
    a.ntr = b.ntr = ntr;
    if (have_a && have_b)
        result = pairs_of(&a, &b);
    else
        result = open_cells(have_a ? &a : &b);
    *nfil += a.k.n_filtered + b.k.n_filtered;
    *nex += a.k.n_exact + b.k.n_exact;
done:
    if (PyErr_Occurred())
        Py_CLEAR(result);
    if (have_a)
        side_free(&a);
    if (have_b)
        side_free(&b);
    return result;
}

PyObject *ck_py_face_pairs(PyObject *self, PyObject *args)
{
    (void)self;
    PyObject *obj[6], *cb, *sa, *sb, *ma, *mb;
    if (!PyArg_ParseTuple(args, "OOOOOOOOOOO", &obj[0], &obj[1], &obj[2], &obj[3], &cb, &sa,
                          &sb, &obj[4], &ma, &mb, &obj[5]))
        return NULL;
    if (!PyList_Check(sa) || !PyList_Check(sb) || !PyList_Check(ma) || !PyList_Check(mb)) {
        PyErr_SetString(PyExc_TypeError, "face_pairs: states and material flags must be lists");
        return NULL;
    }
    Py_buffer B[6];
    static const Py_ssize_t item[6] = {8, 1, 8, 8, 8, 48};
    int held = 0;
    PyObject *result = NULL, *list = NULL;
    for (; held < 6; held++) {
        if (PyObject_GetBuffer(obj[held], &B[held], PyBUF_C_CONTIGUOUS) < 0)
            goto out;
        if (B[held].len % item[held] != 0) {
            held++;
            PyErr_SetString(PyExc_ValueError, "face_pairs: an array of the wrong size");
            goto out;
        }
    }
    Py_ssize_t n = PyList_GET_SIZE(sa);
    if (PyList_GET_SIZE(sb) != n || PyList_GET_SIZE(ma) != n || PyList_GET_SIZE(mb) != n
        || B[4].len != 8 * n || B[5].len != 48 * n) {
        PyErr_SetString(PyExc_ValueError, "face_pairs: per-face inputs of different lengths");
        goto out;
    }
    const double *bnd = B[3].buf;
    Table T = {B[0].buf, B[1].buf, B[2].buf, NULL, (i64)B[1].len, NULL, NULL, 0, bnd[0],
               bnd[1], cb};
    const i64 *faces = B[4].buf, *traces = B[5].buf;
    i64 nfil = 0, nex = 0;
    list = PyList_New(n);
    for (Py_ssize_t i = 0; list != NULL && i < n; i++) {
        PyObject *r = one_face(&T, PyList_GET_ITEM(sa, i), PyList_GET_ITEM(sb, i), faces[i],
                               PyList_GET_ITEM(ma, i), PyList_GET_ITEM(mb, i), traces + 6 * i,
                               3, &nfil, &nex);
        if (r == NULL)
            Py_CLEAR(list);
        else
            PyList_SET_ITEM(list, i, r);
    }
    if (list != NULL)
        result = Py_BuildValue("(OLL)", list, (long long)nfil, (long long)nex);
    Py_XDECREF(list);
out:
    for (int i = 0; i < held; i++)
        PyBuffer_Release(&B[i]);
    return result;
}

/* Connected components of an undirected graph on n vertices, edges a[k] - b[k] (union-find:
 * every root is the least vertex of its tree, path halving), labelled by least vertex: a
 * component's label is the number of components whose least vertex comes before its own, which
 * is scipy's connected_components labelling. Writes the labels into `labels` (int64, n) and
 * returns the number of components. */
PyObject *ck_py_components(PyObject *self, PyObject *args)
{
    (void)self;
    long long n;
    PyObject *oa, *ob, *ol;
    if (!PyArg_ParseTuple(args, "LOOO", &n, &oa, &ob, &ol))
        return NULL;
    Py_buffer A, B, L;
    if (PyObject_GetBuffer(oa, &A, PyBUF_C_CONTIGUOUS) < 0)
        return NULL;
    if (PyObject_GetBuffer(ob, &B, PyBUF_C_CONTIGUOUS) < 0) {
        PyBuffer_Release(&A);
        return NULL;
    }
    if (PyObject_GetBuffer(ol, &L, PyBUF_C_CONTIGUOUS | PyBUF_WRITABLE) < 0) {
        PyBuffer_Release(&A);
        PyBuffer_Release(&B);
        return NULL;
    }
    PyObject *result = NULL;
    i64 *root = NULL;
    if (n < 0 || A.len != B.len || A.len % 8 != 0 || L.len != 8 * n) {
        PyErr_SetString(PyExc_ValueError, "components: arrays of the wrong size");
        goto out;
    }
    const i64 *a = A.buf, *b = B.buf;
    i64 *lab = L.buf, ne = (i64)(A.len / 8);
    for (i64 e = 0; e < ne; e++)
        if (a[e] < 0 || a[e] >= n || b[e] < 0 || b[e] >= n) {
            PyErr_SetString(PyExc_ValueError, "components: a vertex out of range");
            goto out;
        }
    root = malloc(sizeof(i64) * (size_t)(n > 0 ? n : 1));
    if (root == NULL) {
        PyErr_NoMemory();
        goto out;
    }
    for (i64 i = 0; i < n; i++)
        root[i] = i;
    for (i64 e = 0; e < ne; e++) {
        i64 x = a[e], y = b[e];
        while (root[x] != x) {
            root[x] = root[root[x]];
            x = root[x];
        }
        while (root[y] != y) {
            root[y] = root[root[y]];
            y = root[y];
        }
        if (x < y)
            root[y] = x;
        else if (y < x)
            root[x] = y;
    }
    i64 count = 0;
    for (i64 i = 0; i < n; i++) {
        i64 r = i;
        while (root[r] != r)
            r = root[r];
        /* r <= i: a root is the least vertex of its component, labelled when first met */
        lab[i] = r == i ? count++ : lab[r];
    }
    result = PyLong_FromLongLong((long long)count);
out:
    free(root);
    PyBuffer_Release(&A);
    PyBuffer_Release(&B);
    PyBuffer_Release(&L);
    return result;
}

/* Faces of a simplex mesh (see face_topology_doc in module.c). A face slot s = k t + i is
 * face i (opposite vertex i) of element t; its vertices sorted ascending are its key. */
typedef struct {
    i64 key, s;        /* the second and third sorted vertex b n + c (b in 2D), the slot */
} slot_t;

static int slot_cmp(const void *x, const void *y)
{
    const slot_t *p = x, *q = y;
    if (p->key != q->key)
        return p->key < q->key ? -1 : 1;
    return p->s < q->s ? -1 : p->s > q->s;
}

static void sort_slots(slot_t *v, i64 n)
{
    if (n > 64) {
        qsort(v, (size_t)n, sizeof(slot_t), slot_cmp);
        return;
    }
    for (i64 i = 1; i < n; i++) {
        slot_t x = v[i];
        i64 j = i;
        while (j > 0 && slot_cmp(&v[j - 1], &x) > 0) {
            v[j] = v[j - 1];
            j--;
        }
        v[j] = x;
    }
}

PyObject *ck_py_face_topology(PyObject *self, PyObject *args)
{
    (void)self;
    PyObject *obj[11];
    long long nn;
    if (!PyArg_ParseTuple(args, "OOLOOOOOOOOO", &obj[0], &obj[1], &nn, &obj[2], &obj[3],
                          &obj[4], &obj[5], &obj[6], &obj[7], &obj[8], &obj[9], &obj[10]))
        return NULL;
    /* T, face_vertices, then outputs: tet_face, boundary, p_t1, p_i1, p_t2, p_i2, local2,
     * tet_pair, neighbor */
    Py_buffer B[11];
    int held = 0;
    PyObject *result = NULL;
    i64 *start = NULL, *pair_s = NULL, *tcount = NULL;
    slot_t *bucket = NULL;
    for (; held < 11; held++)
        if (PyObject_GetBuffer(obj[held], &B[held],
                               held < 2 ? PyBUF_C_CONTIGUOUS | PyBUF_FORMAT
                                        : PyBUF_C_CONTIGUOUS | PyBUF_WRITABLE) < 0)
            goto out;
    Py_ssize_t tsize = B[0].itemsize;
    if (B[0].ndim != 2 || (tsize != 4 && tsize != 8) || B[1].ndim != 2
        || B[1].itemsize != 8 || B[1].shape[0] != B[0].shape[1]
        || B[1].shape[1] != B[0].shape[1] - 1 || (B[0].shape[1] != 3 && B[0].shape[1] != 4)) {
        PyErr_SetString(PyExc_ValueError, "face_topology: elements (m, 3 or 4) of int32/int64 "
                        "and face vertices (k, k - 1) of int64");
        goto out;
    }
    i64 m = (i64)B[0].shape[0], k = (i64)B[0].shape[1], ns = m * k, d = k - 1;
    if (nn > 3037000499LL) {       /* b n + c must fit in int64 */
        PyErr_SetString(PyExc_ValueError, "face_topology: too many nodes");
        goto out;
    }
    const int32_t *t32 = tsize == 4 ? B[0].buf : NULL;
    const i64 *t64 = tsize == 8 ? B[0].buf : NULL;
    const i64 *fv = B[1].buf;
    i64 *tet_face = B[2].buf, *p_t1 = B[4].buf, *p_i1 = B[5].buf, *p_t2 = B[6].buf;
    i64 *p_i2 = B[7].buf, *local2 = B[8].buf, *tet_pair = B[9].buf, *neighbor = B[10].buf;
    uint8_t *boundary = B[3].buf;
    i64 np_max = ns / 2;
    if (B[2].len != 8 * ns || B[3].len != ns || B[9].len != 8 * ns || B[10].len != 8 * ns
        || B[4].len != 8 * np_max
        || B[5].len != 8 * np_max || B[6].len != 8 * np_max || B[7].len != 8 * np_max
        || B[8].len != 8 * d * np_max) {
        PyErr_SetString(PyExc_ValueError, "face_topology: outputs of the wrong size");
        goto out;
    }
#define TV(s) (t32 != NULL ? (i64)t32[s] : t64[s])
    for (i64 s = 0; s < ns; s++)
        if (TV(s) < 0 || TV(s) >= nn) {
            PyErr_SetString(PyExc_ValueError, "face_topology: a node index out of range");
            goto out;
        }
    start = calloc((size_t)nn + 2, sizeof(i64));
    bucket = malloc(sizeof(slot_t) * (size_t)(ns + 1));
    pair_s = malloc(sizeof(i64) * (size_t)(2 * np_max + 2));
    tcount = calloc((size_t)m + 2, sizeof(i64));
    if (start == NULL || bucket == NULL || pair_s == NULL || tcount == NULL) {
        PyErr_NoMemory();
        goto out;
    }
    /* bucket the slots by their least vertex (stable), with their other two sorted */
    for (i64 s = 0; s < ns; s++) {
        const i64 *f = fv + d * (s % k), base = k * (s / k);
        i64 least = TV(base + f[0]);
        for (i64 j = 1; j < d; j++)
            if (TV(base + f[j]) < least)
                least = TV(base + f[j]);
        start[least + 1]++;
    }
    for (i64 v = 0; v < nn; v++)
        start[v + 1] += start[v];
    for (i64 s = 0; s < ns; s++) {
        const i64 *f = fv + d * (s % k), base = k * (s / k);
        i64 v[3];
        for (i64 j = 0; j < d; j++)
            v[j] = TV(base + f[j]);
        for (i64 x = 1; x < d; x++)        /* insertion sort of 2 or 3 values */
            for (i64 y = x; y > 0 && v[y - 1] > v[y]; y--) {
                i64 w = v[y];
                v[y] = v[y - 1];
                v[y - 1] = w;
            }
        bucket[start[v[0]]++] = (slot_t){d == 3 ? v[1] * nn + v[2] : v[1], s};
    }
    for (i64 v = nn; v > 0; v--)
        start[v] = start[v - 1];
    start[0] = 0;
    /* within a bucket by (second, third vertex, slot): lexicographic ranks, runs of equals */
    i64 rank = 0, npairs = 0;
    for (i64 v = 0; v < nn; v++) {
        slot_t *b = bucket + start[v];
        i64 n = start[v + 1] - start[v];
        sort_slots(b, n);
        for (i64 x = 0; x < n;) {
            i64 y = x + 1;
            while (y < n && b[y].key == b[x].key)
                y++;
            for (i64 z = x; z < y; z++) {
                tet_face[b[z].s] = rank;
                boundary[b[z].s] = y - x == 1;
                tet_pair[b[z].s] = -1;
                neighbor[b[z].s] = -1;
            }
            if (y - x == 2) {
                pair_s[2 * npairs] = b[x].s;       /* the lower slot first */
                pair_s[2 * npairs + 1] = b[x + 1].s;
                tcount[b[x].s / k + 1]++;
                npairs++;
            }
            rank++;
            x = y;
        }
    }
    /* the pairs ordered by their first element, stably (then by rank) */
    for (i64 t = 0; t < m; t++)
        tcount[t + 1] += tcount[t];
    for (i64 p = 0; p < npairs; p++) {
        i64 s1 = pair_s[2 * p], s2 = pair_s[2 * p + 1];
        i64 q = tcount[s1 / k]++;
        i64 t1 = s1 / k, i1 = s1 % k, t2 = s2 / k, i2 = s2 % k;
        p_t1[q] = t1, p_i1[q] = i1, p_t2[q] = t2, p_i2[q] = i2;
        tet_pair[s1] = q, tet_pair[s2] = q;
        neighbor[s1] = t2, neighbor[s2] = t1;
        for (i64 j = 0; j < d; j++) {
            i64 w = TV(k * t1 + fv[d * i1 + j]), pos = 0;
            for (i64 c = 1; c < k; c++)
                if (TV(k * t2 + c) == w)
                    pos = c;
            local2[d * q + j] = pos;
        }
    }
#undef TV
    result = Py_BuildValue("(LL)", (long long)rank, (long long)npairs);
out:
    free(start);
    free(bucket);
    free(pair_s);
    free(tcount);
    for (int i = 0; i < held; i++)
        PyBuffer_Release(&B[i]);
    return result;
}

/* The elements around each node (see node_elements_doc in module.c): a stable counting sort
 * of the element slots by node. */
PyObject *ck_py_node_elements(PyObject *self, PyObject *args)
{
    (void)self;
    PyObject *ot, *os, *oe;
    long long nn;
    if (!PyArg_ParseTuple(args, "OLOO", &ot, &nn, &os, &oe))
        return NULL;
    Py_buffer B[3];
    PyObject *obj[3] = {ot, os, oe};
    int held = 0;
    PyObject *result = NULL;
    for (; held < 3; held++)
        if (PyObject_GetBuffer(obj[held], &B[held],
                               held == 0 ? PyBUF_C_CONTIGUOUS | PyBUF_FORMAT
                                         : PyBUF_C_CONTIGUOUS | PyBUF_WRITABLE) < 0)
            goto out;
    Py_ssize_t tsize = B[0].itemsize;
    if (B[0].ndim != 2 || (tsize != 4 && tsize != 8) || nn < 0) {
        PyErr_SetString(PyExc_ValueError, "node_elements: elements (m, k) of int32/int64");
        goto out;
    }
    i64 k = (i64)B[0].shape[1], ns = (i64)B[0].shape[0] * k;
    if (B[1].len != 8 * (nn + 1) || B[2].len != 8 * ns) {
        PyErr_SetString(PyExc_ValueError, "node_elements: outputs of the wrong size");
        goto out;
    }
    const int32_t *t32 = tsize == 4 ? B[0].buf : NULL;
    const i64 *t64 = tsize == 8 ? B[0].buf : NULL;
    i64 *start = B[1].buf, *elems = B[2].buf;
#define TV(s) (t32 != NULL ? (i64)t32[s] : t64[s])
    memset(start, 0, sizeof(i64) * (size_t)(nn + 1));
    for (i64 s = 0; s < ns; s++) {
        if (TV(s) < 0 || TV(s) >= nn) {
            PyErr_SetString(PyExc_ValueError, "node_elements: a node index out of range");
            goto out;
        }
        start[TV(s) + 1]++;
    }
    for (i64 v = 0; v < nn; v++)
        start[v + 1] += start[v];
    /* start[v] runs ahead while filling, then is shifted back */
    for (i64 s = 0; s < ns; s++)
        elems[start[TV(s)]++] = s / k;
#undef TV
    for (i64 v = nn; v > 0; v--)
        start[v] = start[v - 1];
    start[0] = 0;
    result = Py_None;
    Py_INCREF(result);
out:
    for (int i = 0; i < held; i++)
        PyBuffer_Release(&B[i]);
    return result;
}
