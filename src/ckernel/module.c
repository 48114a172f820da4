/* The Python interface of the compiled cutting kernel, cutfem.geometry.ckernel (see ck.h).
 *
 * refine_batch refines many tetrahedra at once: each task loads its flat state (or builds the
 * uncut tetrahedron), numbers the planes of its insertions locally, inserts the polygons into
 * its pieces, marks the facets covered by the union of coplanar polygons, labels the material
 * components, computes the cells' volumes and writes the new flat state. */
#include "ck.h"

int ck_load(Kern *k, const char *buf, Py_ssize_t len, i64 **cells);
char *ck_save(Kern *k, const i64 *live, const i64 *cells, i64 nlive, Py_ssize_t *len);

/* ------------------------------------------------------------------------ buffers */
typedef struct {
    Py_buffer b;
    int held;
} buf_t;

static int get(PyObject *obj, buf_t *out, Py_ssize_t item, const char *name)
{
    if (PyObject_GetBuffer(obj, &out->b, PyBUF_C_CONTIGUOUS) < 0)
        return -1;
    out->held = 1;
    if (out->b.len % item != 0) {
        PyErr_Format(PyExc_ValueError, "%s: %zd bytes is not a whole number of %zd-byte items",
                     name, out->b.len, item);
        return -1;
    }
    return 0;
}

static void release(buf_t *bufs, int n)
{
    for (int i = 0; i < n; i++)
        if (bufs[i].held) {
            PyBuffer_Release(&bufs[i].b);
            bufs[i].held = 0;
        }
}

/* ------------------------------------------------------------------------ a batch */
typedef struct {
    const i64 *plane, *orient, *e_ptr, *e_idx, *e_ori, *r_ptr, *r_idx, *r_ori, *t_ptr, *t_pts;
    const uint8_t *loose;
    i64 n;
} Polys;

typedef struct {
    const char *blob;      /* NULL: the uncut tetrahedron */
    Py_ssize_t blen;
    const i64 *faces, *sides;
    int sigma;
    const i64 *ins_poly, *ins_cell;
    i64 nins;
    const uint8_t *mat;
    i64 nmat;
    /* results */
    int touched;
    char *out;
    Py_ssize_t olen;
    i64 *origin;
    double *vol;
    i64 ncell;
    i64 n_filtered, n_exact, n_zero;
    int err;
    PyObject *exc[3];
} Task;

static int refine_task(const Table *T, const Polys *Y, Task *t, int threaded)
{
    Kern kk;
    memset(&kk, 0, sizeof(kk));
    Kern *k = &kk;
    k->T = T;
    k->threaded = threaded;
    k->nw = 1;
    i64 *cells = NULL, *loc = NULL, *labels = NULL;
    Poly *ys = NULL;
    ivec ord = {0}, ocell = {0}, ord2 = {0}, ocell2 = {0}, out = {0};
    int rc = -1;
    if (t->blob != NULL) {
        if (ck_load(k, t->blob, t->blen, &cells) < 0)
            goto done;
    } else {
        if (ck_initial(k, t->faces, t->sides, t->sigma) < 0)
            goto done;
        cells = calloc(1, sizeof(i64));
        if (cells == NULL) {
            ck_fail_nomem(k);
            goto done;
        }
    }
    /* the insertions' planes in local numbers */
    i64 nloc = 0;
    for (i64 m = 0; m < t->nins; m++) {
        i64 y = t->ins_poly[m];
        nloc += 2 * (Y->e_ptr[y + 1] - Y->e_ptr[y]) + 2 * (Y->r_ptr[y + 1] - Y->r_ptr[y]);
    }
    ys = calloc((size_t)t->nins + 1, sizeof(Poly));
    loc = malloc(sizeof(i64) * (size_t)(nloc + 1));
    if (ys == NULL || loc == NULL) {
        ck_fail_nomem(k);
        goto done;
    }
    i64 *w = loc;
    for (i64 m = 0; m < t->nins; m++) {
        i64 y = t->ins_poly[m];
        if (y < 0 || y >= Y->n) {
            if (!threaded)
                PyErr_SetString(PyExc_IndexError, "refine_batch: polygon index out of range");
            k->err = 1;
            goto done;
        }
        Poly *p = &ys[m];
        p->t = ck_local(k, Y->plane[y]);
        p->tori = Y->orient[y];
        p->cell = t->ins_cell[m];
        p->loose = Y->loose[y];
        i64 e0 = Y->e_ptr[y], e1 = Y->e_ptr[y + 1], r0 = Y->r_ptr[y], r1 = Y->r_ptr[y + 1];
        p->ne = e1 - e0;
        p->eidx = w;
        for (i64 j = e0; j < e1; j++)
            *w++ = Y->e_idx[j] < 0 ? -1 : ck_local(k, Y->e_idx[j]);
        p->eori = Y->e_ori + e0;
        p->npr = r1 - r0;
        p->prism = w;
        for (i64 j = r0; j < r1; j++)
            *w++ = ck_local(k, Y->r_idx[j]);
        p->porient = Y->r_ori + r0;
        p->tpts = Y->t_pts + Y->t_ptr[y];
        p->ntp = Y->t_ptr[y + 1] - Y->t_ptr[y];
        if (k->err)
            goto done;
    }
    if (ck_set_width(k, (int)((k->npl + 63) / 64)) < 0)
        goto done;
    for (i64 p = 0; p < k->npc; p++)
        if (ck_push(k, &ord, p) < 0 || ck_push(k, &ocell, cells[p]) < 0)
            goto done;
    int touched = 0;
    for (i64 m = 0; m < t->nins; m++) {
        i64 cell = ys[m].cell;
        if (cell < 0 || cell >= t->nmat || !t->mat[cell])
            continue;
        ord2.n = ocell2.n = 0;
        int changed = 0;
        for (i64 i = 0; i < ord.n; i++) {
            i64 p = ord.d[i];
            if (ocell.d[i] == cell) {
                out.n = 0;
                int got = ck_insert(k, p, &ys[m], &out);
                if (got < 0 || k->err)
                    goto done;
                if (got) {
                    changed = 1;
                    for (i64 x = 0; x < out.n; x++)
                        if (ck_push(k, &ord2, out.d[x]) < 0 || ck_push(k, &ocell2, cell) < 0)
                            goto done;
                    continue;
                }
            }
            if (ck_push(k, &ord2, p) < 0 || ck_push(k, &ocell2, ocell.d[i]) < 0)
                goto done;
        }
        if (changed) {
            ivec s = ord;
            ord = ord2, ord2 = s;
            s = ocell, ocell = ocell2, ocell2 = s;
            touched = 1;
        }
    }
    /* an uncut tetrahedron with no insertions is asked for its initial state (its cells,
     * origins and volumes, written like any other: compiled.initial_states) */
    if (t->blob == NULL && t->nins == 0)
        touched = 1;
    t->touched = touched;
    if (!touched) {
        rc = 0;
        goto done;
    }
    if (ck_mark_covered(k, ord.d, ocell.d, ord.n, ys, t->nins) < 0)
        goto done;
    labels = malloc(sizeof(i64) * (size_t)(ord.n + 1));
    t->origin = malloc(sizeof(i64) * (size_t)(ord.n + 1));
    if (labels == NULL || t->origin == NULL) {
        ck_fail_nomem(k);
        goto done;
    }
    if (ck_components(k, ord.d, ocell.d, ord.n, labels, t->origin, &t->ncell) < 0)
        goto done;
    t->vol = malloc(sizeof(double) * (size_t)(t->ncell + 1));
    if (t->vol == NULL) {
        ck_fail_nomem(k);
        goto done;
    }
    if (ck_volumes(k, ord.d, labels, ord.n, t->ncell, t->vol) < 0)
        goto done;
    t->out = ck_save(k, ord.d, labels, ord.n, &t->olen);
    if (t->out == NULL)
        goto done;
    rc = 0;
done:
    t->n_filtered = k->n_filtered;
    t->n_exact = k->n_exact;
    t->n_zero = k->n_zero;
    if (rc < 0 || k->err) {
        rc = -1;
        t->err = 1;
        memcpy(t->exc, k->exc, sizeof(t->exc));
    }
    free(cells), free(loc), free(ys), free(labels);
    free(ord.d), free(ocell.d), free(ord2.d), free(ocell2.d), free(out.d);
    ck_free(k);
    return rc;
}

/* ------------------------------------------------------------------------ threads */
/* The tasks of a batch are independent (each its own Kern; the table and polygons are only
 * read), so they may run on several threads, each taking the next task from a shared counter;
 * a threaded task takes the GIL around its exact callbacks and keeps its exception. */
#ifndef _WIN32
#include <pthread.h>

typedef struct {
    const Table *T;
    const Polys *Y;
    Task *tasks;
    Py_ssize_t n, next;
    pthread_mutex_t lock;
} Queue;

static void *run_queue(void *arg)
{
    Queue *q = arg;
    for (;;) {
        pthread_mutex_lock(&q->lock);
        Py_ssize_t i = q->next++;
        pthread_mutex_unlock(&q->lock);
        if (i >= q->n)
            return NULL;
        refine_task(q->T, q->Y, &q->tasks[i], 1);
    }
}

#define MAX_THREADS 64

/* Run every task over `threads` threads (this one included), without the GIL. */
static void run_threaded(const Table *T, const Polys *Y, Task *tasks, Py_ssize_t n, int threads)
{
    Queue q = {T, Y, tasks, n, 0};
    pthread_t th[MAX_THREADS];
    int started = 0;
    pthread_mutex_init(&q.lock, NULL);
    Py_BEGIN_ALLOW_THREADS
    for (int i = 1; i < threads && i < MAX_THREADS; i++)
        if (pthread_create(&th[started], NULL, run_queue, &q) == 0)
            started++;
    run_queue(&q);
    for (int i = 0; i < started; i++)
        pthread_join(th[i], NULL);
    Py_END_ALLOW_THREADS
    pthread_mutex_destroy(&q.lock);
}
#define CK_THREADS 1
#endif

static void task_free(Task *t)
{
    free(t->out), free(t->origin), free(t->vol);
    t->out = NULL, t->origin = NULL, t->vol = NULL;
    Py_XDECREF(t->exc[0]), Py_XDECREF(t->exc[1]), Py_XDECREF(t->exc[2]);
    t->exc[0] = t->exc[1] = t->exc[2] = NULL;
}

enum {
    B_P, B_F, B_PS, B_D, B_Q, B_G, B_BND, B_PPL, B_POR, B_PLO, B_EPT, B_EID, B_EOR, B_RPT,
    B_RID, B_ROR, B_TPT, B_TPS, B_FACE, B_SIDE, B_SIG, B_IPT, B_IPO, B_ICE, B_MPT, B_MAT, NB
};

static const char *const B_NAMES[NB] = {
    "P", "F", "PS", "D", "Q", "G", "BND", "poly_plane", "poly_orient", "poly_loose", "e_ptr",
    "e_idx", "e_ori", "r_ptr", "r_idx", "r_ori", "t_ptr", "t_pts", "faces", "sides", "sigma",
    "ins_ptr", "ins_poly", "ins_cell", "mat_ptr", "mat"};

static const Py_ssize_t B_ITEM[NB] = {
    8, 1, 8, 8, 8, 1, 8, 8, 8, 1, 8, 8, 8, 8, 8, 8, 8, 8, 8, 8, 8, 8, 8, 8, 8, 1};

PyDoc_STRVAR(refine_batch_doc,
"refine_batch(P, F, PS, D, Q, G, BND, exact, poly_plane, poly_orient, poly_loose, e_ptr,\n"
"             e_idx, e_ori, r_ptr, r_idx, r_ori, t_ptr, t_pts, states, faces, sides, sigma,\n"
"             ins_ptr, ins_poly, ins_cell, mat_ptr, mat[, inc_ptr, inc_pts, threads])\n"
"\n"
"Refine the tetrahedra of a batch. The plane table: scaled float rows P (n, 4), whether the\n"
"filter may use them F, the sign of the dropped normal component PS, double-double rows D\n"
"(n, 8); the polygons' points Q (W > 0) and G; the filter's bound BND (rel, abs, and\n"
"optionally two margins added to the certified boxes' radii: refinement, facets; 0 when\n"
"absent; and the multiplier of the double-double det4 stage's bound, 1; absent or 0: off);\n"
"exact(kind, args),\n"
"called with global plane ids for every sign the filter cannot certify. Per polygon: its\n"
"plane and orientation, whether an edge has no splitting plane, and as CSR ranges its\n"
"splitting edge planes (-1: none) and orientations, prism planes and orientations, points.\n"
"Per task: its flat state (bytes) or None (the uncut tetrahedron with face planes faces[t],\n"
"inside sides[t] and orientation sigma[t]), its insertions (polygon, cell) and the material\n"
"flag of its old cells, as CSR ranges. Optionally the incidences by construction: for global\n"
"plane g < len(inc_ptr) - 1, inc_pts[inc_ptr[g]:inc_ptr[g + 1]] are the batch points (sorted)\n"
"the plane was built through; a sign those decide is 0 with no arithmetic.\n"
"\n"
"An uncut task with no insertions gives its initial state. threads > 1: the tasks run on that\n"
"many threads (this one included, without the GIL; one where threads are not built).\n"
"\n"
"Returns (results, n_filtered, n_exact, n_zero): per task None (untouched) or (state, origin,\n"
"volumes): the new flat state, the old cell of every new cell (int64) and every cell's\n"
"volume rounded to nearest (float64; NaN where the certified bound cannot decide it);\n"
"n_zero the signs found 0 by construction.");

static PyObject *py_refine_batch(PyObject *self, PyObject *args)
{
    PyObject *obj[NB], *cb, *states, *inc[2] = {NULL, NULL};
    int threads = 1;
    buf_t B[NB], BI[2];
    memset(B, 0, sizeof(B));
    memset(BI, 0, sizeof(BI));
    if (!PyArg_ParseTuple(args, "OOOOOOOOOOOOOOOOOOOOOOOOOOOO|OOi", &obj[B_P], &obj[B_F],
                          &obj[B_PS], &obj[B_D], &obj[B_Q], &obj[B_G], &obj[B_BND], &cb,
                          &obj[B_PPL], &obj[B_POR], &obj[B_PLO], &obj[B_EPT], &obj[B_EID],
                          &obj[B_EOR], &obj[B_RPT], &obj[B_RID], &obj[B_ROR], &obj[B_TPT],
                          &obj[B_TPS], &states, &obj[B_FACE], &obj[B_SIDE], &obj[B_SIG],
                          &obj[B_IPT], &obj[B_IPO], &obj[B_ICE], &obj[B_MPT], &obj[B_MAT],
                          &inc[0], &inc[1], &threads))
        return NULL;
    if (!PyCallable_Check(cb) || !PyList_Check(states)) {
        PyErr_SetString(PyExc_TypeError, "refine_batch: exact must be callable, states a list");
        return NULL;
    }
    for (int i = 0; i < NB; i++)
        if (get(obj[i], &B[i], B_ITEM[i], B_NAMES[i]) < 0) {
            release(B, NB);
            return NULL;
        }
    Py_ssize_t ntask = PyList_GET_SIZE(states);
    const double *bnd = B[B_BND].b.buf;
    Table T = {B[B_P].b.buf, B[B_F].b.buf, B[B_PS].b.buf, B[B_D].b.buf, (i64)B[B_F].b.len,
               B[B_Q].b.buf, B[B_G].b.buf, (i64)B[B_G].b.len, bnd[0], bnd[1], cb};
    if (B[B_BND].b.len >= 4 * 8)
        T.box_m[0] = bnd[2], T.box_m[1] = bnd[3];
    if (B[B_BND].b.len >= 5 * 8)
        T.dd_bound = bnd[4];
    if (inc[0] != NULL && inc[1] != NULL) {
        if (get(inc[0], &BI[0], 8, "inc_ptr") < 0 || get(inc[1], &BI[1], 8, "inc_pts") < 0) {
            release(B, NB), release(BI, 2);
            return NULL;
        }
        T.IP = BI[0].b.buf, T.IX = BI[1].b.buf;
        T.ni = BI[0].b.len >= 16 ? (i64)(BI[0].b.len / 8) - 1 : 0;
        if (T.ni > 0 && (T.IP[T.ni] > (i64)(BI[1].b.len / 8) || T.IP[0] != 0)) {
            PyErr_SetString(PyExc_ValueError, "refine_batch: inc_ptr does not fit inc_pts");
            release(B, NB), release(BI, 2);
            return NULL;
        }
    }
    const i64 *ppl = B[B_PPL].b.buf;
    Polys Y = {ppl, B[B_POR].b.buf, B[B_EPT].b.buf, B[B_EID].b.buf, B[B_EOR].b.buf,
               B[B_RPT].b.buf, B[B_RID].b.buf, B[B_ROR].b.buf, B[B_TPT].b.buf, B[B_TPS].b.buf,
               B[B_PLO].b.buf, (i64)(B[B_PPL].b.len / 8)};
    const i64 *faces = B[B_FACE].b.buf, *sides = B[B_SIDE].b.buf, *sigma = B[B_SIG].b.buf;
    const i64 *ipt = B[B_IPT].b.buf, *ipo = B[B_IPO].b.buf, *ice = B[B_ICE].b.buf;
    const i64 *mpt = B[B_MPT].b.buf;
    const uint8_t *mat = B[B_MAT].b.buf;
    PyObject *result = NULL, *list = NULL;
    if (B[B_FACE].b.len < (Py_ssize_t)(32 * ntask) || B[B_SIDE].b.len < (Py_ssize_t)(32 * ntask)
        || B[B_SIG].b.len < (Py_ssize_t)(8 * ntask) || B[B_IPT].b.len < 8 * (ntask + 1)
        || B[B_MPT].b.len < 8 * (ntask + 1)) {
        PyErr_SetString(PyExc_ValueError, "refine_batch: per-task arrays too short");
        release(B, NB), release(BI, 2);
        return NULL;
    }
    Task *tasks = calloc((size_t)ntask + 1, sizeof(Task));
    if (tasks == NULL) {
        release(B, NB), release(BI, 2);
        return PyErr_NoMemory();
    }
    for (Py_ssize_t i = 0; i < ntask; i++) {
        Task *t = &tasks[i];
        PyObject *st = PyList_GET_ITEM(states, i);
        if (st != Py_None) {
            if (!PyBytes_Check(st)) {
                PyErr_SetString(PyExc_TypeError, "refine_batch: a state must be bytes or None");
                goto fail;
            }
            t->blob = PyBytes_AS_STRING(st);
            t->blen = PyBytes_GET_SIZE(st);
        }
        t->faces = faces + 4 * i, t->sides = sides + 4 * i, t->sigma = (int)sigma[i];
        t->ins_poly = ipo + ipt[i], t->ins_cell = ice + ipt[i], t->nins = ipt[i + 1] - ipt[i];
        t->mat = mat + mpt[i], t->nmat = mpt[i + 1] - mpt[i];
    }
    i64 nfil = 0, nex = 0, nzero = 0;
#ifdef CK_THREADS
    if (threads > 1 && ntask > 1) {
        run_threaded(&T, &Y, tasks, ntask, threads);
        for (Py_ssize_t i = 0; i < ntask; i++) {
            Task *t = &tasks[i];
            nfil += t->n_filtered, nex += t->n_exact, nzero += t->n_zero;
            if (t->err) {        /* the first failed task's exception, as run in order */
                if (t->exc[0] != NULL) {
                    PyErr_Restore(t->exc[0], t->exc[1], t->exc[2]);
                    t->exc[0] = t->exc[1] = t->exc[2] = NULL;
                } else {
                    PyErr_SetString(PyExc_RuntimeError, "refine_batch failed");
                }
                goto fail;
            }
        }
    } else
#endif
    for (Py_ssize_t i = 0; i < ntask; i++) {
        int rc = refine_task(&T, &Y, &tasks[i], 0);
        nfil += tasks[i].n_filtered, nex += tasks[i].n_exact, nzero += tasks[i].n_zero;
        if (rc < 0) {
            if (!PyErr_Occurred())
                PyErr_SetString(PyExc_RuntimeError, "refine_batch failed");
            goto fail;
        }
    }
    list = PyList_New(ntask);
    if (list == NULL)
        goto fail;
    for (Py_ssize_t i = 0; i < ntask; i++) {
        Task *t = &tasks[i];
        PyObject *item;
        if (!t->touched) {
            item = Py_None;
            Py_INCREF(item);
        } else {
            item = Py_BuildValue("(y#y#y#)", t->out, t->olen, (const char *)t->origin,
                                 (Py_ssize_t)(8 * t->ncell), (const char *)t->vol,
                                 (Py_ssize_t)(8 * t->ncell));
            if (item == NULL)
                goto fail;
        }
        PyList_SET_ITEM(list, i, item);
        task_free(t);
    }
    result = Py_BuildValue("(OLLL)", list, (long long)nfil, (long long)nex,
                           (long long)nzero);
fail:
    Py_XDECREF(list);
    for (Py_ssize_t i = 0; i < ntask; i++)
        task_free(&tasks[i]);
    free(tasks);
    release(B, NB);
    release(BI, 2);
    return result;
}

/* ------------------------------------------------------------------------ one predicate */
PyDoc_STRVAR(sign_doc,
"sign(P, F, Q, G, BND, exact, kind, a, b, c, d) -> (sign, decided_in_float)\n"
"\n"
"One predicate of the kernel (kinds 3: det of the normals of planes a, b, c; 4: det of\n"
"planes a, b, c, d; 5: plane a at point b), decided as the kernel decides it: by the float\n"
"filter when its bound certifies the sign, else by exact(kind, args).");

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
        if (get(obj[i], &B[i], item[i], name[i]) < 0) {
            release(B, 5);
            return NULL;
        }
    i64 np = (i64)B[1].b.len;
    i64 *ps = calloc((size_t)np + 1, sizeof(i64));
    const double *bnd = B[4].b.buf;
    Table T = {B[0].b.buf, B[1].b.buf, ps, NULL, np, B[2].b.buf, B[3].b.buf,
               (i64)B[3].b.len, bnd[0], bnd[1], cb};
    Kern kk;
    memset(&kk, 0, sizeof(kk));
    kk.T = &T;
    int sg = 0, ok = ps != NULL && (kind == Q_DET3 || kind == Q_DET4 || kind == Q_DOT);
    if (ok && kind == Q_DOT)
        ok = b >= 0 && b < T.nq;
    i64 l[4] = {-1, -1, -1, -1};
    i64 g[4] = {a, kind == Q_DOT ? 0 : b, kind == Q_DOT ? 0 : c, kind == Q_DET4 ? d : 0};
    for (int j = 0; j < 4 && ok; j++) {
        l[j] = ck_local(&kk, g[j]);
        ok = l[j] >= 0;
    }
    if (!ok && !PyErr_Occurred())
        PyErr_SetString(PyExc_ValueError, "sign: bad kind or index");
    else if (ok && kind == Q_DET3)
        sg = det3_sign(&kk, l[0], l[1], l[2]);
    else if (ok && kind == Q_DET4)
        sg = det4_sign(&kk, l[0], l[1], l[2], l[3]);
    else if (ok)
        sg = dot_sign(&kk, l[0], b);
    i64 filtered = kk.n_filtered;
    ck_free(&kk);
    free(ps);
    release(B, 5);
    if (PyErr_Occurred())
        return NULL;
    return Py_BuildValue("(iO)", sg, filtered ? Py_True : Py_False);
}

PyObject *ck_py_face_pairs(PyObject *self, PyObject *args);
PyObject *ck_py_components(PyObject *self, PyObject *args);
PyObject *ck_py_face_topology(PyObject *self, PyObject *args);
PyObject *ck_py_node_elements(PyObject *self, PyObject *args);

PyDoc_STRVAR(face_pairs_doc,
"face_pairs(P, F, PS, BND, exact, states_a, states_b, faces, materials_a, materials_b, traces)\n"
"    -> (results, n_filtered, n_exact)\n"
"\n"
"Material contiguity across faces (plane ids `faces` of the table P, F, PS; filter bound BND;\n"
"exact(kind, args) for the signs it cannot certify) between flat states (lists of bytes, None\n"
"for an uncut side) with the material flags of their cells (lists of bytes). Per face, with\n"
"both states: the set of (cell a, cell b) whose uncovered facets on the face overlap with\n"
"positive area; with one: the set of its material cells with an uncovered facet on the face\n"
"(glued to the uncut side). traces (int64, (n, 3, 2)): per face, pairs of plane ids with the\n"
"same trace on it (the two tetrahedra's faces through each of its edges; -1: unknown), so\n"
"that a vertex on one is known to be on the other without an exact sign.");

PyDoc_STRVAR(components_doc,
"components(n, a, b, labels) -> count\n"
"\n"
"Connected components of the undirected graph on n vertices with edges a[k] - b[k] (int64\n"
"arrays): writes each vertex's component label into labels (int64, n), components numbered in\n"
"the order of their least vertex (scipy's connected_components labelling), and returns their\n"
"number (src/ckernel/glue.c).");

PyDoc_STRVAR(face_topology_doc,
"face_topology(T, face_vertices, n_nodes, tet_face, boundary, pair_t1, pair_i1, pair_t2,\n"
"              pair_i2, local2, tet_pair, neighbor) -> (n_faces, n_pairs)\n"
"\n"
"The faces of a simplex mesh T (m, k) (int32 or int64; k = 4 or 3, face i opposite vertex i,\n"
"its local vertices face_vertices[i]), written into the outputs: tet_face (m k, int64) the\n"
"rank of each face among the distinct sorted vertex rows (np.unique(axis=0)'s), boundary\n"
"(m k, bool) whether it is met once, and the faces met twice as pairs (the first n_pairs of\n"
"each pair output, sized m k // 2): the lower slot's element and face, then the other's,\n"
"ordered by the first element and then by rank; local2 (m k // 2, k - 1) the position in the\n"
"second element of each of face_vertices[pair_i1] of the first; tet_pair and neighbor (m k)\n"
"the pair of each slot and the element across it, or -1 (src/ckernel/glue.c).");

PyDoc_STRVAR(node_elements_doc,
"node_elements(T, n_nodes, start, elements) -> None\n"
"\n"
"The elements around every node of T (m, k) (int32 or int64): writes start (int64, n_nodes +\n"
"1) and elements (int64, m k), the elements at node v being elements[start[v]:start[v + 1]],\n"
"in the order of their slots (a stable counting sort; src/ckernel/glue.c).");

static PyMethodDef methods[] = {
    {"refine_batch", py_refine_batch, METH_VARARGS, refine_batch_doc},
    {"face_pairs", ck_py_face_pairs, METH_VARARGS, face_pairs_doc},
    {"components", ck_py_components, METH_VARARGS, components_doc},
    {"face_topology", ck_py_face_topology, METH_VARARGS, face_topology_doc},
    {"node_elements", ck_py_node_elements, METH_VARARGS, node_elements_doc},
    {"sign", py_sign, METH_VARARGS, sign_doc},
    {NULL, NULL, 0, NULL},
};

static struct PyModuleDef module = {
    PyModuleDef_HEAD_INIT, "ckernel",
    "The compiled plane-based cutting kernel of cutfem (sources in src/ckernel).", -1, methods,
};

PyMODINIT_FUNC PyInit_ckernel(void)
{
    return PyModule_Create(&module);
}
