r"""Judging a solve by its error against a direct solve, not only by the residual (issue 12, item 4).

At contrast 1e6-1e8 a small residual does not mean a small error: ``||e|| <= kappa(A) ||r|| / ||A||``
and kappa grows with the contrast, so a Krylov method stopped at ``rtol`` 1e-8 may leave an error of
1e-2 (and a left-preconditioned GMRES measures only the preconditioned residual). These helpers give the
reference solution (MUMPS LU) and, in one Krylov run, the iterations to the residual tolerance, the
iterations to a relative error of ``target`` (1e-6) and the error when the residual test would have
stopped.
"""

from __future__ import annotations

import logging
from dataclasses import dataclass, field

import numpy as np
from petsc4py import PETSc

from ..._parallel import raise_collectively

logger = logging.getLogger(__name__)

__all__ = ["ERROR_TARGET", "JudgedSolve", "direct_solution", "relative_error", "solve_judged"]

#: the relative error a solve at high contrast must reach
ERROR_TARGET = 1.0e-6


def direct_solution(A: PETSc.Mat, b: PETSc.Vec, rtol: float = 1e-13) -> PETSc.Vec:
    """``A^{-1} b``: MUMPS LU, refined by right-preconditioned GMRES with the LU factors as
    preconditioner to a true relative residual of ``rtol``.

    Plain LU is not enough at high contrast: on the 200 x 200 islands at 1e8 (matrix entries from 1e2
    to 3e10) MUMPS alone leaves a relative residual of 3e-5 and an error of 1.3e-5, larger than the
    1e-6 the solvers are judged by; two or three refinement steps remove it. Refused, on every rank,
    when PETSc has no MUMPS; a warning is logged when ``rtol`` is not reached in 50 steps.
    """
    comm = A.getComm()
    raise_collectively(comm.tompi4py(), None if PETSc.Sys.hasExternalPackage("mumps") else
                       "the reference solve needs PETSc with MUMPS (--download-mumps)")
    ksp = PETSc.KSP().create(comm=comm)
    ksp.setOptionsPrefix("meshless_direct_")
    ksp.setOperators(A)
    ksp.setType("gmres")
    ksp.setPCSide(PETSc.PC.Side.RIGHT)
    ksp.setTolerances(rtol=rtol, atol=0.0, max_it=50)
    pc = ksp.getPC()
    pc.setType("lu")
    pc.setFactorSolverType("mumps")
    x = A.createVecRight()
    ksp.solve(b, x)
    if ksp.getConvergedReason() <= 0:
        logger.warning("reference solve: relative residual %.1e after %d refinement steps (wanted %.0e)",
                       ksp.getResidualNorm() / max(b.norm(), 1e-300), ksp.getIterationNumber(), rtol)
    ksp.destroy()
    return x


def relative_error(x: PETSc.Vec, x_ref: PETSc.Vec) -> float:
    """``||x - x_ref||_2 / ||x_ref||_2``."""
    d = x.duplicate()
    x.copy(d)
    d.axpy(-1.0, x_ref)
    e = d.norm() / x_ref.norm()
    d.destroy()
    return float(e)


@dataclass
class JudgedSolve:
    """One Krylov run, judged by residual and by error.

    ``its_rtol``: first iteration with ``||r|| <= rtol ||r_0||`` (the residual norm of the KSP's norm
    type), ``-1`` if never; ``err_at_rtol``: the relative error there; ``its_err``: first iteration with
    a relative error ``<= target``, ``-1`` if never within ``max_it``; ``error``: the error at the end.
    """

    its_rtol: int
    err_at_rtol: float
    its_err: int
    error: float
    its: int
    errors: list[float] = field(default_factory=list)

    def ok(self, target: float = ERROR_TARGET) -> bool:
        """The residual test was met and the solution there is within ``target`` of the direct one."""
        return self.its_rtol >= 0 and self.err_at_rtol <= target


def solve_judged(ksp: PETSc.KSP, b: PETSc.Vec, x_ref: PETSc.Vec, *, rtol: float = 1e-8,
                 target: float = ERROR_TARGET, max_it: int = 500) -> JudgedSolve:
    """Solve with ``ksp`` (zero initial guess) until both the residual test ``rtol`` and the error
    ``target`` are met or ``max_it`` iterations are done; see :class:`JudgedSolve`.

    The KSP's own convergence test is replaced for this run (the solution is built at every
    iteration, so do not time this run). Use an unpreconditioned norm (CG) or right preconditioning
    (GMRES) so that ``rtol`` is a true-residual test.
    """
    state = {"r0": None, "its_rtol": -1, "err_at_rtol": np.inf, "its_err": -1, "errors": []}
    work = b.duplicate()

    def test(ksp: PETSc.KSP, its: int, rnorm: float) -> int:
        if not np.isfinite(rnorm):
            return PETSc.KSP.ConvergedReason.DIVERGED_NANORINF
        if its == 0:
            state["r0"] = rnorm
        ksp.buildSolution(work)
        err = relative_error(work, x_ref)
        state["errors"].append(err)
        if state["its_rtol"] < 0 and rnorm <= rtol * state["r0"]:
            state["its_rtol"], state["err_at_rtol"] = its, err
        if state["its_err"] < 0 and err <= target:
            state["its_err"] = its
        if state["its_rtol"] >= 0 and state["its_err"] >= 0:
            return PETSc.KSP.ConvergedReason.CONVERGED_RTOL
        if its >= max_it:
            return PETSc.KSP.ConvergedReason.DIVERGED_MAX_IT
        return PETSc.KSP.ConvergedReason.ITERATING

    old_test = ksp.getConvergenceTest()
    rt, at, dt, mi = ksp.getTolerances()
    ksp.setTolerances(max_it=max_it + 1)
    ksp.setConvergenceTest(test)
    x = b.duplicate()
    x.set(0.0)
    ksp.setInitialGuessNonzero(False)
    try:
        ksp.solve(b, x)
        error = relative_error(x, x_ref)
    finally:
        ksp.setConvergenceTest(old_test)  # None: PETSc's default test again
        ksp.setTolerances(rtol=rt, atol=at, divtol=dt, max_it=mi)
        x.destroy()
        work.destroy()
    return JudgedSolve(its_rtol=state["its_rtol"], err_at_rtol=float(state["err_at_rtol"]),
                       its_err=state["its_err"], error=error, its=ksp.getIterationNumber(),
                       errors=state["errors"])
