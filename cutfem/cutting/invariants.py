"""The dimension-generic parts of the exact invariant checks of a cut mesh.

Used by :mod:`cutfem.cutting.checks` (tetrahedra) and :mod:`cutfem.cutting.checks2d`
(triangles): pieces that tile their element, both sides of every interior face seeing the same
material, and the violations told in the words of the dimension.
"""

from __future__ import annotations

from collections import defaultdict
from collections.abc import Callable
from fractions import Fraction


def tiling_defects(emb, measure: Callable) -> list[tuple[int, Fraction]]:
    """(element, exact defect) for cut elements whose pieces (of exact ``measure``) do not tile
    them exactly."""
    bad = []
    top = emb.topology
    for t, st in emb.states.items():
        total = sum((measure(p) for p in st.pieces), Fraction(0))
        if total != top.exact_volume(t):
            bad.append((t, total - top.exact_volume(t)))
    return bad


def pair_mismatches(emb, agrees: Callable) -> list[int]:
    """Interior faces (index into the topology's pairs) next to a cut element where
    ``agrees(state a, state b, face key)`` is false."""
    top = emb.topology
    cut = set(emb.states)
    bad = []
    for f in range(len(top.pair_t1)):
        a, b = int(top.pair_t1[f]), int(top.pair_t2[f])
        if a not in cut and b not in cut:
            continue
        if not agrees(emb.state(a), emb.state(b), top.face_key(a, int(top.pair_i1[f]))):
            bad.append(f)
    return bad


def piece_material(emb) -> defaultdict:
    """Exact material measure of every piece."""
    material = defaultdict(Fraction)
    for k in range(emb.n_elements):
        material[int(emb.pieces[k])] += emb.material_volume_exact(k)
    return material


#: The words of the violations, by dimension: element, its measure, the interior face pair,
#: what both sides see on it, the boundary, its openings (key, words), its defect key.
WORDS = {
    3: ("tetrahedron", "volume", "face pair", "the two tetrahedra see different polygons",
        "surface", "open_edges", "unmatched edges", "volume_defect"),
    2: ("triangle", "area", "edge pair", "the two triangles see different material segments",
        "boundary", "open_ends", "unbalanced ends", "area_defect"),
}


def violations(dim: int, tiling: list, mismatches: list, boundary: dict) -> list[str]:
    """The violations of the three invariants, told in the words of dimension ``dim``."""
    element, measure, pair, differ, bnd, open_key, opening, defect_key = WORDS[dim]
    problems = [f"{element} {t}: pieces miss its {measure} by {d}" for t, d in tiling]
    problems += [f"{pair} {f}: {differ}" for f in mismatches]
    for piece, d in boundary.items():
        if d[open_key]:
            problems.append(f"piece {piece}: {bnd} has {d[open_key]} {opening}")
        if d[defect_key]:
            problems.append(f"piece {piece}: {bnd} encloses {d[defect_key]} more than "
                            f"its material {measure}")
    return problems
