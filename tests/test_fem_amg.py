"""The AMG V-cycle, its reuse across Newton iterations, our CG, and the fast element kernels."""

import numpy as np
import scipy.sparse as sp
import scipy.sparse.linalg as spla

import cutfem
from cutfem.fem import LinearElastic, NeoHookean, Problem, solve_linear
from cutfem.fem.linsolve import AMGCache, AMGPreconditioner, pcg
from cutfem.fem.materials import Material, det_inv3


def _cantilever(cells, mat=None, load=0.05):
    emb = cutfem.EmbeddedMesh(cutfem.box_mesh((10.0, 1.0, 1.0), cells))
    prob = Problem(emb, mat or NeoHookean.from_E_nu(1000.0, 0.3))
    prob.add_dirichlet("x-")
    prob.add_traction("x+", (0.0, -load, 0.0))
    return prob


def _system(cells=(24, 3, 3)):
    prob = _cantilever(cells, LinearElastic.from_E_nu(1000.0, 0.3))
    fixed, _ = prob.constraints()
    free = np.setdiff1d(np.arange(prob.n_dofs), fixed)
    _, g, K = prob.evaluate(np.zeros(prob.n_dofs))
    return K[free][:, free].tocsr(), -g[free], prob.null_space(free)


def test_vcycle_is_symmetric_positive_definite():
    """CG needs an SPD preconditioner: <y, M x> = <x, M y> and <x, M x> > 0."""
    A, _, B = _system()
    M = AMGPreconditioner(A, B)
    assert len(M.ml.levels) >= 2
    rng = np.random.default_rng(1)
    x, y = rng.standard_normal((2, A.shape[0]))
    xMy, yMx = x @ M(y), y @ M(x)
    assert abs(xMy - yMx) <= 1e-10 * np.sqrt(abs(x @ M(x)) * abs(y @ M(y)))
    for v in (x, y, B[:, 3]):
        assert v @ M(v) > 0


def _textbook_cycle(M, lvl, b):
    """The point V-cycle with the level residual formed as ``b - A x`` (pyamg's pieces)."""
    from pyamg.relaxation.relaxation import gauss_seidel

    levels = M.ml.levels
    if lvl == len(levels) - 1:
        return np.asarray(M.ml.coarse_solver(levels[lvl].A, b)).ravel()
    A = sp.csr_matrix(levels[lvl].A)
    x = np.zeros_like(b)
    gauss_seidel(A, x, b, sweep="forward")
    x += levels[lvl].P @ _textbook_cycle(M, lvl + 1, levels[lvl].R @ (b - A @ x))
    gauss_seidel(A, x, b, sweep="backward")
    return x


def test_vcycle_residual_from_the_upper_triangle_equals_the_textbook_cycle():
    """After the forward sweep from zero, ``-U x`` stands for ``b - A x``: the cycle is the
    same operator, to rounding."""
    from cutfem.fem.linsolve import AMG_OPTIONS

    A, _, B = _system()
    M = AMGPreconditioner(A, B, options={**AMG_OPTIONS, "max_coarse": 20})   # three levels
    assert len(M.ml.levels) >= 3 and len(M._upper) == len(M.ml.levels) - 1
    for seed in range(3):
        r = np.random.default_rng(seed).standard_normal(A.shape[0])
        ref = _textbook_cycle(M, 0, r)
        assert np.linalg.norm(M(r) - ref) <= 1e-12 * np.linalg.norm(ref)


def test_pcg_agrees_with_scipy_cg():
    A, b, B = _system()
    M = AMGPreconditioner(A, B)
    x, its, ok = pcg(A, b, M, rtol=1e-10, maxiter=500)
    count = [0]
    Mop = spla.LinearOperator(A.shape, matvec=M, dtype=float)
    xs, info = spla.cg(A, b, rtol=1e-10, atol=0.0, M=Mop,
                       callback=lambda _: count.__setitem__(0, count[0] + 1))
    assert ok and info == 0
    assert abs(its - count[0]) <= 1
    assert np.linalg.norm(A @ x - b) <= 1e-9 * np.linalg.norm(b)
    assert np.abs(x - xs).max() <= 1e-8 * np.abs(xs).max()
    # a budget too small to converge is reported as such
    _, its2, ok2 = pcg(A, b, M, rtol=1e-10, maxiter=2)
    assert not ok2 and its2 == 2


def test_cache_reuses_and_rebuilds_when_the_matrix_changes():
    A, b, B = _system()
    cache = AMGCache()
    x1, i1 = solve_linear(A, b, "amg", near_null=B, cache=cache)
    assert not i1.reused and cache.builds == 1 and cache.fresh_iterations == i1.iterations
    # a slightly different matrix: the kept hierarchy is good enough
    A2 = (1.02 * A).tocsr()
    x2, i2 = solve_linear(A2, b, "amg", near_null=B, cache=cache)
    assert i2.reused and cache.builds == 1 and i2.setup_time == 0.0
    assert i2.iterations <= cache.budget()
    np.testing.assert_allclose(x2, x1 / 1.02, rtol=0, atol=1e-6 * np.abs(x1).max())
    # a very different one (badly scaled rows and columns): CG exceeds the budget, the
    # hierarchy is rebuilt and the solve repeated
    d = np.repeat(np.exp(np.random.default_rng(0).uniform(0, 5, A.shape[0] // 3)), 3)
    A3 = (sp.diags(d) @ A @ sp.diags(d)).tocsr()
    x3, i3 = solve_linear(A3, b, "amg", near_null=B, cache=cache)
    assert cache.builds == 2 and not i3.reused
    assert i3.iterations > cache.budget() - cache.fresh_iterations   # counts both attempts
    assert np.linalg.norm(A3 @ x3 - b) <= 1e-7 * np.linalg.norm(b)
    # a matrix of another size never uses the kept hierarchy
    A4, b4, B4 = _system((12, 3, 3))
    _, i4 = solve_linear(A4, b4, "amg", near_null=B4, cache=cache)
    assert not i4.reused and cache.builds == 3


def test_newton_with_kept_hierarchy_matches_fresh_setup():
    """Reusing the AMG hierarchy across Newton iterations and load steps changes neither the
    solution (beyond the solver tolerances) nor Newton's convergence, and CG stays within the
    reuse budget."""
    runs = {}
    for reuse in (False, True):
        prob = _cantilever((40, 4, 4), load=0.5)
        runs[reuse] = prob.solve(solver="amg", load_steps=2, reuse_amg=reuse)
    fresh, kept = runs[False], runs[True]
    assert fresh.converged and kept.converged
    reused = [r for st in kept.steps for r in st.amg_reused]
    assert not any(r for st in fresh.steps for r in st.amg_reused)
    assert sum(reused) >= len(reused) // 2           # most solves reuse a hierarchy
    assert abs(kept.iterations - fresh.iterations) <= 1
    scale = np.abs(fresh.u).max()
    assert scale > 1e-2
    assert np.abs(kept.u - fresh.u).max() <= 1e-6 * scale
    for st in kept.steps:
        assert st.residuals[-1] <= 1e-8 * st.reference
    # bounded CG iterations with a kept hierarchy: within the budget set by a fresh one
    cache = AMGCache()
    its_fresh = fresh.linear_iterations[0]
    cache.fresh_iterations = its_fresh
    for r, its in zip(reused, kept.linear_iterations, strict=True):
        if r:
            assert its <= cache.budget() + max(fresh.linear_iterations)


def test_neo_hookean_closed_form_tangent_matrices():
    """The closed-form element kernel equals the generic contraction of dP/dF."""
    rng = np.random.default_rng(3)
    nq, nloc = 7, 10
    F = np.eye(3) + 0.2 * rng.standard_normal((nq, 3, 3))
    F[np.linalg.det(F) < 0, 0] *= -1                  # keep J > 0
    dN = rng.standard_normal((nq, nloc, 3))
    w = rng.uniform(0.1, 1.0, nq)
    mat = NeoHookean.from_E_nu(1000.0, 0.3)
    fast = mat.tangent_matrices(F, dN, w)
    generic = Material.tangent_matrices(mat, F, dN, w)
    assert fast.shape == (nq, nloc, 3, nloc, 3)
    np.testing.assert_allclose(fast, generic, rtol=0, atol=1e-11 * np.abs(generic).max())
    K = fast.reshape(nq, 3 * nloc, 3 * nloc)
    np.testing.assert_allclose(K, K.transpose(0, 2, 1), atol=1e-11 * np.abs(K).max())


def test_det_inv3_matches_linalg():
    rng = np.random.default_rng(4)
    F = rng.standard_normal((50, 3, 3))
    J, Fi = det_inv3(F)
    np.testing.assert_allclose(J, np.linalg.det(F), rtol=1e-12, atol=1e-14)
    np.testing.assert_allclose(Fi @ F, np.broadcast_to(np.eye(3), F.shape), atol=1e-9)
    J0, _ = det_inv3(np.zeros((1, 3, 3)))
    assert J0[0] == 0.0


def test_restriction_equals_fancy_indexing_and_follows_the_pattern():
    from cutfem.fem.newton import Restriction

    prob = _cantilever((8, 2, 2))
    fixed, _ = prob.constraints()
    free = np.setdiff1d(np.arange(prob.n_dofs), fixed)
    restrict = Restriction(free)
    u = 1e-3 * np.random.default_rng(5).standard_normal(prob.n_dofs)
    for v in (np.zeros(prob.n_dofs), u):
        _, _, K = prob.evaluate(v)
        A = restrict(K)
        B = K[free][:, free]
        assert A.shape == B.shape and A.nnz == B.nnz
        assert abs(A - B).max() == 0.0
    # another pattern (an extra coupling): detected, the map is rebuilt
    K2 = (K + sp.csr_matrix(([1.0, 1.0], ([free[0], free[-1]], [free[-1], free[0]])),
                            shape=K.shape)).tocsr()
    assert abs(restrict(K2) - K2[free][:, free]).max() == 0.0


def test_neo_hookean_point_last_kernel_equals_closed_form():
    """The point-last kernel of the assembly is the closed-form kernel with the axis moved."""
    rng = np.random.default_rng(6)
    nq, nloc = 9, 4
    F = np.eye(3) + 0.2 * rng.standard_normal((nq, 3, 3))
    F[np.linalg.det(F) < 0, 0] *= -1
    dN = rng.standard_normal((nq, nloc, 3))
    w = rng.uniform(0.1, 1.0, nq)
    mat = NeoHookean.from_E_nu(1000.0, 0.3)
    ref = np.moveaxis(mat.tangent_matrices(F, dN, w), 0, -1)
    fast = mat.tangent_matrices_last(F, dN, w)
    assert fast.shape == (nloc, 3, nloc, 3, nq)
    np.testing.assert_allclose(fast, ref, rtol=0, atol=1e-12 * np.abs(ref).max())
    generic = Material.tangent_matrices_last(mat, F, dN, w)
    np.testing.assert_allclose(generic, ref, rtol=0, atol=1e-11 * np.abs(ref).max())


def test_assembled_tangent_equals_generic_kernel_assembly():
    """The tangent assembled with the fast kernel equals the generic dP/dF contraction
    scattered by plain ``np.add.at`` into a COO matrix (and the gradient matches too)."""
    prob = _cantilever((6, 2, 2))
    asm = prob.elastic
    u = 1e-2 * np.random.default_rng(7).standard_normal(prob.n_dofs)
    _, g, K = asm.assemble(u)
    d = asm.disc
    F = asm.deformation_gradient(u)
    Kq = Material.tangent_matrices(asm.material, F, asm.dN, asm.quad.w)
    k = 3 * d.nloc
    dofs = d.vector_dofs[asm.quad.element]
    rows = np.repeat(dofs, k, axis=1).ravel()
    cols = np.tile(dofs, (1, k)).ravel()
    Kref = sp.coo_matrix((Kq.reshape(-1), (rows, cols)), shape=K.shape).tocsr()
    assert abs(K - Kref).max() <= 1e-12 * abs(Kref).max()
    P = asm.material.stress(F)
    fq = asm.quad.w[:, None, None] * np.einsum("qij,qaj->qai", P, asm.dN)
    gref = np.zeros(prob.n_dofs)
    np.add.at(gref, dofs.ravel(), fq.ravel())
    np.testing.assert_allclose(g, gref, rtol=0, atol=1e-12 * np.abs(gref).max())


def test_strict_upper_equals_triu():
    from cutfem.fem.linsolve import _strict_upper

    rng = np.random.default_rng(10)
    A = sp.random(40, 40, density=0.2, random_state=rng, format="csr") + sp.eye(40)
    A = sp.csr_matrix(A)
    A.sort_indices()
    U = _strict_upper(A, -2.0)
    U.check_format(full_check=True)
    assert U.has_sorted_indices
    assert abs(U - (-2.0) * sp.triu(A, 1)).max() == 0.0


def test_amg_result_does_not_depend_on_the_global_random_state():
    """pyamg seeds its spectral-radius estimates from ``np.random``: the hierarchy is built
    under a fixed seed, so the same solve gives the same bits whatever ran before it (a study
    on Dask workers reproduces the serial run)."""
    import cutfem
    from cutfem.fem import LinearElastic, Problem

    def solve():
        emb = cutfem.EmbeddedMesh(cutfem.box_mesh((10, 1, 1), (30, 3, 3)))
        p = Problem(emb, LinearElastic.from_E_nu(1e3, 0.3))
        p.add_dirichlet("x-")
        p.add_traction("x+", traction=(0, -1, 0))
        return p.solve(solver="amg").u

    first = solve()
    np.random.seed(12345)  # noqa: NPY002  (the global state pyamg would draw from)
    np.random.rand(1000)  # noqa: NPY002
    assert np.array_equal(first, solve())
    assert np.random.rand() == np.random.RandomState(12345).rand(1001)[-1]  # noqa: NPY002
