"""DeflationPC over a sequence of matrices: lagged and reused inner set-up, the cheap application."""

import numpy as np
import pytest
from mpi4py import MPI
from petsc4py import PETSc

from meshless_plugin._parallel import local_csr, mat_from_local_csr
from meshless_plugin.pc import DeflationPC, physics_vectors
from meshless_plugin.problems.benchmarks import create_islands_problem, impes_mobility_sequence

comm = MPI.COMM_WORLD


@pytest.fixture(scope="module")
def sequence():
    """Three 32 x 32 islands matrices (contrast 1e6) along a moving water front, same pattern."""
    pr = create_islands_problem(32, 1e6, comm)
    allx = np.concatenate(comm.allgather(pr.coordinates[:, 0]))
    r0 = pr.A.getOwnershipRange()[0]
    nloc = pr.A.getLocalSize()[0]
    mobs = impes_mobility_sequence(allx[:, None], 6, length=float(allx.max()))[1:4]
    seq = [create_islands_problem(32, 1e6, comm, mobility=m) for m in mobs]
    assert all(q.A.getOwnershipRange()[0] == r0 and q.A.getLocalSize()[0] == nloc for q in seq)
    yield pr, seq
    pr.destroy()
    for q in seq:
        q.destroy()


def _ksp(A, ctx, options, prefix):
    opts = PETSc.Options()
    for k, v in options.items():
        opts[prefix + k] = v
    ksp = PETSc.KSP().create(comm=A.getComm())
    ksp.setOptionsPrefix(prefix)
    ksp.setType("cg")
    ksp.setNormType(PETSc.KSP.NormType.UNPRECONDITIONED)
    ksp.setTolerances(rtol=1e-8, max_it=300)
    pc = ksp.getPC()
    pc.setType("python")
    pc.setPythonContext(ctx)
    ksp.setFromOptions()
    return ksp, lambda: [opts.delValue(prefix + k) for k in options]


def _explicit(ctx, A, x, variant):
    """The deflated operator written with products with ``A`` (Eqs. (5.18), (5.20), (5.23))."""
    Z, E = ctx._Z, ctx._E
    cz, cy = E.createVecs()

    def Q(r, out):
        Z.multTranspose(r, cz)
        ctx._coarse.solve(cz, cy)
        Z.mult(cy, out)

    q, w, t, y = x.duplicate(), x.duplicate(), x.duplicate(), x.duplicate()
    if variant == "bnn":
        Q(x, q)
        A.mult(q, w)
        w.aypx(-1.0, x)  # P_2 x
        ctx._inner.apply(w, t)
    else:  # adef2
        ctx._inner.apply(x, t)
    A.mult(t, w)
    w.aypx(-1.0, x)
    Q(w, y)
    y.axpy(1.0, t)
    for v in (q, w, t, cz, cy):
        v.destroy()
    return y


def _nonsymmetric(A):
    """``A`` plus an upwind-like coupling to the next row: no longer symmetric."""
    A = A.copy()
    r0, r1 = A.getOwnershipRange()
    N = A.getSize()[0]
    d = A.getDiagonal().getArray().copy()
    A.setOption(PETSc.Mat.Option.NEW_NONZERO_ALLOCATION_ERR, False)
    A.setOption(PETSc.Mat.Option.SYMMETRY_ETERNAL, False)
    A.setOption(PETSc.Mat.Option.SYMMETRIC, False)
    for i in range(r0, min(r1, N - 1)):
        A.setValue(i, i + 1, -1e-3 * abs(d[i - r0]), addv=PETSc.InsertMode.ADD_VALUES)
    A.assemble()
    return A


@pytest.mark.parametrize("variant", ["bnn", "adef2"])
@pytest.mark.parametrize("symmetric", [True, False])
def test_application_without_products_with_A(sequence, variant, symmetric):
    """``apply`` uses ``(A^T Z)^T t`` for ``Z^T A t``: the same as the explicit formula, also when
    ``A`` is not symmetric (then ``A^T Z`` is formed and kept). The TPFA matrix says it is
    symmetric (``MAT_SYMMETRIC``); the perturbed one says it is not."""
    pr, _ = sequence
    A = _nonsymmetric(pr.A) if not symmetric else pr.A.copy()  # an upwind-like perturbation
    Z = physics_vectors(pr.labels, comm)
    ctx = DeflationPC(Z=Z, variant=variant)
    ksp, clean = _ksp(A, ctx, {"deflation_pc_type": "jacobi"}, f"ap{variant}{int(symmetric)}_")
    ksp.setOperators(A)
    ksp.setUp()
    assert ctx.symmetric is symmetric
    x = A.createVecLeft()
    x.setArray(np.random.default_rng(comm.rank).random(x.getLocalSize()))
    y = x.duplicate()
    ksp.getPC().apply(x, y)
    ref = _explicit(ctx, A, x, variant)
    ref.axpy(-1.0, y)
    assert ref.norm() <= 1e-10 * y.norm()
    clean()
    for o in (ksp, A, Z, x, y, ref):
        o.destroy()


@pytest.mark.parametrize("in_place", [False, True])
@pytest.mark.parametrize("lag, builds", [(1, 4), (2, 2), (0, 1)])
def test_inner_lag(sequence, lag, builds, in_place):
    """``-deflation_inner_lag k`` sets the inner PC up on every k-th matrix only (0: the first),
    also when the caller refills one matrix in place (then PCApply would otherwise redo the inner
    set-up); every solve converges and ``E = Z^T A Z`` follows the current matrix."""
    pr, seq = sequence
    ctx = DeflationPC(labels=pr.labels)
    ksp, clean = _ksp(pr.A, ctx, {"deflation_space": "physics", "deflation_pc_type": "hypre",
                                  "deflation_inner_lag": lag}, f"lag{lag}{int(in_place)}_")
    x = pr.b.duplicate()
    B = pr.A.copy()
    u, v, v0 = pr.b.duplicate(), pr.b.duplicate(), None
    u.setArray(np.random.default_rng(comm.rank).random(u.getLocalSize()))
    for Ak in [pr.A] + [q.A for q in seq]:
        if in_place:
            Ak.copy(B, PETSc.Mat.Structure.SAME_NONZERO_PATTERN)
            A = B
        else:
            A = Ak
        ksp.setOperators(A)
        ksp.solve(pr.b, x)
        ctx._inner.apply(u, v)  # M^{-1} u: unchanged while the inner PC is lagged
        if v0 is None or ctx._since_inner == 0:
            v0 = v.copy()
        else:
            assert v.equal(v0), "the lagged inner PC was set up again"
        assert ksp.getConvergedReason() > 0
        # the coarse matrix is that of the current operator
        E = A.PtAP(ctx._Z)
        E.axpy(-1.0, ctx._E)
        assert E.norm() <= 1e-12 * ctx._E.norm()
        E.destroy()
    assert ctx.inner_builds == builds and ctx.space_builds == 1 and ctx.setup_count == 4
    clean()
    for o in (ksp, x, B, u, v, v0):
        o.destroy()


def test_inner_gamg_reuses_its_hierarchy(sequence):
    """With GAMG as inner PC the PC keeps a private copy of the operator once the caller passes a
    new Mat, refilled per matrix, so ``-pc_gamg_reuse_interpolation`` sees one matrix with one
    pattern although the caller passes a new Mat each time; the copy holds the current values."""
    pr, seq = sequence
    ctx = DeflationPC(labels=pr.labels)
    ksp, clean = _ksp(pr.A, ctx, {"deflation_space": "physics", "deflation_pc_type": "gamg",
                                  "deflation_pc_gamg_threshold": 0.05,
                                  "deflation_pc_gamg_reuse_interpolation": 1}, "gre_")
    x = pr.b.duplicate()
    for k, q in enumerate(seq):
        ksp.setOperators(q.A)
        ksp.solve(q.b, x)
        assert ksp.getConvergedReason() > 0 and ksp.getIterationNumber() <= 40
        Ain, _ = ctx._inner.getOperators()
        if k == 0:  # the first matrix: no copy yet
            assert ctx._Ain is None and Ain.handle == q.A.handle
            continue
        assert Ain.handle == ctx._Ain.handle and Ain.handle != q.A.handle
        D = Ain.copy()
        D.axpy(-1.0, q.A, PETSc.Mat.Structure.SAME_NONZERO_PATTERN)
        assert D.norm() == 0.0
        D.destroy()
    assert ctx.inner_builds == len(seq)
    clean()
    ksp.destroy()
    x.destroy()


def test_symmetry_detected_when_not_declared(sequence):
    """Without ``MAT_SYMMETRIC`` the PC checks ``A^T Z == A Z`` once and then uses ``A Z`` only."""
    pr, _ = sequence
    A = mat_from_local_csr(local_csr(pr.A), pr.A.getSize()[1], comm)  # same values, no flags
    Z = physics_vectors(pr.labels, comm)
    ctx = DeflationPC(Z=Z)
    ksp, clean = _ksp(A, ctx, {"deflation_pc_type": "jacobi"}, "symdet_")
    ksp.setOperators(A)
    ksp.setUp()
    assert A.isSymmetricKnown()[0] is False
    assert ctx.symmetric is True and ctx._AtZ is None
    clean()
    for o in (ksp, A, Z):
        o.destroy()


@pytest.mark.parametrize("variant", ["bnn", "adef1", "adef2"])
def test_dense_coarse_path_equals_coarse_ksp(sequence, variant):
    """The redundant dense factorisation of ``E`` (default for small spaces) gives the same
    ``apply`` and ``applyTranspose`` as the coarse KSP (``-deflation_coarse_dense_max 0``), on a
    non-symmetric matrix."""
    pr, _ = sequence
    A = _nonsymmetric(pr.A)
    Z = physics_vectors(pr.labels, comm)
    x = A.createVecLeft()
    x.setArray(np.random.default_rng(comm.rank + 7).random(x.getLocalSize()))
    out = {}
    for dmax in (1000, 0):
        ctx = DeflationPC(Z=Z, variant=variant)
        ksp, clean = _ksp(A, ctx, {"deflation_pc_type": "jacobi", "deflation_coarse_dense_max": dmax},
                          f"dn{variant}{dmax}_")
        ksp.setOperators(A)
        ksp.setUp()
        assert ctx.dense is (dmax > 0)
        y, yt = x.duplicate(), x.duplicate()
        ksp.getPC().apply(x, y)
        ksp.getPC().applyTranspose(x, yt)
        out[dmax] = (y, yt)
        clean()
        ksp.destroy()
    for a, b in zip(out[1000], out[0]):
        d = a.copy()
        d.axpy(-1.0, b)
        assert d.norm() <= 1e-10 * b.norm()
        d.destroy()
    for o in (A, Z, x, *out[1000], *out[0]):
        o.destroy()


@pytest.mark.parametrize("dmax", [1000, 0])
def test_singular_coarse_matrix_raises(sequence, dmax):
    """``E = Z^T A Z`` singular (a pure-Neumann operator and ``Z`` = constants: ``E`` is a sum of
    rounding errors, not an exact zero) is a PETSc error at set-up, on the dense path and with the
    coarse KSP (PETSc's LU; in parallel MUMPS has its own null-pivot test, not ours)."""
    if dmax == 0 and comm.size > 1:
        pytest.skip("the parallel coarse KSP factorises with MUMPS, which applies its own pivot test")
    pr, _ = sequence
    A = pr.A.copy()
    one = A.createVecRight()
    one.set(1.0)
    rs = A.createVecLeft()
    A.mult(one, rs)
    d = A.getDiagonal()
    d.axpy(-1.0, rs)  # rows now sum to zero: A 1 = 0
    A.setDiagonal(d)
    Z = physics_vectors(np.zeros(pr.labels.shape, dtype=np.int64), comm)
    ctx = DeflationPC(Z=Z)
    ksp, clean = _ksp(A, ctx, {"deflation_coarse_dense_max": dmax}, f"sing{dmax}_")
    ksp.setOperators(A)
    with pytest.raises(PETSc.Error):
        ksp.setUp()
    clean()
    for o in (ksp, A, Z, one, rs, d):
        o.destroy()


def test_inner_rebuild_ratio(sequence):
    """``-deflation_inner_rebuild_ratio r``: the lagged inner PC is set up again once a solve needs
    more than r times the applications of the first solve after its set-up; a huge r never
    rebuilds; r < 1 is an error."""
    pr, seq = sequence
    builds, its = {}, {}
    for r in (1.0, 100.0):
        ctx = DeflationPC(labels=pr.labels)
        ksp, clean = _ksp(pr.A, ctx, {"deflation_space": "physics", "deflation_pc_type": "hypre",
                                      "deflation_inner_rebuild_ratio": r}, f"rr{int(r)}_")
        x = pr.b.duplicate()
        its[r] = []
        for q in [pr] + seq:
            ksp.setOperators(q.A)
            ksp.solve(q.b, x)
            assert ksp.getConvergedReason() > 0
            its[r].append(ksp.getIterationNumber())
        builds[r] = ctx.inner_builds
        clean()
        ksp.destroy()
        x.destroy()
    assert builds[100.0] == 1
    assert max(its[100.0][1:]) > its[100.0][0]  # the lagged hypre needs more iterations ...
    assert builds[1.0] > 1  # ... so r = 1 sets it up again
    ctx = DeflationPC(labels=pr.labels)
    ksp, clean = _ksp(pr.A, ctx, {"deflation_space": "physics", "deflation_inner_rebuild_ratio": 0.5}, "rrbad_")
    ksp.setOperators(pr.A)
    with pytest.raises(PETSc.Error):
        ksp.setUp()
    clean()
    ksp.destroy()


def test_sor_inner_follows_a_refilled_operator(sequence):
    """With SOR inside and a private operator copy (``inner_copy``), refilling the copy must not
    leave SOR with the old inverse diagonal (PETSc 3.22's MatCopy keeps it: SOR returns inf):
    the inner application equals that of a fresh SOR on the new matrix."""
    pr, seq = sequence
    ctx = DeflationPC(labels=pr.labels)
    ksp, clean = _ksp(pr.A, ctx, {"deflation_space": "physics", "deflation_pc_type": "sor",
                                  "deflation_inner_copy": 1}, "sorcopy_")
    x = pr.b.duplicate()
    ksp.setOperators(pr.A)
    ksp.solve(pr.b, x)
    ksp.setOperators(seq[-1].A)
    ksp.solve(seq[-1].b, x)
    assert ksp.getConvergedReason() > 0
    fresh = PETSc.PC().create(comm=pr.A.getComm())
    fresh.setType("sor")
    fresh.setOperators(seq[-1].A)
    fresh.setUp()
    u, v, w = x.duplicate(), x.duplicate(), x.duplicate()
    u.setArray(np.random.default_rng(comm.rank).random(u.getLocalSize()))
    ctx._inner.apply(u, v)
    fresh.apply(u, w)
    w.axpy(-1.0, v)
    assert np.isfinite(v.norm()) and w.norm() <= 1e-12 * v.norm()
    clean()
    for o in (ksp, x, fresh, u, v, w):
        o.destroy()


def test_inner_gamg_without_copy_when_refilled_in_place(sequence):
    """A caller refilling one Mat in place: GAMG inside needs no private copy (it sees one Mat
    with one pattern anyway); every solve converges with the inner PC on the caller's Mat."""
    pr, seq = sequence
    ctx = DeflationPC(labels=pr.labels)
    ksp, clean = _ksp(pr.A, ctx, {"deflation_space": "physics", "deflation_pc_type": "gamg",
                                  "deflation_pc_gamg_threshold": 0.05,
                                  "deflation_pc_gamg_reuse_interpolation": 1}, "grin_")
    B = pr.A.copy()
    x = pr.b.duplicate()
    for q in [pr] + seq:
        q.A.copy(B, PETSc.Mat.Structure.SAME_NONZERO_PATTERN)
        B.assemble()
        ksp.setOperators(B)
        ksp.solve(q.b, x)
        assert ksp.getConvergedReason() > 0 and ksp.getIterationNumber() <= 40
        assert ctx._Ain is None and ctx._inner.getOperators()[0].handle == B.handle
    assert ctx.inner_builds == len(seq) + 1
    clean()
    for o in (ksp, x, B):
        o.destroy()
