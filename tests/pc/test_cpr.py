"""CPRPC (Algorithm 1, quasi-IMPES (5.2)-(5.4)): field checks, odd per-rank splits, contiguous ordering
in parallel, cell data handed on to a Python pressure PC; and a Python PC's own error message reaching
the caller (issue 12, item 5). Every test runs serially and on 2 ranks."""

import numpy as np
import pytest
import scipy.sparse as sp
from mpi4py import MPI
from petsc4py import PETSc

from meshless_plugin._parallel import local_csr, mat_from_local_csr, ownership_range
from meshless_plugin.pc import get_appctx, python_pc_errors, quasi_impes_pressure_matrix, set_appctx
from meshless_plugin.pc.cpr import check_fields, field_index_sets
from meshless_plugin.problems.benchmarks import create_islands_problem

comm = MPI.COMM_WORLD


def global_block(pr, ordering, coupling=0.1):
    """The whole pressure-saturation system (5.1) of ``pr`` as scipy CSR (every rank), cell ``i``'s
    unknowns at rows ``2i, 2i+1`` (interlaced) or ``i, N+i`` (contiguous):
    ``A_pp = T, A_ps = c D, A_sp = -c T, A_ss = D + T/10``."""
    T = sp.vstack(comm.allgather(local_csr(pr.A))).tocsr()
    d = T.diagonal()
    D = sp.diags(d)
    blocks = [[T, coupling * D], [-coupling * T, D + 0.1 * T]]
    M = sp.bmat(blocks, format="csr")  # contiguous
    N = T.shape[0]
    if ordering == "interlaced":
        perm = np.empty(2 * N, dtype=np.int64)
        perm[0::2], perm[1::2] = np.arange(N), N + np.arange(N)
        M = M[perm][:, perm].tocsr()
    return M


def distributed(M):
    """PETSc's default contiguous row split of the global CSR ``M``."""
    r0, r1 = ownership_range(M.shape[0], comm)
    return mat_from_local_csr(M[r0:r1], M.shape[0], comm)


def cpr_solve(A, options, data=None, prefix="cpr_t_", rtol=1e-8):
    opts = PETSc.Options()
    full = {"pc_type": "python", "pc_python_type": "meshless_plugin.pc.CPRPC", **options}
    for k, v in full.items():
        opts[prefix + k] = v
    ksp = PETSc.KSP().create(comm=A.getComm())
    ksp.setOptionsPrefix(prefix)
    ksp.setOperators(A)
    ksp.setType("fgmres")
    ksp.setTolerances(rtol=rtol, max_it=200)
    if data:
        set_appctx(ksp.getPC(), **data)
    ksp.setFromOptions()
    b, x = A.createVecLeft(), A.createVecRight()
    b.setRandom()
    try:
        with python_pc_errors():
            ksp.solve(b, x)
        r = b.duplicate()
        A.mult(x, r)
        r.aypx(-1.0, b)
        rel = r.norm() / b.norm()
        r.destroy()
        return ksp, ksp.getIterationNumber(), ksp.getConvergedReason(), rel
    finally:
        for k in full:
            opts.delValue(prefix + k)
        b.destroy()
        x.destroy()


@pytest.fixture(scope="module")
def odd():
    """25 x 25 = 625 cells: 1250 rows, split 625 / 625 on 2 ranks, so rank 0 owns a cell's pressure
    whose secondary unknown rank 1 owns (the 'array size 1250 incompatible with vector local size
    1251' case of issue 12 at 2501 cells)."""
    pr = create_islands_problem(25, 1e2, comm)
    yield pr
    pr.destroy()


@pytest.mark.parametrize("ordering", ["interlaced", "contiguous"])
def test_odd_split_and_contiguous_converge(odd, ordering):
    """Interlaced with an odd cell count per rank and contiguous ordering (all pressures on the first
    rank(s)) give the same iterations as serially and a small residual."""
    A = distributed(global_block(odd, ordering))
    if comm.size == 2 and ordering == "interlaced":
        r0, r1 = A.getOwnershipRange()
        assert (r1 - r0) % 2 == 1  # the odd split is really exercised
    ksp, its, reason, rel = cpr_solve(A, {"cpr_ordering": ordering}, prefix=f"cpr_{ordering[0]}_")
    assert reason > 0 and its <= 40, (ordering, its, reason)
    assert rel <= 1e-7
    ksp.destroy()
    A.destroy()


def test_interlaced_and_contiguous_agree(odd):
    """The pressure matrix (5.4) is the same for both orderings (cell by cell)."""
    App = {}
    for ordering in ("interlaced", "contiguous"):
        A = distributed(global_block(odd, ordering))
        is_p, is_s = field_index_sets(A, ordering)
        M, q = quasi_impes_pressure_matrix(A, is_p, is_s)
        App[ordering] = sp.vstack(comm.allgather(local_csr(M))).tocsr()
        for o in (A, is_p, is_s, M, q):
            o.destroy()
    assert abs(App["interlaced"] - App["contiguous"]).max() <= 1e-12 * abs(App["interlaced"]).max()


def test_fields_refused_with_the_fix_named(odd):
    A = distributed(global_block(odd, "interlaced"))
    r0, r1 = A.getOwnershipRange()
    rows = np.arange(r0, r1, dtype=PETSc.IntType)
    is_p = PETSc.IS().createGeneral(rows[rows % 2 == 0], comm=comm)
    is_all = PETSc.IS().createGeneral(rows, comm=comm)
    with pytest.raises(ValueError, match="one secondary unknown per cell"):
        check_fields(A, is_p, is_all)  # sizes differ
    other = (rows + (r1 - r0)) % A.getSize()[0] if comm.size > 1 else rows + A.getSize()[0]
    is_far = PETSc.IS().createGeneral(other[other % 2 == 1].astype(PETSc.IntType), comm=comm)
    with pytest.raises(ValueError, match="does not own"):
        check_fields(A, is_p, is_far)
    with pytest.raises(ValueError, match="overlap"):
        check_fields(A, is_p, is_p)
    with pytest.raises(ValueError, match="-cpr_block_size 2"):
        field_index_sets(A, "interlaced", 3)
    with pytest.raises(ValueError, match="interlaced or contiguous"):
        field_index_sets(A, "striped")
    # the same refusals through the options database reach the caller with their own message
    with pytest.raises(ValueError, match="-cpr_block_size 2"):
        cpr_solve(A, {"cpr_block_size": 3}, prefix="cpr_bs_")
    for o in (A, is_p, is_all, is_far):
        o.destroy()


def test_labels_and_coefficient_reach_a_python_pressure_pc(odd):
    """Coordinates, labels and coefficient given per owned row of the block matrix reach the
    pressure-stage DeflationPC (physics space: it needs the labels) as one row per owned pressure."""
    A = distributed(global_block(odd, "interlaced"))
    r0, r1 = A.getOwnershipRange()
    cells = np.arange(r0, r1) // 2
    lab_all = np.concatenate(comm.allgather(odd.labels))
    K_all = np.concatenate(comm.allgather(odd.K))
    X_all = np.vstack(comm.allgather(odd.coordinates))
    data = {"labels": lab_all[cells], "coefficient": K_all[cells], "coordinates": X_all[cells]}
    options = {"cpr_pressure_pc_type": "python",
               "cpr_pressure_pc_python_type": "meshless_plugin.pc.DeflationPC",
               "cpr_pressure_deflation_space": "physics"}
    ksp, its, reason, rel = cpr_solve(A, options, data=data, prefix="cpr_l_")
    assert reason > 0 and its <= 60, (its, reason)
    ctx = ksp.getPC().getPythonContext()
    p_cells = ctx._is_p.getIndices() // 2
    for key, full in (("labels", lab_all), ("coefficient", K_all), ("coordinates", X_all)):
        got = get_appctx(ctx._ppc, key)
        assert got is not None and np.array_equal(got, full[p_cells]), key
    ksp.destroy()
    # without labels the physics space refuses, and says so (not only 'error code -1')
    with pytest.raises(ValueError, match="labels"):
        cpr_solve(A, options, data={"coordinates": data["coordinates"]}, prefix="cpr_nl_")
    with pytest.raises(ValueError, match="one per owned pressure unknown"):
        cpr_solve(A, options, data={"labels": data["labels"][:-1]}, prefix="cpr_bad_")
    A.destroy()


class _Fails:
    """A Python PC whose set-up raises (a user error inside a PC)."""

    def setUp(self, pc):
        raise RuntimeError("the inner PC's own message")

    def apply(self, pc, x, y):
        x.copy(y)


def test_python_error_reaches_the_caller(odd):
    """An exception inside our PCs (nested: a MultiscalePC without coordinates as CPR's pressure
    stage) and inside any Python PC reaches the caller as itself, not as PETSc's 'error code -1'."""
    A = distributed(global_block(odd, "interlaced"))
    options = {"cpr_pressure_pc_type": "python",
               "cpr_pressure_pc_python_type": "meshless_plugin.pc.MultiscalePC"}
    with pytest.raises(ValueError, match="needs the fine-point coordinates") as info:
        cpr_solve(A, options, prefix="cpr_e_")
    assert any("PCSetUp" in n for n in getattr(info.value, "__notes__", []))
    ksp = PETSc.KSP().create(comm=comm)
    ksp.setOperators(odd.A)
    ksp.getPC().setType("python")
    ksp.getPC().setPythonContext(_Fails())
    b, x = odd.A.createVecs()
    with pytest.raises(RuntimeError, match="the inner PC's own message"):
        with python_pc_errors():
            ksp.solve(b, x)
    with pytest.raises(PETSc.Error):  # a PETSc error without a Python cause stays a PETSc error
        with python_pc_errors():
            odd.A.mult(A.createVecRight(), x)
    for o in (ksp, b, x, A):
        o.destroy()
