"""Isotropic meshless operators: linear exactness, quadratic exactness, convergence."""

import numpy as np
import pytest
from petsc4py import PETSc

from meshless_plugin.cloud import create_box_cloud
from meshless_plugin.operators import assemble_isotropic, create_vector
from meshless_plugin.problems.runner import l2_error


def apply(op, u):
    c = op.cloud
    v = create_vector(c.comm, u[: c.n_owned], c.n_global)
    y = op.A.createVecLeft()
    op.A.mult(v, y)
    out = y.getArray().copy()
    v.destroy()
    y.destroy()
    return out


@pytest.mark.parametrize("scheme", ["schwaiger", "m-sph", "m-sph-harmonic"])
@pytest.mark.parametrize("layout", [(1.2, 0.0), (1.2, 0.1), (1.2, 0.3), (2.002, 0.3), (0.5005, 0.0)])
@pytest.mark.parametrize("dim", [2, 3])
def test_linear_fields_have_zero_laplacian_everywhere(comm, scheme, layout, dim):
    f, pert = layout
    n = [21, 21] if dim == 2 else [8, 8, 8]
    c = create_box_cloud([[2.0, 3.0]] * dim, n, smoothing_factor=f, perturbation=pert, seed=2, comm=comm)
    rng = np.random.default_rng(0)
    m = 1.0 + 0.0 * c.x[:, 0] if scheme != "m-sph-harmonic" else np.exp(rng.normal(size=c.n_local) * 0 + c.x[:, 0])
    op = assemble_isotropic(c, m, scheme, allow_zero_rows=True)  # operator use: zero corner rows are fine
    a = np.array([3.0, -2.0, 1.5][:dim])
    r = apply(op, 0.7 + c.x @ a)
    if scheme == "m-sph-harmonic":
        # with variable mobility a linear field has div(m grad u) = grad m . a != 0; use m = const
        op.destroy()
        op = assemble_isotropic(c, 2.5, scheme, allow_zero_rows=True)
        r = apply(op, 0.7 + c.x @ a)
    op.destroy()
    assert np.abs(r).max() < 1e-10 * max(1.0, float(np.max(np.abs(a)))), np.abs(r).max()


@pytest.mark.parametrize("scheme", ["schwaiger", "m-sph"])
@pytest.mark.parametrize("f", [1.001, 1.2, 2.002])
def test_quadratics_exact_in_the_interior_of_a_lattice(comm, scheme, f):
    c = create_box_cloud([[2.0, 3.0], [2.0, 3.0]], [21, 21], smoothing_factor=f, comm=comm)
    op = assemble_isotropic(c, 1.0, scheme)
    x = c.x[: c.n_owned]
    R = 2.0 * f * c.spacing[0]
    inner = np.all((x - 2.0 > R) & (3.0 - x > R), axis=1)
    for u, lap in [(c.x[:, 0] ** 2 + c.x[:, 1] ** 2, 4.0), (c.x[:, 0] * c.x[:, 1], 0.0),
                   (3 * c.x[:, 0] ** 2 - c.x[:, 1] ** 2 + c.x[:, 0] * c.x[:, 1], 4.0)]:
        r = -apply(op, u) - lap
        assert np.abs(r[inner]).max() < 1e-9
    op.destroy()


def _solve(op, rhs):
    c = op.cloud
    b = create_vector(c.comm, rhs, c.n_global)
    x = op.A.createVecRight()
    ksp = PETSc.KSP().create(c.comm)
    ksp.setOperators(op.A)
    ksp.setType("gmres")
    ksp.setGMRESRestart(200)
    ksp.getPC().setType("hypre")
    ksp.setTolerances(rtol=1e-12, max_it=1000)
    ksp.solve(b, x)
    assert ksp.getConvergedReason() > 0
    out = x.getArray().copy()
    for o in (ksp, b, x):
        o.destroy()
    return out


@pytest.mark.parametrize("scheme,pert", [("m-sph", 0.0), ("m-sph", 0.2), ("schwaiger", 0.2),
                                         ("m-sph-harmonic", 0.1)])
def test_dirichlet_problem_converges_with_order_at_least_one(comm, scheme, pert):
    errors, hs = [], []
    for n in (11, 21, 41):
        c = create_box_cloud([[0, 1], [0, 1]], [n, n], smoothing_factor=1.2, perturbation=pert, seed=1, comm=comm)
        x = c.x[: c.n_owned]
        ue = np.exp(x[:, 0]) * np.sin(x[:, 1]) + 2.0  # harmonic
        d = c.boundary_mask()[: c.n_owned]
        op = assemble_isotropic(c, 1.0, scheme, dirichlet=d)
        uh = _solve(op, np.where(d, ue, 0.0))
        op.destroy()
        errors.append(l2_error(c, (uh - ue) / ue))
        hs.append(1.0 / (n - 1))
    order = np.polyfit(np.log(hs), np.log(errors), 1)[0]
    assert order >= 1.0, (order, errors)


def test_heterogeneous_mobility_manufactured_solution(comm):
    """-div(m grad u) = g with m = 1 + x, u = x^2 y: M-SPH converges (order >= 1)."""
    errs = []
    for n in (11, 21, 41):
        c = create_box_cloud([[0, 1], [0, 1]], [n, n], smoothing_factor=1.2, perturbation=0.1, seed=5,
                             comm=comm)
        x = c.x[: c.n_owned]
        m = 1.0 + c.x[:, 0]
        ue = 1 + x[:, 0] ** 2 * x[:, 1]
        g = -(2 * x[:, 0] * x[:, 1] + (1 + x[:, 0]) * 2 * x[:, 1])
        d = c.boundary_mask()[: c.n_owned]
        for scheme in ("m-sph", "m-sph-harmonic"):
            op = assemble_isotropic(c, m, scheme, dirichlet=d)
            uh = _solve(op, np.where(d, ue, g))
            op.destroy()
            errs.append((scheme, n, l2_error(c, uh - ue)))
    for scheme in ("m-sph", "m-sph-harmonic"):
        e = [v for s, _, v in errs if s == scheme]
        assert np.polyfit(np.log([0.1, 0.05, 0.025]), np.log(e), 1)[0] >= 1.0, e


def test_neumann_rows_give_the_mixed_solution(comm):
    """Mixed problem: Dirichlet at y = 0, Eq. (4.85) Neumann elsewhere, exact linear solution."""
    c = create_box_cloud([[0, 1], [0, 1]], [15, 15], smoothing_factor=1.2, perturbation=0.2, seed=3, comm=comm)
    x = c.x[: c.n_owned]
    a = np.array([2.0, -1.0])
    ue = 1.0 + x @ a
    d = c.boundary_mask(["ymin"])[: c.n_owned]
    nm = c.boundary_mask(["xmin", "xmax", "ymax"])[: c.n_owned] & ~d
    op = assemble_isotropic(c, 3.0, "m-sph", dirichlet=d, neumann=nm)
    flux = 3.0 * (c.normal[: c.n_owned] @ a)
    rhs = np.where(d, ue, np.where(nm, flux / c.h[: c.n_owned], 0.0))
    uh = _solve(op, rhs)
    op.destroy()
    assert np.abs(uh - ue).max() < 1e-8


@pytest.mark.parametrize("scheme", ["m-sph", "schwaiger"])
def test_dirichlet_row_scaling_leaves_the_solution_unchanged(comm, scheme):
    c = create_box_cloud([[0, 1], [0, 1]], [15, 15], smoothing_factor=1.2, perturbation=0.2, seed=2, comm=comm)
    x = c.x[: c.n_owned]
    m = 1.0 + 1e3 * (c.x[:, 0] > 0.5)
    d = c.boundary_mask()[: c.n_owned]
    ue = 1 + x[:, 1]
    sols = []
    for dd in (1.0, "auto"):
        op = assemble_isotropic(c, m, scheme, dirichlet=d, dirichlet_diagonal=dd)
        if dd == "auto":
            ai, aj, av = op.A.getValuesCSR()
            assert op.dirichlet_scale > 10.0  # mean diagonal of the scheme rows (mobility up to 1e3)
        sols.append(_solve(op, np.where(d, ue * op.dirichlet_scale, 0.0)))
        op.destroy()
    assert np.abs(sols[0] - sols[1]).max() <= 1e-9 * np.abs(sols[0]).max()


@pytest.mark.parametrize("scheme", ["brookshaw", "brookshaw-corrected", "schwaiger", "m-sph", "m-sph-harmonic"])
@pytest.mark.parametrize("kernel", ["cubic", "quintic", "wendland-c2"])
@pytest.mark.parametrize("dim", [2, 3])
def test_search_fused_into_the_rows_gives_the_rows_of_the_stored_neighbours(comm, scheme, kernel, dim):
    """Without given neighbours the radial schemes search them inside the row kernel; the matrix
    must be the one assembled on find_neighbours' lists, with variable h and mixed boundary rows."""
    from meshless_plugin.cloud import find_neighbours
    from meshless_plugin.kernels import get_kernel

    n = [17, 13] if dim == 2 else [7, 6, 5]
    c = create_box_cloud([[0.0, 1.0]] * dim, n, smoothing_factor=1.3, perturbation=0.2, seed=4, comm=comm)
    c.h[:] *= 1.0 + 0.3 * np.sin(3.0 * c.x[:, 0])  # h is a function of x: owned and ghost copies agree
    m = np.exp(c.x[:, 0] - c.x[:, -1])
    tags = c.boundary_tags[: c.n_owned]
    dirichlet = (tags & 1) != 0  # xmin
    neumann = (tags != 0) & ~dirichlet
    fused = assemble_isotropic(c, m, scheme, kernel, dirichlet=dirichlet, neumann=neumann,
                               allow_zero_rows=True)
    nb = find_neighbours(c, get_kernel(kernel).support)
    stored = assemble_isotropic(c, m, scheme, kernel, dirichlet=dirichlet, neumann=neumann,
                                neighbours=nb, allow_zero_rows=True)
    (ia, ja, va), (ib, jb, vb) = fused.A.getValuesCSR(), stored.A.getValuesCSR()
    assert np.array_equal(ia, ib) and np.array_equal(ja, jb)
    assert np.abs(va - vb).max() <= 1e-13 * np.abs(vb).max()
    assert np.array_equal(fused.neighbours.indices, nb.indices)  # searched again on demand
    fused.destroy()
    stored.destroy()


@pytest.mark.parametrize("scheme", ["brookshaw", "brookshaw-corrected", "schwaiger", "m-sph", "m-sph-harmonic"])
@pytest.mark.parametrize("dim", [1, 2, 3])
def test_radial_row_kernel_equals_the_general_row_kernel(scheme, dim):
    """The lean kernel for the radial gradient (2.31) and the kernel for any gradient definition,
    called directly on the same neighbour lists with gdef = 0, give the same rows."""
    from mpi4py import MPI

    from meshless_plugin.cloud import find_neighbours
    from meshless_plugin.kernels import get_kernel
    from meshless_plugin.operators import _isotropic_jit as jit
    from meshless_plugin.operators.isotropic import ISOTROPIC_SCHEMES

    n = {1: [40], 2: [15, 12], 3: [6, 6, 5]}[dim]
    c = create_box_cloud([[0.0, 1.0]] * dim, n, smoothing_factor=1.4, perturbation=0.25, seed=7,
                         comm=MPI.COMM_SELF)
    c.h[:] *= 1.0 + 0.2 * np.cos(5.0 * c.x[:, 0])
    k = get_kernel("cubic")
    nb = find_neighbours(c, k.support)
    N = c.n_owned
    kind = np.zeros(N, np.int64)
    kind[(c.boundary_tags[:N] & 1) != 0] = 1  # Dirichlet on xmin
    kind[(c.boundary_tags[:N] & 2) != 0] = 2  # Neumann on xmax
    m = np.exp(c.x[:, 0])
    sid, mean, _ = ISOTROPIC_SCHEMES[scheme]
    ip = np.zeros(N + 1, np.int64)
    np.cumsum(np.diff(nb.indptr) + 1, out=ip[1:])
    out = []
    for general in (False, True):
        cols, vals = np.empty(ip[-1], PETSc.IntType), np.empty(ip[-1])
        st, fb, sc = np.zeros(N, np.int64), np.zeros(N, np.int64), np.zeros(N)
        args = (N, c.x, c.volume, c.h, m, c.global_index, nb.indptr, nb.indices, k.kid, k.sigma(dim))
        tail = (sid, mean, kind, c.normal, True, jit.NORM_INVERSE_TRACE, ip, cols, vals, st, fb, sc)
        if general:
            jit.assemble_rows_fused(*args, 0, *tail)
        else:  # split form; on one rank the off-diagonal block is empty
            ip_d, ip_o = np.zeros(N + 1, PETSc.IntType), np.zeros(N + 1, PETSc.IntType)
            empty_i, empty_v = np.empty(0, PETSc.IntType), np.empty(0)
            jit.assemble_rows_radial(*args, *tail[:6], ip_d, cols, vals, ip_o, empty_i, empty_v,
                                     st, fb, sc)
            assert np.array_equal(ip_d, ip) and not ip_o.any()
        out.append((cols, vals, st, fb, sc))
    (ca, va, sa, fa, xa), (cb, vb, sb, fb_, xb) = out
    assert np.array_equal(ca, cb) and np.array_equal(sa, sb) and np.array_equal(fa, fb_)
    assert np.abs(va - vb).max() <= 1e-11 * np.abs(vb).max()
    assert np.allclose(xa, xb, rtol=1e-12)
