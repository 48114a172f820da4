"""Virtual nodes against conforming remeshing: conditioning and stable time step (issue 7).

For one cut geometry (a plane, a T-cut, the paper's Fig. 4 sticks) two simulation meshes are
built and compared:

* the virtual-node mesh: the original box mesh cut by :meth:`cutfem.EmbeddedMesh.cut` (element
  copies with duplicated nodes), with ``element`` integration and with ``fragment`` integration
  (volume-fraction weights floored at ``min_fraction``);
* a conforming mesh: TetGen on the piecewise linear complex "box surface + cut surface clipped to
  the box" (the cut as internal facets), then split along the cut facets (nodes duplicated across
  them), once as the minimal conforming mesh (``-pY``: no Steiner points) and once as a quality
  mesh (``-pq1.414`` with the original element volume as the maximum volume).

Measured for each: element count, minimum dihedral angle, condition number of the stiffness
matrix restricted to the free DOFs (clamped at ``z = 0``; linear elasticity, E = 1000,
nu = 0.3), the largest eigenvalue of ``M^-1 K`` with the lumped mass ``M`` (the stable explicit
time step is ``2 / sqrt(lambda_max)``), and the iterations of AMG-preconditioned CG for a
gravity load (rtol 1e-8).

The mass of a virtual-node copy is taken consistently with its stiffness quadrature: a whole
element's mass for ``element`` integration, ``max(fraction, min_fraction)`` of it for
``fragment`` integration. The project's lumped mass (:meth:`cutfem.fem.Problem.lumped_mass`,
material volume only) is reported as well (``dt_material_mass``): it has no floor, so tiny
fragments make its ``M^-1 K`` arbitrarily stiff.

Usage::

    from cutfem.validation.remeshing import remeshing_table, format_table
    print(format_table(remeshing_table(quick=True)))
"""

from __future__ import annotations

import contextlib
import os
import sys
import time
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
import scipy.sparse as sp
import scipy.sparse.linalg as spla

import cutfem
from cutfem import merge_surfaces
from cutfem.examples import fig4_sticks
from cutfem.fem import LinearElastic, Problem, solve_linear
from cutfem.refine import min_dihedral

E_MODULUS, POISSON, DENSITY = 1000.0, 0.3, 1.0
MIN_FRACTION = 1e-3
#: Above this many free DOFs the smallest eigenvalue comes from LOBPCG with an AMG
#: preconditioner instead of shift-invert Lanczos.
SHIFT_INVERT_LIMIT = 15_000


# ---------------------------------------------------------------------------- geometry
@dataclass
class Geometry:
    """A cut geometry in the unit cube and its piecewise linear complex for TetGen.

    Attributes
    ----------
    name : str
    mesh : skfem.MeshTet
        The original (virtual-node) mesh.
    surface : (points, triangles)
        The cutting surface given to :meth:`cutfem.EmbeddedMesh.cut`.
    plc : callable
        Returns ``(points, triangles, is_cut)``: a triangulated PLC of the box with the cut
        clipped to it, ``is_cut`` marking the triangles of the cut (internal facets).
    """

    name: str
    mesh: object
    surface: tuple
    plc: Callable


def grid_plc(grids, cuts):
    """PLC of the unit box and axis-aligned cut rectangles, all on one tensor grid.

    ``grids``: the three sorted coordinate lists (including 0 and 1) that every facet edge lies
    on; ``cuts``: rectangles ``(axis, value, (lo_a, hi_a), (lo_b, hi_b))`` in the plane
    ``x[axis] = value``, a and b the other two axes in increasing order. Every facet is split
    into grid rectangles, so facets meet only along shared edges, as TetGen requires.
    """
    grids = [np.asarray(g, float) for g in grids]
    index: dict = {}
    tris, is_cut = [], []

    def vid(p):
        return index.setdefault(tuple(p), len(index))

    def rectangles(axis, value, ra, rb, cut):
        a, b = (i for i in range(3) if i != axis)
        ga = grids[a][(grids[a] >= ra[0]) & (grids[a] <= ra[1])]
        gb = grids[b][(grids[b] >= rb[0]) & (grids[b] <= rb[1])]
        for i in range(len(ga) - 1):
            for j in range(len(gb) - 1):
                q = []
                for u, v in ((ga[i], gb[j]), (ga[i + 1], gb[j]), (ga[i + 1], gb[j + 1]),
                             (ga[i], gb[j + 1])):
                    p = [0.0, 0.0, 0.0]
                    p[axis], p[a], p[b] = value, u, v
                    q.append(vid(p))
                tris.extend([[q[0], q[1], q[2]], [q[0], q[2], q[3]]])
                is_cut.extend([cut, cut])

    for axis in range(3):
        a, b = (i for i in range(3) if i != axis)
        full_a, full_b = (grids[a][0], grids[a][-1]), (grids[b][0], grids[b][-1])
        for value in (grids[axis][0], grids[axis][-1]):
            rectangles(axis, value, full_a, full_b, False)
    for axis, value, ra, rb in cuts:
        rectangles(axis, value, ra, rb, True)
    pts = np.array(sorted(index, key=index.get), float)
    return pts, np.array(tris, dtype=np.int64), np.array(is_cut)


def _plane_plc(point, normal):
    """PLC of the unit box split by one plane (convex pieces, fan-triangulated)."""
    n = np.asarray(normal, float)
    d = float(n @ np.asarray(point, float))
    corners = np.array([[i & 1, (i >> 1) & 1, (i >> 2) & 1] for i in range(8)], float)
    faces = [[0, 2, 6, 4], [1, 5, 7, 3], [0, 4, 5, 1], [2, 3, 7, 6], [0, 1, 3, 2], [4, 6, 7, 5]]
    polys, is_cut = [], []
    for f in faces:
        ring = corners[f]
        for sign in (1.0, -1.0):
            part = _clip(ring, sign * n, sign * d)
            if len(part) >= 3:
                polys.append(part)
                is_cut.append(False)
    edges = [(i, j) for i in range(8) for j in range(i + 1, 8)
             if np.abs(corners[i] - corners[j]).sum() == 1]
    hits = []
    for i, j in edges:
        si, sj = corners[i] @ n - d, corners[j] @ n - d
        if si * sj < 0:
            hits.append(corners[i] + si / (si - sj) * (corners[j] - corners[i]))
    hits = np.array(hits)
    c = hits.mean(axis=0)
    u = hits[0] - c
    u /= np.linalg.norm(u)
    v = np.cross(n / np.linalg.norm(n), u)
    order = np.argsort(np.arctan2((hits - c) @ v, (hits - c) @ u))
    polys.append(hits[order])
    is_cut.append(True)
    pts, tris, cut = [], [], []
    for poly, flag in zip(polys, is_cut, strict=True):
        base = len(pts)
        pts.extend(poly)
        for k in range(1, len(poly) - 1):
            tris.append([base, base + k, base + k + 1])
            cut.append(flag)
    pts = np.array(pts)
    key = np.round(pts, 12)
    _, first, inv = np.unique(key, axis=0, return_index=True, return_inverse=True)
    return pts[first], inv.reshape(-1)[np.array(tris)], np.array(cut)


def _clip(ring, n, d):
    """The part of a convex polygon where ``n . x <= d``."""
    out = []
    s = ring @ n - d
    for k in range(len(ring)):
        a, b, sa, sb = ring[k], ring[(k + 1) % len(ring)], s[k], s[(k + 1) % len(ring)]
        if sa <= 0:
            out.append(a)
        if sa * sb < 0:
            out.append(a + sa / (sa - sb) * (b - a))
    return np.array(out)


def _square(axis, value, ra, rb):
    """Two triangles of the rectangle ``x[axis] = value``, ``ra x rb`` (other axes in order)."""
    a, b = (i for i in range(3) if i != axis)
    q = []
    for u, v in ((ra[0], rb[0]), (ra[1], rb[0]), (ra[1], rb[1]), (ra[0], rb[1])):
        p = [0.0, 0.0, 0.0]
        p[axis], p[a], p[b] = value, u, v
        q.append(p)
    return np.array(q), np.array([[0, 1, 2], [0, 2, 3]])



def geometries(cells: int = 4, pattern: str = "5tet") -> list[Geometry]:
    """The three compared geometries on the unit cube meshed with ``cells^3`` cubes.

    Every cut is vertical or leaves the material connected to ``z = 0``, where it is clamped,
    so every piece is supported.

    * ``plane``: the oblique vertical plane ``x = 0.513 + 0.21 (y - 0.5)`` through the cube;
    * ``T-cut``: a horizontal plate ``z = 0.61`` over ``0.13 <= x <= 0.87`` with a vertical stem
      ``x = 0.52`` from the plate to the top;
    * ``fig4``: the paper's Fig. 4, 16 + 16 planes cutting the cube into 289 sticks (always on
      the 320-element mesh of the figure).
    """
    mesh = cutfem.box_mesh((1, 1, 1), (cells, cells, cells), pattern)
    # plane: normal (1, -0.21, 0) through (0.513, 0.5, 0.5); extend well beyond the box
    n, c = np.array([1.0, -0.21, 0.0]), np.array([0.513, 0.5, 0.5])
    plane = (np.array([c + [-0.21 * 3, -3, -3], c + [0.21 * 3, 3, -3], c + [0.21 * 3, 3, 3],
                       c + [-0.21 * 3, -3, 3]]), np.array([[0, 1, 2], [0, 2, 3]]))
    out = [Geometry("plane", mesh, plane, lambda: _plane_plc(c, n))]
    zp, x0, x1, xs = 0.61, 0.13, 0.87, 0.52
    tcut = merge_surfaces(_square(2, zp, (x0, x1), (-1.0, 2.0)),
                          _square(0, xs, (-1.0, 2.0), (zp, 2.0)))
    out.append(Geometry("T-cut", mesh, tcut, lambda: grid_plc(
        ([0, x0, xs, x1, 1], [0, 1], [0, zp, 1]),
        [(2, zp, (x0, x1), (0, 1)), (0, xs, (0, 1), (zp, 1))])))
    fmesh, sticks = fig4_sticks()
    xg = (np.arange(16) + 0.5) / 16 + 0.013
    yg = xg - 0.027
    out.append(Geometry("fig4", fmesh, sticks, lambda: grid_plc(
        (np.r_[0, xg, 1], np.r_[0, yg, 1], [0, 1]),
        [(0, x, (0, 1), (0, 1)) for x in xg] + [(1, y, (0, 1), (0, 1)) for y in yg])))
    return out


# ---------------------------------------------------------------------------- conforming
def tetgen_mesh(points, triangles, switches: str) -> tuple[np.ndarray, np.ndarray]:
    """Tetrahedralize a PLC with TetGen; returns positively oriented ``(points, tets)``."""
    try:
        import tetgen
    except ImportError as err:
        raise ImportError("the conforming remeshing needs TetGen (a dependency of cutfem): "
                          "python -m pip install tetgen") from err

    tg = tetgen.TetGen(np.asarray(points, float), np.asarray(triangles, np.int32))
    with _quiet_fd():                      # TetGen prints "parsing switches" from C
        nodes, elems = tg.tetrahedralize(switches=switches)[:2]
    nodes, elems = np.asarray(nodes, float), np.asarray(elems, np.int64)
    a, b, c, d = (nodes[elems[:, i]] for i in range(4))
    neg = np.einsum("ij,ij->i", np.cross(b - a, c - a), d - a) < 0
    elems[neg] = elems[neg][:, [0, 2, 1, 3]]
    return nodes, elems


@contextlib.contextmanager
def _quiet_fd():
    """Silence C-level writes to stdout (file descriptor 1) inside the block."""
    sys.stdout.flush()
    try:
        saved = os.dup(1)
    except OSError:                         # no real descriptor (e.g. captured): do nothing
        yield
        return
    devnull = os.open(os.devnull, os.O_WRONLY)
    try:
        os.dup2(devnull, 1)
        yield
    finally:
        os.dup2(saved, 1)
        os.close(saved)
        os.close(devnull)


def split_along_facets(points, tets, facet_points, facet_tris, tol: float = 1e-9):
    """Duplicate nodes across the mesh faces that lie on the given facet triangles.

    Two tetrahedra sharing a face keep their common nodes unless the face lies in one of the
    facets; every node gets one copy per group of its tetrahedra that stay connected through
    uncut faces (a crack front keeps one node). Returns ``(points, tets)`` with duplicated
    points.
    """
    T = np.asarray(tets, np.int64)
    m = len(T)
    loc = np.array([[1, 2, 3], [0, 2, 3], [0, 1, 3], [0, 1, 2]])
    faces = np.sort(T[:, loc], axis=2).reshape(-1, 3)
    _, inv, counts = np.unique(faces, axis=0, return_inverse=True, return_counts=True)
    inv = inv.reshape(-1)
    order = np.argsort(inv, kind="stable")
    pairs = order[counts[inv[order]] == 2].reshape(-1, 2)
    on_cut = _faces_on_facets(points, faces[pairs[:, 0]], facet_points, facet_tris, tol)
    parent = np.arange(4 * m)

    def find(a):
        root = a
        while parent[root] != root:
            root = parent[root]
        while parent[a] != root:
            parent[a], a = root, parent[a]
        return root

    for (fa, fb), cut in zip(pairs, on_cut, strict=True):
        if cut:
            continue
        ta, tb = fa // 4, fb // 4
        for v in faces[fa]:
            ia = 4 * ta + int(np.flatnonzero(T[ta] == v)[0])
            ib = 4 * tb + int(np.flatnonzero(T[tb] == v)[0])
            ra, rb = find(ia), find(ib)
            if ra != rb:
                parent[ra] = rb
    roots = np.array([find(i) for i in range(4 * m)])
    _, first, new = np.unique(roots, return_index=True, return_inverse=True)
    src = T.reshape(-1)[first]
    return np.asarray(points, float)[src], new.reshape(m, 4)


def _faces_on_facets(points, faces, fpts, ftris, tol):
    P = np.asarray(points, float)
    A, B, C = (np.asarray(fpts, float)[np.asarray(ftris)[:, i]] for i in range(3))
    nrm = np.cross(B - A, C - A)
    area2 = np.linalg.norm(nrm, axis=1)
    unit = nrm / area2[:, None]
    out = np.zeros(len(faces), dtype=bool)
    cen = P[faces].mean(axis=1)
    for j in range(len(A)):
        dist = np.abs((P[faces] - A[j]) @ unit[j]).max(axis=1)
        cand = np.flatnonzero(~out & (dist < tol))
        if not len(cand):
            continue
        x = cen[cand]
        inside = np.ones(len(cand), dtype=bool)
        for p, q in ((A[j], B[j]), (B[j], C[j]), (C[j], A[j])):
            inside &= np.cross(q - p, x - p) @ unit[j] >= -tol
        out[cand[inside]] = True
    return out


def conforming_mesh(geom: Geometry, switches: str):
    """TetGen mesh of the geometry's PLC, split along the cut facets: ``(points, tets)``."""
    pts, tris, is_cut = geom.plc()
    nodes, elems = tetgen_mesh(pts, tris, switches)
    return split_along_facets(nodes, elems, pts, tris[is_cut])


# ---------------------------------------------------------------------------- measures
def extreme_eigenvalues(A: sp.spmatrix, near_null: np.ndarray | None = None,
                        mass: np.ndarray | None = None) -> tuple[float, float]:
    """Smallest and largest eigenvalue of SPD ``A`` (of ``diag(mass)^-1 A`` if ``mass``).

    Largest: Lanczos (``eigsh``). Smallest: shift-invert Lanczos up to ``SHIFT_INVERT_LIMIT``
    unknowns, LOBPCG with a smoothed-aggregation preconditioner above.
    """
    A = sp.csr_matrix(A)
    if mass is not None:
        s = sp.diags(1.0 / np.sqrt(np.asarray(mass, float)))
        A = sp.csr_matrix(s @ A @ s)
    lmax = _largest(A)
    n = A.shape[0]
    if n <= SHIFT_INVERT_LIMIT:
        lmin = float(spla.eigsh(A.tocsc(), 1, sigma=0, which="LM", v0=_start(n),
                                return_eigenvectors=False)[0])
    else:
        import pyamg

        ml = pyamg.smoothed_aggregation_solver(A, B=near_null, max_coarse=300)
        X = np.random.default_rng(0).standard_normal((n, 4))
        w, _ = spla.lobpcg(A, X, M=ml.aspreconditioner(), largest=False, tol=1e-6,
                           maxiter=500)
        lmin = float(np.min(w))
    return lmin, lmax


def cg_lanczos_extremes(A, b: np.ndarray, iterations: int = 200) -> tuple[float, float]:
    """Extreme Ritz values of ``A`` from the coefficients of (unpreconditioned) CG on ``Ax = b``.

    The Lanczos tridiagonal is ``T[k, k] = 1/alpha_k + beta_{k-1}/alpha_{k-1}``,
    ``T[k, k+1] = sqrt(beta_k)/alpha_k``; its extreme eigenvalues approach those of ``A`` from
    inside as CG proceeds (the largest quickly, the smallest as CG converges).
    """
    x = np.zeros_like(b, dtype=float)
    r = np.asarray(b, float).copy()
    p = r.copy()
    rr = float(r @ r)
    alphas, betas = [], []
    for _ in range(iterations):
        Ap = A @ p
        alpha = rr / float(p @ Ap)
        x += alpha * p
        r -= alpha * Ap
        rr_new = float(r @ r)
        beta = rr_new / rr
        alphas.append(alpha)
        betas.append(beta)
        rr = rr_new
        if np.sqrt(rr) < 1e-14 * np.linalg.norm(b):
            break
        p = r + beta * p
    k = len(alphas)
    diag = np.array([1 / alphas[0]] + [1 / alphas[i] + betas[i - 1] / alphas[i - 1]
                                       for i in range(1, k)])
    off = np.array([np.sqrt(betas[i]) / alphas[i] for i in range(k - 1)])
    from scipy.linalg import eigvalsh_tridiagonal

    w = eigvalsh_tridiagonal(diag, off)
    return float(w[0]), float(w[-1])


def floored_lumped_mass(emb, min_fraction: float, density: float = DENSITY,
                        whole: bool = False) -> np.ndarray:
    """P1 lumped mass per vector DOF, a quarter of each copy's mass to each of its nodes.

    The mass of a copy is ``density * max(material volume, min_fraction * tet volume)``, or
    the whole tetrahedron's with ``whole`` (consistent with ``element`` integration).
    """
    vol = emb.parent_volume[emb.element_parent]
    m = vol if whole else np.maximum(emb.material_volume, min_fraction * vol)
    nodal = np.bincount(emb.copy_nodes.ravel(), weights=np.repeat(density * m / 4, 4),
                        minlength=emb.n_nodes)
    return np.repeat(nodal, 3)


def measure(emb, integration: str = "element", min_fraction: float = MIN_FRACTION,
            clamp: str = "z-", material_mass: bool = True) -> dict:
    """Conditioning figures of the P1 linear-elastic system on ``emb`` clamped on ``clamp``.

    Returns a dict: ``elements``, ``dofs`` (free), ``pieces``, ``min_dihedral``, ``kappa``,
    ``lam_min``, ``lam_max``, ``lam_max_MK``, ``dt`` (``2/sqrt(lam_max_MK)``), ``amg_its``,
    and ``dt_material_mass`` (with the project's lumped mass) when ``material_mass``.
    """
    mat = LinearElastic.from_E_nu(E_MODULUS, POISSON, density=DENSITY)
    t0 = time.perf_counter()
    prob = Problem(emb, mat, order=1, integration=integration, min_fraction=min_fraction)
    prob.add_dirichlet(clamp)
    prob.add_gravity((0.0, 0.0, -1.0))
    fixed, _ = prob.constraints()
    report = prob.support(fixed)
    if report.unsupported:
        raise cutfem.SingularSystemError(report.message(), pieces=report.unsupported)
    free = np.setdiff1d(np.arange(prob.n_dofs), fixed)
    _, g, K = prob.evaluate(np.zeros(prob.n_dofs))
    Kff = sp.csr_matrix(K[free][:, free])
    nn = prob.null_space(free)
    lmin, lmax = extreme_eigenvalues(Kff, nn)
    whole = integration == "element"
    mass = floored_lumped_mass(emb, min_fraction, whole=whole)[free]
    lmk = _lam_max(Kff, mass)
    x, info = solve_linear(Kff, -g[free], "amg", near_null=nn, rtol=1e-8)
    row = dict(elements=int(emb.n_elements), dofs=int(len(free)), pieces=int(emb.n_pieces),
               min_dihedral=min_dihedral(emb.mesh.p.T, emb.mesh.t.T), kappa=lmax / lmin,
               lam_min=lmin, lam_max=lmax, lam_max_MK=lmk, dt=2.0 / np.sqrt(lmk),
               amg_its=int(info.iterations), finite=bool(np.all(np.isfinite(x))))
    if material_mass:
        pm = prob.lumped_mass(DENSITY)[free]
        row["dt_material_mass"] = 2.0 / np.sqrt(_lam_max(Kff, pm))
    row["seconds"] = time.perf_counter() - t0
    return row


def _lam_max(K, mass):
    s = sp.diags(1.0 / np.sqrt(np.asarray(mass, float)))
    return _largest(sp.csr_matrix(s @ K @ s))


def _start(n: int) -> np.ndarray:
    """A fixed Lanczos start vector: ARPACK's default is random, and the estimates (to tol
    1e-6) then move in their fourth digit from one report to the next."""
    return np.random.default_rng(0).standard_normal(n)


def _largest(A) -> float:
    return float(spla.eigsh(A, 1, which="LA", v0=_start(A.shape[0]),
                            return_eigenvectors=False, tol=1e-6)[0])


# ---------------------------------------------------------------------------- table
TETGEN_MINIMAL = ("conforming, TetGen -pY", "pYQ")
TETGEN_QUALITY = ("conforming, TetGen -pq1.414/10", "pq1.414/10a{v}Q")


def compare(geom: Geometry, tetgen_variants=(TETGEN_MINIMAL, TETGEN_QUALITY)) -> list[dict]:
    """Rows for one geometry: uncut, virtual nodes (element, fragment), conforming meshes.

    ``tetgen_variants``: ``(label, switches)``; ``{v}`` in the switches becomes the volume of
    the original elements (TetGen's maximum volume).
    """
    rows = []
    uncut = cutfem.EmbeddedMesh(geom.mesh)
    t0 = time.perf_counter()
    cut = uncut.cut(geom.surface)
    cut_seconds = time.perf_counter() - t0
    rows.append(dict(geometry=geom.name, mesh="uncut original", **measure(uncut)))
    rows.append(dict(geometry=geom.name, mesh="virtual nodes, element integration",
                     cut_seconds=cut_seconds, **measure(cut, "element")))
    rows.append(dict(geometry=geom.name, mesh=f"virtual nodes, fragment (min_fraction "
                     f"{MIN_FRACTION:g})", **measure(cut, "fragment")))
    vol = float(np.min(uncut.parent_volume))
    for label, switches in tetgen_variants:
        t0 = time.perf_counter()
        pts, tets = conforming_mesh(geom, switches.format(v=f"{vol:.6g}"))
        mesh_seconds = time.perf_counter() - t0
        emb = cutfem.EmbeddedMesh((pts, tets))
        rows.append(dict(geometry=geom.name, mesh=label, mesh_seconds=mesh_seconds,
                         **measure(emb, "element", material_mass=False)))
    ref = rows[0]
    for r in rows:
        r["kappa_ratio"] = r["kappa"] / ref["kappa"]
        r["dt_ratio"] = r["dt"] / ref["dt"]
    return rows


def remeshing_table(quick: bool = True) -> list[dict]:
    """The comparison table: one dict per (geometry, mesh) row.

    ``quick``: the three geometries on the 320-element cube of Fig. 4, the TetGen quality mesh
    only for the plane and the T-cut (about a minute). Otherwise also the quality mesh of the
    Fig. 4 sticks (about 50k tetrahedra: several minutes) and the plane and the T-cut on an
    8^3-cube mesh of 3072 elements.
    """
    rows = []
    for geom in geometries(4, "5tet"):
        variants = (TETGEN_MINIMAL,) if quick and geom.name == "fig4" else (
            TETGEN_MINIMAL, TETGEN_QUALITY)
        rows.extend(compare(geom, variants))
    if not quick:
        for geom in geometries(8, "5tet")[:2]:
            geom.name += " (8^3)"
            rows.extend(compare(geom))
    return rows


COLUMNS = [("geometry", "geometry", "{}"), ("mesh", "mesh", "{}"),
           ("elements", "elements", "{:d}"), ("min_dihedral", "min dihedral (deg)", "{:.2f}"),
           ("kappa", "cond(K)", "{:.3g}"), ("kappa_ratio", "cond / uncut", "{:.3g}"),
           ("lam_max_MK", "lambda_max(M^-1 K)", "{:.3g}"), ("dt_ratio", "dt / uncut", "{:.3g}"),
           ("amg_its", "AMG-CG its", "{:d}"), ("dt_material_mass", "dt / uncut, material mass",
                                               "{:.3g}")]


def format_table(rows: list[dict]) -> str:
    """The rows as a Markdown table (``dt_material_mass`` shown relative to the uncut dt)."""
    head = "| " + " | ".join(h for _, h, _ in COLUMNS) + " |"
    sep = "|" + "---|" * len(COLUMNS)
    lines = [head, sep]
    ref = {}
    for r in rows:
        if r["mesh"] == "uncut original":
            ref[r["geometry"]] = r["dt"]
        cells = []
        for key, _, fmt in COLUMNS:
            v = r.get(key)
            if key == "dt_material_mass" and v is not None:
                v = v / ref[r["geometry"]]
            cells.append("-" if v is None else fmt.format(v))
        lines.append("| " + " | ".join(cells) + " |")
    return "\n".join(lines)


__all__ = ["Geometry", "cg_lanczos_extremes", "compare", "conforming_mesh",
           "extreme_eigenvalues", "floored_lumped_mass", "format_table", "geometries", "grid_plc",
           "measure", "min_dihedral", "remeshing_table", "split_along_facets", "tetgen_mesh"]
