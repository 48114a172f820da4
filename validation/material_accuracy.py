"""Accuracy of the materials against a 50-digit evaluation, from strain 1e-12 to 1.

For every material and strain level a batch of random displacement gradients ``H`` of that
size (stretch, shear and rotation mixed) is evaluated by :mod:`cutfem.fem.materials` and by the
classical formulas in mpmath at 50 significant digits, from the same float ``H`` (so the
reference sees exactly the input the material saw). The relative errors are those of the
energy density, of the first Piola-Kirchhoff stress and of the tangent ``dP/dF`` (Frobenius
norms over the batch).

Run ``python validation/material_accuracy.py`` for the table.
"""

from __future__ import annotations

import mpmath as mp
import numpy as np

from cutfem.fem.materials import Deformation, LinearElastic, NeoHookean, StVenantKirchhoff

STRAINS = (1e-12, 1e-9, 1e-6, 1e-3, 0.1, 1.0)
MATERIALS = (LinearElastic, StVenantKirchhoff, NeoHookean)
DIGITS = 50


def random_gradients(strain: float, n: int = 8, seed: int = 0) -> np.ndarray:
    """``n`` displacement gradients with entries of size ``strain`` and ``det(I + H) > 0.2``."""
    rng = np.random.default_rng(seed)
    out = []
    while len(out) < n:
        H = strain * rng.uniform(-1.0, 1.0, (3, 3))
        if np.linalg.det(np.eye(3) + H) > 0.2:
            out.append(H)
    return np.array(out)


def _matrix(H) -> mp.matrix:
    return mp.matrix([[mp.mpf(float(H[i, j])) for j in range(3)] for i in range(3)])


def _reference_point(cls, lam: float, mu: float, H: np.ndarray):
    """Energy, stress (3x3) and tangent (3x3x3x3) at one point, as mpmath numbers."""
    lam, mu = mp.mpf(lam), mp.mpf(mu)
    Hm = _matrix(H)
    Id = mp.eye(3)
    F = Id + Hm
    if cls is LinearElastic:
        eps = (Hm + Hm.T) / 2
        tr = eps[0, 0] + eps[1, 1] + eps[2, 2]
        psi = mu * sum(eps[i, j] ** 2 for i in range(3) for j in range(3)) + lam / 2 * tr**2
        P = 2 * mu * eps + lam * tr * Id
        A = [[[[lam * Id[i, J] * Id[k, L] + mu * (Id[i, k] * Id[J, L] + Id[i, L] * Id[J, k])
                for L in range(3)] for k in range(3)] for J in range(3)] for i in range(3)]
        return psi, P, A
    if cls is StVenantKirchhoff:
        E = (F.T * F - Id) / 2
        tr = E[0, 0] + E[1, 1] + E[2, 2]
        psi = mu * sum(E[i, j] ** 2 for i in range(3) for j in range(3)) + lam / 2 * tr**2
        S = 2 * mu * E + lam * tr * Id
        P = F * S
        B = F * F.T
        A = [[[[Id[i, k] * S[L, J] + lam * F[i, J] * F[k, L] + mu * F[i, L] * F[k, J]
                + mu * B[i, k] * Id[J, L] for L in range(3)] for k in range(3)]
               for J in range(3)] for i in range(3)]
        return psi, P, A
    J = mp.det(F)
    lnJ = mp.log(J)
    Fi = F**-1
    I1 = sum(F[i, j] ** 2 for i in range(3) for j in range(3))
    psi = mu / 2 * (I1 - 3) - mu * lnJ + lam / 2 * lnJ**2
    P = mu * (F - Fi.T) + lam * lnJ * Fi.T
    c = mu - lam * lnJ
    A = [[[[mu * Id[i, k] * Id[Jj, L] + c * Fi[L, i] * Fi[Jj, k] + lam * Fi[Jj, i] * Fi[L, k]
            for L in range(3)] for k in range(3)] for Jj in range(3)] for i in range(3)]
    return psi, P, A


def _relative(values: np.ndarray, reference: list) -> float:
    ref = [mp.mpf(r) for r in reference]
    num = mp.sqrt(sum((mp.mpf(float(v)) - r) ** 2 for v, r in zip(values, ref, strict=True)))
    den = mp.sqrt(sum(r**2 for r in ref))
    return float(num / den) if den != 0 else float(num)


def relative_errors(material, H: np.ndarray) -> tuple[float, float, float]:
    """Relative errors of energy, stress and tangent of ``material`` over the batch ``H``."""
    with mp.workdps(DIGITS):
        d = Deformation(H)
        psi = np.asarray(material.energy(d)).ravel()
        P = np.asarray(material.stress(d)).ravel()
        A = np.asarray(material.tangent(d)).ravel()
        ref_psi, ref_P, ref_A = [], [], []
        for h in H:
            e, s, t = _reference_point(type(material), material.lam, material.mu, h)
            ref_psi.append(e)
            ref_P.extend(s[i, j] for i in range(3) for j in range(3))
            ref_A.extend(t[i][j][k][m] for i in range(3) for j in range(3) for k in range(3)
                         for m in range(3))
        return _relative(psi, ref_psi), _relative(P, ref_P), _relative(A, ref_A)


def table(materials=MATERIALS, strains=STRAINS, E: float = 70000.0, nu: float = 0.3) -> list:
    """Rows ``(material, strain, energy error, stress error, tangent error)``."""
    rows = []
    for cls in materials:
        mat = cls.from_E_nu(E, nu)
        for s in strains:
            rows.append((mat.name, s, *relative_errors(mat, random_gradients(s))))
    return rows


def main() -> None:
    print("| material | strain | energy | stress | tangent |")
    print("|---|---|---|---|---|")
    for name, s, e, p, a in table():
        print(f"| {name} | {s:g} | {e:.1e} | {p:.1e} | {a:.1e} |")


if __name__ == "__main__":
    main()
