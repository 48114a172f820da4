"""Cut patch test C0.1: uniaxial stress with oblique longitudinal cuts (REFERENCES 2.0).

Bar [0, 10] x [0, 2] x [0, 2] (perturbed mesh), nu = 0.3, cut by two intersecting planes whose
normals are orthogonal to e_x and to every mesh plane (four pieces, each spanning the whole
length). Exact field ``u = eps (x, -nu y, -nu z)`` prescribed on x = 0 and x = L. The cuts are
traction-free in the exact state, so fragment integration must reproduce the field, the strain
energy ``sigma0^2 V / (2 E)`` and the end reaction ``sigma0 b h`` to round-off. Element
integration counts the cut band twice: it is a negative control (its error must be visibly
non-zero). ``min_fraction = 0`` here: the default floor (1e-3) adds stiffness to sliver copies
and breaks exactness at the 1e-4 level (measured; see docs/validation.md).
"""

from __future__ import annotations

import numpy as np

from . import _common as c

NAME = "cut_patch_uniaxial"
TITLE = "Cut patch test C0.1: uniaxial stress, oblique longitudinal cuts"
SECTION = "2.0"
QUANTITY = "max of relative energy-norm error, strain-energy error and reaction error"
LX, HY, BZ, EE, NU, SIG = 10.0, 2.0, 2.0, 1000.0, 0.3, 1.0
REFERENCE = SIG**2 * LX * HY * BZ / (2 * EE)
REFERENCE_LABEL = "u = (sigma0/E)(x, -nu y, -nu z); U = sigma0^2 V/(2E)"
TOL = {(1, "fragment"): 1e-8, (2, "fragment"): 1e-8, (1, "element"): 1e-6,
       (2, "element"): 1e-6}
NEGATIVE = [(1, "element"), (2, "element")]
EXPECTED_RATE = "exact"
RATE_CHECKED = False
RATE_NOTE = ("exact at every level for fragment integration; element integration (negative "
             "control) must fail: it double-counts the cut band")
REQUIRED = [(1, "fragment"), (2, "fragment"), (1, "element"), (2, "element")]


def levels(order: int, quick: bool) -> list[int]:
    if order == 2:
        return [1, 2] if quick else [1, 2, 3]
    return [1, 2] if quick else [1, 2, 3, 4]


def cuts():
    return c.merge(c.plane([5.0, 0.73, 1.1], [0.0, 1.0, 0.37], 20.0),
                   c.plane([5.0, 1.3, 0.9], [0.0, -0.45, 1.0], 20.0))


def run(level_sizes, order, integration, quick):
    out, pb, res = [], None, None
    eps = SIG / EE
    grad = np.diag([eps, -NU * eps, -NU * eps])
    for i, k in enumerate(level_sizes):
        sw = c.Stopwatch()
        cells = (5 * k, k + 1, k + 1)
        emb = c.build((LX, HY, BZ), cells, cuts(), sw=sw, perturb=0.15, seed=7)
        with sw("setup_problem"):
            pb = c.problem(emb, c.linear_material(NU, EE), order, integration, min_fraction=0.0)
            pb.add_dirichlet("x-", gradient=grad)
            pb.add_dirichlet("x+", gradient=grad)
        res, nn, kk = c.solve(pb, sw)
        exact = (pb.disc.doflocs @ grad.T).ravel()
        e_field = c.energy_norm_error(emb, pb.material, order, res.u, exact)
        U = pb.elastic.energy(res.u)
        e_energy = c.rel_error(U, REFERENCE)
        xp = np.isclose(pb.disc.doflocs[:, 0], LX)
        react = abs(res.reactions.reshape(-1, 3)[xp, 0].sum())
        e_react = c.rel_error(react, SIG * HY * BZ)
        err = max(e_field, e_energy, e_react)
        out.append(c.level(i, cells, LX / cells[0], pb, U, err, sw, nn, kk,
                           field=e_field, energy=e_energy, reaction=e_react,
                           pieces=emb.n_pieces))
    return c.result(NAME, order, integration, out, pb, res.u)
