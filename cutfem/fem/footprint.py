"""Memory estimates of a problem: its setup, the stiffness pattern and matrix, and a solve.

The constants are fitted to the peak resident memory measured on box meshes (P1 and P2, 1e4 to
2e5 elements, linear and Neo-Hookean, AMG and SuperLU) with
``validation/bench/bench_memory.py``; the figures are in docs/performance.md and
``tests/test_resources.py`` checks the estimates against measured peaks. A problem checks
:func:`problem_footprint` when it is made and :func:`cutfem.fem.linsolve.solve_linear` checks
:func:`linear_solve_footprint` before it factors or builds a hierarchy, so that what cannot fit
is refused (:class:`~cutfem.errors.ResourceError`) before it is allocated.

Counts come from Euler's formula for a tetrahedral mesh of a solid: faces
``F = 2 T + F_b / 2`` and edges ``E = V + F - T - 1``, with the boundary faces ``F_b`` of a
compact solid taken as ``4.5 T^(2/3)`` (a cube of 6-tetrahedron cells has ``3.6 T^(2/3)``, a
12 x 3 x 3 bar ``4.3 T^(2/3)``; a thin plate has more, and its edges are then underestimated by
up to a fifth).
"""

from __future__ import annotations

from ..resources import Footprint, building, format_count

#: Peak bytes per element of making a :class:`~cutfem.fem.Problem` (DOF numbering, element
#: maps, the stiffness quadrature and its shape-function gradients); all of it is kept.
#: Measured 605-671 B (P1) and 3.8-4.3 KB (P2, four points per element).
SETUP_BYTES_PER_ELEMENT = {1: 720, 2: 4400}
#: The CSR pattern and the first stiffness matrix: bytes per entry of the element matrices
#: (the int32 map into the CSR data, plus the sorting that builds it) and per nonzero (the
#: scalar pattern's unique keys, indices, data, the accumulator). Fitted to P1 and P2 together
#: (4.7 and 30.6 B); the map, the indices and one matrix are kept.
PATTERN_BYTES_PER_ENTRY = 5.0
TANGENT_BYTES_PER_NONZERO = 32.0
#: A solve after assembly: the free-DOF submatrix and the solver. AMG (pyamg smoothed
#: aggregation on 3x3 blocks: the near-null space, tentative and smoothed prolongators, coarse
#: operators, CSR copies for the smoother): fitted to P1 and P2 solves of 7e3-1.1e5 DOFs
#: (measured 18-356 MB, the fit within 0.7-1.3 of each). A Newton solve keeps the hierarchy
#: while it assembles new tangents: measured 27-38 B per nonzero more than a linear solve.
#: SuperLU: 10.2 B per nonzero of its L and U factors, and about 34 B per nonzero of the
#: matrix for the submatrix and its CSC copy.
AMG_BYTES = 5 * 2**20
AMG_BYTES_PER_NONZERO = 24.0
AMG_BYTES_PER_DOF = 1400.0
NEWTON_BYTES_PER_NONZERO = 32.0
LU_BYTES_PER_FILL = 10.5
SUBMATRIX_BYTES_PER_NONZERO = 40.0
#: SuperLU's fill (nonzeros of L + U with the MMD_AT_PLUS_A ordering) for n unknowns and nnz
#: nonzeros: ``FILL_SCALE n^FILL_EXPONENT (nnz / (40 n))^(1/3)``. Fitted to cubes, slabs and
#: beams of 2e3-4e4 unknowns (P1 rows hold about 40 nonzeros, P2 rows 75); cubes have the
#: most fill for their size, slender beams 0.55-0.7 of it.
FILL_SCALE = 4.2
FILL_EXPONENT = 1.56


def mesh_entities(n_nodes: int, n_elements: int) -> tuple[int, int]:
    """Estimated ``(edges, faces)`` of a tetrahedral mesh (see the module docstring)."""
    boundary = 4.5 * n_elements ** (2.0 / 3.0)
    faces = 2 * n_elements + boundary / 2
    return int(n_nodes + faces - n_elements), int(faces)


def dof_count(n_nodes: int, n_elements: int, order: int) -> int:
    """Estimated vector DOFs of vector P1 or P2 on the mesh (exact for P1)."""
    edges, _ = mesh_entities(n_nodes, n_elements)
    return 3 * (n_nodes if order == 1 else n_nodes + edges)


def stiffness_nonzeros(n_nodes: int, n_elements: int, order: int) -> int:
    """Estimated nonzeros of the stiffness matrix: 9 per pair of scalar DOFs sharing an element.

    P1: the diagonal and both directions of every edge, ``V + 2 E``. P2 (DOFs on vertices and
    edges): ``V + 7 E + 12 F + 6 T`` (a vertex with each incident and each face-opposite edge,
    edges sharing a face, opposite edges of a tetrahedron).
    """
    edges, faces = mesh_entities(n_nodes, n_elements)
    if order == 1:
        return 9 * (n_nodes + 2 * edges)
    return 9 * (n_nodes + 7 * edges + 12 * faces + 6 * n_elements)


def setup_footprint(n_elements: int, order: int) -> Footprint:
    """Estimated memory of making a problem (before any assembly)."""
    nbytes = SETUP_BYTES_PER_ELEMENT[order] * n_elements
    return Footprint(nbytes, nbytes)


def tangent_footprint(n_elements: int, order: int, nonzeros: int) -> Footprint:
    """Estimated memory of the CSR pattern and the first stiffness matrix (both kept)."""
    k = 3 * (4 if order == 1 else 10)
    entries = n_elements * k * k
    peak = PATTERN_BYTES_PER_ENTRY * entries + TANGENT_BYTES_PER_NONZERO * nonzeros
    return Footprint(int(peak), int(4 * entries + 16 * nonzeros))


def direct_fill(n: int, nonzeros: int) -> float:
    """Estimated nonzeros of SuperLU's factors of an (n, n) stiffness matrix."""
    if n <= 0:
        return 0.0
    return FILL_SCALE * float(n) ** FILL_EXPONENT * (nonzeros / (40.0 * n)) ** (1.0 / 3.0)


def linear_solve_footprint(n: int, nonzeros: int, method: str,
                           nonlinear: bool = False) -> Footprint:
    """Estimated peak of a solve of an (n, n) system with ``nonzeros`` entries (nothing kept
    but the solution and, for AMG, the hierarchy, counted in the peak).

    ``method``: ``"direct"`` (SuperLU), ``"cg"`` (Jacobi), else an AMG-preconditioned Krylov
    method. ``nonlinear``: a Newton solve, which assembles tangents while the hierarchy lives.
    """
    if method == "direct":
        peak = SUBMATRIX_BYTES_PER_NONZERO * nonzeros + LU_BYTES_PER_FILL * direct_fill(
            n, nonzeros)
    elif method == "cg":
        peak = SUBMATRIX_BYTES_PER_NONZERO * nonzeros + 8 * 8 * n
    else:
        peak = AMG_BYTES + AMG_BYTES_PER_NONZERO * nonzeros + AMG_BYTES_PER_DOF * n
    if nonlinear:
        peak += NEWTON_BYTES_PER_NONZERO * nonzeros
    return Footprint(int(peak), 8 * n)


def problem_footprint(n_nodes: int, n_elements: int, order: int = 1,
                      method: str | None = None, nonlinear: bool = False) -> Footprint:
    """Estimated memory of a problem on a mesh of these sizes: setup, pattern and stiffness
    matrix, and (if ``method`` is given) a static solve with that linear solver."""
    nnz = stiffness_nonzeros(n_nodes, n_elements, order)
    out = setup_footprint(n_elements, order).then(tangent_footprint(n_elements, order, nnz))
    if method is not None:
        n = dof_count(n_nodes, n_elements, order)
        out = out.then(linear_solve_footprint(n, nnz, method, nonlinear))
    return out


def building_problem(n_nodes: int, n_elements: int, order: int):
    """The :func:`~cutfem.resources.building` context of making a problem: its setup, pattern
    and first stiffness matrix checked first (they come with the first solve), a
    ``MemoryError`` reported as a resource error."""
    dofs = dof_count(n_nodes, n_elements, order)
    return building(f"problem of {format_count(n_elements)} elements (P{order}, about "
                    f"{format_count(dofs)} DOFs)", problem_footprint(n_nodes, n_elements,
                                                                     order).peak)
