"""Element fields for output: Cauchy stress, von Mises stress, strain energy density.

Every field is one value per element (copy) of the simulation mesh: the weighted mean over the
element's integration points of the elastic energy (the whole tetrahedron with ``"element"``
integration, the material fragment with ``"fragment"`` integration). For P1 the deformation
gradient is constant in an element, so the mean is the exact element value.

Symmetric tensors are returned in Voigt order ``xx, yy, zz, yz, xz, xy``
(:data:`cutfem.io.VOIGT`), the order of the output files (``docs/outputs.md``).

Example
-------
>>> import cutfem
>>> from cutfem.fem import Problem, LinearElastic
>>> from cutfem.fem.postprocess import element_fields
>>> emb = cutfem.EmbeddedMesh(cutfem.box_mesh((1, 1, 1), (1, 1, 1)))
>>> prob = Problem(emb, LinearElastic.from_E_nu(1.0, 0.3))
>>> f = element_fields(prob, 0.01 * prob.disc.doflocs.ravel())   # u = 0.01 X
>>> f["stress"].shape
(6, 6)
"""

from __future__ import annotations

import numpy as np

#: Index pairs of the Voigt components ``xx, yy, zz, yz, xz, xy``.
VOIGT_INDEX = ((0, 0), (1, 1), (2, 2), (1, 2), (0, 2), (0, 1))


def to_voigt(S: np.ndarray) -> np.ndarray:
    """Symmetric tensors (..., 3, 3) to Voigt vectors (..., 6) ``xx, yy, zz, yz, xz, xy``."""
    S = np.asarray(S, dtype=float)
    S = 0.5 * (S + np.swapaxes(S, -1, -2))
    return np.stack([S[..., i, j] for i, j in VOIGT_INDEX], axis=-1)


def von_mises(voigt: np.ndarray) -> np.ndarray:
    """Von Mises equivalent stress of Voigt stress vectors (..., 6)."""
    s = np.asarray(voigt, dtype=float)
    xx, yy, zz, yz, xz, xy = (s[..., k] for k in range(6))
    j2 = ((xx - yy) ** 2 + (yy - zz) ** 2 + (zz - xx) ** 2) / 6.0 + yz**2 + xz**2 + xy**2
    return np.sqrt(3.0 * np.maximum(j2, 0.0))


def element_fields(problem, u: np.ndarray) -> dict[str, np.ndarray]:
    """Stress, von Mises stress and strain energy density of every element.

    Parameters
    ----------
    problem : cutfem.fem.Problem
        The problem whose material, discretization and quadrature define the fields.
    u : ndarray (n_dofs,)
        Displacement DOFs.

    Returns
    -------
    dict
        ``"stress"`` (n_elements, 6): Cauchy stress in Voigt order (the small-strain stress for
        the linear material); ``"von_mises"`` (n_elements,); ``"strain_energy_density"``
        (n_elements,): stored energy per unit rest volume. An element with a non-positive
        Jacobian somewhere (possible only for a material that allows it) gets the values of its
        other points; an element without integration points gets zeros.
    """
    asm = problem.elastic
    quad = asm.quad
    n = problem.disc.n_elements
    d = asm.deformation(np.asarray(u, dtype=float))
    w = np.asarray(quad.w, dtype=float)
    el = np.asarray(quad.element)
    mat = problem.material
    psi = np.asarray(mat.energy(d), dtype=float)
    if mat.linear:
        sig = mat.cauchy(d)
        ok = np.ones(len(w), dtype=bool)
    else:
        ok = d.J > 0
        sig = np.zeros(d.H.shape[:-2] + (3, 3))            # 3D stress, of 2D models too
        if np.any(ok):
            sig[ok] = mat.cauchy(mat.kinematics(d.H[ok]))
    ok &= np.isfinite(psi)
    wk = np.where(ok, w, 0.0)
    wsum = np.bincount(el, weights=wk, minlength=n)
    safe = np.where(wsum > 0, wsum, 1.0)
    voigt = to_voigt(sig)
    stress = np.zeros((n, 6))
    for k in range(6):
        stress[:, k] = np.bincount(el, weights=wk * voigt[:, k], minlength=n) / safe
    sed = np.bincount(el, weights=wk * np.where(ok, psi, 0.0), minlength=n) / safe
    stress[wsum == 0] = 0.0
    sed[wsum == 0] = 0.0
    return {"stress": stress, "von_mises": von_mises(stress), "strain_energy_density": sed}
