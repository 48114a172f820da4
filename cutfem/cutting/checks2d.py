"""Exact invariants of a cut 2D mesh, for tests and for users who want to verify a result.

* every original triangle: the areas of its pieces add up to its area exactly;
* every interior edge: both triangles see the same material segments on it (equal exact covered
  and uncovered lengths, and every uncovered material segment of one side is covered exactly by
  uncovered material segments of the other);
* every piece: its material boundary is closed and consistently oriented (every vertex has as
  many segments leaving as arriving) and encloses exactly the piece's material area.
"""

from __future__ import annotations

from collections import Counter, defaultdict
from fractions import Fraction

from ..geometry.polygon import direction, param
from .glue2d import edge_facets
from .invariants import pair_mismatches, piece_material, tiling_defects, violations


def area_defects(emb) -> list[tuple[int, Fraction]]:
    """(triangle, exact defect) for triangles whose pieces do not tile them exactly."""
    return tiling_defects(emb, lambda p: p.area())


def _overlap(intervals: list, lo: Fraction, hi: Fraction) -> Fraction:
    return sum((max(Fraction(0), min(hi, b) - max(lo, a)) for a, b in intervals), Fraction(0))


def _edge_agrees(sa, sb, key) -> bool:
    d = direction(key)

    def exact(fs):
        return [(c, *sorted((param(d, p), param(d, q))), cov) for c, p, q, cov in fs]

    fa, fb = exact(edge_facets(sa, key)), exact(edge_facets(sb, key))

    def total(fs, covered):
        return sum((hi - lo for _, lo, hi, c in fs if c == covered), Fraction(0))

    if total(fa, True) != total(fb, True) or total(fa, False) != total(fb, False):
        return False
    for src, dst in ((fa, fb), (fb, fa)):
        other = [(lo, hi) for _, lo, hi, c in dst if not c]
        for _, lo, hi, cov in src:
            if not cov and _overlap(other, lo, hi) != hi - lo:
                return False
    return True


def edge_mismatches(emb) -> list[int]:
    """Interior edges (index into the topology's pairs) where the two sides disagree."""
    return pair_mismatches(emb, _edge_agrees)


def boundary_defects(emb) -> dict:
    """Per piece: unbalanced vertices (open ends) and the enclosed-area defect (exact)."""
    s = emb.material_boundary()
    pts = s.exact_points
    balance = defaultdict(Counter)
    area = defaultdict(Fraction)
    for (a, b), piece in zip(s.segments.tolist(), s.segment_piece.tolist(), strict=True):
        balance[piece][a] += 1
        balance[piece][b] -= 1
        p, q = pts[a], pts[b]
        area[piece] += Fraction(p[0] * q[1] - p[1] * q[0], 2 * p[2] * q[2])
    material = piece_material(emb)
    out = {}
    for piece in range(emb.n_pieces):
        open_ends = sum(abs(n) for n in balance.get(piece, Counter()).values())
        out[piece] = {"open_ends": open_ends,
                      "area_defect": area.get(piece, Fraction(0)) - material[piece]}
    return out


def check_invariants(emb) -> list[str]:
    """All exact invariants of a 2D cut mesh; a list of violations (empty when sound)."""
    return violations(2, area_defects(emb), edge_mismatches(emb), boundary_defects(emb))


__all__ = ["area_defects", "boundary_defects", "check_invariants", "edge_mismatches"]
