"""The field at a crack front: its frame, the stress intensity factors, the kink angle.

Used by :mod:`cutfem.fem.fracture` to orient a crack that grows from a front: the stresses of
the tetrahedra around the tip are fitted to Williams' near-tip field (``K_I``, ``K_II`` and the
T-stress), and the maximum-tangential-stress criterion of Erdogan and Sih gives the angle the
crack turns by.
"""

from __future__ import annotations

import numpy as np

from ..cutting.crack import CrackSurface


def _newell(P: np.ndarray) -> np.ndarray:
    """Unit normal of a (possibly skew) polygon."""
    m = np.zeros(3)
    for k in range(len(P)):
        m += np.cross(P[k], P[(k + 1) % len(P)])
    return m / np.linalg.norm(m)


def front_frame(cs: CrackSurface, t: int, i: int, behind: float = 4.0):
    """The crack's frame at front face ``i`` of cracked ``t``: ``(tip, e1, e2, e3, h)``.

    ``tip`` is the middle of the front segment and ``h`` its length; ``e2`` the mean normal of
    the polygons of the cracked tetrahedra behind the front within ``behind`` times ``h`` (the
    crack plane there, less sensitive than one polygon to how a tetrahedron was split), ``e3``
    the front segment's direction in that plane and ``e1`` the direction the crack runs,
    across the segment (right-handed).
    """
    a, b = cs.front_segment(t, i)
    tip = 0.5 * (cs.points[a] + cs.points[b])
    h = float(np.linalg.norm(cs.points[b] - cs.points[a]))
    P0 = np.array([cs.points[v] for v in cs.cells[t].vertices])
    m0 = _newell(P0)
    ahead = tip - P0.mean(axis=0)
    normals = []
    for cell in cs.cells.values():
        P = np.array([cs.points[v] for v in cell.vertices])
        rel = P.mean(axis=0) - tip
        along = rel - (rel @ m0) * m0
        if np.linalg.norm(along) <= behind * h and along @ ahead <= 0 and abs(rel @ m0) <= h:
            m = _newell(P)
            normals.append(m if m @ m0 >= 0 else -m)
    e2 = np.sum(normals, axis=0) if normals else m0
    e2 = e2 / np.linalg.norm(e2)
    e3 = cs.points[b] - cs.points[a]
    e3 = e3 - (e3 @ e2) * e2
    e3 /= np.linalg.norm(e3)
    e1 = np.cross(e2, e3)
    if e1 @ ahead < 0:
        e1, e3 = -e1, -e3
    return tip, e1, e2, e3, h


def mts_angle(k1: float, k2: float) -> float:
    """Maximum-tangential-stress kink angle (radians) for stress intensity factors ``K_I``,
    ``K_II``: ``2 atan((K_I - sqrt(K_I^2 + 8 K_II^2)) / (4 K_II))``, 0 for ``K_II = 0``
    (-70.53 degrees for pure mode II with ``K_II > 0``)."""
    if k2 == 0.0:
        return 0.0
    return float(2.0 * np.arctan((k1 - np.sqrt(k1 * k1 + 8.0 * k2 * k2)) / (4.0 * k2)))


#: The near-tip field is fitted to the stresses of the tetrahedra between these many front
#: segment lengths from the crack tip (the nearest ones carry the largest discretisation error).
FIT_RING = (0.5, 3.0)


def stress_intensity(cs: CrackSurface, tet_stress: np.ndarray, uncut: np.ndarray, frame,
                     ring: tuple[float, float] = FIT_RING) -> tuple[float, float, float] | None:
    """``(K_I, K_II, T)`` at a crack tip, fitted to the stresses around it.

    In the frame of :func:`front_frame` (``x = e1``, ``y = e2``), the hoop and shear stresses
    of every uncracked tetrahedron whose centroid lies at ``r``, ``theta`` from the tip within
    ``ring`` (and within 1.5 segment lengths of the tip along the front) are fitted, by least
    squares, to Williams' near-tip field with its constant term::

        sigma_tt sqrt(2 pi r) = K_I cos^3(t/2) - 3/2 K_II sin t cos(t/2) + T sin^2 t sqrt(2 pi r)
        sigma_rt sqrt(2 pi r) = cos(t/2) / 2 (K_I sin t + K_II (3 cos t - 1))
                                - T sin t cos t sqrt(2 pi r)

    Both sides of the crack are sampled, so the mesh's own asymmetry largely cancels. None with
    fewer samples than unknowns.
    """
    tip, e1, e2, e3, h = frame
    cen = cs.X[cs.T].mean(axis=1)
    rel = cen - tip
    x1, x2, x3 = rel @ e1, rel @ e2, rel @ e3
    r = np.hypot(x1, x2)
    take = uncut & (r > ring[0] * h) & (r <= ring[1] * h) & (np.abs(x3) <= 1.5 * h)
    if np.count_nonzero(take) < 3:
        return None
    th, r, S = np.arctan2(x2[take], x1[take]), r[take], tet_stress[take]
    er = np.cos(th)[:, None] * e1 + np.sin(th)[:, None] * e2
    et = -np.sin(th)[:, None] * e1 + np.cos(th)[:, None] * e2
    stt = np.einsum("ki,kij,kj->k", et, S, et)
    srt = np.einsum("ki,kij,kj->k", er, S, et)
    q = np.sqrt(2 * np.pi * r)
    c2 = np.cos(th / 2)
    A = np.vstack([np.column_stack([c2 ** 3, -1.5 * np.sin(th) * c2, np.sin(th) ** 2 * q]),
                   np.column_stack([0.5 * c2 * np.sin(th), 0.5 * c2 * (3 * np.cos(th) - 1),
                                    -np.sin(th) * np.cos(th) * q])])
    rhs = np.concatenate([stt * q, srt * q])
    sol, *_ = np.linalg.lstsq(A, rhs, rcond=None)
    if not np.all(np.isfinite(sol)):
        return None
    return float(sol[0]), float(sol[1]), float(sol[2])


#: Kinks smaller than this (radians) are not resolved: the crack goes straight on. On P1 meshes
#: the fitted K_II / K_I of a pure mode I crack scatters by about +-0.1 from front to front
#: (the tetrahedra around a tip are not symmetric about the crack), i.e. by about +-10 degrees
#: of kink; following that scatter makes a crack wander by an element every few elements.
KINK_RESOLUTION = np.radians(15.0)


def kink_normal(cs: CrackSurface, tet_stress: np.ndarray, uncut: np.ndarray, t: int, i: int):
    """The normal of the crack plane that grows across front face ``i`` of cracked ``t``
    (maximum tangential stress, from :func:`stress_intensity`; kinks below
    ``KINK_RESOLUTION`` are taken as none) and the kink angle, or None when the field cannot
    be fitted."""
    frame = front_frame(cs, t, i)
    ks = stress_intensity(cs, tet_stress, uncut, frame)
    if ks is None or (ks[0] == 0.0 and ks[1] == 0.0):
        return None
    theta = mts_angle(ks[0], ks[1])
    if abs(theta) < KINK_RESOLUTION:
        theta = 0.0
    _, e1, e2, _, _ = frame
    return -np.sin(theta) * e1 + np.cos(theta) * e2, theta


__all__ = ["FIT_RING", "KINK_RESOLUTION", "front_frame", "kink_normal", "mts_angle",
           "stress_intensity"]
