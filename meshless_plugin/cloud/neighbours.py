r"""Neighbour lists of a :class:`PointCloud`: the particles inside each owned particle's support.

``J`` is a neighbour of ``I`` when ``0 < |r_J - r_I| < support * h_IJ`` with the symmetrised smoothing
length ``h_IJ = (h_I + h_J) / 2`` of Eq. (2.39); the search radius is the largest such support,
Eq. (2.40). The search itself is scipy's ``cKDTree.sparse_distance_matrix`` (C++), the lists are then
put in CSR form by a JIT-compiled counting sort (``method="kdtree"``), or a JIT-compiled cell list
builds the CSR directly (``method="cells"``, the default). Measured on 1e6 particles of a 2D lattice
with f = 1.2 (21 neighbours each), one core: cKDTree (tree 0.54 s + ``sparse_distance_matrix``
3.5 s + CSR 0.6 s) against the cell list (see ``comparisons/isotropic/assembly_benchmark.py`` and
docs/assembly_benchmark.md for the current figures).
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


@numba.njit(cache=True, error_model="numpy")
def _cell_list_csr(n_owned, x, h, gidx, support, dup_tol):
    """Neighbour CSR of the owned points by a uniform cell list of size support * max(h)."""
    n, dim = x.shape
    hmax = 0.0
    for i in range(n):
        hmax = max(hmax, h[i])
    cs = support * hmax * (1.0 + 1e-12)
    lo = np.empty(dim)
    nc = np.empty(dim, np.int64)
    for a in range(dim):
        lo[a] = np.inf
        hi = -np.inf
        for i in range(n):
            lo[a] = min(lo[a], x[i, a])
            hi = max(hi, x[i, a])
        nc[a] = max(1, int((hi - lo[a]) / cs) + 1)
    ncell = 1
    for a in range(dim):
        ncell *= nc[a]
    cid = np.empty(n, np.int64)
    for i in range(n):
        c = 0
        for a in range(dim):
            k = min(nc[a] - 1, int((x[i, a] - lo[a]) / cs))
            c = c * nc[a] + k
        cid[i] = c
    start = np.zeros(ncell + 1, np.int64)
    for i in range(n):
        start[cid[i] + 1] += 1
    for c in range(ncell):
        start[c + 1] += start[c]
    fill = start[:-1].copy()
    pts = np.empty(n, np.int64)
    for i in range(n):
        pts[fill[cid[i]]] = i
        fill[cid[i]] += 1
    counts = np.zeros(n_owned + 1, np.int64)
    dup_i = -1
    dup_j = -1
    ijk = np.empty(dim, np.int64)
    off = np.empty(dim, np.int64)
    nstencil = 3 ** dim
    for sweep in range(2):
        if sweep == 1:
            for i in range(n_owned):
                counts[i + 1] += counts[i]
            indices = np.empty(counts[n_owned], np.int64)
            pos = counts[:-1].copy()
        else:
            indices = np.empty(0, np.int64)
            pos = np.empty(0, np.int64)
        for i in range(n_owned):
            c = cid[i]
            for a in range(dim - 1, -1, -1):
                ijk[a] = c % nc[a]
                c //= nc[a]
            for s_ in range(nstencil):
                t = s_
                ok = True
                cc = 0
                for a in range(dim):
                    off[a] = t % 3 - 1
                    t //= 3
                for a in range(dim):
                    k = ijk[a] + off[a]
                    if k < 0 or k >= nc[a]:
                        ok = False
                    cc = cc * nc[a] + k
                if not ok:
                    continue
                for q in range(start[cc], start[cc + 1]):
                    j = pts[q]
                    if j == i:
                        continue
                    d2 = 0.0
                    for a in range(dim):
                        dd = x[j, a] - x[i, a]
                        d2 += dd * dd
                    hij = 0.5 * (h[i] + h[j])
                    r = np.sqrt(d2)
                    if r <= dup_tol * hij:
                        if dup_i < 0:
                            dup_i = i
                            dup_j = j
                        continue
                    if r < support * hij:
                        if sweep == 0:
                            counts[i + 1] += 1
                        else:
                            indices[pos[i]] = j
                            pos[i] += 1
    indptr = counts
    for i in range(n_owned):
        a_, b_ = indptr[i], indptr[i + 1]
        for p in range(a_ + 1, b_):
            v = indices[p]
            gv = gidx[v]
            q = p - 1
            while q >= a_ and gidx[indices[q]] > gv:
                indices[q + 1] = indices[q]
                q -= 1
            indices[q + 1] = v
    return indptr, indices, dup_i, dup_j


def find_neighbours(cloud: PointCloud, kernel_support: float, min_neighbours: int = 1,
                    method: str = "cells") -> Neighbours:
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
    if method not in ("cells", "kdtree"):
        raise ValueError(f"method must be 'cells' or 'kdtree', got {method!r}")
    if method == "cells" and cloud.n_local:
        indptr, indices, dup_i, dup_j = _cell_list_csr(n_owned, x, cloud.h, cloud.global_index,
                                                       float(kernel_support), 1e-12)
        return _checked(cloud, indptr, indices, dup_i, dup_j, kernel_support, min_neighbours)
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
    if len(dup):
        dup_i, dup_j = int(dup[0, 0]), int(dup[0, 1])
    return _checked(cloud, indptr, indices, dup_i, dup_j, kernel_support, min_neighbours)


def _checked(cloud, indptr, indices, dup_i, dup_j, kernel_support, min_neighbours) -> Neighbours:
    msg = None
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
