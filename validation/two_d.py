"""The report's section "Two dimensions": the 2D cases, and the 2D cantilever beside the 3D one.

The 2D cases (:data:`CASES_2D`, the modules ``cases.*_2d`` listed in
:data:`cutfem.validation.runner.CASES`) run through :func:`cutfem.validation.runner.run_case`
like the 3D ones and the report shows them the same way (tables, convergence and
accuracy-against-time plots; :func:`picture_data` draws their deformed material). With nu = 0 a
beam's 3D solution is its plane-stress one, so the 3D suite's cut cantilevers keep their
references in 2D; :func:`cantilever_comparison` runs the intact cantilever in both dimensions
side by side (P2, the same cells in the beam's plane, element integration).
"""

from __future__ import annotations

import html
import time

import numpy as np

import cutfem
from cutfem.fem import Problem

from .cases import _common as c
from .cases import _common2d as c2
from .cases.cantilever import REFERENCE as CANTILEVER_REFERENCE
from .report_format import html_table, md_table
from .runner import CASES

#: The 2D cases, in report order.
CASES_2D: tuple[str, ...] = tuple(n for n in CASES if n.endswith("_2d"))

INTRO = ("Plane-stress plates cut by segments and carved by polylines (docs/two-dimensional.md). "
         "The cut cantilevers of the 3D suite keep their references (nu = 0 makes the 3D "
         "solution the plane-stress one; thickness b = 10 mm); the Kirsch case is a quarter of "
         "an infinite plate with a hole, loaded by Kirsch's own tractions so that its exact "
         "solution is Kirsch's field.")

COMPARISON_HEAD = ["cells (x, y)", "3D tip [mm]", "3D error", "3D DOFs", "3D s", "2D tip [mm]",
                   "2D error", "2D DOFs", "2D s", "(2D - 3D) / ref"]


def _tip_3d(ny: int) -> tuple[float, int, float]:
    t0 = time.perf_counter()
    emb = cutfem.EmbeddedMesh(cutfem.box_mesh((c.L, c.H, c.B), (10 * ny, ny, 1)))
    pb = Problem(emb, c.linear_material(), order=2)
    pb.add_dirichlet("x-")
    pb.add_traction("x+", (0.0, -c.P_TIP / (c.B * c.H), 0.0))
    res = pb.solve(solver="direct")
    return c.tip_deflection(pb, res.u), pb.n_dofs, time.perf_counter() - t0


def _tip_2d(ny: int) -> tuple[float, int, float]:
    t0 = time.perf_counter()
    emb = cutfem.EmbeddedMesh(cutfem.box_mesh((c.L, c.H), (10 * ny, ny)))
    pb = c2.plate_problem(emb, 2, "element")
    pb.add_dirichlet("x-")
    pb.add_traction("x+", (0.0, -c.P_TIP / (c.B * c.H)))
    res = pb.solve(solver="direct")
    return c.tip_deflection(pb, res.u), pb.n_dofs, time.perf_counter() - t0


def cantilever_comparison(quick: bool = False) -> list[dict]:
    """The intact cantilever (Beam B, nu = 0, end shear), P2, in 3D and in 2D on the same
    cells of the beam's plane (one cell across the width in 3D): both tip deflections, their
    errors against Timoshenko-Cowper (0.574857 mm), and their difference."""
    ref = CANTILEVER_REFERENCE
    rows = []
    for ny in ([1, 2] if quick else [1, 2, 4]):
        t3, n3, s3 = _tip_3d(ny)
        t2, n2, s2 = _tip_2d(ny)
        rows.append({"cells": (10 * ny, ny), "tip_3d": t3, "error_3d": abs(t3 / ref - 1),
                     "dofs_3d": n3, "seconds_3d": s3, "tip_2d": t2,
                     "error_2d": abs(t2 / ref - 1), "dofs_2d": n2, "seconds_2d": s2,
                     "difference": (t2 - t3) / ref})
    return rows


def comparison_table(rows: list[dict]) -> list[list[str]]:
    """Rows of :data:`COMPARISON_HEAD` as strings."""
    return [[f"{r['cells'][0]} x {r['cells'][1]}", f"{r['tip_3d']:.6f}",
             f"{r['error_3d']:.2e}", str(r["dofs_3d"]), f"{r['seconds_3d']:.2f}",
             f"{r['tip_2d']:.6f}", f"{r['error_2d']:.2e}", str(r["dofs_2d"]),
             f"{r['seconds_2d']:.2f}", f"{r['difference']:+.2e}"] for r in rows]


def section(quick: bool = False) -> tuple[str, str]:
    """(html, markdown) of the section "Two dimensions" (the comparison table; the 2D cases
    themselves are ordinary cases of the report). A failure is shown, never raised."""
    try:
        rows = comparison_table(cantilever_comparison(quick))
    except Exception as exc:                                     # report, do not hide
        msg = f"2D / 3D cantilever comparison failed: {type(exc).__name__}: {exc}"
        return f'<p class="failtext">{html.escape(msg)}</p>', f"**{msg}**"
    text = (INTRO + " Cases: " + ", ".join(CASES_2D) + ". Below: the intact cantilever "
            "(P2, element integration, direct solver) on the same cells in 3D (one cell "
            "across the width) and in 2D; reference Timoshenko-Cowper "
            f"{CANTILEVER_REFERENCE:.6f} mm.")
    return (f"<p>{html.escape(text)}</p>" + html_table(COMPARISON_HEAD, rows),
            text + "\n\n" + md_table(COMPARISON_HEAD, rows))


def picture_data(emb, disp: np.ndarray) -> dict:
    """What the report's picture draws for a 2D mesh (the twin of the 3D material surface):
    the material's triangles at the deformed node positions (displacement scaled for view,
    z = 0), ``|u|`` at their corners and the scale."""
    rest = emb.mesh.p.T
    disp = np.asarray(disp, dtype=float)
    size = float(np.max(rest.max(0) - rest.min(0)))
    dmax = float(np.max(np.linalg.norm(disp, axis=1))) if len(disp) else 0.0
    scale = 0.0 if dmax == 0 else min(1.0, 0.1 * size / dmax) if dmax > 0.1 * size else \
        0.1 * size / dmax
    el, bary = emb.fragment_embedding()
    corners = emb.copy_nodes[el]                                   # (k, 3)
    x = np.einsum("kvi,kid->kvd", bary, (rest + scale * disp[:, :2])[corners])
    u = np.einsum("kvi,kid->kvd", bary, disp[corners])
    pts = np.zeros((3 * len(el), 3))
    pts[:, :2] = x.reshape(-1, 2)
    return {"points": pts, "triangles": np.arange(3 * len(el)).reshape(-1, 3),
            "dmag": np.linalg.norm(u.reshape(-1, disp.shape[1]), axis=1), "scale": scale,
            "view": (0.0, 0.0, 1.0)}
