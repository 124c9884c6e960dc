r"""Deflation spaces ``Z`` (``N_F x d`` distributed AIJ matrices), Eqs. (5.24), (5.39)-(5.40) of [Thesis]_.

- :func:`subdomain_vectors`: piecewise-constant vectors of non-overlapping subdomains, Eq. (5.24);
- :func:`levelset_vectors`, :func:`subdomain_levelset_vectors`: regions of similar coefficient
  (section 5.2.2, Fig. 5.2 (b), (c));
- :func:`physics_vectors`: one vector per user label (an island, a fracture), section 5.4;
- :func:`meshless_vectors`: the meshless options (I)-(V) of Eq. (5.40) from the transfer operators;
- :func:`mixed_vectors`: ``[Z1 Z2 ...]`` with linearly dependent columns removed;
- :func:`independent_columns`, :func:`check_full_rank`: the rank test behind them.

References
----------
.. [Thesis] A. Lukyanov, Meshless numerical methods applied to multiphysics and multiscale
   problems, PhD thesis, TU Delft, 2019.
"""

from __future__ import annotations

import logging
from collections.abc import Sequence
from typing import Any

import numpy as np
import numpy.typing as npt
import scipy.linalg as sla
import scipy.sparse as sp
from mpi4py import MPI
from petsc4py import PETSc

from .._parallel import as_comm as _comm
from .._parallel import gather_dense, local_csr, mat_from_local_csr, raise_collectively, transpose

logger = logging.getLogger(__name__)

__all__ = [
    "check_full_rank",
    "independent_columns",
    "indicator_vectors",
    "levelset_vectors",
    "meshless_vectors",
    "mixed_vectors",
    "normalise_columns",
    "physics_vectors",
    "subdomain_levelset_vectors",
    "subdomain_vectors",
]


def indicator_vectors(labels: npt.NDArray[np.int64], comm: Any = None, n_labels: int | None = None) -> PETSc.Mat:
    """Columns ``Z_j = 1`` where ``labels == j`` and 0 elsewhere (``labels < 0``: in no column).

    Labels that no point carries are dropped (the columns are compressed), so ``Z`` has no zero
    column. ``labels`` are the labels of the owned rows.
    """
    comm = _comm(comm)
    labels = np.asarray(labels, dtype=np.int64)
    nl = int(comm.allreduce(int(labels.max()) + 1 if labels.size else 0, op=MPI.MAX)) if n_labels is None else n_labels
    cnt = comm.allreduce(np.bincount(labels[labels >= 0], minlength=nl), op=MPI.SUM)
    used = cnt > 0
    new = np.cumsum(used) - 1
    d = int(used.sum())
    raise_collectively(comm, None if d > 0 else "no point carries a non-negative label: Z would be empty")
    rows = np.flatnonzero(labels >= 0)
    Z = sp.csr_matrix((np.ones(rows.size), (rows, new[labels[rows]])), shape=(labels.size, d))
    return mat_from_local_csr(Z, d, comm)


def subdomain_vectors(parts: npt.NDArray[np.int64], comm: Any = None) -> PETSc.Mat:
    r"""Subdomain deflation vectors of Eq. (5.24): :math:`(\bar Z_j)_i = 1` iff :math:`x_i\in\bar\Omega_j`.

    ``parts`` labels the owned points with their subdomain (e.g. from
    :func:`~meshless_plugin.pc.transfer.partition_points`).
    """
    return indicator_vectors(parts, comm)


def _levels(coefficient: npt.NDArray[np.float64], n_levels: int, comm: MPI.Comm,
            thresholds: Sequence[float] | None) -> npt.NDArray[np.int64]:
    c = np.log10(np.maximum(np.asarray(coefficient, float), 1e-300))
    if thresholds is None:
        lo = comm.allreduce(float(c.min()) if c.size else np.inf, op=MPI.MIN)
        hi = comm.allreduce(float(c.max()) if c.size else -np.inf, op=MPI.MAX)
        if hi - lo < 1e-12:
            return np.zeros(c.size, np.int64)
        edges = np.linspace(lo, hi, n_levels + 1)[1:-1]
    else:
        edges = np.log10(np.asarray(thresholds, float))
    return np.searchsorted(edges, c, side="right").astype(np.int64)


def levelset_vectors(
    coefficient: npt.NDArray[np.float64],
    comm: Any = None,
    *,
    n_levels: int = 2,
    thresholds: Sequence[float] | None = None,
) -> PETSc.Mat:
    """Level-set deflation vectors: one column per band of ``log10(coefficient)`` (Fig. 5.2 (b)).

    The bands are ``n_levels`` equal intervals of the global ``log10`` range, or given by
    ``thresholds`` (coefficient values). Empty bands are dropped.
    """
    comm = _comm(comm)
    return indicator_vectors(_levels(coefficient, n_levels, comm, thresholds), comm)


def subdomain_levelset_vectors(
    parts: npt.NDArray[np.int64],
    coefficient: npt.NDArray[np.float64],
    comm: Any = None,
    *,
    n_levels: int = 2,
    thresholds: Sequence[float] | None = None,
) -> PETSc.Mat:
    """Subdomain-level-set vectors (Fig. 5.2 (c)): one column per non-empty (subdomain, band) pair."""
    comm = _comm(comm)
    lev = _levels(coefficient, n_levels, comm, thresholds)
    nb = int(comm.allreduce(int(lev.max()) + 1 if lev.size else 1, op=MPI.MAX))
    return indicator_vectors(np.asarray(parts, np.int64) * nb + lev, comm)


def physics_vectors(labels: npt.NDArray[np.int64], comm: Any = None, *, complement: bool = False) -> PETSc.Mat:
    """Physics-based deflation vectors (``Z_1`` of section 5.4): one column per island/fracture.

    ``labels`` is the structure id of each owned point, ``-1`` outside every structure. With
    ``complement`` one more column covers the points outside all structures.
    """
    lab = np.asarray(labels, np.int64)
    if complement:
        comm = _comm(comm)
        nl = int(comm.allreduce(int(lab.max()) + 1 if lab.size else 0, op=MPI.MAX))
        lab = np.where(lab < 0, nl, lab)
    return indicator_vectors(lab, comm)


def normalise_columns(Z: PETSc.Mat) -> PETSc.Mat:
    """A copy of ``Z`` with every column scaled to unit 2-norm (zero columns left alone)."""
    comm = Z.getComm().tompi4py()
    Zl = local_csr(Z)
    n2 = comm.allreduce(np.asarray(Zl.multiply(Zl).sum(axis=0)).ravel(), op=MPI.SUM)
    s = np.where(n2 > 0, 1.0 / np.sqrt(np.where(n2 > 0, n2, 1.0)), 0.0)
    return mat_from_local_csr(Zl @ sp.diags(s), Z.getSize()[1], comm)


def independent_columns(Z: PETSc.Mat, tol: float = 1e-8) -> npt.NDArray[np.int64]:
    r"""Indices of a maximal set of linearly independent columns of ``Z`` (greedy, in column order).

    Pivoted on the order of the columns: a column is kept when its distance to the span of the
    kept ones, relative to its own norm, exceeds ``sqrt(tol)``; computed from the Gram matrix
    ``Z^T Z`` (``d x d``, gathered on every rank) by a left-looking Cholesky.
    """
    Zn = normalise_columns(Z)
    G = Zn.transposeMatMult(Zn)
    Gd = gather_dense(G)
    G.destroy()
    Zn.destroy()
    d = Gd.shape[0]
    try:  # fast path (LAPACK): all columns independent when the Cholesky pivots stay large
        Lf = sla.cholesky(Gd, lower=True)
        if np.all(np.diag(Lf) ** 2 > tol * np.diag(Gd)):
            return np.arange(d, dtype=np.int64)
    except np.linalg.LinAlgError:
        pass
    keep: list[int] = []
    Lrows = np.zeros((d, d))
    for j in range(d):  # over the (few) columns, not over points
        if Gd[j, j] <= 0:
            continue
        k = len(keep)
        l = sla.solve_triangular(Lrows[:k, :k], Gd[keep, j], lower=True) if k else np.zeros(0)
        r2 = Gd[j, j] - l @ l
        if r2 > tol * Gd[j, j]:
            Lrows[k, :k] = l
            Lrows[k, k] = np.sqrt(r2)
            keep.append(j)
    return np.asarray(keep, np.int64)


def check_full_rank(Z: PETSc.Mat, tol: float = 1e-8, name: str = "Z") -> None:
    """Raise ``ValueError`` on every rank if ``Z`` does not have full column rank."""
    d = Z.getSize()[1]
    keep = independent_columns(Z, tol)
    comm = Z.getComm().tompi4py()
    raise_collectively(
        comm,
        None if keep.size == d else (
            f"the deflation space {name} is rank deficient: rank {keep.size} < {d} columns; remove the "
            f"dependent columns with mixed_vectors([{name}]) or choose another space"
        ),
    )


def _select_columns(Z: PETSc.Mat, keep: npt.NDArray[np.int64]) -> PETSc.Mat:
    comm = Z.getComm().tompi4py()
    Zl = local_csr(Z)[:, keep]
    return mat_from_local_csr(sp.csr_matrix(Zl), int(keep.size), comm)


def mixed_vectors(spaces: Sequence[PETSc.Mat], tol: float = 1e-8) -> PETSc.Mat:
    """Mixed deflation space ``Z_mix = [Z1 Z2 ...]`` with linearly dependent columns removed.

    The columns are taken in order (``Z1`` first), and a column is dropped when it lies (up to
    ``tol``, see :func:`independent_columns`) in the span of the columns kept before it.
    """
    comm = spaces[0].getComm().tompi4py()
    blocks = [local_csr(Z) for Z in spaces]
    Zl = sp.hstack(blocks, format="csr")
    d = Zl.shape[1]
    Zall = mat_from_local_csr(Zl, d, comm)
    keep = independent_columns(Zall, tol)
    if keep.size < d:
        logger.info("mixed_vectors: kept %d of %d columns", keep.size, d)
    Z = _select_columns(Zall, keep)
    Zall.destroy()
    return Z


def meshless_vectors(
    P: PETSc.Mat,
    option: str = "I",
    *,
    R: PETSc.Mat | None = None,
    A: PETSc.Mat | None = None,
    n_vectors: int | None = None,
) -> PETSc.Mat:
    r"""Meshless deflation vectors of Eq. (5.40) from the transfer operators.

    ======= =================================================================================
    option  columns of ``Z``
    ======= =================================================================================
    I       the prolongation's columns, ``D_ij = W^P_ij`` (``P``)
    II      ``D_ij = W^R_ji``: columns of ``R^T`` (``R`` = :func:`build_restriction` or a
            normalised form)
    III     as II with the normalised restriction (pass ``R`` = ``W~R``)
    IV      Ritz vectors ``Z_j = W^P S_j`` of ``A_C = R A P`` (smallest ``|theta|``), needs ``A``
    V       harmonic Ritz vectors: ``(R A^T)(A z - gamma z) = 0``, ``z = W^P s``, needs ``A``
    VI      ``[II, III]`` with dependent columns removed (pass ``R``; III uses ``(B^{-1} R)``)
    ======= =================================================================================

    ``n_vectors`` limits IV and V (default: all, ``N_C``). The small coarse eigenproblems are solved
    densely (scipy) on every rank.
    """
    option = option.upper()
    if option == "I":
        return P.copy()
    if option in ("II", "III", "VI") and R is None:
        raise ValueError(f"deflation option ({option}) of Eq. (5.40) needs the restriction R")
    if option in ("II", "III"):
        return transpose(R)
    if option == "VI":
        from .transfer import normalised_transfer

        Pt, Rt = normalised_transfer(P, R)
        Pt.destroy()
        Z2, Z3 = transpose(R), transpose(Rt)
        Rt.destroy()
        Z = mixed_vectors([Z2, Z3])
        Z2.destroy()
        Z3.destroy()
        return Z
    if option in ("IV", "V"):
        if A is None:
            raise ValueError(f"deflation option ({option}) of Eq. (5.40) needs the matrix A")
        comm = P.getComm().tompi4py()
        Rm = transpose(P) if R is None else R
        AP = A.matMult(P)
        RAP = Rm.matMult(AP)
        Ac = gather_dense(RAP)
        RAP.destroy()
        if option == "IV":  # Ritz values of A_C
            theta, S = sla.eig(Ac)
            order = np.argsort(np.abs(theta))
        else:  # harmonic Ritz: (R A^T A P) s = gamma (R A^T P) s
            AT = transpose(A)
            RAT = Rm.matMult(AT)
            M1m, M2m = RAT.matMult(AP), RAT.matMult(P)
            M1, M2 = gather_dense(M1m), gather_dense(M2m)
            for o in (AT, RAT, M1m, M2m):
                o.destroy()
            theta, S = sla.eig(M1, M2)
            order = np.argsort(np.abs(theta))
        AP.destroy()
        if R is None:
            Rm.destroy()
        m = S.shape[1] if n_vectors is None else int(n_vectors)
        S = np.real(S[:, order[:m]])
        Zl = sp.csr_matrix(local_csr(P) @ S)
        return mat_from_local_csr(Zl, m, comm)
    raise ValueError(f"unknown deflation option {option!r}: choose I, II, III, IV, V or VI")
