"""Exact invariants of a cut mesh, for tests and for users who want to verify a result.

* every original tetrahedron: the material volumes of its copies (plus removed material)
  add up to its volume exactly;
* every interior face: both tetrahedra see the same material polygons on it (equal exact
  areas, and every material cell's polygons are matched by the cells glued to it);
* every piece: its material surface is closed and consistently oriented (each directed edge
  is matched by the opposite one) and encloses exactly the piece's material volume.
"""

from __future__ import annotations

from collections import Counter, defaultdict
from fractions import Fraction

from ..geometry.planar import area2d, clip_convex
from ..geometry.polyhedron import signed_tet_volume
from .checks2d import check_invariants as check_invariants_2d
from .glue import face_facets
from .invariants import pair_mismatches, piece_material, tiling_defects, violations


def volume_defects(emb) -> list[tuple[int, Fraction]]:
    """(tet, exact defect) for tetrahedra whose pieces do not tile them exactly."""
    return tiling_defects(emb, lambda p: p.volume())


def face_mismatches(emb) -> list[int]:
    """Interior faces (index into the base face pairs) where the two sides disagree."""
    return pair_mismatches(emb, _face_agrees)


def _face_agrees(sa, sb, key) -> bool:
    fa, fb = face_facets(sa, key), face_facets(sb, key)

    def total(fs, covered):
        return sum((abs(area2d(p)) for _, p, _, c in fs if c == covered), Fraction(0))

    if total(fa, True) != total(fb, True) or total(fa, False) != total(fb, False):
        return False
    # every uncovered material polygon of one side is covered exactly by the other side's
    for src, dst in ((fa, fb), (fb, fa)):
        for _, p, _, cov in src:
            if cov:
                continue
            got = sum((abs(area2d(clip_convex(p, q))) for _, q, _, c in dst
                       if not c and clip_convex(p, q)), Fraction(0))
            if got != abs(area2d(p)):
                return False
    return True


def surface_defects(emb) -> dict:
    """Per piece: unmatched directed edges and the enclosed-volume defect (exact)."""
    s = emb.material_surface()
    pts = s.exact_points
    edges = defaultdict(Counter)
    vol = defaultdict(Fraction)
    origin = (0, 0, 0, 1)
    for tri, piece in zip(s.triangles, s.triangle_piece, strict=True):
        a, b, c = (int(v) for v in tri)
        for u, v in ((a, b), (b, c), (c, a)):
            edges[int(piece)][u, v] += 1
        vol[int(piece)] += signed_tet_volume(origin, pts[a], pts[b], pts[c])
    material = piece_material(emb)
    out = {}
    for piece in range(emb.n_pieces):
        cnt = edges.get(piece, Counter())
        open_edges = sum(abs(n - cnt.get((v, u), 0)) for (u, v), n in cnt.items())
        out[piece] = {"open_edges": open_edges,
                      "volume_defect": vol.get(piece, Fraction(0)) - material[piece]}
    return out


def check_invariants(emb) -> list[str]:
    """All exact invariants; returns a list of violations (empty when the mesh is sound).

    A 2D mesh is checked by :func:`cutfem.cutting.checks2d.check_invariants` (the same
    invariants one dimension down)."""
    if emb.dim == 2:
        return check_invariants_2d(emb)
    return violations(3, volume_defects(emb), face_mismatches(emb), surface_defects(emb))


__all__ = ["check_invariants", "face_mismatches", "surface_defects", "volume_defects"]
