"""Input meshes: the accepted types (``skfem.MeshTet`` or ``skfem.MeshTri``, ``meshio.Mesh``, a
``(points, cells)`` pair), their validation, and reading them from files.

A 2D mesh has points of shape (n, 2) and counter-clockwise (positively oriented) triangles; a
mesh file whose points have a third coordinate is read as 2D when it holds triangles and no
volume cells and that coordinate is zero everywhere (a planar mesh written by a 3D tool)."""

from __future__ import annotations

import contextlib
import hashlib
import io
import os
import weakref
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import meshio
import numpy as np
import skfem

from .errors import MeshError
from .geometry.exact import orient3d
from .geometry.polygon import orient2d
from .resources import Footprint, building, format_count

#: meshio cell types of dimension lower than 3; they are ignored when reading a volume mesh.
LOWER_DIMENSIONAL = {"vertex", "line", "line3", "triangle", "triangle6", "quad", "quad8", "quad9"}


#: Peak bytes of validating a mesh (:func:`check_tet_mesh`, :func:`check_tri_mesh`: checked
#: copies, sorted indices, the exact orientation filter) per element and per node, by
#: dimension. Fitted to the peak resident memory measured at 3.8e5 tetrahedra (303 B each) and
#: 6.4e5 triangles (docs/performance.md).
VALIDATION_BYTES_PER_ELEMENT = {3: 320, 2: 200}
VALIDATION_BYTES_PER_NODE = {3: 40, 2: 24}


def validation_footprint(n_nodes: int, n_elements: int, dim: int = 3) -> Footprint:
    """Estimated memory of validating a mesh and keeping it as a scikit-fem mesh."""
    return Footprint(VALIDATION_BYTES_PER_ELEMENT[dim] * n_elements
                     + VALIDATION_BYTES_PER_NODE[dim] * n_nodes,
                     8 * dim * n_nodes + 8 * (dim + 1) * n_elements)


def mesh_counts(mesh) -> tuple[int, int] | None:
    """``(nodes, elements)`` of any accepted mesh input without validating or copying it (the
    volume cells of a meshio mesh, or its triangles when it has none); None if not a mesh."""
    if isinstance(mesh, skfem.Mesh):
        return int(mesh.p.shape[1]), int(mesh.t.shape[1])
    if hasattr(mesh, "points") and hasattr(mesh, "cells"):
        sizes = {}
        for block in mesh.cells:
            sizes[block.type] = sizes.get(block.type, 0) + len(block.data)
        return len(mesh.points), sizes.get("tetra", 0) or sizes.get("triangle", 0)
    if isinstance(mesh, (tuple, list)) and len(mesh) == 2:
        try:
            return len(mesh[0]), len(mesh[1])
        except TypeError:
            return None
    return None


@dataclass(frozen=True)
class _Simplex:
    """The words and the orientation test of one kind of mesh element."""
    dim: int
    noun: str
    plural: str
    measure: str
    sign: Callable
    swap: tuple[int, int]
    wrong: str           # how a negatively oriented element is told, then the fix


_SIMPLICES = {
    3: _Simplex(3, "tetrahedron", "tetrahedra", "volume", orient3d, (2, 3),
                "is inverted (negative volume), nodes {nodes}; reorder its nodes (or let cutfem "
                "do it: orient=True in Python, mesh.orient = true in a scene, cutfem cut "
                "--orient)"),
    2: _Simplex(2, "triangle", "triangles", "area", orient2d, (1, 2),
                "is clockwise (negative area), nodes {nodes}; reorder its nodes or pass "
                "orient=True"),
}


def _as_points_cells(points, cells, where: str, kind: _Simplex):
    try:
        p = np.asarray(points, dtype=float)
    except (TypeError, ValueError) as exc:
        raise MeshError(f"{where}: points are not numeric ({exc})") from None
    if p.ndim != 2 or p.shape[1] != kind.dim:
        raise MeshError(f"{where}: points must have shape (n, {kind.dim}), got {p.shape}")
    t = np.asarray(cells)
    if t.ndim != 2 or t.shape[1] != kind.dim + 1:
        raise MeshError(f"{where}: {kind.plural} must have shape (m, {kind.dim + 1}), got "
                        f"{t.shape}")
    if t.size and not np.issubdtype(t.dtype, np.integer):
        if not np.all(np.equal(np.mod(t, 1), 0)):
            raise MeshError(f"{where}: {kind.noun} indices must be integers, got dtype "
                            f"{t.dtype}")
    t = t.astype(np.int64)
    if len(t) == 0:
        raise MeshError(f"{where}: the mesh has no {kind.plural}")
    return p, t


def _check_simplices(points, cells, where: str, orient: bool, kind: _Simplex):
    """The checks of :func:`check_tet_mesh` and :func:`check_tri_mesh`, for either kind."""
    p, t = _as_points_cells(points, cells, where, kind)
    bad = np.flatnonzero(~np.all(np.isfinite(p), axis=1))
    if len(bad):
        raise MeshError(f"{where}: node {bad[0]} has a non-finite coordinate {p[bad[0]].tolist()}")
    out = np.flatnonzero(np.any((t < 0) | (t >= len(p)), axis=1))
    if len(out):
        raise MeshError(f"{where}: {kind.noun} {out[0]} has node index out of range "
                        f"{t[out[0]].tolist()} (there are {len(p)} nodes)")
    srt = np.sort(t, axis=1)
    rep = np.flatnonzero(np.any(srt[:, 1:] == srt[:, :-1], axis=1))
    if len(rep):
        raise MeshError(f"{where}: {kind.noun} {rep[0]} repeats a node {t[rep[0]].tolist()}")
    used = np.zeros(len(p), dtype=bool)
    used[t.ravel()] = True
    if not used.all():
        raise MeshError(f"{where}: node {np.flatnonzero(~used)[0]} is not used by any "
                        f"{kind.noun}")
    sign = kind.sign(*(p[t[:, i]] for i in range(kind.dim + 1)))
    flat = np.flatnonzero(sign == 0)
    if len(flat):
        raise MeshError(f"{where}: {kind.noun} {flat[0]} is flat (zero {kind.measure}), nodes "
                        f"{t[flat[0]].tolist()}")
    inv = np.flatnonzero(sign < 0)
    if len(inv):
        if not orient:
            raise MeshError(f"{where}: {kind.noun} {inv[0]} "
                            + kind.wrong.format(nodes=t[inv[0]].tolist()))
        i, j = kind.swap
        t = t.copy()
        t[inv, i], t[inv, j] = t[inv, j].copy(), t[inv, i].copy()
    return p, t


def check_tet_mesh(points, tets, where: str = "mesh", orient: bool = False):
    """Validate a tetrahedral mesh and return ``(points (n, 3) float, tets (m, 4) int)``.

    Checks, in order, each raising :class:`~cutfem.errors.MeshError` that names the first
    offending node or element: array shapes and types, finite coordinates, indices in range,
    repeated vertices in an element, unreferenced nodes, and the exact sign of every element's
    volume (flat elements are errors; inverted ones are errors unless ``orient`` is true, in which
    case two vertices are swapped).
    """
    return _check_simplices(points, tets, where, orient, _SIMPLICES[3])


def make_tet_mesh(points, tets, orient: bool = False, where: str = "mesh") -> skfem.MeshTet:
    """A validated ``skfem.MeshTet`` from node coordinates (n, 3) and tetrahedra (m, 4)."""
    p, t = check_tet_mesh(points, tets, where=where, orient=orient)
    # copies: the mesh never shares memory with the caller's arrays
    return mark_checked(skfem.MeshTet(np.array(p.T, order="C"), np.array(t.T, order="C"),
                                      validate=False))


#: The meshes cutfem validated (or built valid by construction), held weakly: id -> (a weak
#: reference, a digest of the arrays as checked). Nothing a user does to such a mesh afterwards
#: passes for checked: the digest of the arrays' contents, shapes and types is taken again at
#: each use and compared.
_CHECKED: dict[int, tuple] = {}


def _digest(mesh: skfem.Mesh) -> bytes:
    h = hashlib.sha256()
    for a in (mesh.p, mesh.t):
        h.update(f"{type(a).__name__} {a.dtype.str} {a.shape};".encode())
        h.update(np.ascontiguousarray(a).data)
    return h.digest()


def mark_checked(mesh: skfem.Mesh) -> skfem.Mesh:
    """Record that ``mesh`` (whose checks it passes, by validation or by construction) is valid
    as it is now: :func:`as_tet_mesh` and :func:`as_tri_mesh` then copy it without checking it
    again, as long as its arrays are unchanged (see :func:`is_checked`). Returns ``mesh``."""
    key = id(mesh)

    def forget(ref, key=key):
        if _CHECKED.get(key, (None,))[0] is ref:
            del _CHECKED[key]

    _CHECKED[key] = (weakref.ref(mesh, forget), _digest(mesh))
    return mesh


def is_checked(mesh) -> bool:
    """Is ``mesh`` one that :func:`mark_checked` recorded, with its arrays as they were then?
    (A mesh changed since, or built elsewhere, is not: the checks run on it.)"""
    got = _CHECKED.get(id(mesh))
    return got is not None and got[0]() is mesh and got[1] == _digest(mesh)


def _checked_copy(mesh: skfem.Mesh, mesh_type: type) -> skfem.Mesh:
    """The mesh the checks would return for a mesh recorded valid: a copy (it passes them as
    it is, its elements positively oriented, its arrays float and int64)."""
    p = np.array(mesh.p, dtype=float, order="C")
    t = np.array(mesh.t, dtype=np.int64, order="C")
    if mesh_type is skfem.MeshTri:
        return skfem.MeshTri(p, t, sort_t=False, validate=False)
    return mesh_type(p, t, validate=False)


def as_tet_mesh(mesh, orient: bool = False) -> skfem.MeshTet:
    """Accept a ``skfem.MeshTet``, a ``meshio.Mesh`` or a ``(points, tets)`` pair."""
    return _as_mesh(mesh, orient, skfem.MeshTet, make_tet_mesh, _from_meshio,
                    "a tetrahedral mesh", "skfem.MeshTet", "tets")


def _as_mesh(mesh, orient: bool, mesh_type: type, make, from_meshio, what: str, name: str,
             cells: str):
    """The mesh of :func:`as_tet_mesh` or :func:`as_tri_mesh`."""
    if isinstance(mesh, mesh_type):
        if is_checked(mesh):
            return _checked_copy(mesh, mesh_type)
        return make(mesh.p.T, mesh.t.T, orient=orient)
    if hasattr(mesh, "points") and hasattr(mesh, "cells"):
        return from_meshio(mesh, "meshio.Mesh", orient)
    if isinstance(mesh, (tuple, list)) and len(mesh) == 2:
        return make(mesh[0], mesh[1], orient=orient)
    raise MeshError(f"cannot use {type(mesh).__name__} as {what}; give a "
                    f"{name}, a meshio.Mesh or a (points, {cells}) pair")


def _from_meshio(m, where: str, orient: bool) -> skfem.MeshTet:
    tets = []
    p = np.asarray(m.points, dtype=float)
    referenced = np.zeros(len(p), dtype=bool)
    for block in m.cells:
        referenced[np.asarray(block.data, dtype=np.int64).ravel()] = True
    if not referenced.all():
        raise MeshError(f"{where}: node {np.flatnonzero(~referenced)[0]} is not used by any cell")
    for block in m.cells:
        if block.type == "tetra":
            tets.append(np.asarray(block.data))
        elif block.type not in LOWER_DIMENSIONAL:
            raise MeshError(f"{where}: cell block of type {block.type!r} is not a linear "
                            "tetrahedron (only 'tetra' volume cells are supported)")
    if not tets:
        raise MeshError(f"{where}: contains no tetrahedra")
    t = np.vstack(tets)
    if p.ndim == 2 and p.shape[1] == 2:
        raise MeshError(f"{where}: points are 2D; a tetrahedral mesh needs 3D points")
    # Nodes used only by ignored lower-dimensional cells are dropped, not reported.
    used = np.unique(t)
    if len(used) < len(p):
        remap = -np.ones(len(p), dtype=np.int64)
        remap[used] = np.arange(len(used))
        bad = np.flatnonzero(~np.all(np.isfinite(p[used]), axis=1))
        if len(bad):
            raise MeshError(f"{where}: node {used[bad[0]]} has a non-finite coordinate")
        p, t = p[used], remap[t]
    return make_tet_mesh(p, t, orient=orient, where=where)


def check_tri_mesh(points, tris, where: str = "mesh", orient: bool = False):
    """Validate a triangle mesh and return ``(points (n, 2) float, triangles (m, 3) int)``.

    Checks, in order, each raising :class:`~cutfem.errors.MeshError` that names the first
    offending node or element: array shapes and types, finite coordinates, indices in range,
    repeated vertices, unreferenced nodes, and the exact sign of every triangle's area (flat
    triangles are errors; clockwise ones are errors unless ``orient`` is true, in which case two
    vertices are swapped).
    """
    return _check_simplices(points, tris, where, orient, _SIMPLICES[2])


def make_tri_mesh(points, tris, orient: bool = False, where: str = "mesh") -> skfem.MeshTri:
    """A validated ``skfem.MeshTri`` from node coordinates (n, 2) and triangles (m, 3)."""
    p, t = check_tri_mesh(points, tris, where=where, orient=orient)
    return mark_checked(skfem.MeshTri(np.array(p.T, order="C"), np.array(t.T, order="C"),
                                      sort_t=False, validate=False))


def as_tri_mesh(mesh, orient: bool = False) -> skfem.MeshTri:
    """Accept a ``skfem.MeshTri``, a ``meshio.Mesh`` or a ``(points, triangles)`` pair."""
    return _as_mesh(mesh, orient, skfem.MeshTri, make_tri_mesh, tri_mesh_from_meshio,
                    "a triangle mesh", "skfem.MeshTri", "triangles")


def planar_points(p: np.ndarray, where: str) -> np.ndarray:
    """The (n, 2) coordinates of a point array with two, or three with z = 0, columns."""
    p = np.asarray(p, dtype=float)
    if p.ndim == 2 and p.shape[1] == 3:
        off = np.flatnonzero(p[:, 2] != 0)
        if len(off):
            raise MeshError(f"{where}: a 2D mesh needs points in the plane z = 0; node {off[0]} "
                            f"has z = {p[off[0], 2]}")
        return p[:, :2]
    return p


def is_triangle_mesh(m) -> bool:
    """Is a meshio mesh a 2D mesh: triangles, no volume cells, points in the plane z = 0?"""
    types = {block.type for block in m.cells}
    if "triangle" not in types or types & {"tetra", "hexahedron", "wedge", "pyramid", "tetra10"}:
        return False
    p = np.asarray(m.points)
    return p.ndim == 2 and (p.shape[1] == 2 or (p.shape[1] == 3 and not np.any(p[:, 2])))


def tri_mesh_from_meshio(m, where: str, orient: bool = False) -> skfem.MeshTri:
    """The triangles of a meshio mesh (line and vertex cells are ignored)."""
    tris = [np.asarray(b.data) for b in m.cells if b.type == "triangle"]
    other = [b.type for b in m.cells if b.type not in ("triangle", "line", "vertex")]
    if other:
        raise MeshError(f"{where}: cell block of type {other[0]!r} is not a linear triangle "
                        "(a 2D mesh takes 'triangle' cells, lines and vertices are ignored)")
    if not tris:
        raise MeshError(f"{where}: contains no triangles")
    t = np.vstack(tris).astype(np.int64)
    p = planar_points(m.points, where)
    used = np.unique(t)
    if len(used) < len(p):                   # nodes of ignored lines and vertices are dropped
        remap = -np.ones(len(p), dtype=np.int64)
        remap[used] = np.arange(len(used))
        p, t = p[used], remap[t]
    return make_tri_mesh(p, t, orient=orient, where=where)


def mesh_dimension(mesh) -> int:
    """2 for a triangle mesh (``skfem.MeshTri``, a meshio mesh of planar triangles and no
    volume cells, a pair of (n, 2) points and (m, 3) cells), else 3 (the tetrahedral checks then
    report what is wrong)."""
    if isinstance(mesh, skfem.MeshTri):
        return 2
    if isinstance(mesh, skfem.MeshTet):
        return 3
    if hasattr(mesh, "points") and hasattr(mesh, "cells"):
        return 2 if is_triangle_mesh(mesh) else 3
    if isinstance(mesh, (tuple, list)) and len(mesh) == 2:
        try:
            points, cells = np.asarray(mesh[0]), np.asarray(mesh[1])
        except (TypeError, ValueError):
            return 3
        return 2 if cells.ndim == 2 and cells.shape[1] == 3 and points.ndim == 2 and (
            points.shape[1] == 2) else 3
    return 3


def read_meshio(path: str | os.PathLike, what: str = "mesh"):
    """``meshio.read`` with meshio's own printing silenced and every failure as a MeshError.

    meshio prints diagnostics and may even call ``sys.exit`` on unreadable files; here they
    become one :class:`~cutfem.errors.MeshError` whose message carries meshio's text.
    """
    path = Path(path)
    if not path.is_file():
        raise MeshError(f"{path}: no such {what} file")
    out, err = io.StringIO(), io.StringIO()
    try:
        with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
            return meshio.read(path)
    except (Exception, SystemExit) as exc:  # meshio raises many types, even SystemExit
        said = " ".join((err.getvalue() + " " + out.getvalue()).split())
        detail = said if said else f"{type(exc).__name__}: {exc}"
        raise MeshError(f"{path}: cannot be read as a {what} ({detail})") from None


def read_mesh(path: str | os.PathLike, orient: bool = False) -> skfem.MeshTet | skfem.MeshTri:
    """Read a tetrahedral or triangle mesh from any file format meshio reads.

    A file with tetrahedra gives a ``skfem.MeshTet``: lower-dimensional cells (boundary
    triangles, lines, vertices) are ignored, any other volume cell type is an error, and the
    mesh is validated by :func:`check_tet_mesh`. A file with triangles and no volume cells, in
    the plane z = 0, gives a ``skfem.MeshTri`` (lines and vertices ignored), validated by
    :func:`check_tri_mesh`.

    Raises
    ------
    MeshError
        If the file is missing, unreadable, not a mesh or fails a check; the message names the
        file and the first offending entity.
    """
    path = Path(path)
    m = read_meshio(path, "mesh")
    dim = 2 if is_triangle_mesh(m) else 3
    nodes, elements = mesh_counts(m)
    kind = "triangles" if dim == 2 else "tetrahedra"
    with building(f"{path}: mesh of {format_count(elements)} {kind}",
                  validation_footprint(nodes, elements, dim).peak):
        if dim == 2:
            return tri_mesh_from_meshio(m, str(path), orient)
        return _from_meshio(m, str(path), orient)
