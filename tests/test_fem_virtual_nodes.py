"""Dirichlet regions hold only copies whose material reaches them (not virtual nodes)."""

import numpy as np
import pytest

import cutfem
from cutfem.examples import plane_square
from cutfem.fem import Problem, make_material


def test_piece_cut_off_a_clamped_element_is_free():
    p = np.array([[0, 0, 0], [1, 0, 0], [0, 1, 0], [0, 0, 1.0]])
    emb = cutfem.EmbeddedMesh((p, [[0, 1, 2, 3]])).cut(plane_square([0.6, 0.2, 0.2],
                                                                     [1, 0, 0], 3.0))
    assert emb.n_pieces == 2
    corner = int(emb.pieces[np.argmin(emb.material_volume)])
    pb = Problem(emb, make_material("linear", E=1.0, nu=0.3))
    pb.add_dirichlet("x-")
    pb.add_gravity([0, 0, -1.0], density=1.0)
    with pytest.raises(cutfem.SingularSystemError) as info:
        pb.solve(solver="direct")
    assert info.value.pieces == [corner]
    res = pb.solve(solver="direct", free_pieces="drop")
    assert np.all(np.isfinite(res.u))
