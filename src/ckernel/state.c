/* The flat state of one tetrahedron (one immutable byte string) and the refinement task that
 * turns one state into the next.
 *
 * Layout (native byte order; int32 unless said):
 *   header[16]: MAGIC, VERSION, npl, nv, npc, ns, nf, nr, nw, 0...
 *   SB  uint64[ns * nw]  supporting-plane bits of every vertex slot (local planes)
 *   PL  [npl]            global plane id of every local plane
 *   VT  [nv * 4]         defining local planes of every vertex, sign of their normals' det
 *   PC  [npc * 3]        first slot, first facet and cell of every piece
 *   SV  [ns]             vertex of every slot
 *   FA  [nf * 4]         local plane, side, covered, first ring entry of every facet
 *   RG  [nr]             rings: the piece's slots around each facet, counter-clockwise in the
 *                        plane's 2D projection (from any start)
 * The Python side (cutfem.cutting.flat) reads the same layout. */
#include "ck.h"

#define MAGIC 0x4B464343 /* "CCFK" */
#define VERSION 1
#define HEADER 16

typedef struct {
    const i32 *h;
    const u64 *SB;
    const i32 *PL, *VT, *PC, *SV, *FA, *RG;
} view_t;

static int view(const char *buf, Py_ssize_t len, view_t *v)
{
    if (len < (Py_ssize_t)(HEADER * 4))
        return -1;
    const i32 *h = (const i32 *)buf;
    if (h[0] != MAGIC || h[1] != VERSION)
        return -1;
    i64 npl = h[2], nv = h[3], npc = h[4], ns = h[5], nf = h[6], nr = h[7], nw = h[8];
    i64 need = 4 * HEADER + 8 * ns * nw + 4 * (npl + 4 * nv + 3 * npc + ns + 4 * nf + nr);
    if (npl < 0 || nv < 0 || npc < 1 || ns < 0 || nf < 0 || nr < 0 || nw < 1 || need != len)
        return -1;
    v->h = h;
    v->SB = (const u64 *)(buf + 4 * HEADER);
    v->PL = (const i32 *)(buf + 4 * HEADER + 8 * ns * nw);
    v->VT = v->PL + npl;
    v->PC = v->VT + 4 * nv;
    v->SV = v->PC + 3 * npc;
    v->FA = v->SV + ns;
    v->RG = v->FA + 4 * nf;
    return 0;
}

/* Load a state into an empty task: its planes become local planes 0..npl-1; `cells` gets the
 * cell of every piece (malloc'd). */
int ck_load(Kern *k, const char *buf, Py_ssize_t len, i64 **cells)
{
    view_t v;
    if (view(buf, len, &v) < 0) {
        if (!k->threaded)
            PyErr_SetString(PyExc_ValueError, "not a flat cutfem state");
        k->err = 1;
        return -1;
    }
    i64 npl = v.h[2], nv = v.h[3], npc = v.h[4], ns = v.h[5], nf = v.h[6], nr = v.h[7];
    int nw = v.h[8];
    for (i64 i = 0; i < npl; i++)
        if (ck_local(k, v.PL[i]) != i) {
            if (!k->err && !k->threaded)
                PyErr_SetString(PyExc_ValueError, "a flat state repeats a plane");
            k->err = 1;
            return -1;
        }
    k->nw = nw;
    if (ck_room(k, ns, nf, nv, nr, npc) < 0)
        return -1;
    for (i64 i = 0; i < 4 * nv; i++)
        k->VT[i] = v.VT[i];
    for (i64 i = 0; i < ns; i++)
        k->SV[i] = v.SV[i];
    memcpy(k->SB, v.SB, sizeof(u64) * (size_t)(ns * nw));
    for (i64 f = 0; f < nf; f++) {
        i64 *fa = k->FA + 5 * f;
        const i32 *src = v.FA + 4 * f;
        fa[0] = src[0], fa[1] = src[1], fa[2] = src[2], fa[3] = src[3];
        fa[4] = (f + 1 < nf ? v.FA[4 * (f + 1) + 3] : nr) - src[3];
    }
    for (i64 i = 0; i < nr; i++)
        k->RG[i] = v.RG[i];
    *cells = malloc(sizeof(i64) * (size_t)npc);
    if (*cells == NULL) {
        ck_fail_nomem(k);
        return -1;
    }
    for (i64 p = 0; p < npc; p++) {
        i64 *pr = k->PR + 6 * p;
        pr[0] = v.PC[3 * p], pr[1] = p + 1 < npc ? v.PC[3 * (p + 1)] : ns;
        pr[2] = v.PC[3 * p + 1], pr[3] = p + 1 < npc ? v.PC[3 * (p + 1) + 1] : nf;
        pr[4] = p, pr[5] = p;
        (*cells)[p] = v.PC[3 * p + 2];
    }
    k->nv = nv, k->ns = ns, k->nf = nf, k->nr = nr, k->npc = npc;
    return 0;
}

/* The live pieces (with their cells) as a state: only the planes and vertices they use,
 * renumbered in their old order. Returns a malloc'd buffer. */
char *ck_save(Kern *k, const i64 *live, const i64 *cells, i64 nlive, Py_ssize_t *len)
{
    i64 *pmap = malloc(sizeof(i64) * (size_t)(k->npl + k->nv + 2));
    char *buf = NULL;
    if (pmap == NULL) {
        ck_fail_nomem(k);
        return NULL;
    }
    i64 *vmap = pmap + k->npl + 1;
    for (i64 i = 0; i < k->npl; i++)
        pmap[i] = -1;
    for (i64 i = 0; i < k->nv; i++)
        vmap[i] = -1;
    i64 ns = 0, nf = 0, nr = 0;
    for (i64 i = 0; i < nlive; i++) {
        i64 p = live[i];
        ns += PRK(p, 1) - PRK(p, 0);
        for (i64 f = PRK(p, 2); f < PRK(p, 3); f++) {
            nf++;
            nr += FAF(f, 4);
            pmap[FAF(f, 0)] = 0;
        }
        for (i64 x = PRK(p, 0); x < PRK(p, 1); x++) {
            i64 v = k->SV[x];
            vmap[v] = 0;
            for (int j = 0; j < 3; j++)
                pmap[k->VT[4 * v + j]] = 0;
            const u64 *row = k->SB + x * k->nw;
            for (int w = 0; w < k->nw; w++)
                for (u64 m = row[w]; m; m &= m - 1)
                    pmap[64 * w + lowest_bit(m)] = 0;
        }
    }
    i64 npl = 0, nv = 0;
    for (i64 i = 0; i < k->npl; i++)
        if (pmap[i] == 0)
            pmap[i] = npl++;
    for (i64 i = 0; i < k->nv; i++)
        if (vmap[i] == 0)
            vmap[i] = nv++;
    i64 nw = npl > 0 ? (npl + 63) / 64 : 1;
    *len = (Py_ssize_t)(4 * HEADER + 8 * ns * nw + 4 * (npl + 4 * nv + 3 * nlive + ns + 4 * nf
                                                          + nr));
    buf = calloc((size_t)*len, 1);
    if (buf == NULL) {
        ck_fail_nomem(k);
        free(pmap);
        return NULL;
    }
    i32 *h = (i32 *)buf;
    h[0] = MAGIC, h[1] = VERSION, h[2] = (i32)npl, h[3] = (i32)nv, h[4] = (i32)nlive;
    h[5] = (i32)ns, h[6] = (i32)nf, h[7] = (i32)nr, h[8] = (i32)nw;
    u64 *SB = (u64 *)(buf + 4 * HEADER);
    i32 *PL = (i32 *)(buf + 4 * HEADER + 8 * ns * nw);
    i32 *VT = PL + npl, *PC = VT + 4 * nv, *SV = PC + 3 * nlive, *FA = SV + ns, *RG = FA + 4 * nf;
    for (i64 i = 0; i < k->npl; i++)
        if (pmap[i] >= 0)
            PL[pmap[i]] = (i32)k->pl[i];
    for (i64 i = 0; i < k->nv; i++)
        if (vmap[i] >= 0) {
            i32 *t = VT + 4 * vmap[i];
            for (int j = 0; j < 3; j++)
                t[j] = (i32)pmap[k->VT[4 * i + j]];
            t[3] = (i32)k->VT[4 * i + 3];
        }
    i64 s = 0, g = 0, r = 0;
    for (i64 i = 0; i < nlive; i++) {
        i64 p = live[i];
        PC[3 * i] = (i32)s, PC[3 * i + 1] = (i32)g, PC[3 * i + 2] = (i32)cells[i];
        for (i64 x = PRK(p, 0); x < PRK(p, 1); x++, s++) {
            SV[s] = (i32)vmap[k->SV[x]];
            const u64 *row = k->SB + x * k->nw;
            for (int w = 0; w < k->nw; w++)
                for (u64 m = row[w]; m; m &= m - 1) {
                    i64 q = pmap[64 * w + lowest_bit(m)];
                    SB[s * nw + (q >> 6)] |= (u64)1 << (q & 63);
                }
        }
        for (i64 f = PRK(p, 2); f < PRK(p, 3); f++, g++) {
            FA[4 * g] = (i32)pmap[FAF(f, 0)], FA[4 * g + 1] = (i32)FAF(f, 1);
            FA[4 * g + 2] = (i32)FAF(f, 2), FA[4 * g + 3] = (i32)r;
            for (i64 x = 0; x < FAF(f, 4); x++)
                RG[r++] = (i32)k->RG[FAF(f, 3) + x];
        }
    }
    free(pmap);
    return buf;
}
