"""The fused Scheme III assembly (issue 11, item 6): same matrices as before, and the 3D timing script runs.

``tests/data/mmpfa_reference_matrices.npz`` holds small matrices assembled by the OLD code path
(``operators/mmpfa.py`` and ``operators/_tensor_jit.py`` of commit b658349: two-point rows in numba, then
``A += -D (K_o G)`` with PETSc's ``matMult`` and ``axpy``), written by
``python tests/test_scheme3_3d_speed_smoke.py --write tests/data/mmpfa_reference_matrices.npz`` before the
assembly was rewritten (do not regenerate it with today's code: it is the old code's record). The tests
compare today's assembly with them (serial and on 2 ranks, matched by
particle coordinates) and with invariants that do not depend on the saved data: exactness of Scheme III
on linear fields for a constant full tensor, zero row sums of the scheme rows, and the product
``-D (K_o G)`` built independently here with dense numpy from the gradient operator.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from mpi4py import MPI

from meshless_plugin._parallel import gather_dense
from meshless_plugin.cloud import create_box_cloud
from meshless_plugin.kernels import get_kernel
from meshless_plugin.operators import assemble_mmpfa
from meshless_plugin.problems.permeability import tensor_4_87

ROOT = Path(__file__).resolve().parents[1]
DATA = ROOT / "tests" / "data" / "mmpfa_reference_matrices.npz"
SCRIPT = ROOT / "comparisons" / "darcy" / "scheme3_assembly_3d.py"


#: name -> (dim, n per side, perturbation, assemble_mmpfa keywords, boundary: "dirichlet" | "mixed")
CASES = {
    "iii_3d": (3, 5, 0.0, {}, "dirichlet"),
    "iii_3d_mixed": (3, 5, 0.0, {}, "mixed"),
    "iii_3d_perturbed": (3, 5, 0.25, {}, "dirichlet"),
    "iii_3d_thesis_arith": (3, 5, 0.0, {"diagonal_part": "thesis", "diagonal_mean": "arithmetic"}, "dirichlet"),
    "div_3d": (3, 5, 0.0, {"scheme": "mmpfa-divergence"}, "mixed"),
    "ii_3d": (3, 5, 0.0, {"scheme": "mmpfa-scheme-ii"}, "dirichlet"),
    "iii_2d": (2, 9, 0.0, {}, "dirichlet"),
    "iii_2d_perturbed_mixed": (2, 9, 0.2, {}, "mixed"),
}


def boundary_masks(cloud, bc: str):
    """Dirichlet and Neumann masks of the owned particles: all sides Dirichlet, or x sides Dirichlet
    and the rest Neumann (``bc = "mixed"``)."""
    no = cloud.n_owned
    if bc == "dirichlet":
        return cloud.boundary_mask("all")[:no], None
    dm = cloud.boundary_mask(["xmin", "xmax"])[:no]
    return dm, cloud.boundary_mask("all")[:no] & ~dm


def build(name: str, comm=MPI.COMM_WORLD):
    """(cloud, operator) of a case."""
    dim, n, pert, kw, bc = CASES[name]
    cloud = create_box_cloud([[0.0, 1.0]] * dim, [n] * dim, smoothing_factor=1.3, perturbation=pert, seed=3,
                             kernel_support=get_kernel("cubic").support, comm=comm)
    dm, nm = boundary_masks(cloud, bc)
    op = assemble_mmpfa(cloud, tensor_4_87(cloud.x), dirichlet=dm, neumann=nm, dirichlet_diagonal="auto", **kw)
    return cloud, op


def gathered(cloud, op):
    """Dense matrix and the coordinates of its rows (global order), on every rank."""
    A = gather_dense(op.A)
    n = cloud.n_owned
    gi = np.concatenate(cloud.comm.allgather(np.asarray(cloud.global_index[:n])))
    xs = np.concatenate(cloud.comm.allgather(cloud.x[:n]))
    X = np.empty_like(xs)
    X[gi] = xs
    return A, X


def _order(X):
    return np.lexsort(np.round(X, 10).T[::-1])


def _write(path: Path) -> None:
    out = {}
    for name in CASES:
        cloud, op = build(name, MPI.COMM_SELF)
        A, X = gathered(cloud, op)
        out[f"{name}__A"] = A
        out[f"{name}__x"] = X
        out[f"{name}__nnz"] = np.array(op.nnz)
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(path.name + ".tmp.npz")
    np.savez_compressed(tmp, **out)
    os.replace(tmp, path)


@pytest.mark.parametrize("name", list(CASES))
def test_matrix_equals_the_old_assembly(name):
    ref = np.load(DATA)
    cloud, op = build(name)
    A, X = gathered(cloud, op)
    A0, X0 = ref[f"{name}__A"], ref[f"{name}__x"]
    assert A.shape == A0.shape
    p, p0 = _order(X), _order(X0)
    np.testing.assert_allclose(X[p], X0[p0], atol=1e-12)
    # bring both to coordinate order
    B = A[np.ix_(p, p)]
    B0 = A0[np.ix_(p0, p0)]
    err = np.abs(B - B0).max() / np.abs(B0).max()
    # perturbed clouds: the row systems of (4.69) amplify round-off; noise of 1 ulp in K alone moves
    # the OLD code's matrix by 2.7e-13 (iii_2d_perturbed_mixed) and 2.2e-14 (iii_3d_perturbed)
    tol = 1e-11 if CASES[name][2] > 0 else 1e-12
    assert err <= tol, f"{name}: max|A - A_old| / max|A_old| = {err:.3e}"
    # the stored pattern too (PETSc's product kept structural zeros in the boundary rows' two-ring)
    assert op.nnz == int(ref[f"{name}__nnz"])
    # no row of these clouds is repaired (mmpfa.repair_rows): every row is compared with the old code
    assert op.n_repaired == 0, op.repair_reasons
    # no value moved into or out of the pattern beyond round-off
    assert np.array_equal(np.abs(B) > 1e-12 * np.abs(B0).max(), np.abs(B0) > 1e-12 * np.abs(B0).max())
    op.destroy()


def _scheme_rows(cloud, op, X):
    kind = np.concatenate(cloud.comm.allgather(np.asarray(op.row_kind)))
    gi = np.concatenate(cloud.comm.allgather(np.asarray(cloud.global_index[: cloud.n_owned])))
    k = np.empty_like(kind)
    k[gi] = kind
    return k == 0


@pytest.mark.parametrize("dim", [2, 3])
def test_scheme_iii_is_exact_for_linear_fields_with_a_constant_full_tensor(dim):
    """Consistency of Scheme III (Eqs. (4.69)-(4.72)): -div(K grad u) = 0 for linear u, constant K."""
    n = 6 if dim == 3 else 10
    cloud = create_box_cloud([[0.0, 1.0]] * dim, [n] * dim, smoothing_factor=1.3,
                             kernel_support=get_kernel("cubic").support, comm=MPI.COMM_WORLD)
    K = tensor_4_87(np.full((1, dim), 0.4))[0]
    dm = cloud.boundary_mask("all")[: cloud.n_owned]
    op = assemble_mmpfa(cloud, K, dirichlet=dm)
    A, X = gathered(cloud, op)
    sch = _scheme_rows(cloud, op, X)
    assert sch.sum() > 0
    rowsum = A @ np.ones(len(X))
    assert np.abs(rowsum[sch]).max() <= 1e-10 * np.abs(A).max()
    for c in ([1.0, 0.0, 0.0], [0.3, -2.0, 0.7]):
        u = X @ np.asarray(c[:dim]) + 1.5
        res = A @ u
        assert np.abs(res[sch]).max() <= 1e-9 * np.abs(A).max() * np.abs(u).max()
    # a quadratic is not in the kernel of the operator: the test can fail
    q = (A @ (X[:, 0] ** 2))[sch]
    assert np.abs(q).max() > 1e-3
    op.destroy()


def _dense_gradient(cloud):
    """The corrected-gradient operator (4.72) as a dense (n, dim, n) array, row by row from
    :mod:`meshless_plugin.kernels.rows` (serial cloud): ``(G u)_{I,a} = sum_J G[I, a, J] u_J``."""
    from meshless_plugin.cloud import find_neighbours
    from meshless_plugin.kernels import gradient_id, rows

    k = get_kernel("cubic")
    nb = find_neighbours(cloud, k.support)
    n, dim = cloud.n_owned, cloud.dim
    G = np.zeros((n, dim, n))
    m = int(np.diff(nb.indptr).max())
    dx, r, w, g, gs = (np.zeros((m, dim)), np.zeros(m), np.zeros(m), np.zeros((m, dim)), np.zeros((m, dim)))
    C, N, Nt, Gam, Gs = np.zeros((dim, dim)), np.zeros(dim), np.zeros(dim), np.zeros((dim, dim)), np.zeros((dim, dim))
    for I in range(n):
        a = nb.indptr[I]
        cnt = rows.row_gradients(I, cloud.x, cloud.volume, cloud.h, nb.indptr, nb.indices, k.kid, k.sigma(dim),
                                 gradient_id("standard"), dx, r, w, g)
        rows.correction_matrix(cnt, a, nb.indices, cloud.volume, dx, g, C)
        rows.row_tensors(cnt, a, nb.indices, cloud.volume, dx, r, g, C, gs, N, Nt, Gam, Gs)
        for kk in range(cnt):
            J = nb.indices[a + kk]
            G[I, :, J] += cloud.volume[J] * gs[kk]
            G[I, :, I] -= cloud.volume[J] * gs[kk]
    return G


@pytest.mark.parametrize("name", ["iii_3d", "iii_3d_perturbed", "iii_2d_perturbed_mixed"])
def test_off_diagonal_part_equals_a_dense_product(name):
    """Scheme III rows: A(K) - A(K_d) == -D (K_o G) (Eqs. (4.66), (4.71)-(4.72)), with the gradient
    operator G built densely here and D = G's values on the scheme rows (transposed blocks)."""
    dim, n, pert, kw, bc = CASES[name]
    assert kw == {}
    cloud, op = build(name, MPI.COMM_SELF)
    A, _ = gathered(cloud, op)
    sch = np.asarray(op.row_kind) == 0
    Kf = tensor_4_87(cloud.x)
    Kd = np.zeros_like(Kf)
    for p in range(dim):
        Kd[:, p, p] = Kf[:, p, p]
    dm, nm = boundary_masks(cloud, bc)
    op_d = assemble_mmpfa(cloud, Kd, dirichlet=dm, neumann=nm, dirichlet_diagonal="auto")
    A_d, _ = gathered(cloud, op_d)
    G = _dense_gradient(cloud)
    H = np.einsum("jab,jbk->jak", Kf - Kd, G)  # rows (J, a) of K_o G
    prod = np.einsum("iaj,jak->ik", G, H)  # sum_{J,a} D[I, (J, a)] H[(J, a), :], D[I, (J, a)] = G[I, a, J]
    ref = A_d[sch] - prod[sch]
    err = np.abs(A[sch] - ref).max() / np.abs(ref).max()
    assert err <= 1e-12, err
    # the off-diagonal product is not negligible here: the comparison can fail
    assert np.abs(prod[sch]).max() > 1e-3 * np.abs(ref).max()
    op.destroy()
    op_d.destroy()


def test_script_runs_at_a_tiny_size(tmp_path):
    """The comparison script (one process): both assemblies timed, ratio printed, JSON written."""
    if MPI.COMM_WORLD.size > 1:
        pytest.skip("the script is started as its own serial process")
    env = dict(os.environ)
    env["PYTHONPATH"] = str(ROOT) + os.pathsep + env.get("PYTHONPATH", "")
    res = subprocess.run([sys.executable, str(SCRIPT), "--n", "6", "--repeat", "2", "--out", str(tmp_path)],
                         capture_output=True, text=True, timeout=600, env=env, cwd=tmp_path)
    assert res.returncode == 0, res.stderr[-3000:]
    assert "Scheme III / MPFA-O" in res.stdout
    files = list(tmp_path.glob("scheme3_assembly_3d_n6*.json"))
    assert len(files) == 1, files
    rec = json.loads(files[0].read_text())
    assert rec["n"] == 6 and rec["unknowns"] == 216
    for key in ("scheme_iii", "mpfa_o"):
        t = rec[key]["times"]
        assert len(t) == 2 and all(v > 0 for v in t)
        assert rec[key]["min"] == min(t)
    assert rec["ratio_min"] == pytest.approx(rec["scheme_iii"]["min"] / rec["mpfa_o"]["min"])
    assert not list(tmp_path.glob("*.tmp*"))


if __name__ == "__main__":
    if len(sys.argv) == 3 and sys.argv[1] == "--write":
        _write(Path(sys.argv[2]))
    else:
        sys.exit("usage: python tests/test_scheme3_3d_speed_smoke.py --write PATH.npz")
