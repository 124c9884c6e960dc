r"""Neighbour lists of a :class:`PointCloud`: the particles inside each owned particle's support.

``J`` is a neighbour of ``I`` when ``0 < |r_J - r_I| < support * h_IJ`` with the symmetrised smoothing
length ``h_IJ = (h_I + h_J) / 2`` of Eq. (2.39); the search radius is the largest such support,
Eq. (2.40). The search itself is scipy's ``cKDTree.sparse_distance_matrix`` (C++), the lists are then
put in CSR form by a JIT-compiled counting sort.
"""

from __future__ import annotations

from dataclasses import dataclass

import numba
import numpy as np
import numpy.typing as npt
from mpi4py import MPI
from scipy.spatial import cKDTree

from .._mpi import raise_collectively
from .pointcloud import PointCloud

__all__ = ["Neighbours", "find_neighbours"]


@dataclass(frozen=True)
class Neighbours:
    """CSR neighbour lists of the owned particles (self excluded).

    ``indices[indptr[I]:indptr[I+1]]`` are the local indices (owned or ghost) of the neighbours of
    owned particle ``I``, sorted by global index.
    """

    indptr: npt.NDArray[np.int64]
    indices: npt.NDArray[np.int64]
    kernel_support: float

    @property
    def n_pairs(self) -> int:
        return int(self.indices.size)

    def counts(self) -> npt.NDArray[np.int64]:
        return np.diff(self.indptr)

    @property
    def max_degree(self) -> int:
        return int(np.max(np.diff(self.indptr))) if self.indptr.size > 1 else 0


@numba.njit(cache=True)
def _csr_filter(n_owned, ii, jj, dd, h, gidx, support, dup_tol):
    """Counting sort of (i, j, d) by i, keep 0 < d < support * (h_i + h_j) / 2, sort rows by gidx."""
    m = ii.size
    keep = np.zeros(m, np.bool_)
    counts = np.zeros(n_owned + 1, np.int64)
    dup_i = -1
    dup_j = -1
    for k in range(m):
        i = ii[k]
        j = jj[k]
        if i == j:
            continue
        hij = 0.5 * (h[i] + h[j])
        if dd[k] <= dup_tol * hij:
            if dup_i < 0:
                dup_i = i
                dup_j = j
            continue
        if dd[k] < support * hij:
            keep[k] = True
            counts[i + 1] += 1
    indptr = np.cumsum(counts)
    fill = indptr[:-1].copy()
    indices = np.empty(indptr[-1], np.int64)
    for k in range(m):
        if keep[k]:
            i = ii[k]
            indices[fill[i]] = jj[k]
            fill[i] += 1
    # insertion sort of each row by global index (rows are short)
    for i in range(n_owned):
        a, b = indptr[i], indptr[i + 1]
        for p in range(a + 1, b):
            v = indices[p]
            gv = gidx[v]
            q = p - 1
            while q >= a and gidx[indices[q]] > gv:
                indices[q + 1] = indices[q]
                q -= 1
            indices[q + 1] = v
    return indptr, indices, dup_i, dup_j


def find_neighbours(cloud: PointCloud, kernel_support: float, min_neighbours: int = 1) -> Neighbours:
    """Neighbour lists of all owned particles; bad clouds raise a collective ``ValueError``.

    Raises
    ------
    ValueError
        If two particles coincide (naming both, with coordinates), or if a particle has fewer than
        ``min_neighbours`` neighbours inside its support (an isolated point: name, coordinates and
        smoothing length are given, with the fix: a larger ``smoothing_factor``).
    """
    x = cloud.x
    n_owned = cloud.n_owned
    hmax_local = float(cloud.h.max()) if cloud.n_local else 0.0
    radius = kernel_support * hmax_local * (1.0 + 1e-12)
    if cloud.n_local:
        tree_all = cKDTree(x)
        tree_own = cKDTree(x[:n_owned]) if n_owned < cloud.n_local else tree_all
        pairs = tree_own.sparse_distance_matrix(tree_all, radius, output_type="ndarray")
        ii = np.ascontiguousarray(pairs["i"], dtype=np.int64)
        jj = np.ascontiguousarray(pairs["j"], dtype=np.int64)
        dd = np.ascontiguousarray(pairs["v"], dtype=np.float64)
        # sparse_distance_matrix drops exact zero distances: find coincident points separately
        dup = tree_all.query_pairs(1e-12 * max(hmax_local, 1e-300), output_type="ndarray")
    else:
        ii = jj = np.zeros(0, np.int64)
        dd = np.zeros(0)
        dup = np.zeros((0, 2), np.int64)
    indptr, indices, dup_i, dup_j = _csr_filter(
        n_owned, ii, jj, dd, cloud.h, cloud.global_index, float(kernel_support), 1e-12
    )
    msg = None
    if len(dup):
        dup_i, dup_j = int(dup[0, 0]), int(dup[0, 1])
    if dup_i >= 0:
        gi, gj = int(cloud.global_index[dup_i]), int(cloud.global_index[dup_j])
        msg = (f"duplicate points: particles {min(gi, gj)} and {max(gi, gj)} coincide at "
               f"{cloud.x[dup_i].tolist()}; remove one of them")
    else:
        counts = np.diff(indptr)
        few = np.flatnonzero(counts < min_neighbours)
        if few.size:
            I = int(few[0])
            msg = (f"particle {int(cloud.global_index[I])} at {cloud.x[I].tolist()} has "
                   f"{int(counts[I])} neighbour(s) inside its support (h = {cloud.h[I]:.4g}, "
                   f"support = {kernel_support:g} h), needs at least {min_neighbours}; "
                   f"{few.size} particle(s) are affected: increase smoothing_factor")
    raise_collectively(cloud.comm, msg)
    return Neighbours(indptr=indptr, indices=indices, kernel_support=float(kernel_support))
