"""Stress-driven fracture: where a crack starts, which way it runs, and the cut that opens it.

The paper's second application: "fracture applications add triangles based on stress criteria".
A :class:`Fracture` evaluates a criterion on a solved state and grows a
:class:`~cutfem.cutting.crack.CrackSurface` (one connected crack surface, one polygon per cracked
tetrahedron, built in the rest configuration); the new polygons are cut into the embedded mesh
as one incremental cut, exactly like any other cut.

Criteria
--------
``"max-principal-stress"`` (the paper's stress criterion)
    A tetrahedron cracks when the largest principal Cauchy stress of one of its elements reaches
    ``strength``. Tetrahedra at the crack front (with a crack vertex on one of their edges) are
    tried first, in decreasing stress; a new crack starts only when no front tetrahedron
    exceeds the strength (at most ``max_initiations_per_step`` per step), at the most stressed
    tetrahedron that shares no node with a cracked one (next to a crack, the crack grows rather
    than a second one starting beside it).
``"energy-release-rate"`` (Griffith, for a front that exists)
    The front advances when the potential energy it releases per unit of new crack area,
    ``G = -(Pi_after - Pi_before) / dA``, computed by cutting the candidate polygons and solving
    the static problem again at the same load, reaches ``toughness``. A rejected trial leaves
    the mesh and the crack as they were (cuts return new meshes). With a ``strength`` as well,
    cracks start by the stress criterion. Static runs only.

Orientation
-----------
A crack that starts is normal to the principal direction of the largest principal stress (mapped
to the rest configuration, ``N ~ F^T n``) and passes through the tetrahedron's centroid. A crack
that grows from a front keeps the front segment it starts from (the surface stays connected) and
turns about it by the maximum-tangential-stress angle (Erdogan and Sih)
``theta = 2 atan((K_I - sqrt(K_I^2 + 8 K_II^2)) / (4 K_II))``, with the ratio ``K_II / K_I``
taken from the sliding and opening displacements of the two crack faces behind the front
(displacement correlation: both are proportional to ``sqrt(r)`` with the same factor), fitted
over the cracked tetrahedra up to ``JUMP_WINDOW`` element sizes behind it. With
``direction="principal"`` a growing crack is normal to the principal direction of the
tetrahedron it enters instead.

A pure stress criterion is mesh dependent: the stress at a crack front grows without bound as
the elements shrink (``~ 1 / sqrt(h)``), so the load at which a crack grows, and how far it runs
per load step, depend on the element size. See ``docs/fracture.md``.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field

import numpy as np

from ..cutting.crack import RING, CrackCell, CrackSurface
from ..errors import CutfemError
from .crack_tip import front_frame, kink_normal
from .postprocess import element_fields

CRITERIA = ("max-principal-stress", "energy-release-rate")

#: Elements whose material is below this fraction of their tetrahedron are not evaluated: the
#: rounding of a crack vertex next to its edge can cut slivers of ~1e-50 of a tetrahedron off
#: (exact cells of the given triangles), whose stress says nothing about the material.
SLIVER = 1e-9
DIRECTIONS = ("mts", "principal")


@dataclass
class FractureEvent:
    """One tetrahedron cracked.

    Attributes
    ----------
    tet : int
        Original tetrahedron.
    kind : ``"initiation"``, ``"growth"`` or ``"seed"``
    stress : float
        Largest principal stress of the tetrahedron's elements when it cracked (nan for a seed).
    normal : ndarray (3,)
        Normal of the ideal crack plane in the rest configuration.
    kink : float
        Maximum-tangential-stress angle (radians) the crack turned by at the front (growth with
        ``direction="mts"``; 0 otherwise).
    area : float
        Rest area of the new polygon.
    """

    tet: int
    kind: str
    stress: float
    normal: np.ndarray
    kink: float = 0.0
    area: float = 0.0


@dataclass
class FractureStep:
    """What one fracture evaluation did.

    Attributes
    ----------
    events : list of FractureEvent
    triangles : int
        Triangles cut into the mesh.
    stress_seconds, cut_seconds : float
        Time spent evaluating the criterion and cutting.
    rejected : int
        Candidate tetrahedra of an energy-release-rate trial that was rejected.
    release_rate : float or None
        ``G`` of the last energy-release-rate trial.
    solved : tuple or None
        ``(problem, u)`` of an accepted energy-release-rate trial (already solved on the new
        mesh, at the same load).
    points, tris : ndarray
        The triangles that were cut (rest configuration).
    """

    events: list = field(default_factory=list)
    triangles: int = 0
    stress_seconds: float = 0.0
    cut_seconds: float = 0.0
    rejected: int = 0
    release_rate: float | None = None
    solved: tuple | None = None
    points: np.ndarray = field(default_factory=lambda: np.zeros((0, 3)))
    tris: np.ndarray = field(default_factory=lambda: np.zeros((0, 3), dtype=np.int64))

    @property
    def cracked(self) -> bool:
        return bool(self.events)


class Fracture:
    """A fracture criterion and the crack it grows on one original mesh.

    Parameters
    ----------
    strength : float, optional
        Largest principal stress at which a tetrahedron cracks (max-principal-stress; with
        energy-release-rate, the stress at which a crack starts).
    criterion : ``"max-principal-stress"`` or ``"energy-release-rate"``
    toughness : float, optional
        Critical energy release rate ``G_c`` (energy per unit crack area), energy-release-rate.
    max_cracks_per_step : int
        At most this many tetrahedra crack per evaluation: how far a crack may run on one stress
        field.
    max_initiations_per_step : int
        New cracks started per evaluation (where no front tetrahedron exceeds the criterion).
    direction : ``"mts"`` or ``"principal"``
        How a growing crack is oriented (see the module docstring).
    ring : float
        Width of the ring that guarantees a cracked tetrahedron is cut through, relative to its
        polygon (:mod:`cutfem.cutting.crack`).

    Examples
    --------
    >>> fr = Fracture(strength=300.0, max_cracks_per_step=20)
    >>> # emb, step = fr.step(emb, problem, u)   # after a solve; then rebuild the problem
    """

    def __init__(self, strength: float | None = None, criterion: str = "max-principal-stress",
                 toughness: float | None = None, max_cracks_per_step: int = 16,
                 max_initiations_per_step: int = 1, direction: str = "mts",
                 ring: float = RING):
        if criterion not in CRITERIA:
            raise CutfemError(f"fracture criterion must be one of {CRITERIA}, got {criterion!r}")
        if direction not in DIRECTIONS:
            raise CutfemError(f"fracture direction must be one of {DIRECTIONS}, got "
                              f"{direction!r}")
        if criterion == "max-principal-stress" and strength is None:
            raise CutfemError("fracture: the max-principal-stress criterion needs a strength")
        if criterion == "energy-release-rate" and toughness is None:
            raise CutfemError("fracture: the energy-release-rate criterion needs a toughness")
        for name, value in (("strength", strength), ("toughness", toughness)):
            if value is not None and not (np.isfinite(value) and value > 0):
                raise CutfemError(f"fracture: {name} must be a finite number > 0, got {value}")
        if int(max_cracks_per_step) < 1 or int(max_initiations_per_step) < 0:
            raise CutfemError("fracture: max_cracks_per_step must be >= 1 and "
                              "max_initiations_per_step >= 0")
        self.strength = None if strength is None else float(strength)
        self.toughness = None if toughness is None else float(toughness)
        self.criterion = criterion
        self.max_cracks = int(max_cracks_per_step)
        self.max_initiations = int(max_initiations_per_step)
        self.direction = direction
        self.ring = float(ring)
        self.crack: CrackSurface | None = None

    @property
    def needs_solve(self) -> bool:
        """True for the energy-release-rate criterion (a trial needs a static re-solve)."""
        return self.criterion == "energy-release-rate"

    def surface(self, emb) -> CrackSurface:
        """The crack surface on ``emb``'s original mesh (created on first use)."""
        if self.crack is None:
            self.crack = CrackSurface(emb.base_mesh, ring=self.ring)
        elif self.crack.mesh is not emb.base_mesh:
            raise CutfemError("fracture: this Fracture grows a crack on another mesh")
        return self.crack

    # ------------------------------------------------------------------ seeds
    def seed(self, emb, point, normal, box=None):
        """An initial crack: the plane through ``point`` with ``normal`` in every tetrahedron it
        crosses whose centroid lies in the box ``(lo, hi)`` (default: all).

        Returns ``(new_emb, FractureStep)``.
        """
        cs = self.surface(emb)
        point, normal = np.asarray(point, float), np.asarray(normal, float)
        s = (cs.X - point) @ normal
        st = s[cs.T]
        crossed = np.flatnonzero((st.min(axis=1) < 0) & (st.max(axis=1) > 0))
        if box is not None:
            lo, hi = (np.asarray(b, float) for b in box)
            c = cs.X[cs.T[crossed]].mean(axis=1)
            crossed = crossed[np.all((c >= lo) & (c <= hi), axis=1)]
        # in order of distance from the point, so that each joins the ones before it
        c = cs.X[cs.T[crossed]].mean(axis=1)
        crossed = crossed[np.argsort(np.linalg.norm(c - point, axis=1), kind="stable")]
        events = []
        for t in crossed.tolist():
            cell = cs.crack(t, normal, point, follow=False)
            if cell is not None:
                events.append(FractureEvent(t, "seed", float("nan"), cell.normal,
                                            area=cs.polygon_area(cell)))
        return self._cut(emb, events, FractureStep(events=events))

    # ------------------------------------------------------------------ criterion
    def principal_stress(self, problem, u) -> tuple[np.ndarray, np.ndarray]:
        """Largest principal Cauchy stress of every element and its direction mapped to the
        rest configuration (``N ~ F^T n``, unit), arrays (n_elements,) and (n_elements, 3)."""
        sig, N, _ = self._stresses(problem, u)
        return sig, N

    @staticmethod
    def _stresses(problem, u):
        """Principal stress and rest direction per element, and the stress tensors."""
        voigt = element_fields(problem, u)["stress"]
        S = np.empty((len(voigt), 3, 3))
        for k, (i, j) in enumerate(((0, 0), (1, 1), (2, 2), (1, 2), (0, 2), (0, 1))):
            S[:, i, j] = S[:, j, i] = voigt[:, k]
        w, V = np.linalg.eigh(S)
        sig, n = w[:, -1], V[:, :, -1]
        F = _element_mean_F(problem, u)
        N = np.einsum("eji,ej->ei", F, n)
        N /= np.maximum(np.linalg.norm(N, axis=1, keepdims=True), 1e-300)
        return sig, N, S

    def step(self, emb, problem, u, solve=None, load_factor: float = 1.0):
        """Evaluate the criterion on the solved state ``u`` of ``problem`` (on ``emb``) and
        cut the cracks it calls for.

        Parameters
        ----------
        emb : EmbeddedMesh
            The mesh ``problem`` is on.
        problem : Problem
        u : ndarray (n_dofs,)
        solve : callable, optional
            ``solve(new_emb) -> (problem, u)``: the static solve at the current load on a cut
            mesh (energy-release-rate only).

        Returns
        -------
        (EmbeddedMesh, FractureStep)
            ``emb`` itself when nothing cracked.
        """
        t0 = time.perf_counter()
        if self.needs_solve and solve is None:
            raise CutfemError("fracture: the energy-release-rate criterion needs a static "
                              "solve of the cut mesh (static load steps)")
        cs = self.surface(emb)
        sig, N, S = self._stresses(problem, u)
        sig = np.where(np.asarray(emb.material_fraction) >= SLIVER, sig, -np.inf)
        tet_sig, tet_dir = _per_tet(emb, sig, N, len(cs.T))
        self._field = _tet_field(emb, S, len(cs.T))
        rec = FractureStep()
        if self.needs_solve:
            return self._energy_release(emb, problem, u, tet_sig, tet_dir, solve, rec, t0,
                                        load_factor)
        events = self._grow(emb, problem, u, tet_sig, tet_dir, self.strength, self.max_cracks)
        if not events and self.max_initiations:
            events = self._initiate(emb, problem, u, tet_sig, tet_dir)
        rec.events = events
        rec.stress_seconds = time.perf_counter() - t0
        return self._cut(emb, events, rec)

    def _initiate(self, emb, problem, u, tet_sig, tet_dir) -> list:
        if self.strength is None:
            return []
        cs = self.crack
        over = np.flatnonzero(tet_sig >= self.strength)
        over = over[np.argsort(-tet_sig[over], kind="stable")]
        events, started = [], 0
        for t in over.tolist():
            if started >= self.max_initiations or len(events) >= self.max_cracks:
                break
            if cs.next_to_crack(t):
                continue
            cell = cs.crack(t, tet_dir[t])
            if cell is None:
                continue
            started += 1
            events.append(FractureEvent(t, "initiation", float(tet_sig[t]), cell.normal,
                                        area=cs.polygon_area(cell)))
            events += self._grow(emb, problem, u, tet_sig, tet_dir, self.strength,
                                 self.max_cracks - len(events))
        return events

    def _grow(self, emb, problem, u, tet_sig, tet_dir, threshold, cap) -> list:
        """Crack front tetrahedra whose stress reaches ``threshold``, most stressed first,
        including fronts the step itself exposes, up to ``cap``."""
        cs = self.crack
        events = []
        opened = set(cs.cells)              # cut into emb: the solved state knows them
        while len(events) < cap:
            fronts = _front_by_tet(cs)
            ready = [n for n in fronts if tet_sig[n] >= threshold]
            if not ready:
                break
            n = max(ready, key=lambda k: (tet_sig[k], -k))
            normal, kink = self._growth_normal(emb, problem, u, n, fronts[n], tet_dir[n],
                                               opened)
            cell = cs.crack(n, normal)
            if cell is None:                  # no split agrees with its cracked neighbours
                tet_sig[n] = -np.inf
                continue
            events.append(FractureEvent(n, "growth", float(tet_sig[n]), cell.normal, kink,
                                        cs.polygon_area(cell)))
        return events

    def _growth_normal(self, emb, problem, u, n, behind, principal,
                       opened) -> tuple[np.ndarray, float]:
        """The ideal plane's normal for front tetrahedron ``n``: principal, or turned by the
        kink angle at the front faces behind it whose crack the solved state already holds;
        across a front this evaluation made (the stress field knows nothing of it yet) the
        crack goes straight on, in the crack's plane behind."""
        if self.direction == "principal":
            return principal, 0.0
        cs = self.crack
        if not any(t in opened for t, _ in behind):
            e2 = [front_frame(cs, t, i)[2] for t, i in behind]
            m = np.sum([n if n @ e2[0] >= 0 else -n for n in e2], axis=0)
            return m / np.linalg.norm(m), 0.0
        normals, kinks = [], []
        tet_stress, uncut = self._field
        uncut = uncut & ~np.isin(np.arange(len(uncut)), list(cs.cells))
        for t, i in behind:
            if t not in opened:
                continue
            got = kink_normal(cs, tet_stress, uncut, t, i)
            if got is not None:
                normals.append(got[0] if not normals or got[0] @ normals[0] >= 0 else -got[0])
                kinks.append(got[1])
        if not normals:
            return principal, 0.0
        m = np.mean(normals, axis=0)
        return m / np.linalg.norm(m), float(np.mean(kinks))

    def _energy_release(self, emb, problem, u, tet_sig, tet_dir, solve, rec, t0, s):
        cs = self.crack
        fronts = _front_by_tet(cs)
        order = sorted(fronts, key=lambda k: (-tet_sig[k], k))
        energy = problem.energy(u, s)
        for group in (order[: self.max_cracks], order[:1]):
            if not group:
                break
            trial = cs.copy()
            self.crack = trial
            events = []
            for n in group:
                normal, kink = self._growth_normal(emb, problem, u, n, fronts[n], tet_dir[n],
                                                   set(cs.cells))
                cell = trial.crack(n, normal)
                if cell is not None:
                    events.append(FractureEvent(n, "growth", float(tet_sig[n]), cell.normal,
                                                kink, trial.polygon_area(cell)))
            if not events:
                self.crack = cs
                continue
            rec.stress_seconds = time.perf_counter() - t0
            new, rec_try = self._cut(emb, events, FractureStep(events=events))
            prob2, u2 = solve(new)
            area = sum(e.area for e in events)
            G = (energy - prob2.energy(u2, s)) / area
            rec.release_rate = float(G)
            if G >= self.toughness:
                rec_try.release_rate, rec_try.solved = float(G), (prob2, u2)
                rec_try.stress_seconds = rec.stress_seconds
                return new, rec_try
            rec.rejected += len(events)
            self.crack = cs
            if len(group) == 1:
                break
        self.crack = cs
        if self.strength is not None and self.max_initiations:
            events = self._initiate(emb, problem, u, tet_sig, tet_dir)
            rec.events = events
            return self._cut(emb, events, rec)
        return emb, rec

    # ------------------------------------------------------------------ cut
    def _cut(self, emb, events, rec: FractureStep):
        """Cut the polygons of ``events`` into ``emb``; a tetrahedron the polygon did not cut
        through (the rounding of a vertex it shares with a neighbour) is cut again with its
        ring."""
        if not events:
            return emb, rec
        t0 = time.perf_counter()
        cs = self.crack
        cells = [cs.cells[e.tet] for e in events]
        pts, tris = cs.polygon_triangles(cells)
        new = emb.cut((pts, tris))
        open_ = [c for c in cells if not _split(emb, new, c)]
        if open_:
            rpts, rtris = cs.ring_triangles(open_)
            new = _compose(new, new.cut((rpts, rtris)))
            pts, tris = np.vstack([pts, rpts]), np.vstack([tris, rtris + len(pts)])
        rec.points, rec.tris, rec.triangles = pts, tris, int(len(tris))
        rec.cut_seconds += time.perf_counter() - t0
        return new, rec


def _compose(first, second):
    """``second`` (cut from ``first``) with its origins pointing past ``first``."""
    second.copy_origin = first.copy_origin[second.copy_origin]
    second.node_origin = first.node_origin[second.node_origin]
    return second


def _split(old, new, cell: CrackCell) -> bool:
    """Whether the crack split a material cell of the cell's tetrahedron."""
    return len(new.state(cell.tet).material_cells()) > len(old.state(cell.tet).material_cells())


def _element_mean_F(problem, u) -> np.ndarray:
    """Deformation gradient per element: the weighted mean over its integration points."""
    asm = problem.elastic
    F = asm.deformation_gradient(np.asarray(u, float))
    el = np.asarray(asm.quad.element)
    w = np.asarray(asm.quad.w, float)
    n = problem.disc.n_elements
    out = np.zeros((n, 3, 3))
    wsum = np.bincount(el, weights=w, minlength=n)
    for i in range(3):
        for j in range(3):
            out[:, i, j] = np.bincount(el, weights=w * F[:, i, j], minlength=n)
    out /= np.where(wsum > 0, wsum, 1.0)[:, None, None]
    out[wsum == 0] = np.eye(3)
    return out


def _tet_field(emb, S: np.ndarray, n_tets: int) -> tuple[np.ndarray, np.ndarray]:
    """Stress tensor per original tetrahedron held by one element, and which those are."""
    parent = np.asarray(emb.element_parent)
    single = np.bincount(parent, minlength=n_tets) == 1
    out = np.zeros((n_tets, 3, 3))
    out[parent] = S
    return out, single


def _per_tet(emb, sig, N, n_tets) -> tuple[np.ndarray, np.ndarray]:
    """The largest stress over each original tetrahedron's elements, and its direction."""
    parent = np.asarray(emb.element_parent)
    tet_sig = np.full(n_tets, -np.inf)
    order = np.argsort(sig, kind="stable")              # the last write per tet is its max
    tet_sig[parent[order]] = sig[order]
    tet_dir = np.zeros((n_tets, 3))
    tet_dir[parent[order]] = N[order]
    return tet_sig, tet_dir


def _front_by_tet(cs: CrackSurface) -> dict[int, list[tuple[int, int]]]:
    """Uncracked tetrahedra at the front, each with the front faces behind it."""
    return cs.front_map()


__all__ = ["CRITERIA", "DIRECTIONS", "Fracture", "FractureEvent", "FractureStep", "SLIVER"]
