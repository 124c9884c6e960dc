r"""Coarse-level steps shared by the preconditioners: Galerkin operator, coarse solver, MsRSB smoothing.

- :func:`galerkin_coarse_operator`: ``A_C = R A P`` (Eqs. (5.5), (5.16), (5.50));
- :func:`create_coarse_solver`: a KSP for ``A_C`` under a derived options prefix (LU, MUMPS in
  parallel, by default), which raises a PETSc error when the factorisation fails;
- :func:`restriction_smoothed_basis`: restricted Jacobi smoothing of the basis, Eqs. (5.25)-(5.27).

References
----------
.. [Thesis] A. Lukyanov, Meshless numerical methods applied to multiphysics and multiscale
   problems, PhD thesis, TU Delft, 2019.
"""

from __future__ import annotations

import logging

import numpy as np
from mpi4py import MPI
from petsc4py import PETSc

from .._parallel import local_csr, mat_from_local_csr

logger = logging.getLogger(__name__)

__all__ = ["check_coarse_solver", "create_coarse_solver", "galerkin_coarse_operator", "restriction_smoothed_basis"]


def galerkin_coarse_operator(A: PETSc.Mat, P: PETSc.Mat, R: PETSc.Mat | None = None,
                             E: PETSc.Mat | None = None) -> PETSc.Mat:
    """Coarse matrix ``A_C = R A P`` (``R = P^T`` if not given: ``E = Z^T A Z``, Eq. (5.16)).

    Passing the ``E`` of an earlier call with the same patterns refills it in place
    (``MAT_REUSE_MATRIX``), which is what :meth:`update` of the PCs does.
    """
    if R is None:
        if E is None:
            return A.PtAP(P)
        A.PtAP(P, result=E)
    elif E is None:
        return R.matMatMult(A, P)
    else:
        R.matMatMult(A, P, result=E)
    E.stateIncrease()  # so that PCSetUp of the coarse solver sees new values and refactorises
    return E


def create_coarse_solver(E: PETSc.Mat, prefix: str, parent: PETSc.PC | None = None,
                         zeropivot: float | None = None) -> PETSc.KSP:
    """KSP for the coarse system under options prefix ``prefix`` (default ``preonly`` + ``lu``).

    In parallel the default factorisation package is MUMPS. The zero-pivot tolerance is
    ``zeropivot`` if given (absolute), else relative to the largest diagonal entry of ``E``
    (PETSc's LU; MUMPS applies its own null-pivot test). Options given under ``prefix``
    (``<prefix>ksp_type``, ``<prefix>pc_type``, ...) override the defaults. The KSP is set to raise
    an error if it does not converge, so a singular coarse matrix is reported by PETSc (zero pivot)
    instead of returning garbage.
    """
    comm = E.getComm()
    ksp = PETSc.KSP().create(comm=comm)
    if parent is not None:
        ksp.incrementTabLevel(1, parent=parent)
    ksp.setOptionsPrefix(prefix)
    ksp.setOperators(E)
    ksp.setType("preonly")
    pc = ksp.getPC()
    pc.setType("lu")
    if comm.getSize() > 1:
        pc.setFactorSolverType("mumps")
    if zeropivot is None:
        d = E.getDiagonal()
        zeropivot = 1e-14 * d.norm(PETSc.NormType.INFINITY)  # relative zero-pivot test
        d.destroy()
    if zeropivot > 0:
        pc.setFactorPivot(zeropivot=zeropivot)
    ksp.setErrorIfNotConverged(True)
    ksp.setFromOptions()
    return ksp


def check_coarse_solver(ksp: PETSc.KSP, what: str = "coarse matrix") -> None:
    """Set the coarse KSP up and raise a ``RuntimeError`` (all ranks) if its PC failed."""
    ksp.setUp()
    reason = ksp.getPC().getFailedReason()
    if reason != 0:  # every rank sees the same reason after PCSetUp (collective)
        raise RuntimeError(
            f"the {what} could not be factorised (PCFailedReason {reason}): it is singular, "
            f"usually because the deflation space or prolongation is rank deficient"
        )


def restriction_smoothed_basis(
    A: PETSc.Mat, P0: PETSc.Mat, iterations: int = 10, omega: float = 2.0 / 3.0, *, tol: float = 1e-3
) -> PETSc.Mat:
    r"""Restriction-smoothed basis functions (MsRSB), Eqs. (5.25)-(5.27).

    Damped Jacobi increments :math:`\delta\mathcal P = -\omega D^{-1} A \mathcal P` (5.25), restricted to
    the support (sparsity pattern) of the initial basis ``P0`` and added (5.26), followed by a row
    rescaling that keeps the partition of unity; stops after ``iterations`` steps or when the largest
    relative increment falls below ``tol``. Returns a new matrix with the pattern of ``P0``.

    The product ``A P`` is formed once and refilled in place (``MatMatMult`` with ``MAT_REUSE_MATRIX``),
    its entries on the support of ``P0`` located once; ``P`` is refilled in place too (3-4 times faster
    than rebuilding both matrices every sweep: 100 sweeps at 64 x 64 in 1.1 s instead of 3.9 s).
    """
    comm = P0.getComm().tompi4py()
    nc = P0.getSize()[1]
    d = A.getDiagonal()
    dinv = 1.0 / d.getArray().copy()
    d.destroy()
    Pl = local_csr(P0).tocsr()
    Pl.sort_indices()
    indptr, indices = Pl.indptr.astype(PETSc.IntType), Pl.indices.astype(PETSc.IntType)
    pv = Pl.data.copy()
    rows = np.repeat(np.arange(Pl.shape[0]), np.diff(indptr))
    P = mat_from_local_csr(Pl, nc, comm)
    # the numeric product A P is redone in place on the fixed pattern of the first one; the entries
    # of A P on the pattern of P (a subset: A has its diagonal) are found once by their (row, column)
    AP = A.matMult(P)
    ai, aj, _ = AP.getValuesCSR()
    key_ap = np.repeat(np.arange(len(ai) - 1), np.diff(ai)).astype(np.int64) * nc + aj
    where = np.searchsorted(key_ap, rows.astype(np.int64) * nc + indices)
    scale = -omega * dinv[rows]
    nonempty = np.diff(indptr) > 0
    starts = indptr[:-1][nonempty]
    for it in range(iterations):
        if it:
            A.matMult(P, result=AP)
        inc = scale * AP.getValuesCSR()[2][where]  # Eq. (5.25), restricted to the support of P0
        pv = pv + inc  # Eq. (5.26)
        rs = np.zeros(Pl.shape[0])
        rs[nonempty] = np.add.reduceat(pv, starts)
        pv = pv * np.where(np.abs(rs) > 0, 1.0 / np.where(rs == 0, 1.0, rs), 0.0)[rows]  # partition of unity
        P.zeroEntries()
        P.setValuesCSR(indptr, indices, pv)
        P.assemble()
        rel = comm.allreduce(float(np.abs(inc).max()) if inc.size else 0.0, op=MPI.MAX)
        if rel < tol:
            logger.info("MsRSB basis converged after %d iterations", it + 1)
            break
    AP.destroy()
    return P
