"""Dirichlet conditions on DOF sets selected geometrically.

A condition prescribes ``u(x) = value + gradient @ x`` (an affine field, the constant case being
the usual one) on the selected components of every DOF whose rest location lies in a region.
For P2 the edge DOFs are nodal values at edge midpoints, so an affine field is interpolated
exactly.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from ..errors import InputError
from .regions import as_region, select_points


@dataclass
class DirichletCondition:
    """A prescribed displacement on a region.

    Parameters
    ----------
    region
        Region or its dictionary form (see :mod:`cutfem.fem.regions`).
    value : (m,)
        Constant part of the displacement (``m`` components: 3, or 2 for a plate in its
        plane).
    gradient : (m, d), optional
        Linear part: ``u(x) = value + gradient @ x`` (``d`` the mesh's dimension).
    components : sequence of int, optional
        Components constrained (default all).
    """

    region: object
    value: Sequence[float] = (0.0, 0.0, 0.0)
    gradient: Sequence[Sequence[float]] | None = None
    components: Sequence[int] | None = None

    def resolve(self, doflocs: np.ndarray, bounds, touching=None,
                n_components: int = 3) -> tuple[np.ndarray, np.ndarray]:
        """Vector DOFs and their prescribed values.

        ``touching(region) -> bool mask over doflocs`` restricts the selection to DOFs of copies
        whose material reaches the region (so a piece cut off a clamped element is not held by
        the virtual nodes it shares the element's position with).
        """
        m = int(n_components)
        comps = tuple(range(m)) if self.components is None else tuple(
            int(c) for c in self.components)
        if not comps or any(c not in range(m) for c in comps) or len(set(comps)) != len(comps):
            raise InputError(f"dirichlet components must be distinct values in 0..{m - 1}, got "
                             f"{comps}")
        value = np.asarray(self.value, dtype=float).ravel()
        if value.size == 3 and m == 2 and value[2] == 0:
            value = value[:2]              # the 3D default (0, 0, 0) on a plate
        if value.size != m:
            raise InputError(f"dirichlet value must have {m} components, got {value.size}")
        if not np.all(np.isfinite(value)):
            raise InputError("dirichlet value is not finite")
        nodes = select_points(as_region(self.region), doflocs, bounds, what="DOFs (dirichlet)")
        if touching is not None:
            nodes = nodes[touching(as_region(self.region))[nodes]]
        u = np.tile(value, (len(nodes), 1))
        if self.gradient is not None:
            G = np.asarray(self.gradient, dtype=float)
            if G.size != m * doflocs.shape[1]:
                raise InputError(f"dirichlet gradient must have shape ({m}, "
                                 f"{doflocs.shape[1]}), got {G.shape}")
            G = G.reshape(m, doflocs.shape[1])
            u = u + doflocs[nodes] @ G.T
        c = np.asarray(comps)
        dofs = (m * nodes[:, None] + c[None, :]).ravel()
        return dofs, u[:, c].ravel()


def material_touching(emb, disc, bounds):
    """``region -> mask over DOF locations``: DOFs of copies whose material meets the region.

    A copy meets a region when a vertex of its material (its fragment simplices) lies in it. An
    uncut mesh has no virtual nodes, so every DOF qualifies.
    """
    if not emb.cut_tetrahedra():
        return None
    elems, verts = emb.fragment_tets()
    flat = verts.reshape(-1, verts.shape[-1])
    owner = np.repeat(elems, verts.shape[1])

    def touching(region) -> np.ndarray:
        inside = region.contains(flat, bounds)
        copies = np.zeros(disc.n_elements, dtype=bool)
        copies[owner[inside]] = True
        mask = np.zeros(disc.n_scalar, dtype=bool)
        mask[disc.element_dofs[copies].ravel()] = True
        return mask

    return touching


def holdings(conditions, doflocs: np.ndarray, bounds, touching,
             dof_piece: np.ndarray, n_components: int = 3) -> list[dict[int, int]]:
    """Per condition: piece -> number of vector DOFs of that piece it holds.

    An empty dict is a condition that holds no material: its region selects DOF locations, but
    no copy whose material reaches the region has a DOF there (after a carve, for example, a
    side of the mesh's bounding box may lie where no material is).
    """
    out = []
    for cond in conditions:
        dofs, _ = cond.resolve(doflocs, bounds, touching, n_components)
        pieces, counts = np.unique(dof_piece[dofs // n_components], return_counts=True)
        out.append({int(p): int(c) for p, c in zip(pieces, counts, strict=True)})
    return out


def combine(conditions, doflocs: np.ndarray, bounds, touching=None,
            n_components: int = 3) -> tuple[np.ndarray, np.ndarray]:
    """All constrained DOFs (sorted, unique) and their values; later conditions win."""
    n = n_components * len(doflocs)
    values = np.full(n, np.nan)
    for cond in conditions:
        d, v = cond.resolve(doflocs, bounds, touching, n_components)
        values[d] = v
    dofs = np.flatnonzero(~np.isnan(values))
    return dofs, values[dofs]
