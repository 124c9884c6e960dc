"""problems.benchmarks.judge: iterations to the residual test and to an error of 1e-6 against a direct
solve, in one run (issue 12, item 4)."""

import numpy as np
from mpi4py import MPI
from petsc4py import PETSc

from meshless_plugin.problems.benchmarks import (
    create_islands_problem,
    direct_solution,
    relative_error,
    solve_judged,
)

comm = MPI.COMM_WORLD


def make_ksp(pr, pc_type):
    ksp = PETSc.KSP().create(comm=comm)
    ksp.setOperators(pr.A)
    ksp.setType("cg")
    ksp.setNormType(PETSc.KSP.NormType.UNPRECONDITIONED)
    ksp.getPC().setType(pc_type)
    return ksp


def test_residual_is_not_error_at_high_contrast():
    """Jacobi-CG stopped at rtol 1e-4 at contrast 1e8 leaves an error above 1e-6: the judge runs on to
    the error and reports both; its error history is that of the iterates (the last one equals the
    returned error); the KSP's own test is restored."""
    with create_islands_problem(24, 1e8, comm) as pr:
        x_ref = direct_solution(pr.A, pr.b)
        r = pr.b.duplicate()
        pr.A.mult(x_ref, r)
        r.aypx(-1.0, pr.b)
        assert r.norm() <= 1e-10 * pr.b.norm()  # the reference is a solution
        ksp = make_ksp(pr, "jacobi")
        j = solve_judged(ksp, pr.b, x_ref, rtol=1e-4, max_it=2000)
        assert j.its_rtol > 0 and j.err_at_rtol > 1e-6, j.err_at_rtol
        assert not j.ok()
        assert j.its_err > j.its_rtol  # the error needs more iterations than the residual test
        assert j.errors[-1] == j.error and j.its == len(j.errors) - 1
        # the KSP's own test is back afterwards: a plain solve stops at rtol again
        ksp.setTolerances(rtol=1e-4, max_it=2000)
        x = pr.b.duplicate()
        ksp.solve(pr.b, x)
        assert ksp.getIterationNumber() == j.its_rtol
        assert np.isclose(relative_error(x, x_ref), j.err_at_rtol, rtol=1e-6)
        for o in (ksp, x, x_ref, r):
            o.destroy()


def test_strong_preconditioner_reaches_the_error_at_once():
    """LU (serially) reaches the error in one iteration, hypre (in parallel) within 10."""
    with create_islands_problem(16, 1e6, comm) as pr:
        x_ref = direct_solution(pr.A, pr.b)
        ksp = make_ksp(pr, "lu" if comm.size == 1 else "hypre")
        j = solve_judged(ksp, pr.b, x_ref, rtol=1e-10, max_it=500)
        assert j.ok() and 0 <= j.its_err <= (1 if comm.size == 1 else 10), j
        assert j.error <= 1e-6
        ksp.destroy()
        x_ref.destroy()
