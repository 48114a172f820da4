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
