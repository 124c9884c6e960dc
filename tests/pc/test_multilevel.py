"""MeshlessMGPC: PCMG with the MsRSB-smoothed meshless interpolation (issue 12, item 1, first step)."""

import pytest
from mpi4py import MPI
from petsc4py import PETSc

from meshless_plugin.pc import python_pc_errors, set_appctx
from meshless_plugin.problems.benchmarks import (
    create_islands_problem,
    direct_solution,
    solve_judged,
)

comm = MPI.COMM_WORLD


def run(pr, options, prefix):
    opts = PETSc.Options()
    full = {"pc_type": "python", "pc_python_type": "meshless_plugin.pc.MeshlessMGPC", **options}
    for k, v in full.items():
        opts[prefix + k] = v
    ksp = PETSc.KSP().create(comm=comm)
    ksp.setOptionsPrefix(prefix)
    ksp.setOperators(pr.A)
    ksp.setType("cg")
    ksp.setNormType(PETSc.KSP.NormType.UNPRECONDITIONED)
    set_appctx(ksp.getPC(), coordinates=pr.coordinates)
    ksp.setFromOptions()
    x_ref = direct_solution(pr.A, pr.b)
    try:
        with python_pc_errors():
            j = solve_judged(ksp, pr.b, x_ref, rtol=1e-8, max_it=400)
        ctx = ksp.getPC().getPythonContext()
        return j, ctx.levels()
    finally:
        for k in full:
            opts.delValue(prefix + k)
        ksp.destroy()
        x_ref.destroy()


def test_smoothing_the_basis_against_the_operator_pays_in_iterations():
    """At contrast 1e6 the MsRSB sweeps make the coarse space follow the islands: fewer iterations to
    an error of 1e-6 than the unsmoothed meshless basis (measured 32 x 32 serially: 11 against 48)."""
    with create_islands_problem(32, 1e6, comm) as pr:
        j0, lv = run(pr, {"mmg_smooth_basis": 0, "mmg_mg_levels_ksp_type": "chebyshev",
                          "mmg_mg_levels_pc_type": "jacobi"}, "mmg0_")
        j1, _ = run(pr, {"mmg_mg_levels_ksp_type": "chebyshev", "mmg_mg_levels_pc_type": "jacobi"}, "mmg1_")
        N = pr.A.getSize()[0]
    assert len(lv) == 2 and lv[0][0] == N and lv[1][0] < lv[0][0]
    assert 0 <= j1.its_err <= 40 and 0 <= j1.its_rtol <= 60, (j1.its_err, j1.its_rtol)
    assert j0.its_err < 0 or j1.its_err < 0.6 * j0.its_err, (j0.its_err, j1.its_err)


def test_needs_coordinates():
    with create_islands_problem(8, 1e2, comm) as pr:
        ksp = PETSc.KSP().create(comm=comm)
        ksp.setOperators(pr.A)
        pc = ksp.getPC()
        pc.setType("python")
        pc.setPythonType("meshless_plugin.pc.MeshlessMGPC")
        b, x = pr.A.createVecs()
        with pytest.raises(ValueError, match="needs the fine-point coordinates"):
            with python_pc_errors():
                ksp.solve(b, x)
        for o in (ksp, b, x):
            o.destroy()
