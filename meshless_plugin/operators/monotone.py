r"""A monotone meshless full-tensor scheme: positive two-point stencils chosen by a linear programme per
particle, with a per-row certificate (``"mmpfa-monotone"``).

Route and why
-------------
Every row is of the two-point form (4.2), ``(A u)_I = sum_J T_IJ (u_I - u_J)``, and Lemma 4.19 asks
for ``T_IJ > 0`` for every neighbour ``J`` (Theorem 4.20: then the scheme is monotone). Scheme III
(4.62)-(4.72) meets it only statistically (Fig. 4.10) and breaks it for strong anisotropy (issue 13:
433 cells outside the data on anisotropy 1e3 at 30 degrees). Instead of hoping for the sign we
*choose* the coefficients: per particle, over its neighbours, a linear programme

.. math::

    \min_{T \ge 0} \sum_J T_{IJ} |r_J - r_I|^4 \quad\text{s.t.}\quad
    \sum_J T_{IJ} (r_J - r_I)(r_J - r_I)^T = 2 K_I, \qquad \sum_J T_{IJ} (r_J - r_I) = \operatorname{div} K_I,

the moment conditions under which ``sum_J T_IJ (u_J - u_I) = K:H u + (div K) . grad u + O(h)`` equals
``div(K grad u)`` for every quadratic ``u`` (Taylor expansion as in section 4.2), i.e. consistency of
second order in the moments, first order in the truncation on irregular clouds. ``T >= 0`` is the
sign condition of Lemma 4.19 imposed exactly rather than through (4.90)/(4.91); the objective, the
fourth moment, is the leading truncation term, so the LP picks the most compact positive stencil
(in the line of minimal positive stencils for meshfree finite differences, Seibold 2008). A linear
route was chosen over nonlinear two-point fluxes because it keeps a linear system (one solve, the
same solvers and PCs as the other schemes) and gives a certificate that can be checked entry by
entry.

Where no positive stencil exists in the neighbourhood (strong anisotropy needs neighbours nearly
along the principal direction: anisotropy ``a`` at an irrational angle needs a pair of directions
bracketing it within about ``2/sqrt(a)`` radians), the row is solved again over a wider neighbourhood
(``widen`` factors of the kernel support). A row that still has none keeps the positive stencil with
the smallest moment defect (slack variables with a large penalty): it stays monotone, loses
consistency there, and is reported (``rows_widened``, ``rows_inconsistent``, ``moment_defect``).

All rows of a chunk are one sparse LP (the rows are independent; HiGHS solves the block-diagonal
programme at once), so 1e4-1e5 particles cost seconds, not one LP call per particle.

Certificate (:func:`certify_rows`, checked by a test on every row): scheme rows have ``A_II > 0``,
``A_IJ <= 0`` (J != I), ``sum_J A_IJ = 0`` and the moment defect recorded; Dirichlet rows are
``D u_I = D g_I`` with ``D > 0``. With every scheme row linked to a Dirichlet row through its
stencil (checked by :func:`certify_rows` on one rank), ``A`` is an irreducibly diagonally dominant
M-matrix (Definition 4.14): ``A^-1 >= 0``, the discrete maximum principle holds.

Neumann rows are not provided (refused). On several ranks the widened neighbourhoods only reach the
cloud's ghost layer: build the cloud with ``kernel_support`` at least the widest radius.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field
from typing import Any

import numpy as np
import numpy.typing as npt
import scipy.sparse as sp
from petsc4py import PETSc
from scipy.optimize import linprog
from scipy.sparse import csgraph

from .._parallel import raise_collectively
from ..cloud import Neighbours, PointCloud, find_neighbours
from ..kernels import get_kernel
from .assembly import create_aij, row_kinds, scale_dirichlet_rows

__all__ = ["MonotoneOperator", "assemble_monotone", "positive_stencils", "certify_rows", "divergence_of_tensor",
           "WIDEN", "DEFECT_TOL"]

#: neighbourhood radii tried, as multiples of the kernel support ``support * h``
WIDEN = (1.0, 2.0, 3.0, 4.0)
#: moment defect (relative to the row's ``tr K``) below which a row counts as consistent
DEFECT_TOL = 1e-8
#: penalty of the moment slacks in the LP (the stencil terms are O(1) in scaled units)
_PENALTY = 1e6
#: rows per sparse LP
_CHUNK = 4000


@dataclass
class MonotoneOperator:
    """An assembled monotone operator (see :class:`~.mmpfa.TensorOperator`): ``A`` and the rows' report."""

    A: PETSc.Mat
    cloud: PointCloud
    scheme: str
    kernel: str
    row_kind: npt.NDArray[np.int8]
    #: per owned row: the radius factor used (0 for Dirichlet rows) and the relative moment defect
    radius_factor: npt.NDArray[np.float64]
    moment_defect: npt.NDArray[np.float64]
    n_widened: int
    n_inconsistent: int
    nnz: int
    time_neighbours: float
    time_assemble: float
    dirichlet_scale: float = 1.0
    gradient: str = "lp"
    n_fallback: int = 0
    time_stages: dict[str, float] = field(default_factory=dict)

    @property
    def n_repaired(self) -> int:
        """Rows that needed help (a wider neighbourhood, or no consistent positive stencil at all)."""
        return self.n_widened

    def destroy(self) -> None:
        if self.A is not None:
            self.A.destroy()
            self.A = None  # type: ignore[assignment]


def _moment_index(dim: int) -> list[tuple[int, int]]:
    return [(p, q) for p in range(dim) for q in range(p, dim)]


def divergence_of_tensor(cloud: PointCloud, K: npt.NDArray[np.float64], nb: Neighbours) -> npt.NDArray[np.float64]:
    """``(div K)_i = sum_j d_j K_ij`` at the owned particles, from least-squares gradients (weights
    ``1/|r|^2``) of the components of ``K`` over the neighbours."""
    n, dim = cloud.n_owned, cloud.dim
    rows = np.repeat(np.arange(n), np.diff(nb.indptr))
    d = cloud.x[nb.indices] - cloud.x[rows]
    w = 1.0 / np.einsum("ij,ij->i", d, d)
    M = np.zeros((n, dim, dim))
    np.add.at(M, rows, w[:, None, None] * d[:, :, None] * d[:, None, :])
    out = np.zeros((n, dim))
    for i in range(dim):
        for j in range(dim):
            df = K[nb.indices, i, j] - K[rows, i, j]
            rhs = np.zeros((n, dim))
            np.add.at(rhs, rows, (w * df)[:, None] * d)
            g = np.linalg.solve(M, rhs[..., None])[..., 0]
            out[:, i] += g[:, j]
    return out


def _solve_chunk(rows, pairs_ip, cols, dx, hI, KI, bI, dim):
    """One sparse LP for the rows of a chunk. ``dx``: (npairs, dim) neighbour offsets of the rows
    (CSR ``pairs_ip``). Returns ``T`` per pair (physical units) and the relative moment defect per row."""
    idx = _moment_index(dim)
    m = dim + len(idx)
    nr = len(rows)
    npairs = len(dx)
    prow = np.repeat(np.arange(nr), np.diff(pairs_ip))
    kap = np.trace(KI, axis1=1, axis2=2) / dim
    d = dx / hI[prow, None]
    # moment rows: first dim = first moments, then second moments (p <= q)
    coef = np.empty((npairs, m))
    coef[:, :dim] = d
    target = np.empty((nr, m))
    target[:, :dim] = bI * hI[:, None] / kap[:, None]
    for k, (p, q) in enumerate(idx):
        coef[:, dim + k] = d[:, p] * d[:, q]
        target[:, dim + k] = 2.0 * KI[:, p, q] / kap
    r = (prow[:, None] * m + np.arange(m)[None, :]).ravel()
    c = np.repeat(np.arange(npairs), m)
    keep = coef.ravel() != 0.0
    ns = 2 * m * nr  # slacks s+ and s- per moment
    srow = np.tile(np.arange(m * nr), 2)
    scol = npairs + np.arange(ns)
    sval = np.concatenate([np.ones(m * nr), -np.ones(m * nr)])
    Aeq = sp.csr_matrix((np.concatenate([coef.ravel()[keep], sval]), (np.concatenate([r[keep], srow]),
                                                                      np.concatenate([c[keep], scol]))),
                        shape=(m * nr, npairs + ns))
    obj = np.concatenate([np.einsum("ij,ij->i", d, d) ** 2, np.full(ns, _PENALTY)])
    res = linprog(obj, A_eq=Aeq, b_eq=target.ravel(), bounds=(0, None), method="highs")
    if res.status != 0:  # the slacks make every row feasible and the objective is bounded below
        raise RuntimeError(f"positive stencils: HiGHS failed on {nr} rows: {res.message}")
    t = np.maximum(res.x[:npairs], 0.0)
    # the defect measured on the stencil itself (not the LP's slacks), relative to 2 tr K / dim
    mom = np.zeros((nr, m))
    np.add.at(mom, prow, t[:, None] * coef)
    defect = np.abs(mom - target).max(axis=1) / 2.0
    return t * (kap[prow] / hI[prow] ** 2), defect


def positive_stencils(cloud: PointCloud, K: npt.NDArray[np.float64], rows: npt.NDArray[np.int64],
                      div_K: npt.NDArray[np.float64], support: float, widen: tuple[float, ...] = WIDEN,
                      defect_tol: float = DEFECT_TOL):
    """Positive stencils of the owned ``rows``: ``(indptr, columns (local), T, factor, defect)``.

    Each row is solved over the neighbours within ``widen[0] * support * h_I``; rows whose moment
    defect exceeds ``defect_tol`` are solved again over the next radius, and so on."""
    n, dim = cloud.n_owned, cloud.dim
    rows = np.asarray(rows, np.int64)
    factor = np.zeros(n)
    defect = np.full(n, np.inf)
    stencils: dict[int, tuple[npt.NDArray, npt.NDArray]] = {}
    todo = rows
    for f in widen:
        if not cloud.comm.allreduce(len(todo)):  # collective: find_neighbours is
            break
        nb = find_neighbours(cloud, support * f, min_neighbours=0)
        for c0 in range(0, len(todo), _CHUNK):
            ch = todo[c0:c0 + _CHUNK]
            cnt = nb.indptr[ch + 1] - nb.indptr[ch]
            ip = np.zeros(len(ch) + 1, np.int64)
            np.cumsum(cnt, out=ip[1:])
            sel = np.concatenate([np.arange(nb.indptr[i], nb.indptr[i + 1]) for i in ch]) if len(ch) else \
                np.zeros(0, np.int64)
            cols = nb.indices[sel]
            prow = np.repeat(ch, cnt)
            dx = cloud.x[cols] - cloud.x[prow]
            T, dfc = _solve_chunk(ch, ip, cols, dx, cloud.h[ch], K[ch], div_K[ch], dim)
            for k, I in enumerate(ch):
                if dfc[k] < defect[I]:  # keep the best stencil found so far
                    a, b = ip[k], ip[k + 1]
                    nz = T[a:b] > 0
                    stencils[int(I)] = (cols[a:b][nz], T[a:b][nz])
                    defect[I], factor[I] = dfc[k], f
        todo = todo[defect[todo] > defect_tol]
    ip = np.zeros(len(rows) + 1, np.int64)
    np.cumsum([len(stencils[int(I)][0]) for I in rows], out=ip[1:])
    cols = np.concatenate([stencils[int(I)][0] for I in rows]) if len(rows) else np.zeros(0, np.int64)
    T = np.concatenate([stencils[int(I)][1] for I in rows]) if len(rows) else np.zeros(0)
    return ip, cols.astype(np.int64), T, factor, defect


def assemble_monotone(cloud: PointCloud, K: Any, kernel: str = "cubic", dirichlet: npt.ArrayLike | None = None,
                      neumann: npt.ArrayLike | None = None, div_K: npt.ArrayLike | None = None,
                      widen: tuple[float, ...] = WIDEN, dirichlet_diagonal: float | str = 1.0,
                      **unused: Any) -> MonotoneOperator:
    """Assemble the monotone scheme for ``-div(K grad u)`` (module docstring) into a PETSc AIJ matrix.

    ``K``: the checked tensor at every local particle, (n_local, dim, dim) (:func:`~.mmpfa.assemble_mmpfa`
    with ``scheme="mmpfa-monotone"`` takes every other form and checks it); ``div_K`` (n_owned, dim):
    the divergence of the tensor at the owned particles (``None``: least-squares estimate from ``K``)."""
    comm = cloud.comm
    kind = row_kinds(cloud.n_owned, dirichlet, neumann)
    raise_collectively(comm, "mmpfa-monotone: Neumann rows are not provided; use Dirichlet sides"
                       if (kind == 2).any() else None)
    k = get_kernel(kernel)
    dim, n = cloud.dim, cloud.n_owned
    Kf = np.asarray(K, np.float64)
    if Kf.shape != (cloud.n_local, dim, dim):
        raise ValueError(f"assemble_monotone: K of shape {Kf.shape}, expected ({cloud.n_local}, {dim}, {dim}); "
                         "assemble_mmpfa(scheme='mmpfa-monotone') takes scalars and constant tensors")
    t0 = time.perf_counter()
    nb = find_neighbours(cloud, k.support)
    if div_K is None:
        div = divergence_of_tensor(cloud, Kf, nb)
    else:
        div = np.broadcast_to(np.asarray(div_K, float), (n, dim)).copy()
    t1 = time.perf_counter()
    srows = np.flatnonzero(kind == 0)
    sip, scols, sT, factor, defect = positive_stencils(cloud, Kf, srows, div, k.support, widen)
    t2 = time.perf_counter()
    gidx = np.asarray(cloud.global_index)
    # rows: scheme rows [sum T, -T ...] sorted by global column; Dirichlet rows the identity
    counts = np.ones(n, np.int64)
    counts[srows] += np.diff(sip)
    ip = np.zeros(n + 1, np.int64)
    np.cumsum(counts, out=ip[1:])
    cols = np.empty(ip[-1], np.int64)
    vals = np.empty(ip[-1])
    for k_, I in enumerate(srows):
        a, b = sip[k_], sip[k_ + 1]
        gc = np.concatenate([[gidx[I]], gidx[scols[a:b]]])
        gv = np.concatenate([[sT[a:b].sum()], -sT[a:b]])
        o = np.argsort(gc, kind="stable")
        cols[ip[I]:ip[I + 1]], vals[ip[I]:ip[I + 1]] = gc[o], gv[o]
    drows = np.flatnonzero(kind != 0)
    cols[ip[drows]] = gidx[drows]
    vals[ip[drows]] = 1.0
    dscale = scale_dirichlet_rows(comm, ip, cols, vals, kind, dirichlet_diagonal, int(gidx[0]) if n else 0)
    A = create_aij(comm, n, cloud.n_global, ip, cols, vals)
    t3 = time.perf_counter()
    factor[kind != 0] = 0.0
    defect[kind != 0] = 0.0
    return MonotoneOperator(A=A, cloud=cloud, scheme="mmpfa-monotone", kernel=k.name, row_kind=kind.astype(np.int8),
                            radius_factor=factor, moment_defect=defect,
                            n_widened=int(comm.allreduce(int((factor > widen[0]).sum()))),
                            n_inconsistent=int(comm.allreduce(int((defect > DEFECT_TOL).sum()))),
                            nnz=int(A.getInfo()["nz_used"]), time_neighbours=t1 - t0, time_assemble=t3 - t1,
                            dirichlet_scale=dscale,
                            time_stages={"neighbours, div K": t1 - t0, "stencils (LP)": t2 - t1, "petsc": t3 - t2})


def certify_rows(A: PETSc.Mat, row_kind: npt.ArrayLike, tol: float = 1e-12) -> dict[str, Any]:
    """The per-row certificate of a monotone operator (collective). Every owned row is checked:

    scheme rows: ``A_II > 0``, ``A_IJ <= 0`` for ``J != I``, ``|sum_J A_IJ| <= tol A_II``;
    Dirichlet rows: ``A_II > 0`` and no off-diagonal entry. On one rank also that every scheme row
    reaches a Dirichlet row through the stencil graph (irreducible diagonal dominance: ``A`` is an
    M-matrix). Returns ``ok`` and the failing rows' global indices per condition."""
    comm = A.getComm().tompi4py()
    ai, aj, av = A.getValuesCSR()
    r0, r1 = A.getOwnershipRange()
    kind = np.asarray(row_kind)
    nr = r1 - r0
    rows = np.repeat(np.arange(nr), np.diff(ai))
    on = aj == rows + r0
    diag = np.bincount(rows[on], weights=av[on], minlength=nr)
    rsum = np.bincount(rows, weights=av, minlength=nr)
    pos_off = np.bincount(rows[~on], weights=(av[~on] > 0).astype(float), minlength=nr) > 0
    any_off = np.bincount(rows[~on], weights=(av[~on] != 0).astype(float), minlength=nr) > 0
    sch = kind == 0
    fails = {"diagonal_not_positive": np.flatnonzero(~(diag > 0)),
             "positive_off_diagonal": np.flatnonzero(sch & pos_off),
             "row_sum_not_zero": np.flatnonzero(sch & (np.abs(rsum) > tol * np.abs(diag))),
             "dirichlet_row_coupled": np.flatnonzero(~sch & any_off)}
    out: dict[str, Any] = {k: [int(r0 + i) for i in v] for k, v in fails.items()}
    out = {k: sum(comm.allgather(v), []) for k, v in out.items()}
    if comm.size == 1:  # every scheme row reaches a Dirichlet row along a_IJ != 0 (I -> J)
        off = ~on & (av != 0)
        # reversed edges J -> I, and a source node nr -> every Dirichlet row
        src = np.concatenate([aj[off] - r0, np.full(int((~sch).sum()), nr)])
        dst = np.concatenate([rows[off], np.flatnonzero(~sch)])
        G = sp.csr_matrix((np.ones(len(src)), (src, dst)), shape=(nr + 1, nr + 1))
        seen = np.zeros(nr + 1, bool)
        seen[csgraph.breadth_first_order(G, nr, directed=True, return_predecessors=False)] = True
        out["not_linked_to_dirichlet"] = [int(i) for i in np.flatnonzero(sch & ~seen[:nr])]
    out["n_rows"] = int(comm.allreduce(nr))
    out["ok"] = not any(v for k, v in out.items() if isinstance(v, list))
    return out
