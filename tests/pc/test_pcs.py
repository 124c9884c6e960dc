"""The Python PCs: options-database and setPythonContext usage, reuse, failures, memory."""


import numpy as np
import pytest
from mpi4py import MPI
from petsc4py import PETSc

from meshless_plugin._parallel import local_csr, mat_from_local_csr
from meshless_plugin.pc import (
    ADMMSPC,
    CPRPC,
    DeflationPC,
    MultiscalePC,
    physics_vectors,
    set_appctx,
    set_coordinates,
)
from meshless_plugin.problems.benchmarks import (
    ERROR_TARGET,
    create_fractured_problem,
    create_islands_problem,
    direct_solution,
    solve_judged,
)

comm = MPI.COMM_WORLD


@pytest.fixture(scope="module")
def islands():
    pr = create_islands_problem(48, 1e6)
    yield pr
    pr.destroy()


@pytest.fixture(scope="module")
def islands_ref(islands):
    """The direct (MUMPS) solution of the islands system: the tests at contrast 1e6 judge by error."""
    x = direct_solution(islands.A, islands.b)
    yield x
    x.destroy()


def solve(A, b, options, *, ctx=None, data=None, ksp_type="cg", rtol=1e-8, max_it=400, prefix="t_",
          x_ref=None):
    """Solve with the PC of ``options``; with ``x_ref`` (a direct solution) return the
    :class:`~meshless_plugin.problems.benchmarks.JudgedSolve` of the run instead of its/reason."""
    opts = PETSc.Options()
    for k, v in options.items():
        opts[prefix + k] = v
    ksp = PETSc.KSP().create(comm=A.getComm())
    ksp.setOptionsPrefix(prefix)
    ksp.setOperators(A)
    ksp.setType(ksp_type)
    ksp.setTolerances(rtol=rtol, max_it=max_it)
    pc = ksp.getPC()
    if ctx is not None:
        pc.setType("python")
        pc.setPythonContext(ctx)
    if data:
        set_appctx(pc, **data)
    if ksp_type == "cg":
        ksp.setNormType(PETSc.KSP.NormType.UNPRECONDITIONED)  # rtol on the true residual
    if ksp_type in ("gmres", "fgmres"):
        # classical Gram-Schmidt loses orthogonality at contrast 1e6 (GMRES stalls or breaks down)
        ksp.setGMRESRestart(200)
        opts[prefix + "ksp_gmres_cgs_refinement_type"] = "refine_always"
        # right preconditioning: rtol is a test of the true residual (left-preconditioned GMRES
        # stopped MsMBM at contrast 1e8 with a 2.4 % error, issue 12)
        ksp.setPCSide(PETSc.PC.Side.RIGHT)
    ksp.setFromOptions()
    x = b.duplicate()
    if x_ref is not None:
        judged = solve_judged(ksp, b, x_ref, rtol=rtol, max_it=max_it)
    else:
        judged = None
        ksp.solve(b, x)
    opts.delValue(prefix + "ksp_gmres_cgs_refinement_type")
    its, reason = ksp.getIterationNumber(), ksp.getConvergedReason()
    for k in options:
        opts.delValue(prefix + k)
    if judged is not None:
        return ksp, x, judged
    return ksp, x, its, reason


def data_of(pr):
    return {"coordinates": pr.coordinates, "labels": pr.labels, "coefficient": pr.K}


PY = {"pc_type": "python"}
CASES = {
    "deflation-physics-sor": ({**PY, "pc_python_type": "meshless_plugin.pc.DeflationPC",
                               "deflation_space": "physics", "deflation_pc_type": "sor"}, "cg", 120),
    "deflation-meshless-physics-hypre": ({**PY, "pc_python_type": "meshless_plugin.pc.DeflationPC",
                                          "deflation_space": "physics,meshless", "deflation_n_coarse": 16,
                                          "deflation_pc_type": "hypre"}, "cg", 15),
    "deflation-adef2-gmres": ({**PY, "pc_python_type": "meshless_plugin.pc.DeflationPC",
                               "deflation_space": "physics,subdomain", "deflation_n_parts": 16,
                               "deflation_variant": "adef2", "deflation_pc_type": "sor"}, "gmres", 150),
    "msmbm-sor": ({**PY, "pc_python_type": "meshless_plugin.pc.MultiscalePC", "ms_pc_type": "sor"}, "cg", 200),
    "msmbm-ilu": ({**PY, "pc_python_type": "meshless_plugin.pc.MultiscalePC", "ms_pc_type": "bjacobi"},
                  "cg", 150),
    "msmbm-rsb": ({**PY, "pc_python_type": "meshless_plugin.pc.MultiscalePC", "ms_smooth_basis": 5,
                   "ms_order": 0}, "cg", 250),
    "msmbm-inner-ksp": ({**PY, "pc_python_type": "meshless_plugin.pc.MultiscalePC",
                         "ms_coarse_ksp_type": "gmres", "ms_coarse_pc_type": "lu",
                         "ms_coarse_pc_factor_mat_solver_type": "mumps",
                         "ms_coarse_ksp_rtol": 1e-12, "ksp_gmres_restart": 200}, "fgmres", 250),
    "admms-decoupled": ({**PY, "pc_python_type": "meshless_plugin.pc.ADMMSPC",
                         "admms_pre_smooth": 2, "admms_post_smooth": 2}, "cg", 150),
    "admms-mixed": ({**PY, "pc_python_type": "meshless_plugin.pc.ADMMSPC", "admms_variant": "mixed"}, "cg", 120),
    "admms-fully": ({**PY, "pc_python_type": "meshless_plugin.pc.ADMMSPC", "admms_variant": "fully",
                     "ksp_gmres_restart": 200}, "fgmres", 200),
}


@pytest.mark.parametrize("case", sorted(CASES))
def test_options_database(islands, islands_ref, case):
    """Every PC from ``-pc_type python -pc_python_type ...`` meets the residual test and reaches a
    relative error of 1e-6 against the direct solve within a bound (contrast 1e6)."""
    opts, ksp_type, bound = CASES[case]
    ksp, x, j = solve(islands.A, islands.b, opts, data=data_of(islands), ksp_type=ksp_type, x_ref=islands_ref)
    assert 0 <= j.its_rtol <= bound, f"{case}: residual test met at iteration {j.its_rtol} (bound {bound})"
    assert 0 <= j.its_err <= bound, (f"{case}: error {ERROR_TARGET} reached at iteration {j.its_err} "
                                     f"(bound {bound}; error at the residual test {j.err_at_rtol:.2e})")
    assert j.error <= 1e-5, f"{case}: final error {j.error:.2e}"
    ksp.destroy()
    x.destroy()


def test_petsc_deflation_engine(islands):
    """``variant petsc`` hands Z to PCDEFLATION (PCDeflationSetSpace)."""
    Z = physics_vectors(islands.labels, comm)
    ctx = DeflationPC(Z=Z, variant="petsc")
    ksp = PETSc.KSP().create(comm=comm)
    ksp.setOperators(islands.A)
    pc = ksp.getPC()
    pc.setType("python")
    pc.setPythonContext(ctx)
    ksp.setUp()
    assert ctx._inner.getType() == "deflation"
    u, v = islands.A.createVecs()
    u.set(1.0)
    pc.apply(u, v)
    assert np.isfinite(v.norm())
    for o in (ksp, u, v, Z):
        o.destroy()


def test_set_python_context_and_reuse(islands):
    """``setPythonContext(MultiscalePC(coordinates=X))``; a second set-up keeps P."""
    ctx = MultiscalePC(coordinates=islands.coordinates)
    ksp, x, its1, reason = solve(islands.A, islands.b, {}, ctx=ctx)
    assert reason > 0
    A2 = islands.A.copy()
    A2.scale(4.0)  # a power of two: the same rounding, so the same iterations if E was refreshed
    ksp.setOperators(A2)
    ksp.solve(islands.b, x)
    assert ksp.getConvergedReason() > 0 and ksp.getIterationNumber() == its1
    assert ctx.setup_count == 2 and ctx.transfer_builds == 1
    ksp.view()  # the -ksp_view path of the Python PC
    ksp.destroy()
    x.destroy()
    A2.destroy()


def test_deflation_reuse_and_set_coordinates(islands):
    ksp = PETSc.KSP().create(comm=islands.A.getComm())
    ksp.setOperators(islands.A)
    ksp.setType("cg")
    pc = ksp.getPC()
    opts = PETSc.Options()
    opts["r_deflation_space"] = "meshless"
    opts["r_deflation_n_coarse"] = 16
    ksp.setOptionsPrefix("r_")
    pc.setType("python")
    pc.setPythonType("meshless_plugin.pc.DeflationPC")
    set_coordinates(pc, islands.coordinates)
    ksp.setFromOptions()
    x = islands.b.duplicate()
    ksp.solve(islands.b, x)
    ctx = pc.getPythonContext()
    A2 = islands.A.copy()
    A2.scale(0.5)
    ksp.setOperators(A2)
    ksp.solve(islands.b, x)
    assert ksp.getConvergedReason() > 0
    assert ctx.space_builds == 1 and ctx.setup_count == 2
    ksp.view()  # -ksp_view path
    for k in ("r_deflation_space", "r_deflation_n_coarse"):
        opts.delValue(k)
    ksp.destroy()
    x.destroy()
    A2.destroy()


def test_rank_deficient_space_raises_petsc_error(islands):
    """A rank-deficient Z is reported through PETSc's error machinery, not by a wrong answer."""
    Z1 = physics_vectors(islands.labels, comm)
    import scipy.sparse as sp

    Zl = local_csr(Z1)
    d = Z1.getSize()[1]
    bad = mat_from_local_csr(sp.hstack([Zl, Zl[:, :1]], format="csr"), d + 1, comm)
    with pytest.raises(PETSc.Error):
        ksp, x, its, reason = solve(islands.A, islands.b, {}, ctx=DeflationPC(Z=bad))
    Z1.destroy()
    bad.destroy()


def test_missing_coordinates_raise(islands):
    with pytest.raises(PETSc.Error):
        solve(islands.A, islands.b, {}, ctx=MultiscalePC())


def test_transpose_application(islands):
    """``applyTranspose`` is the adjoint of ``apply``: (M^T u, v) = (u, M v) (with SOR inside:
    BoomerAMG's transpose application is not the adjoint of its application)."""
    opts = PETSc.Options()
    opts["tr_deflation_pc_type"] = "sor"
    for ctx in (MultiscalePC(coordinates=islands.coordinates),
                DeflationPC(Z=None, coordinates=islands.coordinates, variant="adef2")):
        ksp = PETSc.KSP().create(comm=islands.A.getComm())
        ksp.setOptionsPrefix("tr_")
        ksp.setOperators(islands.A)
        pc = ksp.getPC()
        pc.setType("python")
        pc.setPythonContext(ctx)
        ksp.setUp()
        u, v = islands.A.createVecs()
        rng = np.random.default_rng(comm.rank)
        u.setArray(rng.random(u.getLocalSize()))
        v.setArray(rng.random(v.getLocalSize()))
        Mu, Mtv = u.duplicate(), v.duplicate()
        pc.apply(u, Mu)
        pc.applyTranspose(v, Mtv)
        assert Mtv.dot(u) == pytest.approx(v.dot(Mu), rel=1e-8)
        for o in (ksp, u, v, Mu, Mtv):
            o.destroy()
    opts.delValue("tr_deflation_pc_type")


@pytest.mark.parametrize("cls", [DeflationPC, MultiscalePC, ADMMSPC, CPRPC])
def test_refcount(islands, cls):
    """Destroying the KSP and the PC releases every reference the PC took on the operator.

    The PC is destroyed explicitly: petsc4py defers the destruction of objects on a parallel
    communicator that are garbage collected (until ``PETSc.garbage_cleanup``), which under
    ``mpirun`` looked like a leak when the test relied on ``del pc``.
    """
    if cls is CPRPC:
        A = block_system(islands)
    else:
        A = islands.A
    before = A.getRefCount()
    ksp = PETSc.KSP().create(comm=A.getComm())
    ksp.setOperators(A)
    pc = ksp.getPC()
    pc.setType("python")
    pc.setPythonContext(cls(**data_of(islands)) if cls is not CPRPC else cls())
    ksp.setUp()
    assert A.getRefCount() > before
    ksp.destroy()
    pc.destroy()  # collective, as every PETSc destroy
    assert A.getRefCount() == before
    if cls is CPRPC:
        A.destroy()


def test_destroy_before_setup():
    for cls in (DeflationPC, MultiscalePC, ADMMSPC, CPRPC):
        pc = PETSc.PC().create(comm=comm)
        pc.setType("python")
        pc.setPythonContext(cls())
        pc.destroy()


def block_system(pr, coupling=0.1):
    """A pressure-saturation system (5.1), interlaced: A_pp = T, A_ps = c D, A_sp = -c T, A_ss = D + T/10."""
    import scipy.sparse as sp

    T = local_csr(pr.A)
    n, N = T.shape[0], pr.A.getSize()[0]
    r0 = pr.A.getOwnershipRange()[0]
    d = np.asarray(T[np.arange(n), np.arange(r0, r0 + n)]).ravel()
    Ti = T.tocoo()
    g = np.arange(r0, r0 + n)
    blocks = [  # (rows, cols, values) of the 2 x 2 blocks
        (2 * (Ti.row + r0), 2 * Ti.col, Ti.data),  # A_pp
        (2 * (Ti.row + r0) + 1, 2 * Ti.col, -coupling * Ti.data),  # A_sp
        (2 * (Ti.row + r0) + 1, 2 * Ti.col + 1, 0.1 * Ti.data),  # A_ss (part)
        (2 * g + 1, 2 * g + 1, d),  # A_ss accumulation
        (2 * g, 2 * g + 1, coupling * d),  # A_ps
    ]
    rows, cols, vals = (list(c) for c in zip(*blocks))
    rows = np.concatenate(rows) - 2 * r0
    M = sp.csr_matrix((np.concatenate(vals), (rows, np.concatenate(cols))), shape=(2 * n, 2 * N))
    return mat_from_local_csr(M, 2 * N, comm)


def test_cpr_with_msmbm_pressure_stage():
    """CPR (Algorithm 1) with MsMBM as the pressure stage and ILU(0) second stage, FGMRES."""
    islands = create_islands_problem(32, 1e2)
    A = block_system(islands)
    b = A.createVecLeft()
    b.setRandom()
    X = np.repeat(islands.coordinates, 1, axis=0)
    for pressure in ({"cpr_pressure_pc_type": "hypre"},
                     {"cpr_pressure_pc_type": "python",
                      "cpr_pressure_pc_python_type": "meshless_plugin.pc.MultiscalePC"}):
        ksp, x, its, reason = solve(
            A, b, {**PY, "pc_python_type": "meshless_plugin.pc.CPRPC", **pressure},
            data={"coordinates": X}, ksp_type="fgmres", rtol=1e-8,
        )
        assert reason > 0 and its <= 60, (pressure, its, reason)
        ksp.view()
        ksp.destroy()
        x.destroy()
    A.destroy()
    b.destroy()
    islands.destroy()


def test_msmbm_first_order_restriction_option(islands, islands_ref):
    """``-ms_restriction_order 1`` puts the first-order restriction (5.36)-(5.37) into MsMBM with a
    transfer option that uses ``W^R`` (III: ``P = W^P``, ``R = W^R``); right-preconditioned GMRES
    reaches an error of 1e-6 with both (the non-Galerkin order 1 is the slower one)."""
    R = {}
    for order in (0, 1):
        opts = {**PY, "pc_python_type": "meshless_plugin.pc.MultiscalePC", "ms_transfer": "III",
                "ms_restriction_order": order}
        ksp, x, j = solve(islands.A, islands.b, opts, data=data_of(islands), ksp_type="gmres",
                          prefix=f"ro{order}_", max_it=600, x_ref=islands_ref)
        print(f"restriction order {order}: residual test at {j.its_rtol}, error 1e-6 at {j.its_err}")
        assert 0 <= j.its_rtol <= 500 and 0 <= j.its_err <= 500, (order, j.its_rtol, j.its_err)
        R[order] = ksp.getPC().getPythonContext()._R.copy()
        ksp.destroy()
        x.destroy()
    R[1].axpy(-1.0, R[0], PETSc.Mat.Structure.DIFFERENT_NONZERO_PATTERN)
    assert R[1].norm() > 1e-6 * R[0].norm()
    for M in R.values():
        M.destroy()


# MsMBM's coarse space does not see the coefficient (issue 12, item 1): at contrast 1e8 on the
# islands the error does not reach 1e-6 within 200 iterations (2.4e-2 when the residual test stops
# it; measured serially, 32 x 32); on the fractures it needs 203 iterations serially
MSMBM_1E8 = pytest.mark.xfail(strict=True, reason="MsMBM's coarse space does not adapt to the coefficient "
                              "(issue 12, item 1): no error of 1e-6 within the bound at contrast 1e8")


@pytest.mark.parametrize("pc", ["deflation", "msmbm"])
@pytest.mark.parametrize("contrast", [1e4, 1e6, pytest.param(1e8, id="1e8")])
@pytest.mark.parametrize("problem", ["islands", "fractures"])
def test_contrast_range(problem, contrast, pc, request):
    """DeflationPC (physics space, hypre inside) with CG and MsMBM with right-preconditioned GMRES on
    the islands and the fractured reservoir from contrast 1e4 to 1e8 (32 x 32), judged by the error
    against a direct solve: the residual test is met and the relative error reaches 1e-6 within the
    bound (measured serially: deflation 5 iterations to the error, MsMBM 30-56 up to 1e6 and 203 on
    the fractures at 1e8)."""
    if pc == "msmbm" and contrast >= 1e8 and problem == "islands":
        request.applymarker(MSMBM_1E8)
    make = create_islands_problem if problem == "islands" else create_fractured_problem
    with make(32, contrast, comm) as pr:
        x_ref = direct_solution(pr.A, pr.b)
        opts, ksp_type, bound = (({"deflation_space": "physics", "deflation_pc_type": "hypre"}, "cg", 20)
                                 if pc == "deflation" else ({}, "gmres", 120 if contrast < 1e8 else 250))
        ctx = DeflationPC() if pc == "deflation" else MultiscalePC()
        ksp, x, j = solve(pr.A, pr.b, opts, ctx=ctx, data=data_of(pr), ksp_type=ksp_type, max_it=bound,
                          prefix=f"cr{problem[0]}{int(np.log10(contrast))}{pc}_", x_ref=x_ref)
        ksp.destroy()
        x.destroy()
        x_ref.destroy()
    assert 0 <= j.its_rtol <= bound, (problem, contrast, pc, j.its_rtol)
    assert 0 <= j.its_err <= bound, (problem, contrast, pc, j.its_err, j.err_at_rtol)
