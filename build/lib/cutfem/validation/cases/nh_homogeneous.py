"""Neo-Hookean homogeneous states with traction-free cuts (REFERENCES 3.1).

Box 2 x 1 x 1 (perturbed mesh), E = 1, nu = 0.3, library Neo-Hookean energy. Two problems per
level, each with exact (affine) Dirichlet data on the faces that carry load, and a cut that is
traction-free in the exact state:

* uniaxial stretch lambda1 = 1.5 (lambda2 = 0.880175, P11 = 0.378280): exact field prescribed on
  x = 0 and x = 2, lateral faces free, oblique longitudinal cut (normal (0, 1, 0.37));
* simple shear gamma = 0.5 (P12 = mu gamma = 0.192308): exact field on the x and y faces, z faces
  free, cut z = 0.37 (normal e_z: P e_z = 0).

Error = max over both of the relative energy-norm field error and the end-reaction error.
Fragment integration must be exact to the Newton tolerance; element integration double-counts
the cut band (negative control). ``min_fraction = 0`` (see :mod:`cut_patch_uniaxial`).
"""

from __future__ import annotations

import numpy as np
from scipy.optimize import brentq

from . import _common as c

NAME = "nh_homogeneous"
TITLE = "Neo-Hookean uniaxial stretch and simple shear, with cuts"
SECTION = "3.1"
QUANTITY = "max relative error (field, reaction P11 / P12)"
EE, NU, LAM1, GAMMA = 1.0, 0.3, 1.5, 0.5
MU = EE / (2 * (1 + NU))
LAML = EE * NU / ((1 + NU) * (1 - 2 * NU))
LAM2 = brentq(lambda l2: MU * (l2**2 - 1) + LAML * np.log(LAM1 * l2**2), 0.3, 1.0)
P11 = MU * (LAM1 - LAM2**2 / LAM1)
P12 = MU * GAMMA
REFERENCE = P11
REFERENCE_LABEL = (f"P11 = {P11:.6f} (lambda2 = {LAM2:.6f}), P12 = mu gamma = {P12:.6f}")
TOL = {(1, "fragment"): 1e-7, (2, "fragment"): 1e-7, (1, "element"): 1e-5,
       (2, "element"): 1e-5}
NEGATIVE = [(1, "element"), (2, "element")]
EXPECTED_RATE = "exact"
RATE_CHECKED = False
RATE_NOTE = "homogeneous states: exact (to the Newton tolerance) with fragment integration"


def levels(order: int, quick: bool) -> list[int]:
    if order == 2:
        return [1] if quick else [1, 2, 3]
    return [1, 2] if quick else [1, 2, 3, 4]


def _field_error(pb, u, grad):
    exact = (pb.disc.doflocs @ grad.T).ravel()
    # energy-norm error of the linearized difference over the material (fragment, no floor)
    return c.energy_norm_error(pb.emb, c.linear_material(NU, EE), pb.order, u, exact)


def run(level_sizes, order, integration, quick):
    out, pb, res = [], None, None
    mat = c.make_material("neo-hookean", E=EE, nu=NU)
    g_ax = np.diag([LAM1 - 1, LAM2 - 1, LAM2 - 1])
    g_sh = np.zeros((3, 3))
    g_sh[0, 1] = GAMMA
    for i, k in enumerate(level_sizes):
        sw = c.Stopwatch()
        cells = (2 * k + 1, k + 1, k + 1)
        emb = c.build((2.0, 1.0, 1.0), cells, c.plane([1.0, 0.43, 0.5], [0, 1, 0.37], 5.0),
                      sw=sw, perturb=0.15, seed=3)
        with sw("setup_problem"):
            pb = c.problem(emb, mat, order, integration, min_fraction=0.0)
            pb.add_dirichlet("x-", gradient=g_ax)
            pb.add_dirichlet("x+", gradient=g_ax)
        res, nn, kk = c.solve(pb, sw, load_steps=3, rtol=1e-11)
        xp = np.isclose(pb.disc.doflocs[:, 0], 2.0)
        e1 = _field_error(pb, res.u, g_ax)
        r1 = c.rel_error(abs(res.reactions.reshape(-1, 3)[xp, 0].sum()), P11 * 1.0)
        emb2 = c.build((2.0, 1.0, 1.0), cells, c.rect(2, 0.37, (-1, -1), (3, 2)), sw=sw,
                       perturb=0.15, seed=3)
        pb2 = c.problem(emb2, mat, order, integration, min_fraction=0.0)
        for side in ("x-", "x+", "y-", "y+"):
            pb2.add_dirichlet(side, gradient=g_sh)
        res2, nn2, kk2 = c.solve(pb2, sw, load_steps=2, rtol=1e-11)
        yp = np.isclose(pb2.disc.doflocs[:, 1], 1.0)
        e2 = _field_error(pb2, res2.u, g_sh)
        r2 = c.rel_error(abs(res2.reactions.reshape(-1, 3)[yp, 0].sum()), P12 * 2.0)
        err = max(e1, r1, e2, r2)
        out.append(c.level(i, cells, 1.0 / (k + 1), pb, P11 * (1 + r1), err, sw, nn + nn2,
                           kk + kk2, uniaxial_field=e1, uniaxial_P11=r1, shear_field=e2,
                           shear_P12=r2))
    return c.result(NAME, order, integration, out, pb, res.u)
