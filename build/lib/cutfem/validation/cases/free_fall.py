"""Cut free piece under gravity in dynamics (REFERENCES 2.1 d, 2.5).

Bar 100 x 20 x 10 mm clamped at x = 0, cut through by an oblique plane (normal (1, 0.3, 0.2)
through (55, 10, 5)); the free piece falls. Newmark average acceleration with lumped mass and
lumped gravity integrates constant acceleration exactly: every node of the free piece must
move by ``g t^2 / 2`` to round-off, its strain energy must vanish and its lumped mass must equal
``rho V_piece`` with V_piece from the cut geometry (``b h (L - x_m)``, x_m where the plane
crosses the axis). Error = max of the three relative errors.
"""

from __future__ import annotations

import numpy as np

from . import _common as c

NAME = "free_fall"
TITLE = "Free piece under gravity (Newmark dynamics)"
SECTION = "2.5"
QUANTITY = "max relative error of u = g t^2/2, strain energy, piece mass"
LX, HY, BZ, RHO, GRAV = 100.0, 20.0, 10.0, 2.7e-9, 9810.0
T_END, DT = 0.01, 0.001
REFERENCE = 0.5 * GRAV * T_END**2
REFERENCE_LABEL = "u = g t^2/2, U_piece = 0, m = rho V_piece"
TOL = {(1, "fragment"): 1e-8, (2, "fragment"): 1e-8, (1, "element"): 1e-8,
       (2, "element"): 1e-8}
EXPECTED_RATE = "exact"
RATE_CHECKED = False
RATE_NOTE = "exact at every level and time step (Newmark integrates constant acceleration)"
NORMAL = np.array([1.0, 0.3, 0.2])
POINT = np.array([55.0, 10.0, 5.0])


def levels(order: int, quick: bool) -> list[int]:
    if order == 1:
        return [2, 4] if quick else [2, 4, 6, 8]
    return [1, 2] if quick else [1, 2, 3, 4]


def run(level_sizes, order, integration, quick):
    from cutfem.fem import Dynamics

    out, pb, u = [], None, None
    cut = c.plane(POINT, NORMAL, 200.0)
    v_piece = BZ * HY * (LX - POINT[0])
    for i, ny in enumerate(level_sizes):
        sw = c.Stopwatch()
        cells = (5 * ny, ny, 1)
        emb = c.build((LX, HY, BZ), cells, cut, sw=sw)
        with sw("setup_problem"):
            mat = c.linear_material(0.3, density=RHO)
            pb = c.problem(emb, mat, order, integration)
            pb.add_dirichlet("x-")
            pb.add_gravity((0.0, -GRAV, 0.0))
        with sw("solve_total"):
            dyn = Dynamics(pb, scheme="newmark", solver="direct")
            dyn.run(T_END, DT)
        u = dyn.state.u
        labels = np.asarray(emb.pieces)
        xmax = emb.mesh.p[0, emb.mesh.t].mean(axis=0)
        free_piece = labels[np.argmax(xmax)]
        el = np.flatnonzero(labels == free_piece)
        sdofs = np.unique(pb.disc.element_dofs[el])
        vd = (3 * sdofs[:, None] + np.arange(3)).ravel()
        exact = np.tile([0.0, -REFERENCE, 0.0], len(sdofs))
        e_u = np.max(np.abs(u[vd] - exact)) / REFERENCE
        uf = np.zeros_like(u)
        uf[vd] = u[vd]
        U = pb.elastic.energy(uf)
        m_piece = RHO * v_piece
        e_U = abs(U) / (m_piece * GRAV * REFERENCE)
        mass = pb.lumped_mass()[vd].reshape(-1, 3)[:, 1].sum()
        e_m = abs(mass - m_piece) / m_piece
        err = max(e_u, e_U, e_m)
        times = sw.finish()
        out.append(c.LevelResult(level=i, cells=cells, h=HY / ny, dofs=pb.n_dofs,
                                 value=float(np.mean(-u[vd][1::3])), error=float(err),
                                 times=times, newton=int(sum(dyn.log.iterations)), krylov=0,
                                 extra={"u": e_u, "energy": e_U, "mass": e_m,
                                        "pieces": emb.n_pieces}))
    return c.result(NAME, order, integration, out, pb, u)
