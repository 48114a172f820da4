"""Generators of box meshes: tetrahedra (5 and 6 per cube, a BCC lattice) and, for a rectangle,
triangles (2 per square along one or alternating diagonals, 4 around a centre node)."""

from __future__ import annotations

import itertools
import math
from collections.abc import Sequence

import numpy as np
import skfem

from .errors import MeshError
from .mesh_input import make_tet_mesh, make_tri_mesh, mark_checked
from .resources import Footprint, building, format_count

PATTERNS = ("5tet", "6tet", "bcc")
#: Patterns of the 2D (triangle) box meshes.
PATTERNS_2D = ("2tri", "2tri-alt", "4tri")


def _grid(size, cells, origin):
    axes = [np.linspace(o, o + s, n + 1) for o, s, n in zip(origin, size, cells, strict=True)]
    X, Y, Z = np.meshgrid(*axes, indexing="ij")
    pts = np.column_stack([X.ravel(), Y.ravel(), Z.ravel()])
    nx, ny, nz = cells

    def vid(i, j, k):
        return (i * (ny + 1) + j) * (nz + 1) + k

    return pts, vid


def _strictly_increasing_axes(size, cells, origin) -> bool:
    """Are the grid coordinates strictly increasing along every axis? Then each cube is an
    axis-aligned box of positive extents, the image of the unit cube under a positive
    diagonal scaling, and a tetrahedron of it has exactly the orientation of its pattern in
    the unit cube (no flat or inverted element can arise)."""
    return all(bool(np.all(np.diff(np.linspace(o, o + s, n + 1)) > 0))
               for o, s, n in zip(origin, size, cells, strict=True))


# Local corner index: 4*dx + 2*dy + dz.
_FIVE = np.array([(0, 4, 2, 1), (6, 4, 2, 7), (5, 4, 1, 7), (3, 2, 1, 7), (4, 2, 1, 7)])
_FIVE_MIRROR = np.array([(4, 0, 6, 5), (2, 0, 6, 3), (1, 0, 5, 3), (7, 6, 5, 3),
                         (0, 6, 5, 3)])


def _kuhn_pattern() -> np.ndarray:
    """The six Kuhn tetrahedra of the unit cube, in the order of the permutations of the
    axes: each is the chain of corners from 0 to 7 that raises the axes in that order."""
    tets = []
    for perm in itertools.permutations(range(3)):
        bits, chain = [0, 0, 0], [0]
        for axis in perm:
            bits[axis] = 1
            chain.append(4 * bits[0] + 2 * bits[1] + bits[2])
        tets.append(chain)
    return np.array(tets)


_SIX = _kuhn_pattern()


def _cube_offsets(cells) -> tuple[np.ndarray, np.ndarray]:
    """Grid id of corner (0, 0, 0) of every cube (cubes in the order i, j, k, k fastest),
    and the offset of each local corner ``4*dx + 2*dy + dz`` from it."""
    nx, ny, nz = cells
    i, j, k = np.meshgrid(np.arange(nx), np.arange(ny), np.arange(nz), indexing="ij")
    base = ((i * (ny + 1) + j) * (nz + 1) + k).ravel()
    bits = np.array([(dx, dy, dz) for dx in (0, 1) for dy in (0, 1) for dz in (0, 1)])
    offsets = bits @ np.array([(ny + 1) * (nz + 1), nz + 1, 1])
    return base, offsets


def _unit_orientation(local: np.ndarray) -> np.ndarray:
    """Sign of the orientation of tetrahedra given by local cube corners (k, 4), in the unit
    cube (coordinates 0 and 1: the float determinant is exact)."""
    bits = np.array([(dx, dy, dz) for dx in (0, 1) for dy in (0, 1) for dz in (0, 1)], float)
    v = bits[local]
    return np.sign(np.linalg.det(v[:, 1:] - v[:, :1])).astype(np.int64)


#: The tetrahedra of a cube in local corners, per pattern: 6tet's six, then 5tet's five of
#: an even cube followed by the five of an odd (mirrored) one.
_PATTERN_ROWS = {"6tet": _SIX, "5tet": np.vstack([_FIVE, _FIVE_MIRROR])}


def _pattern_rows(cells, pattern: str) -> tuple[np.ndarray, np.ndarray]:
    """Per tetrahedron of a 5tet or 6tet grid: the grid id of its cube's corner (0, 0, 0) and
    its row in ``_PATTERN_ROWS[pattern]`` (cubes in the order i, j, k, k fastest; in each the
    pattern's tetrahedra in order)."""
    base, _ = _cube_offsets(cells)
    if pattern == "6tet":
        row = np.tile(np.arange(6), len(base))
    else:
        nx, ny, nz = cells
        i, j, k = np.meshgrid(np.arange(nx), np.arange(ny), np.arange(nz), indexing="ij")
        odd = ((i + j + k) % 2).ravel()
        row = (5 * odd[:, None] + np.arange(5)).ravel()
    return np.repeat(base, len(row) // max(len(base), 1)), row


def _pattern_tets(size, cells, origin, pattern: str):
    """Points and tetrahedra (as the pattern lists their corners) of a 5tet or 6tet grid."""
    pts, _ = _grid(size, cells, origin)
    base, row = _pattern_rows(cells, pattern)
    return pts, base[:, None] + _cube_offsets(cells)[1][_PATTERN_ROWS[pattern][row]]


def _five_tet(size, cells, origin):
    return _pattern_tets(size, cells, origin, "5tet")


def _six_tet(size, cells, origin):
    return _pattern_tets(size, cells, origin, "6tet")


def _oriented_grid_mesh(size, cells, origin, pattern: str) -> skfem.MeshTet:
    """The mesh ``make_tet_mesh(pts, tets, orient=True)`` makes of a 5tet or 6tet grid whose
    axes increase strictly, without running its checks, which it passes by construction:
    every index is in range and used, no element repeats a node, and each element's exact
    orientation is that of its pattern row in the unit cube (see
    :func:`_strictly_increasing_axes`), so the inverted rows get vertices 2 and 3 swapped as
    the check would swap them."""
    pts, _ = _grid(size, cells, origin)
    base, row = _pattern_rows(cells, pattern)
    rows = _PATTERN_ROWS[pattern].copy()
    inverted = _unit_orientation(rows) < 0
    rows[inverted, 2], rows[inverted, 3] = rows[inverted, 3], rows[inverted, 2].copy()
    tets = base[:, None] + _cube_offsets(cells)[1][rows[row]]
    return mark_checked(skfem.MeshTet(np.array(pts.T, order="C"), np.array(tets.T, order="C"),
                                      validate=False))


def _bcc(size, cells, origin):
    """Body-centred cubic lattice: two cube centres and a face edge per tetrahedron.

    Across a boundary face the missing neighbour centre is replaced by the face centre, so the
    mesh fills the box exactly.
    """
    pts, vid = _grid(size, cells, origin)
    nx, ny, nz = cells
    h = np.asarray(size, float) / np.asarray(cells)
    o = np.asarray(origin, float)
    extra = []

    def add(p):
        extra.append(p)
        return len(pts) + len(extra) - 1

    centre = {}
    for i, j, k in itertools.product(range(nx), range(ny), range(nz)):
        centre[i, j, k] = add(o + h * (np.array([i, j, k]) + 0.5))
    tets = []
    for i, j, k in itertools.product(range(nx), range(ny), range(nz)):
        for axis in range(3):
            for side in (0, 1):
                nb = [i, j, k]
                nb[axis] += 1 if side else -1
                inside = 0 <= nb[axis] < cells[axis]
                if inside and side == 0:
                    continue  # interior faces are visited once, from the lower cube
                if inside:
                    other = centre[tuple(nb)]
                else:
                    fc = o + h * (np.array([i, j, k]) + 0.5)
                    fc[axis] = o[axis] + h[axis] * ([i, j, k][axis] + side)
                    other = add(fc)
                # the four corners of the face, in cyclic order
                a1, a2 = [a for a in range(3) if a != axis]
                ring = [(0, 0), (1, 0), (1, 1), (0, 1)]
                corners = []
                for u, v in ring:
                    idx = [i, j, k]
                    idx[axis] += side
                    idx[a1] += u
                    idx[a2] += v
                    corners.append(vid(*idx))
                for m in range(4):
                    tets.append([centre[i, j, k], other, corners[m], corners[(m + 1) % 4]])
    return np.vstack([pts, np.array(extra)]), np.array(tets)


def _grid2(size, cells, origin):
    xs = np.linspace(origin[0], origin[0] + size[0], cells[0] + 1)
    ys = np.linspace(origin[1], origin[1] + size[1], cells[1] + 1)
    X, Y = np.meshgrid(xs, ys, indexing="ij")
    return np.column_stack([X.ravel(), Y.ravel()])


def _square_triangles(cells, pattern, n_grid):
    nx, ny = cells
    i, j = np.meshgrid(np.arange(nx), np.arange(ny), indexing="ij")
    i, j = i.ravel(), j.ravel()
    a = i * (ny + 1) + j                   # corner (i, j)
    b = a + (ny + 1)                       # (i + 1, j)
    c = b + 1                              # (i + 1, j + 1)
    d = a + 1                              # (i, j + 1)
    if pattern == "4tri":
        m = n_grid + np.arange(nx * ny)    # centre of each square
        return np.vstack([np.column_stack(x) for x in ((a, b, m), (b, c, m), (c, d, m),
                                                       (d, a, m))])
    up = np.column_stack([a, b, c, a, c, d]).reshape(-1, 3)             # diagonal a-c
    if pattern == "2tri":
        return up
    down = np.column_stack([a, b, d, b, c, d]).reshape(-1, 3)           # diagonal b-d
    flip = np.repeat((i + j) % 2 == 1, 2)
    return np.where(flip[:, None], down, up)


def _perturbed(pts, size, cells, origin, perturb: float, seed) -> np.ndarray:
    """Interior nodes moved randomly by up to ``perturb`` of the smallest cell edge; every
    coordinate on the box's boundary stays put."""
    rng = np.random.default_rng(seed)
    h = min(s / n for s, n in zip(size, cells, strict=True))
    lo, hi = np.asarray(origin, float), np.asarray(origin, float) + size
    on_boundary = np.isclose(pts, lo) | np.isclose(pts, hi)
    shift = rng.uniform(-perturb * h, perturb * h, size=pts.shape)
    shift[on_boundary] = 0.0
    return pts + shift


#: Peak bytes of generating a box mesh, per element and per node: the generators' index lists,
#: the arrays and their validation (exact orientation, sorted copies). Fitted to the peak
#: resident memory measured at 2-6e5 elements (351 B per tetrahedron for all three patterns,
#: 195 B per triangle, nodes a few percent; ``validation/bench/bench_memory.py``,
#: docs/performance.md).
PEAK_BYTES_PER_ELEMENT = {3: 360, 2: 200}
PEAK_BYTES_PER_NODE = {3: 40, 2: 24}
#: The same for an unperturbed 5tet or 6tet grid, built by arrays without the checks (the
#: index array, its pattern rows and the int32 copy of the mesh): 102-111 B per tetrahedron
#: measured at 2.5e4-3.8e5 elements.
GRID_PEAK_BYTES_PER_ELEMENT = 115


def box_mesh_counts(cells: Sequence[int], pattern: str | None = None) -> tuple[int, int]:
    """``(nodes, elements)`` of :func:`box_mesh` with these ``cells`` and ``pattern``, without
    building it (two cell counts: a triangle mesh)."""
    cells = tuple(int(n) for n in cells)
    grid = math.prod(n + 1 for n in cells)
    boxes = math.prod(cells)
    if len(cells) == 2:
        pattern = pattern or "2tri"
        return (grid + boxes, 4 * boxes) if pattern == "4tri" else (grid, 2 * boxes)
    pattern = pattern or "6tet"
    if pattern == "bcc":
        # a centre per cube and per boundary face; four tetrahedra per face of the grid
        nx, ny, nz = cells
        boundary = 2 * (ny * nz + nx * nz + nx * ny)
        faces = (nx + 1) * ny * nz + nx * (ny + 1) * nz + nx * ny * (nz + 1)
        return grid + boxes + boundary, 4 * faces
    return grid, (5 if pattern == "5tet" else 6) * boxes


def box_mesh_footprint(cells: Sequence[int], pattern: str | None = None,
                       perturb: float = 0.0) -> Footprint:
    """Estimated memory of :func:`box_mesh`: the peak while generating, and the mesh kept
    (float64 points, int64 elements)."""
    nodes, elements = box_mesh_counts(cells, pattern)
    dim = len(tuple(cells))
    grid = dim == 3 and (pattern or "6tet") in ("5tet", "6tet") and not perturb
    per_element = GRID_PEAK_BYTES_PER_ELEMENT if grid else PEAK_BYTES_PER_ELEMENT[dim]
    return Footprint(per_element * elements + PEAK_BYTES_PER_NODE[dim] * nodes,
                     8 * dim * nodes + 8 * (dim + 1) * elements)


def _what(cells: Sequence[int], pattern: str) -> str:
    nodes, elements = box_mesh_counts(cells, pattern)
    kind = "tetrahedra" if len(cells) == 3 else "triangles"
    return (f"box mesh of {format_count(math.prod(cells))} cells ({format_count(elements)} "
            f"{kind}, {pattern})")


def box_mesh(size: Sequence[float] = (1.0, 1.0, 1.0), cells: Sequence[int] = (1, 1, 1),
             pattern: str | None = None, origin: Sequence[float] | None = None,
             perturb: float = 0.0, seed: int | None = None) -> skfem.MeshTet | skfem.MeshTri:
    """Tetrahedral mesh of the box ``origin + [0, size]``, or triangle mesh of a rectangle.

    Parameters
    ----------
    size, cells, origin
        Box extent, number of cubes (squares) along each axis, lower corner (default the
        origin). Two sizes and two cell counts give a 2D triangle mesh.
    pattern
        3D: ``"5tet"`` (five tetrahedra per cube, alternating), ``"6tet"`` (Kuhn split, six
        per cube, the default) or ``"bcc"`` (body-centred cubic lattice, as in the paper).
        2D: ``"2tri"`` (every square split along the same diagonal, the default), ``"2tri-alt"``
        (diagonals alternating, the "union jack" pattern) or ``"4tri"`` (four triangles around
        a node at each square's centre).
    perturb
        Move interior nodes randomly by up to this fraction of the smallest cell edge (the
        elements stay positively oriented for ``perturb < 0.2``); boundary nodes stay on the box.
    seed
        Seed of the perturbation.

    Returns
    -------
    skfem.MeshTet or skfem.MeshTri
        With positively oriented elements.
    """
    if len(tuple(size)) == 2:
        return _box_mesh_2d(size, cells, pattern or "2tri",
                            (0.0, 0.0) if origin is None else origin, perturb, seed)
    pattern = pattern or "6tet"
    origin = (0.0, 0.0, 0.0) if origin is None else origin
    size, cells = _checked_box(size, cells, pattern, 3)
    builder = {"5tet": _five_tet, "6tet": _six_tet, "bcc": _bcc}[pattern]
    origin = tuple(float(o) for o in origin)
    with building(_what(cells, pattern), box_mesh_footprint(cells, pattern, perturb).peak):
        if pattern != "bcc" and not perturb and _strictly_increasing_axes(size, cells, origin):
            return _oriented_grid_mesh(size, cells, origin, pattern)
        pts, tets = builder(size, cells, origin)
        if perturb:
            pts = _perturbed(pts, size, cells, origin, perturb, seed)
        return make_tet_mesh(pts, tets, orient=True)


def _checked_box(size, cells, pattern: str, dim: int) -> tuple[tuple, tuple]:
    """``(size, cells)`` as floats and ints, checked with ``pattern`` for a box of ``dim``."""
    patterns, two, count, where = ((PATTERNS_2D, "2D ", "two", " in 2D") if dim == 2
                                   else (PATTERNS, "", "three", ""))
    if pattern not in patterns:
        raise MeshError(f"unknown {two}box_mesh pattern {pattern!r}; choose one of {patterns}")
    cells = tuple(int(n) for n in cells)
    if len(cells) != dim or min(cells) < 1:
        raise MeshError(f"box_mesh cells must be {count} positive integers{where}, got {cells}")
    size = tuple(float(s) for s in size)
    if len(size) != dim or not all(np.isfinite(size)) or min(size) <= 0:
        raise MeshError(f"box_mesh size must be {count} positive finite numbers, got {size}")
    return size, cells


def _box_mesh_2d(size, cells, pattern: str, origin, perturb: float, seed) -> skfem.MeshTri:
    size, cells = _checked_box(size, cells, pattern, 2)
    origin = tuple(float(o) for o in origin)
    with building(_what(cells, pattern), box_mesh_footprint(cells, pattern).peak):
        pts = _grid2(size, cells, origin)
        tris = _square_triangles(cells, pattern, len(pts))
        if pattern == "4tri":
            h = np.asarray(size) / np.asarray(cells)
            i, j = np.meshgrid(np.arange(cells[0]), np.arange(cells[1]), indexing="ij")
            centres = np.asarray(origin) + h * (np.column_stack([i.ravel(), j.ravel()]) + 0.5)
            pts = np.vstack([pts, centres])
        if perturb:
            pts = _perturbed(pts, size, cells, origin, perturb, seed)
        return make_tri_mesh(pts, tris, orient=True)
