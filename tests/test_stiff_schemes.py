"""Operator and solution diagnostics (issue 13, item 4): M-matrix sign pattern, positive off-diagonals,
row-sum defects, the maximum principle of source-free solutions; serially and on 2 ranks, and in the
records of meshless and reference runs."""

import numpy as np
import pytest
from mpi4py import MPI

from meshless_plugin.operators import create_aij, data_range_diagnostics, matrix_diagnostics
from meshless_plugin.problems import parse_scene
from meshless_plugin.problems.runner import run_scene

COMM = MPI.COMM_WORLD


def _split(n):
    """Row range of this rank in an n-row matrix split as PETSc would (first ranks one more)."""
    q, r = divmod(n, COMM.size)
    lo = COMM.rank * q + min(COMM.rank, r)
    return lo, lo + q + (COMM.rank < r)


def _tridiagonal(n, bad_row=None, shift_row=None):
    """The 1D Laplacian (2, -1, -1) with, optionally, one positive off-diagonal (row ``bad_row``: +0.5
    to the right, diagonal 3 so the row sum stays 0) and one row-sum defect (row ``shift_row``: +1
    on the diagonal)."""
    lo, hi = _split(n)
    ip, cols, vals = [0], [], []
    for i in range(lo, hi):
        row = {i: 2.0}
        if i > 0:
            row[i - 1] = -1.0
        if i < n - 1:
            row[i + 1] = -1.0
        if i == bad_row:
            row = {i: 3.0, i - 1: -3.5, i + 1: 0.5}
        if i == shift_row:
            row[i] += 1.0
        for j in sorted(row):
            cols.append(j)
            vals.append(row[j])
        ip.append(len(cols))
    return create_aij(COMM, hi - lo, n, np.array(ip), np.array(cols), np.array(vals)), (lo, hi)


def test_matrix_diagnostics_counts_what_was_built():
    n = 11
    A, (lo, hi) = _tridiagonal(n, bad_row=5, shift_row=8)
    try:
        d = matrix_diagnostics(A)
        assert d["n_rows_checked"] == n
        assert d["m_matrix_row_fraction"] == pytest.approx((n - 1) / n)
        assert d["n_rows_positive_offdiag"] == 1
        assert d["max_positive_offdiag_ratio"] == pytest.approx(0.5 / 3.0)
        assert d["max_offdiag_ratio"] == pytest.approx(3.5 / 3.0)
        # end rows (2, -1) sum to 1/2 of their diagonal; row 8 to 1/3
        assert d["max_row_sum_defect"] == pytest.approx(0.5)
        assert d["n_rows_row_sum_defect"] == 3
        assert d["n_rows_nonpositive_diag"] == 0
        # Dirichlet rows left out: the bad row and the two ends
        mask = np.isin(np.arange(lo, hi), [0, 5, n - 1])
        e = matrix_diagnostics(A, mask)
        assert e["n_rows_checked"] == n - 3
        assert e["m_matrix_row_fraction"] == 1.0 and e["n_rows_positive_offdiag"] == 0
        assert e["n_rows_row_sum_defect"] == 1
        with pytest.raises(ValueError, match="owned rows"):
            matrix_diagnostics(A, np.zeros(hi - lo + 1, bool))
    finally:
        A.destroy()


def test_matrix_diagnostics_same_on_any_rank_count():
    """The numbers of a PETSc-built random sparse matrix against a dense computation of the whole."""
    n = 40
    rng = np.random.default_rng(3)
    dense = np.where(rng.random((n, n)) < 0.15, rng.normal(size=(n, n)), 0.0)
    dense[np.arange(n), np.arange(n)] = np.abs(dense).sum(axis=1) * rng.uniform(0.5, 1.5, n)
    dense[np.arange(0, n, 3), (np.arange(0, n, 3) + 1) % n] = -0.2  # some rows all non-positive off-diag
    lo, hi = _split(n)
    sub = dense[lo:hi]
    ip = np.concatenate([[0], np.cumsum((sub != 0).sum(axis=1))])
    r, c = np.nonzero(sub)
    A = create_aij(COMM, hi - lo, n, ip, c, sub[r, c])
    try:
        d = matrix_diagnostics(A)
    finally:
        A.destroy()
    diag = np.diag(dense)
    off = dense - np.diag(diag)
    pos = (off > 1e-12 * diag[:, None]).any(axis=1)
    assert d["n_rows_positive_offdiag"] == int(pos.sum())
    assert d["m_matrix_row_fraction"] == pytest.approx(1 - pos.mean())
    assert d["max_offdiag_ratio"] == pytest.approx((np.abs(off).max(axis=1) / diag).max())
    assert d["max_row_sum_defect"] == pytest.approx((np.abs(dense.sum(axis=1)) / diag).max())


def test_data_range_diagnostics():
    n = 13
    lo, hi = _split(n)
    u = np.linspace(-0.1, 1.2, n)[lo:hi]  # beyond [0, 1] at both ends
    g = np.array([0.0, 1.0]) if COMM.rank == 0 else np.array([0.5])
    d = data_range_diagnostics(COMM, u, g)
    full = np.linspace(-0.1, 1.2, n)
    assert d["data_min"] == 0.0 and d["data_max"] == 1.0
    assert d["n_outside_data_range"] == int(((full < 0) | (full > 1)).sum())
    assert d["worst_overshoot"] == pytest.approx(0.2)
    inside = data_range_diagnostics(COMM, np.clip(u, 0, 1), g)
    assert inside["n_outside_data_range"] == 0 and inside["worst_overshoot"] == 0.0


def _aniso_scene(scheme, n=21, layout="grid"):
    """q = 0, anisotropy 1e3 rotated 30 degrees, data in [0, 1] (the issue's monotonicity case)."""
    c, s = np.cos(np.pi / 6), np.sin(np.pi / 6)
    R = np.array([[c, -s], [s, c]])
    K = R @ np.diag([1e3, 1.0]) @ R.T
    return parse_scene({
        "name": "aniso_mp", "task": "solve", "domain": {"box": [[0.0, 1.0], [0.0, 1.0]]},
        "particles": {"layout": layout, "n": [n, n], "smoothing_factor": 1.3},
        "physics": {"permeability": K.tolist(), "source": 0.0},
        "boundary": {"dirichlet": "all", "dirichlet_value": "np.where(x + 0.3 * y < 0.5, 1.0, 0.0)"},
        "method": {"scheme": scheme},
        "solver": {"ksp_type": "preonly", "pc_type": "lu"} if COMM.size == 1 else
        {"ksp_type": "gmres", "pc_type": "jacobi", "ksp_rtol": 1e-12, "ksp_max_it": 5000}})


@pytest.mark.parametrize("scheme", ["mmpfa", "tpfa", "mpfa-o"])
def test_records_carry_the_diagnostics(scheme):
    res = run_scene(_aniso_scene(scheme, layout="cells" if scheme != "mmpfa" else "grid"))
    d = res.record["diagnostics"]
    for key in ("m_matrix_row_fraction", "n_rows_positive_offdiag", "max_row_sum_defect",
                "n_outside_data_range", "worst_overshoot", "data_min", "data_max"):
        assert key in d, key
    assert d["data_min"] == 0.0 and d["data_max"] == 1.0
    u = np.concatenate(COMM.allgather(np.asarray(res.solution)))
    assert d["n_outside_data_range"] == int(((u < -1e-9) | (u > 1 + 1e-9)).sum())
    assert d["worst_overshoot"] == pytest.approx(max(0.0, -u.min(), u.max() - 1.0), abs=1e-14)
    if scheme == "tpfa":  # a two-point flux scheme is an M-matrix and monotone
        assert d["m_matrix_row_fraction"] == 1.0 and d["n_outside_data_range"] == 0
    if scheme == "mmpfa":  # Scheme III is not monotone here: the diagnostics must see it
        assert d["n_rows_positive_offdiag"] > 0 and d["n_outside_data_range"] > 0
        assert "n_repaired" in d


def test_no_data_range_with_a_source():
    sc = _aniso_scene("tpfa", layout="cells")
    sc.physics["source"] = 1.0
    d = run_scene(sc).record["diagnostics"]
    assert "n_outside_data_range" not in d and "m_matrix_row_fraction" in d


# --- self-diagnosing Scheme III (issue 13, item 1) ------------------------------------------------------

def _cells_problem(nx, ny, repair):
    """The issue's case: ``cells`` layout, f = 1.3, the variable tensor of (4.87); one rank."""
    from meshless_plugin.operators import assemble_mmpfa
    from meshless_plugin.problems.build import build_cloud
    from meshless_plugin.problems.permeability import permeability_at_particles

    sc = parse_scene({
        "name": "cells_4_87", "task": "solve", "domain": {"box": [[0.0, 1.0], [0.0, 1.0]]},
        "particles": {"layout": "cells", "n": [nx, ny], "smoothing_factor": 1.3},
        "physics": {"permeability": [["10 + (x+2)**2 + y**2", "2 + 2*np.sin(x*y)"],
                                     ["2 + 2*np.sin(x*y)", "2"]]},
        "exact": {"solution": "np.sin(x) * np.exp(y) + 2"}, "boundary": {"dirichlet": "all"},
        "method": {"scheme": "mmpfa"}, "solver": {"ksp_type": "preonly", "pc_type": "lu"}})
    cloud = build_cloud(sc, MPI.COMM_SELF)
    n = cloud.n_owned
    cell = np.asarray(cloud.fields["is_cell"][:n], bool)
    K = permeability_at_particles(sc, cloud)
    return sc, cloud, assemble_mmpfa(cloud, K, dirichlet=~cell, repair=repair), cell


@pytest.mark.skipif(COMM.size > 1, reason="one-rank matrices compared row by row")
def test_scheme_iii_repairs_the_unsafe_corner_row():
    from meshless_plugin.operators.diagnostics import row_sign_diagnostics
    from meshless_plugin.operators.mmpfa import RATIO_MAX

    _, cloud, bad, cell = _cells_problem(40, 30, repair=False)
    _, _, good, _ = _cells_problem(40, 30, repair=True)
    try:
        n = cloud.n_owned
        d0 = row_sign_diagnostics(*bad.A.getValuesCSR(), np.arange(n))
        d1 = row_sign_diagnostics(*good.A.getValuesCSR(), np.arange(n))
        unsafe = cell & ~(d0["offdiag_ratio"] <= RATIO_MAX)
        assert unsafe.sum() >= 1  # the corner row: off-diagonal 1.2 times its diagonal
        assert good.n_repaired == int(unsafe.sum()) and good.repair_reasons["offdiag_ratio"] == int(unsafe.sum())
        assert bad.n_repaired == 0
        # the repaired rows: M-matrix sign pattern, zero row sum, and every other row unchanged
        assert d1["m_pattern"][unsafe].all() and np.all(d1["row_sum_defect"][unsafe] < 1e-10)
        assert np.all(d1["offdiag_ratio"][cell] <= RATIO_MAX)
        import scipy.sparse as sp

        M0, M1 = (sp.csr_matrix((v, j, i), shape=(n, n)) for i, j, v in (bad.A.getValuesCSR(), good.A.getValuesCSR()))
        diff = abs(M1 - M0).max(axis=1).toarray().ravel()
        assert np.all(diff[~unsafe] == 0.0) and np.all(diff[unsafe] > 0)
        # the repaired row is consistent: on u = x^2 + x y (H = [[2, 1], [1, 0]]) it gives
        # -div(K grad u) = -(K:H + div K . grad u) up to O(h) (div K from least squares)
        x = cloud.x[:n]
        u = x[:, 0] ** 2 + x[:, 0] * x[:, 1]
        for I in np.flatnonzero(unsafe):
            X, Y = x[I]
            K = np.array([[10 + (X + 2) ** 2 + Y ** 2, 2 + 2 * np.sin(X * Y)], [2 + 2 * np.sin(X * Y), 2.0]])
            divK = np.array([2 * (X + 2) + 2 * X * np.cos(X * Y), 2 * Y * np.cos(X * Y)])
            exact = -(np.sum(K * np.array([[2.0, 1.0], [1.0, 0.0]])) + divK @ np.array([2 * X + Y, X]))
            assert abs((M1 @ u)[I] - exact) < 0.05 * abs(exact), ((M1 @ u)[I], exact, (M0 @ u)[I])
    finally:
        bad.destroy()
        good.destroy()


def test_record_counts_repaired_rows():
    sc, *_ = _cells_problem(40, 30, repair=True)
    d = run_scene(sc).record["diagnostics"]
    assert d["n_repaired"] == 1 and d["max_offdiag_ratio"] <= 1.0
