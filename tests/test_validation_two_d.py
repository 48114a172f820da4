"""The report's section "Two dimensions": the 2D cantilever beside the 3D one, and the picture
of a 2D case (the 2D cases themselves run in tests/test_validation_quick.py)."""

import numpy as np

import cutfem
from cutfem.validation import two_d
from cutfem.validation.runner import CASES


def test_the_2d_cases_are_cases_of_the_report():
    assert two_d.CASES_2D == ("cantilever_2d", "split_shear_2d", "cut_midspan_2d",
                              "edge_crack_2d", "kirsch_2d")
    assert set(two_d.CASES_2D) <= set(CASES)


def test_2d_and_3d_cantilevers_agree_to_their_discretisation_errors():
    rows = two_d.cantilever_comparison(quick=True)
    assert [r["cells"] for r in rows] == [(10, 1), (20, 2)]
    for r in rows:
        assert abs(r["difference"]) < 0.25 * max(r["error_3d"], r["error_2d"])
        assert r["dofs_2d"] < r["dofs_3d"]
    assert rows[1]["error_2d"] < rows[0]["error_2d"] / 8          # P2 converges
    html, md = two_d.section(quick=True)
    assert "<table" in html and "| 20 x 2 |" in md


def test_picture_data_draws_the_material_triangles():
    emb = cutfem.EmbeddedMesh(cutfem.box_mesh((2.0, 1.0), (4, 2))).cut(
        np.array([[-0.1, 0.5], [1.2, 0.5]]))
    disp = np.zeros((emb.n_nodes, 2))
    disp[:, 1] = 0.01 * emb.mesh.p[0]
    d = two_d.picture_data(emb, disp)
    tri = d["points"][d["triangles"]]
    assert np.allclose(tri[..., 2], 0.0)
    e1, e2 = tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0]
    area = 0.5 * (e1[:, 0] * e2[:, 1] - e1[:, 1] * e2[:, 0])
    assert np.all(area > 0)
    assert np.isclose(area.sum(), 2.0, rtol=1e-12)                # a shear keeps the area
    assert np.allclose(d["dmag"], 0.01 * d["points"][:, 0])       # |u| at the corners
    assert d["scale"] > 0
