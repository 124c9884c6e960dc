r"""Diagnostics of an assembled operator and of a solution: the M-matrix sign pattern and the discrete
maximum principle.

* :func:`matrix_diagnostics`: per owned row of a (distributed) AIJ matrix, the sign pattern of an
  M-matrix (Definition 4.14: positive diagonal, non-positive off-diagonal entries; with the row sums
  of Lemma 4.19 these rows give a monotone operator), the rows with a positive off-diagonal entry,
  the largest ratio ``|a_IJ| / a_II`` of an off-diagonal entry to the diagonal and the row-sum defect
  ``|sum_J a_IJ| / a_II`` (zero for an operator that is exact for constants, Eq. (4.7)). Dirichlet
  rows (``dirichlet_rows``) are left out: they are ``D u_I = D g_I``.
* :func:`data_range_diagnostics`: for a problem without sources (q = 0) with Dirichlet data ``g``
  (and no-flow or no Neumann sides), the exact solution lies in ``[min g, max g]``; the number of
  unknowns outside that range and the worst overshoot beyond it.

Both are collective (every rank calls them) and give the same numbers on any number of ranks.
"""

from __future__ import annotations

from typing import Any

import numba
import numpy as np
import numpy.typing as npt
from mpi4py import MPI
from petsc4py import PETSc

__all__ = ["matrix_diagnostics", "data_range_diagnostics", "row_sign_diagnostics"]

#: relative size of an off-diagonal entry (to the diagonal) below which its sign does not count
SIGN_TOL = 1e-12
#: relative overshoot (to the data range) below which an unknown counts as inside the data range
RANGE_TOL = 1e-9


@numba.njit(cache=True)
def _row_sums(indptr, indices, values, row_global):
    """Per CSR row: diagonal, row sum, largest positive off-diagonal (0 if none), largest |off-diagonal|."""
    nr = len(indptr) - 1
    diag, rsum, pos, mag = np.zeros(nr), np.zeros(nr), np.zeros(nr), np.zeros(nr)
    for i in range(nr):
        for k in range(indptr[i], indptr[i + 1]):
            v = values[k]
            rsum[i] += v
            if indices[k] == row_global[i]:
                diag[i] += v
            else:
                if v > pos[i]:
                    pos[i] = v
                if abs(v) > mag[i]:
                    mag[i] = abs(v)
    return diag, rsum, pos, mag


def row_sign_diagnostics(indptr: npt.NDArray[np.integer], indices: npt.NDArray[np.integer],
                         values: npt.NDArray[np.float64], row_global: npt.NDArray[np.integer],
                         tol: float = SIGN_TOL) -> dict[str, npt.NDArray]:
    """Per row of a CSR block (global column indices, ``row_global`` the rows' global indices):
    ``diag``, ``max_positive_offdiag / diag`` (``positive_ratio``), ``max |offdiag| / diag``
    (``offdiag_ratio``), ``|row sum| / diag`` (``row_sum_defect``) and ``m_pattern`` (diag > 0 and no
    off-diagonal entry above ``tol * diag``)."""
    indptr = np.asarray(indptr, np.int64)
    diag, rsum, pos, mag = _row_sums(indptr, np.asarray(indices, np.int64), np.asarray(values, np.float64),
                                     np.asarray(row_global, np.int64))
    with np.errstate(divide="ignore", invalid="ignore"):
        d = np.where(diag > 0, diag, np.nan)
        pr, orat, rdef = pos / d, mag / d, np.abs(rsum) / d
    m_pattern = (diag > 0) & ~(pos > tol * np.abs(diag))
    return {"diag": diag, "positive_ratio": pr, "offdiag_ratio": orat, "row_sum_defect": rdef,
            "m_pattern": m_pattern}


def matrix_diagnostics(A: PETSc.Mat, dirichlet_rows: npt.ArrayLike | None = None,
                       tol: float = SIGN_TOL) -> dict[str, Any]:
    """M-matrix and row-sum diagnostics of the owned rows of ``A`` (collective), Dirichlet rows left out.

    ``dirichlet_rows``: a boolean mask over the owned rows (or ``None``: every row counts).
    Returns ``n_rows_checked``, ``m_matrix_row_fraction`` (rows with the sign pattern of an M-matrix),
    ``n_rows_positive_offdiag``, ``n_rows_nonpositive_diag``, ``max_positive_offdiag_ratio``,
    ``max_offdiag_ratio`` (largest ``|a_IJ| / a_II``), ``max_row_sum_defect`` and
    ``n_rows_row_sum_defect`` (rows with ``|sum_J a_IJ| > 1e-8 a_II``)."""
    comm = A.getComm().tompi4py()
    ai, aj, av = A.getValuesCSR()
    r0, r1 = A.getOwnershipRange()
    d = row_sign_diagnostics(ai, aj, av, np.arange(r0, r1), tol)
    keep = np.ones(r1 - r0, bool)
    if dirichlet_rows is not None:
        mask = np.asarray(dirichlet_rows, bool)
        if mask.shape != keep.shape:
            raise ValueError(f"dirichlet_rows has {mask.size} entries for {keep.size} owned rows")
        keep &= ~mask
    n = int(comm.allreduce(int(keep.sum())))
    n_m = int(comm.allreduce(int(d["m_pattern"][keep].sum())))
    good = keep & (d["diag"] > 0)

    def gmax(a: npt.NDArray) -> float | None:
        loc = float(np.max(a[good])) if good.any() else -np.inf
        val = comm.allreduce(loc, op=MPI.MAX)
        return None if not np.isfinite(val) else float(val)

    return {"n_rows_checked": n,
            "m_matrix_row_fraction": (n_m / n) if n else None,
            "n_rows_positive_offdiag": int(comm.allreduce(int((keep & (d["positive_ratio"] > tol)).sum()))),
            "n_rows_nonpositive_diag": int(comm.allreduce(int((keep & ~(d["diag"] > 0)).sum()))),
            "max_positive_offdiag_ratio": gmax(d["positive_ratio"]),
            "max_offdiag_ratio": gmax(d["offdiag_ratio"]),
            "max_row_sum_defect": gmax(d["row_sum_defect"]),
            "n_rows_row_sum_defect": int(comm.allreduce(int((good & (d["row_sum_defect"] > 1e-8)).sum())))}


def data_range_diagnostics(comm: Any, u: npt.ArrayLike, boundary_values: npt.ArrayLike,
                           tol: float = RANGE_TOL) -> dict[str, Any]:
    """Discrete maximum principle of a source-free solution (collective).

    ``u``: this rank's unknowns; ``boundary_values``: the Dirichlet data at any points this rank holds
    (the range is the global ``[min, max]`` of all ranks' values). Returns ``data_min``, ``data_max``,
    ``n_outside_data_range`` (unknowns beyond the range by more than ``tol`` times its width, or ``tol``
    for constant data) and ``worst_overshoot`` (the largest distance beyond it, 0 inside)."""
    u = np.asarray(u, np.float64).ravel()
    g = np.asarray(boundary_values, np.float64).ravel()
    lo = comm.allreduce(float(g.min()) if g.size else np.inf, op=MPI.MIN)
    hi = comm.allreduce(float(g.max()) if g.size else -np.inf, op=MPI.MAX)
    if not (np.isfinite(lo) and np.isfinite(hi)):
        raise ValueError("data_range_diagnostics: no boundary values on any rank")
    eps = tol * max(hi - lo, 1.0 if hi == lo else 0.0)
    over = np.maximum(u - hi, lo - u)
    n_out = int(comm.allreduce(int((over > eps).sum())))
    worst = comm.allreduce(float(over.max()) if u.size else -np.inf, op=MPI.MAX)
    return {"data_min": float(lo), "data_max": float(hi), "n_outside_data_range": n_out,
            "worst_overshoot": max(float(worst), 0.0)}
