r"""Neighbour lists of a :class:`PointCloud`: the particles inside each owned particle's support.

``J`` is a neighbour of ``I`` when ``0 < |r_J - r_I| < support * h_IJ`` with the symmetrised smoothing
length ``h_IJ = (h_I + h_J) / 2`` of Eq. (2.39); the search radius is the largest such support,
Eq. (2.40). The search itself is scipy's ``cKDTree.sparse_distance_matrix`` (C++), the lists are then
put in CSR form by a JIT-compiled counting sort (``method="kdtree"``), or a JIT-compiled cell list
builds the CSR directly (``method="cells"``, the default). Measured on 1e6 particles of a 2D lattice
with f = 1.2 (21 neighbours each), one core: cKDTree (tree 0.54 s + ``sparse_distance_matrix``
3.5 s + CSR 0.6 s) against the cell list (see ``comparisons/isotropic/assembly_benchmark.py`` and
docs/reports/assembly_benchmark.md for the current figures).
"""

from __future__ import annotations

from dataclasses import dataclass

import numba
import numpy as np
import numpy.typing as npt
from scipy.spatial import cKDTree

from .._parallel import raise_collectively
from .pointcloud import PointCloud

__all__ = ["Neighbours", "find_neighbours", "neighbour_error", "build_cells", "gather_row", "row_search_workspace"]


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
def build_cells(x, h, support):
    """A uniform cell list of all local points with cells of size ``support * max(h)``.

    Returns ``(lo, nc, cs, start, pts, max_occupancy)``: the points of cell ``c`` (row-major over
    the ``nc`` cells per axis, the first axis slowest) are ``pts[start[c]:start[c + 1]]``."""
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
    maxocc = 0
    for c in range(ncell):
        maxocc = max(maxocc, start[c + 1])
        start[c + 1] += start[c]
    fill = start[:-1].copy()
    pts = np.empty(n, np.int64)
    for i in range(n):
        pts[fill[cid[i]]] = i
        fill[cid[i]] += 1
    return lo, nc, cs, start, pts, maxocc


@numba.njit(cache=True, error_model="numpy")
def row_search_workspace(dim, maxocc):
    """Scratch of :func:`gather_row` for a cell list with ``maxocc`` points per cell at most:
    ``(buf, d2buf, key)``."""
    cap = 3 ** dim * maxocc + 1
    return np.empty(cap, np.int64), np.empty(cap), np.empty(cap, np.int64)


@numba.njit(cache=True, error_model="numpy")
def gather_row(i, x, h, gidx, support, dup_tol, lo, nc, cs, start, pts, ws):
    """Neighbours of point ``i`` from the cell list: their local indices in ``ws[0][:count]``
    (sorted by global index) and squared distances in ``ws[1]``; returns
    ``(count, j_duplicate or -1)``. ``ws`` comes from :func:`row_search_workspace`.

    ``J`` is kept when ``dup_tol h_IJ < |r_J - r_I| < support h_IJ`` with ``h_IJ`` of Eq. (2.39)."""
    buf, d2buf, key = ws
    dim = x.shape[1]
    hi = h[i]
    xi0 = x[i, 0]
    xi1 = x[i, 1] if dim > 1 else 0.0
    xi2 = x[i, 2] if dim > 2 else 0.0
    ci0 = min(nc[0] - 1, int((xi0 - lo[0]) / cs))
    ci1 = min(nc[1] - 1, int((xi1 - lo[1]) / cs)) if dim > 1 else 0
    ci2 = min(nc[2] - 1, int((xi2 - lo[2]) / cs)) if dim > 2 else 0
    n = 0
    dup = -1
    for s_ in range(3 ** dim):
        k0 = ci0 + s_ // (3 ** (dim - 1)) - 1  # first axis slowest
        if k0 < 0 or k0 >= nc[0]:
            continue
        cc = k0
        if dim > 1:
            k1 = ci1 + (s_ // (3 ** (dim - 2))) % 3 - 1
            if k1 < 0 or k1 >= nc[1]:
                continue
            cc = cc * nc[1] + k1
        if dim > 2:
            k2 = ci2 + s_ % 3 - 1
            if k2 < 0 or k2 >= nc[2]:
                continue
            cc = cc * nc[2] + k2
        for q in range(start[cc], start[cc + 1]):
            j = pts[q]
            d0 = x[j, 0] - xi0
            d1 = x[j, 1] - xi1 if dim > 1 else 0.0
            d2 = x[j, 2] - xi2 if dim > 2 else 0.0
            r2 = d0 * d0 + d1 * d1 + d2 * d2
            hij = 0.5 * (hi + h[j])
            rdup = dup_tol * hij
            if r2 <= rdup * rdup:  # i itself, or a point on top of it
                if j != i and dup < 0:
                    dup = j
                continue
            rmax = support * hij
            buf[n] = j
            d2buf[n] = r2
            n += r2 < rmax * rmax  # branch-free append
    # insertion sort by global index (rows are short)
    for p in range(n):
        key[p] = gidx[buf[p]]
    for p in range(1, n):
        v = buf[p]
        dv = d2buf[p]
        gv = key[p]
        q = p - 1
        while q >= 0 and key[q] > gv:
            buf[q + 1] = buf[q]
            d2buf[q + 1] = d2buf[q]
            key[q + 1] = key[q]
            q -= 1
        buf[q + 1] = v
        d2buf[q + 1] = dv
        key[q + 1] = gv
    return n, dup


@numba.njit(cache=True, error_model="numpy")
def _cell_list_csr(n_owned, x, h, gidx, support, dup_tol):
    """Neighbour CSR of the owned points by a uniform cell list of size support * max(h), in one
    sweep (the output grows geometrically; it is not counted first)."""
    dim = x.shape[1]
    lo, nc, cs, start, pts, maxocc = build_cells(x, h, support)
    ws = row_search_workspace(dim, maxocc)
    buf = ws[0]
    indptr = np.zeros(n_owned + 1, np.int64)
    cap = min(n_owned, 1024) * (3 ** dim * maxocc) + 16  # then extrapolated from the rows done
    indices = np.empty(cap, np.int64)
    dup_i = -1
    dup_j = -1
    o = 0
    for i in range(n_owned):
        n, dup = gather_row(i, x, h, gidx, support, dup_tol, lo, nc, cs, start, pts, ws)
        if dup >= 0 and dup_i < 0:
            dup_i = i
            dup_j = dup
        if o + n > cap:
            cap = max(cap + cap // 2, int(1.25 * o / max(i, 1) * n_owned) + n + 64)
            grown = np.empty(cap, np.int64)
            grown[:o] = indices[:o]
            indices = grown
        for k in range(n):
            indices[o + k] = buf[k]
        o += n
        indptr[i + 1] = o
    return indptr, indices[:o], dup_i, dup_j  # untouched capacity is never paged in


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
    msg = neighbour_error(cloud, dup_i, dup_j, np.diff(indptr), kernel_support, min_neighbours)
    raise_collectively(cloud.comm, msg)
    return Neighbours(indptr=indptr, indices=indices, kernel_support=float(kernel_support))


def neighbour_error(cloud: PointCloud, dup_i: int, dup_j: int, counts: npt.NDArray[np.integer],
                    kernel_support: float, min_neighbours: int = 1) -> str | None:
    """The message for coincident points (local ``dup_i``, ``dup_j``; -1 if none) or for owned
    particles with fewer than ``min_neighbours`` neighbours, or None (this rank only: raise it with
    :func:`~meshless_plugin._parallel.raise_collectively`)."""
    msg = None
    if dup_i >= 0:
        gi, gj = int(cloud.global_index[dup_i]), int(cloud.global_index[dup_j])
        msg = (f"duplicate points: particles {min(gi, gj)} and {max(gi, gj)} coincide at "
               f"{cloud.x[dup_i].tolist()}; remove one of them")
    else:
        few = np.flatnonzero(counts < min_neighbours)
        if few.size:
            I = int(few[0])
            msg = (f"particle {int(cloud.global_index[I])} at {cloud.x[I].tolist()} has "
                   f"{int(counts[I])} neighbour(s) inside its support (h = {cloud.h[I]:.4g}, "
                   f"support = {kernel_support:g} h), needs at least {min_neighbours}; "
                   f"{few.size} particle(s) are affected: increase smoothing_factor")
    return msg
