r"""Structure labels from the operator: one label per connected cluster of strong couplings.

The physics-based deflation space of section 5.4 (``Z_1``, one vector per island or fracture) needs
labels of the high-permeability structures. Without them these are derived from what a PC sees: a
coupling ``a_ij`` is *strong* when ``|a_ij| >= threshold * s``, ``s`` the global median of the
off-diagonal ``|a_ij|`` (the background transmissibility when the structures cover less than half of
the domain); with a coefficient ``K`` a cell is *high* when ``K_i >= threshold * median(K)`` and the
strong couplings are the matrix couplings between two high cells. Each connected component of the
graph of strong couplings with at least ``min_size`` unknowns is one label (numbered by its smallest
global row), ``-1`` elsewhere. One label per cluster, not one for all high cells: on the fractured
model this took GAMG-ICC from 17 to 7 iterations to an error of 1e-6 (issue 12).

The median is taken from a global histogram of ``log10`` values (1024 bins, exact to 0.5 % of a
decade), so serial and parallel runs give the same labels; the strong edges (few: those inside the
structures) are gathered on every rank for the components (scipy's ``connected_components``).
"""

from __future__ import annotations

from typing import Any

import numpy as np
import numpy.typing as npt
import scipy.sparse as sp
from mpi4py import MPI
from petsc4py import PETSc
from scipy.sparse.csgraph import connected_components

from .._parallel import local_csr, raise_collectively

__all__ = ["global_median", "strong_clusters"]

_BINS = 1024


def global_median(values: npt.NDArray[np.float64], comm: Any) -> float:
    """Median of the positive ``values`` of all ranks, from a histogram of ``log10`` (0 if none)."""
    v = np.asarray(values, float)
    v = np.log10(v[v > 0])
    lo = comm.allreduce(float(v.min()) if v.size else np.inf, op=MPI.MIN)
    hi = comm.allreduce(float(v.max()) if v.size else -np.inf, op=MPI.MAX)
    if not np.isfinite(lo):
        return 0.0
    if hi <= lo:
        return float(10.0 ** lo)
    counts = np.histogram(v, bins=_BINS, range=(lo, hi))[0].astype(np.int64)
    counts = comm.allreduce(counts, op=MPI.SUM)
    k = int(np.searchsorted(np.cumsum(counts), (counts.sum() + 1) // 2))
    return float(10.0 ** (lo + (k + 0.5) * (hi - lo) / _BINS))


def strong_clusters(
    A: PETSc.Mat,
    coefficient: npt.ArrayLike | None = None,
    *,
    threshold: float = 10.0,
    min_size: int = 2,
) -> npt.NDArray[np.int64]:
    """Labels of the owned rows of ``A``: one per connected cluster of strong couplings, ``-1`` elsewhere.

    See the module docstring. ``coefficient`` (one value per owned row, e.g. the permeability) picks
    the high cells; without it the matrix values decide. Refuses a threshold ``<= 1``, a
    ``min_size < 1`` and a coefficient of the wrong length, on every rank.
    """
    comm = A.getComm().tompi4py()
    n = A.getLocalSize()[0]
    r0 = A.getOwnershipRange()[0]
    msg = None
    if not threshold > 1.0:
        msg = f"cluster threshold must be > 1, got {threshold}"
    elif min_size < 1:
        msg = f"cluster min_size must be >= 1, got {min_size}"
    elif coefficient is not None and np.asarray(coefficient).shape[0] != n:
        msg = f"coefficient has {np.asarray(coefficient).shape[0]} values but the operator has {n} owned rows"
    raise_collectively(comm, msg)
    if coefficient is None:
        M = local_csr(A).tocoo()
        off = M.row + r0 != M.col
        rows, cols, a = M.row[off] + r0, M.col[off], np.abs(M.data[off])
        s = global_median(a, comm)
        strong = a >= threshold * s if s > 0 else np.zeros(a.shape, bool)
    else:
        K = np.asarray(coefficient, float)
        high = (K >= threshold * global_median(K, comm)).astype(PETSc.ScalarType)
        h = A.createVecLeft()
        h.setArray(high)
        B = A.duplicate(copy=True)
        B.diagonalScale(L=h, R=h)  # couplings between two high cells keep their value
        M = local_csr(B).tocoo()
        B.destroy()
        h.destroy()
        off = (M.row + r0 != M.col) & (M.data != 0)
        rows, cols = M.row[off] + r0, M.col[off]
        strong = np.ones(rows.shape, bool)
        # a high cell without a high neighbour is a cluster of one (kept when min_size is 1)
        isolated = np.flatnonzero(high > 0) + r0
        rows, cols = np.concatenate([rows, isolated]), np.concatenate([cols, isolated])
        strong = np.concatenate([strong, np.ones(isolated.shape, bool)])
    e = np.stack([rows[strong], cols[strong]]).astype(np.int64)
    e = e[:, e[0] <= e[1]] if coefficient is None else e
    edges = np.concatenate(comm.allgather(e), axis=1) if comm.size > 1 else e
    labels = np.full(n, -1, np.int64)
    if edges.shape[1] == 0:
        return labels
    nodes, inv = np.unique(edges.ravel(), return_inverse=True)
    inv = inv.reshape(2, -1)
    G = sp.coo_matrix((np.ones(inv.shape[1]), (inv[0], inv[1])), shape=(nodes.size, nodes.size))
    nc, comp = connected_components(G, directed=False)
    size = np.bincount(comp, minlength=nc)
    first = np.full(nc, np.iinfo(np.int64).max)
    np.minimum.at(first, comp, nodes)  # numbered by the smallest global row of each cluster
    keep = size >= min_size
    order = np.argsort(first[keep], kind="stable")
    new = np.full(nc, -1, np.int64)
    new[np.flatnonzero(keep)[order]] = np.arange(int(keep.sum()))
    mine = (nodes >= r0) & (nodes < r0 + n)
    labels[nodes[mine] - r0] = new[comp[mine]]
    return labels
