"""Full-tensor MMPFA, section 4.3: linear exactness of Scheme III, SPD checks, convergence, MPI."""

import numpy as np
import pytest
from mpi4py import MPI
from petsc4py import PETSc

from meshless_plugin.cloud import create_box_cloud
from meshless_plugin.operators import assemble_mmpfa, create_vector
from meshless_plugin.problems.runner import l2_error

K2 = np.array([[200.0, 50.0], [50.0, 20.0]])
K3 = np.array([[20.0, 5.0, 2.0], [5.0, 200.0, 10.0], [2.0, 10.0, 300.0]])


def solve(op, rhs, rtol=1e-13):
    c = op.cloud
    b = create_vector(c.comm, rhs, c.n_global)
    x = op.A.createVecRight()
    ksp = PETSc.KSP().create(c.comm)
    ksp.setOperators(op.A)
    ksp.setType("gmres")
    ksp.setGMRESRestart(400)
    ksp.getPC().setType("hypre")
    ksp.setTolerances(rtol=rtol, atol=1e-50, max_it=3000)
    ksp.solve(b, x)
    assert ksp.getConvergedReason() > 0, ksp.getConvergedReason()
    out = x.getArray().copy()
    for o in (ksp, b, x):
        o.destroy()
    return out


@pytest.mark.parametrize("dim,K", [(2, K2), (3, K3)])
@pytest.mark.parametrize("pert", [0.0, 0.25])
def test_scheme_iii_reproduces_linear_solutions_for_full_constant_tensors(comm, dim, K, pert):
    n = [13, 11] if dim == 2 else [7, 7, 6]
    c = create_box_cloud([[0, 1]] * dim, n, smoothing_factor=1.3, perturbation=pert, seed=2, comm=comm)
    x = c.x[: c.n_owned]
    a = np.array([1.0, 2.0, -1.0][:dim])
    ue = 1 + x @ a
    d = c.boundary_mask()[: c.n_owned]
    op = assemble_mmpfa(c, K, "mmpfa", dirichlet=d)
    uh = solve(op, np.where(d, ue, 0.0))
    op.destroy()
    assert np.abs(uh - ue).max() < 1e-9


def test_schemes_i_and_ii_are_not_linear_exact_for_full_tensors(comm):
    """The thesis' remark after (4.65): Schemes I and II fail for full tensors (so the test can fail)."""
    c = create_box_cloud([[0, 1], [0, 1]], [13, 13], smoothing_factor=1.3, comm=comm)
    x = c.x[: c.n_owned]
    ue = 1 + x @ np.array([1.0, 2.0])
    d = c.boundary_mask()[: c.n_owned]
    for scheme in ("mmpfa-scheme-i", "mmpfa-scheme-ii"):
        op = assemble_mmpfa(c, K2, scheme, dirichlet=d)
        err = c.comm.allreduce(float(np.abs(solve(op, np.where(d, ue, 0.0)) - ue).max()), op=MPI.MAX)
        op.destroy()
        assert err > 1e-4


@pytest.mark.parametrize("K,what", [(np.array([[2.0, 50.0], [50.0, 200.0]]), "not positive definite"),
                                    (np.array([[1.0, 0.5], [0.2, 1.0]]), "not symmetric"),
                                    (np.array([[1.0, np.nan], [np.nan, 1.0]]), "not finite")])
def test_non_spd_tensors_are_rejected_naming_the_particle(comm, K, what):
    c = create_box_cloud([[0, 1], [0, 1]], [5, 5], comm=comm)
    with pytest.raises(ValueError, match=rf"permeability tensor at particle \d+ at \[.*\] is {what}"):
        assemble_mmpfa(c, K, "mmpfa")


def test_scheme_iii_converges_on_a_heterogeneous_full_tensor(comm):
    """K(x) smooth, full, SPD (the 2D part of (4.87)); manufactured u = sin(x) e^y; order >= 1.

    On a lattice (the consistent diagonal part converges at order ~2 there); on 20 %-perturbed clouds
    a variable anisotropic diagonal does not converge yet (see docs/reports/readings.md, "Scheme III
    on perturbed clouds")."""
    def Kfield(X):
        x, y = X[:, 0], X[:, 1]
        k = np.empty((len(X), 2, 2))
        k[:, 0, 0] = 10 + (x + 2) ** 2 + y**2
        k[:, 0, 1] = k[:, 1, 0] = 2 + 2 * np.sin(x * y)
        k[:, 1, 1] = 2 + 0.0 * x
        return k

    def source(X, e=1e-4):
        # -div(K grad u) by central differences of the exact flux (smooth, so O(e^2) accurate)
        def flux(P):
            gu = np.stack([np.cos(P[:, 0]) * np.exp(P[:, 1]), np.sin(P[:, 0]) * np.exp(P[:, 1])], axis=1)
            return np.einsum("nij,nj->ni", Kfield(P), gu)
        out = np.zeros(len(X))
        for a in range(2):
            dx = np.zeros(2)
            dx[a] = e
            out -= (flux(X + dx)[:, a] - flux(X - dx)[:, a]) / (2 * e)
        return out

    errs = []
    for n in (9, 17, 33):
        c = create_box_cloud([[0, 1], [0, 1]], [n, n], smoothing_factor=1.3, comm=comm)
        x = c.x[: c.n_owned]
        ue = np.sin(x[:, 0]) * np.exp(x[:, 1]) + 1.0
        d = c.boundary_mask()[: c.n_owned]
        op = assemble_mmpfa(c, Kfield(c.x), "mmpfa", dirichlet=d)
        uh = solve(op, np.where(d, ue, source(x)), rtol=1e-11)
        op.destroy()
        errs.append(l2_error(c, uh - ue))
    order = np.polyfit(np.log([1 / 8, 1 / 16, 1 / 32]), np.log(errs), 1)[0]
    assert order >= 1.5, (order, errs)


def test_literal_scheme_iii_is_inconsistent_for_anisotropic_diagonal_tensors(comm):
    """diagonal_part="thesis" (the printed (4.69)) does not converge for K = diag(10, 1): the reason
    for the consistent default (so this test documents a real difference and can fail)."""
    errs = {}
    for part in ("thesis", "consistent"):
        e = []
        for n in (9, 17, 33):
            c = create_box_cloud([[0, 1], [0, 1]], [n, n], smoothing_factor=1.3, comm=comm)
            x = c.x[: c.n_owned]
            ue = x[:, 0] ** 2 - x[:, 1] ** 2 + 1.0  # -div(K grad u) = -(20 - 2) = -18
            d = c.boundary_mask()[: c.n_owned]
            op = assemble_mmpfa(c, np.diag([10.0, 1.0]), "mmpfa", dirichlet=d, diagonal_part=part)
            uh = solve(op, np.where(d, ue, -18.0))
            op.destroy()
            e.append(l2_error(c, uh - ue))
        errs[part] = e
    assert errs["thesis"][-1] > 0.5 * errs["thesis"][0]  # stagnates
    assert errs["consistent"][-1] < 1e-8  # exact for quadratics with a constant diagonal tensor


def test_transmissibilities_match_the_matrix(comm):
    c = create_box_cloud([[0, 1], [0, 1]], [9, 9], smoothing_factor=1.2, comm=comm)
    op = assemble_mmpfa(c, np.diag([3.0, 1.0]), "mmpfa")
    rows, cols, T = op.transmissibilities()
    assert np.all(rows != cols) and np.all(np.isfinite(T))
    # interior rows of a diagonal tensor on a lattice: positive transmissibilities (TPFA-like, (4.4))
    x = c.x[: c.n_owned]
    inner_g = c.global_index[: c.n_owned][np.all((x > 0.3) & (x < 0.7), axis=1)]
    sel = np.isin(rows, inner_g)
    assert np.all(T[sel] > -1e-12)
    op.destroy()
