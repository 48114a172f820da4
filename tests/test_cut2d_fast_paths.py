"""The 2D cutter's float filters against the plain exact path: identical states.

Every filter may only skip work whose outcome it has proved; switching all of them off (each is
a module attribute) must leave every decision, and so every exact state, unchanged.
"""

import numpy as np
import pytest
from conftest2d import embed, exact_state, soup, square_mesh

import cutfem.cutting.cells2d as cells2d
import cutfem.cutting.segments as segments
import cutfem.geometry.polygon as polygon
from cutfem.cutting.segments import polyline


def plain(monkeypatch):
    """Switch every float filter and array pre-filter off."""
    monkeypatch.setattr(cells2d, "_box_sides", lambda piece, seg: False)
    monkeypatch.setattr(cells2d, "VECTOR_MIN_PIECES", 10 ** 9)
    monkeypatch.setattr(polygon, "FILTER_MIN_VERTICES", 10 ** 9)
    monkeypatch.setattr(polygon, "_float_param", lambda d, scale, p: 0.0)
    monkeypatch.setattr(segments, "_line_filter", lambda near, verts, p, q: near)


def cases():
    rng = np.random.default_rng(11)
    th = 2 * np.pi * np.arange(200) / 200
    ring = np.column_stack([0.33 + 0.1 * np.cos(th), 0.17 + 0.1 * np.sin(th)])
    spiral_t = np.linspace(0, 6 * np.pi, 240)
    r = 0.02 + 0.4 * spiral_t / spiral_t[-1]
    spiral = np.column_stack([0.5 + r * np.cos(spiral_t), 0.5 + r * np.sin(spiral_t)])
    yield "grid", square_mesh(6, "2tri-alt"), soup(
        *[((x, -1), (x, 2)) for x in (0.25, 0.4, 0.7)], ((-1, 0.5), (2, 0.5)))
    yield "ring", square_mesh(2, "2tri"), polyline(ring, closed=True)
    yield "spiral", square_mesh(5, "4tri", 0.1, 2), polyline(spiral)
    a = rng.uniform(-0.1, 1.1, size=(40, 2))
    yield "random", square_mesh(4, "2tri"), soup(*zip(a, a + rng.normal(0, 0.3, (40, 2)),
                                                     strict=True))
    c = np.array([0.5, 0.5])
    yield "fan", square_mesh(4, "2tri"), soup(*[(c, c + [np.cos(t), np.sin(t)])
                                                 for t in np.linspace(0, 6, 30)])
    yield "offset", square_mesh(4, "4tri"), soup(((-1, 0.5 + 1e-15), (2, 0.5 + 1e-15)),
                                                 ((0.5, -1), (0.5, 2)))


@pytest.mark.parametrize("name,mesh,cut", list(cases()), ids=[c[0] for c in cases()])
def test_filters_change_no_decision(monkeypatch, name, mesh, cut):
    fast = embed(mesh).cut(cut)
    with monkeypatch.context() as m:
        plain(m)
        slow = embed(mesh).cut(cut)
    assert exact_state(fast) == exact_state(slow)
    assert fast.material_boundary().segments.tolist() == slow.material_boundary(
    ).segments.tolist()
