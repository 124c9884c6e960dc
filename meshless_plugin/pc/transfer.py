r"""Meshless transfer operators between fine and coarse point sets, Eqs. (5.32)-(5.38) of [Thesis]_.

The fine points ``S_F`` are the unknowns of the matrix (cell centres, nodes, particles), distributed
with the rows; the coarse points ``S_C`` are few, and every rank holds all of them. Each step is a
small public function:

- coarse points: :func:`lattice_coarse_points`, :func:`kmeans_coarse_points`,
  :func:`subdomain_coarse_points`; a partition of the fine points: :func:`partition_points`;
- kernel weights ``V_J W(r_I - xi_J, h)``: :func:`meshless_weights`;
- prolongation ``W^P`` (zeroth order (5.32), first order (5.33)-(5.34)): :func:`build_prolongation`;
- restriction ``W^R`` (zeroth order (5.35), first order (5.36)-(5.37)): :func:`build_restriction`,
  with the corrected gradient on the fine points :func:`fine_gradient`;
- normalised forms and the options (I)-(VII) of (5.38): :func:`normalised_transfer`,
  :func:`transfer_pair`.

All operators are distributed PETSc matrices: ``P`` is ``N_F x N_C`` with the fine rows split like
the operator's rows and the coarse columns split by PETSc's contiguous rule.

References
----------
.. [Thesis] A. Lukyanov, Meshless numerical methods applied to multiphysics and multiscale
   problems, PhD thesis, TU Delft, 2019.
"""

from __future__ import annotations

import logging
from typing import Any, Literal

import numpy as np
import numpy.typing as npt
import scipy.sparse as sp
from mpi4py import MPI
from petsc4py import PETSc
from scipy.spatial import cKDTree

from .._parallel import as_comm as _comm
from .._parallel import gather_dense, local_csr, mat_from_local_csr, raise_collectively, transpose
from ..kernels import get_kernel

logger = logging.getLogger(__name__)

__all__ = [
    "bounding_box",
    "build_prolongation",
    "build_restriction",
    "coarse_gradient",
    "coarse_spacing",
    "dense_inverse",
    "fine_gradient",
    "kmeans_coarse_points",
    "lattice_coarse_points",
    "meshless_weights",
    "normalised_transfer",
    "partition_points",
    "subdomain_coarse_points",
    "transfer_pair",
]

TRANSFER_OPTIONS = ("I", "II", "III", "IV", "V", "VI", "VII")


def bounding_box(X: npt.NDArray[np.float64], comm: Any = None) -> npt.NDArray[np.float64]:
    """Global ``(dim, 2)`` bounding box of the fine points distributed over ``comm``."""
    comm = _comm(comm)
    X = np.atleast_2d(X)
    lo = X.min(axis=0) if X.shape[0] else np.full(X.shape[1], np.inf)
    hi = X.max(axis=0) if X.shape[0] else np.full(X.shape[1], -np.inf)
    lo, hi = np.ascontiguousarray(lo, float), np.ascontiguousarray(hi, float)
    comm.Allreduce(MPI.IN_PLACE, lo, op=MPI.MIN)
    comm.Allreduce(MPI.IN_PLACE, hi, op=MPI.MAX)
    return np.stack([lo, hi], axis=1)


def _lattice_shape(extent: npt.NDArray[np.float64], n: int) -> tuple[int, ...]:
    """Points per direction, about ``n`` in all, proportional to the box extents."""
    ext = np.maximum(extent, 1e-300)
    active = extent > 1e-12 * ext.max()
    d = int(active.sum())
    base = (n / np.prod(ext[active])) ** (1.0 / d)
    shape = np.where(active, np.maximum(np.rint(ext * base), 1), 1).astype(int)
    return tuple(int(s) for s in shape)


def lattice_coarse_points(
    X: npt.NDArray[np.float64], n: int | tuple[int, ...], comm: Any = None
) -> npt.NDArray[np.float64]:
    """Coarse points at the centres of a lattice of boxes covering the fine points' bounding box.

    ``n`` is the approximate total number (split proportionally to the extents) or a shape.

    Examples
    --------
    >>> X = np.random.default_rng(0).random((500, 2))
    >>> lattice_coarse_points(X, (2, 2)).round(2).tolist()[:2]
    [[0.25, 0.25], [0.25, 0.75]]
    """
    box = bounding_box(X, comm)
    ext = box[:, 1] - box[:, 0]
    shape = tuple(n) if isinstance(n, (tuple, list)) else _lattice_shape(ext, int(n))
    axes = [box[a, 0] + (np.arange(s) + 0.5) * ext[a] / s for a, s in enumerate(shape)]
    grid = np.meshgrid(*axes, indexing="ij")
    return np.stack([g.ravel() for g in grid], axis=1)


def kmeans_coarse_points(
    X: npt.NDArray[np.float64], n: int, comm: Any = None, *, iterations: int = 15, seed: int = 0
) -> npt.NDArray[np.float64]:
    """Coarse points as the centroids of a distributed k-means (Lloyd) clustering of the fine points.

    Starts from a slightly perturbed lattice (:func:`lattice_coarse_points`); empty clusters keep
    their centre. Deterministic and independent of the number of ranks up to round-off.
    """
    comm = _comm(comm)
    C = lattice_coarse_points(X, n, comm)
    box = bounding_box(X, comm)
    rng = np.random.default_rng(seed)
    C = C + 1e-3 * rng.standard_normal(C.shape) * (box[:, 1] - box[:, 0])
    for _ in range(iterations):
        lab = cKDTree(C).query(X)[1] if X.shape[0] else np.zeros(0, int)
        s = np.zeros_like(C)
        np.add.at(s, lab, X)
        c = np.bincount(lab, minlength=C.shape[0]).astype(float)
        s = comm.allreduce(s, op=MPI.SUM)
        c = comm.allreduce(c, op=MPI.SUM)
        nz = c > 0
        C[nz] = s[nz] / c[nz, None]
    return C


def subdomain_coarse_points(
    X: npt.NDArray[np.float64], parts: npt.NDArray[np.int64], n_parts: int | None = None, comm: Any = None
) -> npt.NDArray[np.float64]:
    """One coarse point per subdomain: the centroid of its fine points (labels ``parts``)."""
    comm = _comm(comm)
    n_parts = int(comm.allreduce(int(parts.max()) + 1 if parts.size else 0, op=MPI.MAX)) if n_parts is None else n_parts
    s = np.zeros((n_parts, X.shape[1]))
    np.add.at(s, parts, X)
    c = np.bincount(parts, minlength=n_parts).astype(float)
    s = comm.allreduce(s, op=MPI.SUM)
    c = comm.allreduce(c, op=MPI.SUM)
    raise_collectively(comm, None if np.all(c > 0) else f"{int((c == 0).sum())} subdomains are empty")
    return s / c[:, None]


def partition_points(
    X: npt.NDArray[np.float64],
    n_parts: int,
    comm: Any = None,
    *,
    method: Literal["lattice", "kmeans"] = "lattice",
) -> npt.NDArray[np.int64]:
    """Non-overlapping subdomains of the fine points (labels ``0..n_parts'-1``) for Eq. (5.24).

    ``"lattice"``: boxes of a lattice over the bounding box (the coarse grid of a Cartesian
    model); ``"kmeans"``: Voronoi cells of :func:`kmeans_coarse_points`. Empty boxes are dropped
    and the labels compressed, so the number of parts may be smaller than requested. (Graph
    partitioners through PETSc ``MatPartitioning`` need ParMETIS or PT-Scotch, which this PETSc build
    lacks.)

    Examples
    --------
    >>> X = np.array([[0.1, 0.1], [0.9, 0.1], [0.1, 0.9], [0.9, 0.9]])
    >>> partition_points(X, 4).tolist()
    [0, 2, 1, 3]
    """
    comm = _comm(comm)
    if method == "lattice":
        box = bounding_box(X, comm)
        ext = np.maximum(box[:, 1] - box[:, 0], 1e-300)
        shape = _lattice_shape(box[:, 1] - box[:, 0], n_parts)
        ij = np.floor((X - box[:, 0]) / ext * np.asarray(shape)).astype(np.int64)
        ij = np.clip(ij, 0, np.asarray(shape) - 1)
        lab = np.ravel_multi_index(tuple(ij.T), shape) if X.shape[0] else np.zeros(0, np.int64)
        ntot = int(np.prod(shape))
    elif method == "kmeans":
        C = kmeans_coarse_points(X, n_parts, comm)
        lab = cKDTree(C).query(X)[1] if X.shape[0] else np.zeros(0, np.int64)
        ntot = C.shape[0]
    else:
        raise ValueError(f"unknown partition method {method!r}: use 'lattice' or 'kmeans'")
    used = comm.allreduce(np.bincount(lab, minlength=ntot), op=MPI.SUM) > 0
    new = np.cumsum(used) - 1
    return new[lab].astype(np.int64)


def coarse_spacing(Y: npt.NDArray[np.float64]) -> float:
    """Typical coarse spacing: the median distance to the nearest other coarse point."""
    if Y.shape[0] < 2:
        return 1.0
    d = cKDTree(Y).query(Y, k=2)[0][:, 1]
    return float(np.median(d))


def _kernel_volumes(Y: npt.NDArray[np.float64], h: float, kernel: str) -> npt.NDArray[np.float64]:
    """SPH volumes ``V_J = 1 / sum_K W(xi_J - xi_K, h)`` (number density) of a point set."""
    k = get_kernel(kernel)
    tree = cKDTree(Y)
    pairs = tree.query_pairs(k.support * h, output_type="ndarray")
    dim = Y.shape[1]
    r = np.linalg.norm(Y[pairs[:, 0]] - Y[pairs[:, 1]], axis=1)
    w = k.W(r, h, dim)
    dens = np.full(Y.shape[0], float(k.W(np.zeros(1), h, dim)[0]))
    np.add.at(dens, pairs[:, 0], w)
    np.add.at(dens, pairs[:, 1], w)
    return 1.0 / dens


def meshless_weights(
    X: npt.NDArray[np.float64],
    Y: npt.NDArray[np.float64],
    h: float,
    *,
    kernel: str = "cubic",
    volumes: npt.NDArray[np.float64] | None = None,
) -> sp.csr_matrix:
    """Kernel weights ``V_J W(|x_I - y_J|, h)`` of Eq. (5.32) as a local ``(len(X), len(Y))`` CSR matrix.

    ``volumes`` defaults to the SPH number-density volumes of ``Y``.

    Examples
    --------
    >>> Y = np.array([[0.0, 0.0], [1.0, 0.0]])
    >>> W = meshless_weights(np.array([[0.5, 0.0]]), Y, h=1.0)
    >>> bool(np.isclose(W[0, 0], W[0, 1]))
    True
    """
    k = get_kernel(kernel)
    X = np.atleast_2d(X)
    dim = X.shape[1]
    V = _kernel_volumes(Y, h, kernel) if volumes is None else np.asarray(volumes, float)
    if X.shape[0] == 0:
        return sp.csr_matrix((0, Y.shape[0]))
    res = cKDTree(X).sparse_distance_matrix(cKDTree(Y), k.support * h, output_type="ndarray")
    i, j, r = res["i"], res["j"], res["v"]
    w = k.W(r, h, dim) * V[j]
    keep = w > 0
    W = sp.csr_matrix((w[keep], (i[keep], j[keep])), shape=(X.shape[0], Y.shape[0]))
    W.sum_duplicates()
    return W


def coarse_gradient(Y: npt.NDArray[np.float64], h: float, *, kernel: str = "cubic") -> list[sp.csr_matrix]:
    r"""Corrected SPH gradient on the coarse points, the :math:`\nabla^*` of Eq. (5.34).

    Returns ``dim`` sparse ``(N_C, N_C)`` matrices ``G_a`` with
    :math:`(\nabla^* p)_a(\xi_J) = \sum_K (G_a)_{JK} p_K`, exact for linear ``p``:
    :math:`\nabla^* p_J = L_J^{-1}\sum_K V_K (p_K - p_J)\nabla_J W_{JK}`,
    :math:`L_J = \sum_K V_K \nabla_J W_{JK}\otimes(\xi_K - \xi_J)`.

    Examples
    --------
    >>> Y = np.stack(np.meshgrid(np.arange(5.0), np.arange(5.0), indexing="ij"), -1).reshape(-1, 2)
    >>> G = coarse_gradient(Y, h=1.2)
    >>> p = 2.0 * Y[:, 0] - Y[:, 1] + 3.0
    >>> bool(np.allclose(G[0] @ p, 2.0) and np.allclose(G[1] @ p, -1.0))
    True
    """
    k = get_kernel(kernel)
    n, dim = Y.shape
    V = _kernel_volumes(Y, h, kernel)
    pairs = cKDTree(Y).query_pairs(k.support * h, output_type="ndarray")
    J = np.concatenate([pairs[:, 0], pairs[:, 1]])
    Kk = np.concatenate([pairs[:, 1], pairs[:, 0]])
    dx = Y[J] - Y[Kk]
    gw = k.grad_W(dx, h) * V[Kk][:, None]  # V_K grad_J W(xi_J - xi_K)
    L = np.zeros((n, dim, dim))
    np.add.at(L, J, gw[:, :, None] * (Y[Kk] - Y[J])[:, None, :])
    Linv = np.linalg.pinv(L)
    raw = []
    for a in range(dim):
        M = sp.csr_matrix((gw[:, a], (J, Kk)), shape=(n, n))
        M = M - sp.diags(np.asarray(M.sum(axis=1)).ravel())
        raw.append(M.tocsr())
    return [sp.csr_matrix(sum(sp.diags(Linv[:, a, b]) @ raw[b] for b in range(dim))) for a in range(dim)]


def fine_gradient(
    X: npt.NDArray[np.float64], comm: Any = None, *, h: float, kernel: str = "cubic"
) -> list[PETSc.Mat]:
    r"""Corrected SPH gradient on the distributed fine points, the :math:`\nabla^*` of Eq. (5.37).

    Returns ``dim`` ``N_F x N_F`` MPIAIJ matrices ``G_a`` (rows split like ``X``) with
    :math:`(\nabla^* p)_a(\xi_J) = \sum_K (G_a)_{JK} p_K`,
    :math:`\nabla^* p_J = L_J^{-1}\sum_K (p_K - p_J)\nabla_J W_{JK}`,
    :math:`L_J = \sum_K \nabla_J W_{JK}\otimes(\xi_K - \xi_J)`: exact for linear ``p`` (unit
    volumes; the correction ``L_J`` makes the result independent of them for linear fields).
    Every rank gathers all fine coordinates to find its neighbours (fine for ~1e6 points).

    Examples
    --------
    >>> X = np.stack(np.meshgrid(np.arange(6.0), np.arange(6.0), indexing="ij"), -1).reshape(-1, 2)
    >>> G = fine_gradient(X, h=1.5)
    >>> p, g = PETSc.Vec().createWithArray(3.0 * X[:, 0] - X[:, 1]), PETSc.Vec().createSeq(36)
    >>> G[1].mult(p, g)
    >>> bool(np.allclose(g.getArray(), -1.0))
    True
    """
    comm = _comm(comm)
    X = np.atleast_2d(np.asarray(X, float))
    n, dim = X.shape
    Xall = np.concatenate(comm.allgather(X)) if comm.size > 1 else X
    offset = int(comm.exscan(n) or 0) if comm.size > 1 else 0
    N = Xall.shape[0]
    k = get_kernel(kernel)
    res = cKDTree(X).sparse_distance_matrix(cKDTree(Xall), k.support * h, output_type="ndarray")
    i, j = res["i"], res["j"]
    keep = j != i + offset
    i, j = i[keep], j[keep]
    gw = k.grad_W(X[i] - Xall[j], h)  # grad_J W(xi_J - xi_K), J owned
    L = np.zeros((n, dim, dim))
    np.add.at(L, i, gw[:, :, None] * (Xall[j] - X[i])[:, None, :])
    Linv = np.linalg.pinv(L)
    diag_cols = offset + np.arange(n)
    raw = []
    for a in range(dim):
        M = sp.csr_matrix((gw[:, a], (i, j)), shape=(n, N))
        rs = np.asarray(M.sum(axis=1)).ravel()
        raw.append((M - sp.csr_matrix((rs, (np.arange(n), diag_cols)), shape=(n, N))).tocsr())
    out = []
    for a in range(dim):
        Ga = sp.csr_matrix(sum(sp.diags(Linv[:, a, b]) @ raw[b] for b in range(dim)))
        Ga.eliminate_zeros()
        out.append(mat_from_local_csr(Ga, N, comm))
    return out


def _default_h(Y: npt.NDArray[np.float64], h: float | None, h_factor: float) -> float:
    return float(h) if h is not None else h_factor * coarse_spacing(Y)


def build_prolongation(
    X: npt.NDArray[np.float64],
    Y: npt.NDArray[np.float64],
    comm: Any = None,
    *,
    h: float | None = None,
    h_factor: float = 1.0,
    order: int = 1,
    kernel: str = "cubic",
    normalise: bool = True,
) -> PETSc.Mat:
    r"""Meshless prolongation ``W^P: S_C -> S_F`` (``N_F x N_C`` MPIAIJ), Eqs. (5.32)-(5.34).

    Parameters
    ----------
    X : (nloc, dim) owned fine points
    Y : (N_C, dim) all coarse points (the same on every rank)
    h : coarse smoothing length ``h_C``; default ``h_factor`` times :func:`coarse_spacing`
    order : 0 for Eq. (5.32), 1 for the first-order consistent Eq. (5.33)-(5.34)
    normalise : divide the weights by their row sum (Shepard), so that constants are reproduced;
        the first-order form needs it to be exact for linear pressure.

    Notes
    -----
    With Shepard weights :math:`\phi_{IJ}` and the corrected coarse gradient ``G_a``
    (:func:`coarse_gradient`), Eq. (5.33) reads
    :math:`p_F(r_I) = \sum_J \phi_{IJ}[p_J + (r_I - \xi_J)\cdot\nabla^* p_J]`, i.e.
    ``P = Phi + sum_a (diag(x_a) Phi - Phi diag(xi_a)) G_a``. Fine points outside every coarse
    support are an error (raise ``h``).
    """
    comm = _comm(comm)
    X = np.atleast_2d(np.asarray(X, float))
    hc = _default_h(Y, h, h_factor)
    Phi = meshless_weights(X, Y, hc, kernel=kernel)  # Eq. (5.32)
    rs = np.asarray(Phi.sum(axis=1)).ravel()
    raise_collectively(
        comm,
        None if np.all(rs > 0) else f"{int((rs <= 0).sum())} fine points lie outside every coarse kernel "
        f"support (h_C = {hc:g}); increase h or h_factor",
    )
    if normalise or order == 1:
        Phi = sp.diags(1.0 / rs) @ Phi
    P = Phi
    if order == 1:  # Eq. (5.33)-(5.34)
        G = coarse_gradient(Y, hc, kernel=kernel)
        for a in range(X.shape[1]):
            Ma = sp.diags(X[:, a]) @ Phi - Phi @ sp.diags(Y[:, a])
            P = P + Ma @ G[a]
    elif order != 0:
        raise ValueError(f"order must be 0 or 1, got {order}")
    P = sp.csr_matrix(P)
    P.eliminate_zeros()
    return mat_from_local_csr(P, Y.shape[0], comm)


def build_restriction(
    X: npt.NDArray[np.float64],
    Y: npt.NDArray[np.float64],
    comm: Any = None,
    *,
    h: float,
    kernel: str = "cubic",
    volumes: npt.NDArray[np.float64] | float = 1.0,
    normalise: bool = True,
    order: int = 0,
) -> PETSc.Mat:
    r"""Meshless restriction ``W^R: S_F -> S_C`` (``N_C x N_F``), Eq. (5.35) or (5.36)-(5.37).

    :math:`p_C(X_J) = \sum_I V_I W(X_J - \xi_I, h_F) p_F(\xi_I)` with fine volumes ``V_I``
    (``volumes``) and fine smoothing length ``h``; with ``normalise`` every row is divided by its
    sum (a weighted average, exact for constants). Coarse points whose support contains no fine
    point are an error.

    ``order=1`` is the first-order consistent restriction (5.36)-(5.37), a Taylor expansion about
    each fine point with the corrected fine gradient ``G`` (:func:`fine_gradient`):
    :math:`p_C(X_J) = \sum_I \phi_{JI}[p_I + (X_J - \xi_I)\cdot\nabla^* p_I]`, i.e.
    ``R^T = Phi^T + sum_a G_a^T (Phi^T diag(X_a) - diag(xi_a) Phi^T)``. With normalised weights it
    is exact for linear ``p_F``. (The printed
    (5.36) has ``xi_J . G_2``; by analogy with (5.33)-(5.34) it must be ``xi_J . G_1``, which is
    what is implemented.)
    """
    comm = _comm(comm)
    X = np.atleast_2d(np.asarray(X, float))
    Vf = np.broadcast_to(np.asarray(volumes, float), (X.shape[0],))
    k = get_kernel(kernel)
    if X.shape[0]:
        res = cKDTree(X).sparse_distance_matrix(cKDTree(Y), k.support * h, output_type="ndarray")
        i, j, r = res["i"], res["j"], res["v"]
        w = k.W(r, h, X.shape[1]) * Vf[i]
    else:
        i = j = np.zeros(0, int)
        w = np.zeros(0)
    RT = sp.csr_matrix((w, (i, j)), shape=(X.shape[0], Y.shape[0]))
    cs = comm.allreduce(np.asarray(RT.sum(axis=0)).ravel(), op=MPI.SUM)
    raise_collectively(
        comm,
        None if np.all(cs > 0) else f"{int((cs <= 0).sum())} coarse points see no fine point within "
        f"{k.support}h_F (h_F = {h:g}); increase h",
    )
    if normalise or order == 1:
        RT = RT @ sp.diags(1.0 / cs)
    RTm = mat_from_local_csr(RT, Y.shape[0], comm)
    if order == 1:  # Eq. (5.36)-(5.37)
        for a, Ga in enumerate(fine_gradient(X, comm, h=h, kernel=kernel)):
            Ma = sp.csr_matrix(RT @ sp.diags(Y[:, a]) - sp.diags(X[:, a]) @ RT)
            Mm = mat_from_local_csr(Ma, Y.shape[0], comm)
            GtM = Ga.transposeMatMult(Mm)
            RTm.axpy(1.0, GtM, PETSc.Mat.Structure.DIFFERENT_NONZERO_PATTERN)
            for o in (Ga, Mm, GtM):
                o.destroy()
    elif order != 0:
        raise ValueError(f"order must be 0 or 1, got {order}")
    R = transpose(RTm)
    RTm.destroy()
    return R


def dense_inverse(B: npt.NDArray[np.float64]) -> npt.NDArray[np.float64]:
    """Inverse of a small dense matrix by PETSc's sequential LU (``MatLUFactor`` + ``MatMatSolve``).

    A singular ``B`` raises ``PETSc.Error`` (zero pivot).
    """
    n = B.shape[0]
    b_arr = np.array(B, dtype=PETSc.ScalarType, order="F")  # PETSc uses these buffers in place
    i_arr = np.asfortranarray(np.eye(n, dtype=PETSc.ScalarType))
    Bm = PETSc.Mat().createDense((n, n), array=b_arr, comm=PETSc.COMM_SELF)
    Bm.assemble()
    rp, cp = Bm.getOrdering("natural")
    Bm.factorLU(rp, cp)
    Id = PETSc.Mat().createDense((n, n), array=i_arr, comm=PETSc.COMM_SELF)
    Id.assemble()
    Xm = PETSc.Mat().createDense((n, n), comm=PETSc.COMM_SELF)
    Xm.setUp()
    Xm.assemble()
    Bm.matSolve(Id, Xm)
    out = np.array(Xm.getDenseArray())
    for o in (Bm, Id, Xm, rp, cp):
        o.destroy()
    return out


def normalised_transfer(Wp: PETSc.Mat, Wr: PETSc.Mat) -> tuple[PETSc.Mat, PETSc.Mat]:
    r"""The normalised operators of Eq. (5.38): ``W~P = W^P B^{-1}``, ``W~R = B^{-1} W^R``, ``B = W^R W^P``.

    ``B`` is ``N_C x N_C``; it is gathered and inverted by PETSc's sequential LU on every rank, so
    this is meant for coarse sets of up to a few thousand points. The results are dense in general
    and are returned as AIJ matrices holding the dense local blocks.
    """
    comm = Wp.getComm().tompi4py()
    Bm = Wr.matMult(Wp)
    B = gather_dense(Bm)
    Bm.destroy()
    Binv = dense_inverse(B)
    nc = B.shape[0]
    Pt = sp.csr_matrix(local_csr(Wp) @ Binv)  # Eq. (5.38), W~P
    WrT = transpose(Wr)
    Rt_T = sp.csr_matrix(local_csr(WrT) @ Binv.T)
    WrT.destroy()
    Pm = mat_from_local_csr(Pt, nc, comm)
    RTm = mat_from_local_csr(Rt_T, nc, comm)
    Rm = transpose(RTm)
    RTm.destroy()
    return Pm, Rm


def transfer_pair(Wp: PETSc.Mat, Wr: PETSc.Mat | None = None, option: str = "I") -> tuple[PETSc.Mat, PETSc.Mat]:
    r"""Prolongation and restriction ``(P, R)`` for the options (I)-(VII) of Eq. (5.38).

    ====== ================= ====================
    option P                 R
    ====== ================= ====================
    I      ``W^P``           ``(W^P)^T``
    II     ``W~P``           ``(W~P)^T``
    III    ``W^P``           ``W^R``
    IV     ``W^P``           ``W~R``
    V      ``W~P``           ``W^R``
    VI     ``(W^R)^T``       ``W^R``
    VII    ``(W~R)^T``       ``W~R``
    ====== ================= ====================

    Both returned matrices are new references (destroy them). Options other than (I) need ``Wr``.
    """
    option = option.upper()
    if option not in TRANSFER_OPTIONS:
        raise ValueError(f"unknown transfer option {option!r}: choose one of {', '.join(TRANSFER_OPTIONS)}")
    if option == "I":
        return Wp.copy(), transpose(Wp)
    if Wr is None:
        raise ValueError(f"transfer option ({option}) needs the restriction W^R (build_restriction)")
    if option == "III":
        return Wp.copy(), Wr.copy()
    if option == "VI":
        return transpose(Wr), Wr.copy()
    Pt, Rt = normalised_transfer(Wp, Wr)
    if option == "II":
        Rt.destroy()
        return Pt, transpose(Pt)
    if option == "IV":
        Pt.destroy()
        return Wp.copy(), Rt
    if option == "V":
        Rt.destroy()
        return Pt, Wr.copy()
    Pt.destroy()  # VII
    return transpose(Rt), Rt
