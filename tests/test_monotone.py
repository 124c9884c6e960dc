"""The monotone meshless scheme (``mmpfa-monotone``, operators/monotone.py; issue 13, item 3): the
per-row certificate on every row, the maximum principle on strongly anisotropic rotated tensors on
lattices and perturbed clouds, the report of the rows that needed help, and convergence on (4.86)."""

import numpy as np
import pytest
from mpi4py import MPI

from meshless_plugin.cloud import create_box_cloud
from meshless_plugin.operators import LinearProblem, data_range_diagnostics, matrix_diagnostics
from meshless_plugin.operators.monotone import DEFECT_TOL, certify_rows
from meshless_plugin.problems.exact import expression_solution

LU = {"ksp_type": "preonly", "pc_type": "lu"}


def rotated(a, degrees=30.0):
    c, s = np.cos(np.deg2rad(degrees)), np.sin(np.deg2rad(degrees))
    R = np.array([[c, -s], [s, c]])
    return R @ np.diag([a, 1.0]) @ R.T


def step(x):
    return np.where(x[:, 0] + 0.3 * x[:, 1] < 0.5, 1.0, 0.0)


def _solve(n, perturbation, K, scheme="mmpfa-monotone", **kw):
    cloud = create_box_cloud([[0, 1], [0, 1]], [n, n], smoothing_factor=1.3, perturbation=perturbation, seed=2,
                             comm=MPI.COMM_SELF, kernel_support=8.0)
    p = LinearProblem(cloud, K, scheme=scheme, dirichlet="all", petsc_options=LU, **kw)
    u = p.solve(as_function=False)
    return p, u


@pytest.mark.parametrize("perturbation", [0.0, 0.2])
@pytest.mark.parametrize("anisotropy", [1e2, 1e3, 1e4])
def test_certificate_and_maximum_principle(perturbation, anisotropy):
    p, u = _solve(17, perturbation, rotated(anisotropy), dirichlet_values=step)
    op = p.operator
    try:
        cert = certify_rows(op.A, op.row_kind)
        assert cert["n_rows"] == 17 * 17
        assert cert["ok"], {k: v[:5] for k, v in cert.items() if isinstance(v, list) and v}
        # the certificate again, by hand from the matrix diagnostics: all rows M-matrix pattern
        d = matrix_diagnostics(op.A, np.asarray(op.row_kind) == 1)
        assert d["m_matrix_row_fraction"] == 1.0 and d["n_rows_positive_offdiag"] == 0
        assert d["max_row_sum_defect"] < 1e-12
        r = data_range_diagnostics(MPI.COMM_SELF, u, step(p.cloud.x))
        assert r["n_outside_data_range"] == 0 and r["worst_overshoot"] < 1e-12
        # every row that needed help is reported: widened rows used a radius beyond the support,
        # inconsistent rows carry their moment defect
        sch = op.row_kind == 0
        assert op.n_widened == int((op.radius_factor[sch] > 1.0).sum()) > 0
        assert op.n_inconsistent == int((op.moment_defect > DEFECT_TOL).sum())
    finally:
        p.destroy()


def test_scheme_iii_is_not_monotone_there():
    """The case the monotone scheme is for: Scheme III leaves the data range (issue 13)."""
    p, u = _solve(17, 0.0, rotated(1e3), scheme="mmpfa", dirichlet_values=step)
    try:
        assert data_range_diagnostics(MPI.COMM_SELF, u, step(p.cloud.x))["n_outside_data_range"] > 0
    finally:
        p.destroy()


def test_certificate_catches_a_bad_row():
    p, _ = _solve(9, 0.0, np.eye(2), dirichlet_values=step)
    A = p.operator.A
    try:
        r = 40  # an interior row
        cols, vals = A.getRow(r)
        j = int(cols[cols != r][0])
        A.setValue(r, j, 0.5)
        A.assemble()
        cert = certify_rows(A, p.operator.row_kind)
        assert not cert["ok"] and cert["positive_off_diagonal"] == [r] and cert["row_sum_not_zero"] == [r]
    finally:
        p.destroy()


def test_converges_on_4_86_with_order_at_least_one():
    ex = expression_solution("np.exp(x) * np.sin(y) + 1", 2, mobility=[[200.0, 50.0], [50.0, 200.0]])
    errs = []
    for n in (11, 21, 41):
        p, u = _solve(n, 0.2, np.array([[200.0, 50.0], [50.0, 200.0]]), dirichlet_values=ex.u,
                      source=ex.source)
        m = p.operator.row_kind == 0
        x, V = p.cloud.x[: p.cloud.n_owned], p.cloud.volume[: p.cloud.n_owned]
        ue = ex.u(x)
        errs.append(np.sqrt(np.sum((u - ue)[m] ** 2 * V[m]) / np.sum(ue[m] ** 2 * V[m])))
        p.destroy()
    orders = np.log(np.array(errs[:-1]) / np.array(errs[1:])) / np.log(2.0)
    assert np.all(orders >= 1.0), (errs, orders)


def test_neumann_refused():
    cloud = create_box_cloud([[0, 1], [0, 1]], [7, 7], comm=MPI.COMM_SELF)
    x = cloud.x[: cloud.n_owned]
    with pytest.raises(ValueError, match="Neumann"):
        LinearProblem(cloud, 1.0, scheme="mmpfa-monotone", dirichlet=x[:, 0] == 0, neumann=x[:, 0] == 1,
                      neumann_values=0.0, petsc_options=LU).assemble_operator()


def test_distributed_certificate_and_maximum_principle():
    """The same on a cloud split over the ranks (ghost layer as wide as the widest radius)."""
    comm = MPI.COMM_WORLD
    cloud = create_box_cloud([[0, 1], [0, 1]], [15, 15], smoothing_factor=1.3, perturbation=0.2, seed=2, comm=comm,
                             kernel_support=8.0)
    p = LinearProblem(cloud, rotated(1e3), scheme="mmpfa-monotone", dirichlet="all", dirichlet_values=step,
                      petsc_options={"ksp_type": "gmres", "pc_type": "hypre", "ksp_rtol": 1e-12, "ksp_max_it": 500})
    try:
        u = p.solve(as_function=False)
        op = p.operator
        cert = certify_rows(op.A, op.row_kind)
        assert cert["ok"] and cert["n_rows"] == 15 * 15
        r = data_range_diagnostics(comm, u, step(cloud.x[: cloud.n_owned]))
        assert r["n_outside_data_range"] == 0 and r["worst_overshoot"] < 1e-10
        assert op.n_widened > 0
    finally:
        p.destroy()
