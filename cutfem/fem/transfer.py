"""Carrying P1 and P2 DOF fields from a mesh to the mesh it was cut (or carved) into.

A cut returns a new :class:`~cutfem.EmbeddedMesh` whose nodes each come from one node of the old
mesh (``new.node_origin``). A vertex DOF takes the value of the node it was split from; a P2
edge DOF takes the value of the old edge its two end nodes came from, or, where the new edge
joins nodes of no old edge, the mean of its two vertex values (a field linear along the edge is
kept exactly). Displacement, velocity and acceleration of a dynamic run carried this way stay
continuous wherever the material stays connected.
"""

from __future__ import annotations

import numpy as np

from ..errors import InputError


def transfer_dofs(old, new, values: np.ndarray, order: int) -> np.ndarray:
    """A DOF vector of the order-``order`` problem on ``old``, carried to the mesh ``new``.

    Parameters
    ----------
    old, new : EmbeddedMesh
        ``new`` was made from ``old`` by one cut or carve (``new.node_origin`` points into
        ``old``'s nodes).
    values : ndarray (m * n_scalar_dofs_of_old,)
        Interleaved vector DOFs (``m`` components per scalar DOF: 3, or 2 for a plate in its
        plane): nodes, then (P2) edges.
    order : 1 or 2

    Returns
    -------
    ndarray (m * n_scalar_dofs_of_new,)

    Raises
    ------
    InputError
        When ``values`` does not fit ``old`` or ``new`` was not cut from ``old``.
    """
    order = int(order)
    if order not in (1, 2):
        raise InputError(f"transfer: order must be 1 or 2, got {order}")
    n_old = old.n_nodes
    origin = np.asarray(new.node_origin)
    if len(origin) != new.n_nodes or (len(origin) and (origin.min() < 0
                                                        or origin.max() >= n_old)):
        raise InputError("transfer: the new mesh was not cut from the old one (its node "
                         "origins do not point into the old mesh's nodes)")
    n_scalar = n_old + (len(_edges(old.mesh)) if order == 2 else 0)
    vals = np.asarray(values, float)
    m = vals.size // max(1, n_scalar)
    if m not in (2, 3) or vals.size != m * n_scalar:
        raise InputError(f"transfer: expected 3 * {n_scalar} (or 2 * {n_scalar}) values (order "
                         f"{order} on the old mesh), got {vals.size}")
    vals = vals.reshape(-1, m)
    nodes = new.transfer(vals[:n_old])
    if order == 1:
        return nodes.ravel()
    old_edges = np.sort(_edges(old.mesh), axis=1)
    key = {(int(a), int(b)): k for k, (a, b) in enumerate(old_edges)}
    new_edges = np.sort(origin[_edges(new.mesh)], axis=1)
    edge_vals = np.empty((len(new_edges), m))
    for k, (a, b) in enumerate(new_edges):
        j = key.get((int(a), int(b)))
        edge_vals[k] = vals[n_old + j] if j is not None else 0.5 * (vals[a] + vals[b])
    return np.vstack([nodes, edge_vals]).ravel()


def _edges(mesh) -> np.ndarray:
    """The edges (k, 2) that number the P2 edge DOFs: scikit-fem's edges of a tetrahedral mesh,
    its facets for a triangle mesh."""
    return (mesh.edges if mesh.t.shape[0] == 4 else mesh.facets).T
