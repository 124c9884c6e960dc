r"""Meshless multi-point flux approximation (MMPFA) for full permeability tensors, section 4.3.

``-div(K grad u)`` with a symmetric positive definite, heterogeneous, possibly discontinuous ``K``:

* ``"mmpfa-scheme-i"``: Scheme I, Eq. (4.60): Brookshaw's form with ``K_I + K_J`` inside
  ``(r_J - r_I)^T (K_I + K_J) gradW / |r|^2`` and the multiplier ``tr C / n`` of (4.28).
* ``"mmpfa-scheme-ii"``: Scheme II, Eq. (4.61): Schwaiger's form with the tensor; the bracket of
  (4.61) reduces to ``N . (K_I + K_J) g*``.
* ``"mmpfa"``: Scheme III, Eqs. (4.62), (4.66)-(4.72): ``K = K_d + K_o`` (4.66); the diagonal part is
  the two-point form (4.69) with the mean (4.70a) (``diagonal_mean="harmonic"``, default) or (4.70b)
  (``"arithmetic"``); the off-diagonal part is the divergence (4.71) of the velocity
  ``v_o = -K_o <grad u>`` with the corrected gradient (4.72), assembled as the product of distributed
  matrices ``-D (K_o G)``, which gives the two-ring stencil without a second ghost layer.
* ``"mmpfa-monotone"``: positive two-point stencils from a linear programme per particle, monotone
  by construction with a per-row certificate (:mod:`.monotone`).
* ``"mmpfa-divergence"``: Remark 4.10 / Theorem 4.11: (4.71)-(4.72) applied to the whole tensor,
  ``-D (K G)``. Consistent for any smooth tensor field, but not of two-point form.

Notes
-----
* As in (4.64), (4.70a) prints ``[K_J^-1 + K_I^-1]^-1``, half the harmonic mean; we use twice the
  harmonic mean, ``4 k_I k_J / (k_I + k_J)`` per component, which equals (4.70b) for equal values.
* In (4.69) the diagonal tensor enters the two-point bracket as ``(r_J - r_I)^T K~_d gradW / |r|^2``,
  and the correction vector is ``sum_J V_J [(r_J - r_I)^T K~_d gradW / |r|^2] (r_J - r_I)`` (which is
  ``(k_I + k_J) N~`` of (4.44) for a constant scalar ``k``): with it the diagonal part is exact for
  linear fields for any diagonal tensor field, and with (4.71)-(4.72) Scheme III reproduces linear
  solutions for constant full tensors. The normalisation is ``n / tr Gamma*`` as for M-SPH.
* The two-point form (4.69) is not consistent for an anisotropic diagonal tensor: for
  ``u = x^T H x / 2`` on a lattice it gives ``H_xx (k_1 A + k_2 B) + H_yy (k_1 B + k_2 A)`` with the
  kernel's fourth moments ``A, B`` (``B ~ 1/4``), not ``k_1 H_xx + k_2 H_yy``; measured: no
  convergence (error 1.0e-2 at every resolution for -div(K grad u) = f with
  ``K = diag(10 + (x+2)^2 + y^2, 2)``). With ``diagonal_part="consistent"`` (default) each row gets a
  shape tensor ``P`` (a d(d+1)/2 linear system) so that ``q_J = b_J (e^T 2K_d,I e)(e^T P e)`` times
  the pair mean's ratio reproduces the second moments ``2 K_d,I``; the pair means (4.70) still carry
  the discontinuities. Where the system is singular (some boundary particles) the row falls back to
  the printed form. ``diagonal_part="thesis"`` is the literal (4.69).
* The off-diagonal product ``-D (K_o G)`` is summed row by row in numba (``_tensor_jit.product_rows``)
  with the rows of ``K_o G`` of ghost particles fetched from their owners; its pattern is the
  structural one of the product (boundary rows keep the two-ring pattern as stored zeros), as when
  PETSc's ``MatMatMult`` and ``MatAXPY`` built it.
* The meshless transmissibilities (4.63)/(4.88) of the assembled operator are
  ``T_IJ = -A_IJ`` (:meth:`TensorOperator.transmissibilities`).
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field
from typing import Any

import numpy as np
import numpy.typing as npt
from petsc4py import PETSc

from .._parallel import raise_collectively
from ..cloud import Neighbours, PointCloud, find_neighbours
from ..kernels import get_kernel, gradient_id
from . import _tensor_jit as jit
from .assembly import SplitCSR, create_aij, create_aij_split, row_kinds, scale_dirichlet_rows
from .diagnostics import row_sign_diagnostics
from .isotropic import _status_message
from .monotone import assemble_monotone, divergence_of_tensor, positive_stencils

__all__ = ["TENSOR_SCHEMES", "TensorOperator", "assemble_mmpfa", "check_tensor_field", "as_tensor_field"]

TENSOR_SCHEMES = {"mmpfa": jit.SCHEME_III, "mmpfa-scheme-i": jit.SCHEME_I, "mmpfa-scheme-ii": jit.SCHEME_II,
                  "mmpfa-divergence": jit.SCHEME_DIV, "mmpfa-monotone": -1}


@dataclass
class TensorOperator:
    """An assembled full-tensor operator (see :class:`~.isotropic.IsotropicOperator`)."""

    A: PETSc.Mat
    cloud: PointCloud
    neighbours: Neighbours
    scheme: str
    kernel: str
    gradient: str
    row_kind: npt.NDArray[np.int8]
    n_fallback: int
    nnz: int
    time_neighbours: float
    time_assemble: float
    dirichlet_scale: float = 1.0
    #: wall time of the stages of :func:`assemble_mmpfa` (neighbours, rows, off-diagonal product, petsc)
    time_stages: dict[str, float] = field(default_factory=dict)
    #: scheme rows replaced by a consistent positive stencil (:func:`repair_rows`), and why
    n_repaired: int = 0
    repair_reasons: dict[str, int] = field(default_factory=dict)

    def transmissibilities(self) -> tuple[npt.NDArray[np.int64], npt.NDArray[np.int64], npt.NDArray[np.float64]]:
        """Owned rows' meshless transmissibilities ``T_IJ = -A_IJ`` (J != I), Eqs. (4.63), (4.88):
        ``(row global index, column global index, T)``."""
        ai, aj, av = self.A.getValuesCSR()
        rstart = self.A.getOwnershipRange()[0]
        rows = rstart + np.repeat(np.arange(len(ai) - 1), np.diff(ai))
        off = aj != rows
        return rows[off], aj[off].astype(np.int64), -av[off]

    def destroy(self) -> None:
        if self.A is not None:
            self.A.destroy()
            self.A = None  # type: ignore[assignment]


def as_tensor_field(K: Any, n: int, dim: int) -> npt.NDArray[np.float64]:
    """Broadcast a scalar, a (dim,) diagonal, a (dim, dim) tensor or per-particle arrays to (n, dim, dim)."""
    K = np.asarray(K, dtype=np.float64)
    if K.ndim == 0:
        return np.broadcast_to(K * np.eye(dim), (n, dim, dim)).copy()
    if K.shape == (dim,):
        return np.broadcast_to(np.diag(K), (n, dim, dim)).copy()
    if K.shape == (dim, dim):
        return np.broadcast_to(K, (n, dim, dim)).copy()
    if K.shape == (n,):
        return K[:, None, None] * np.eye(dim)
    if K.shape == (n, dim):
        return np.einsum("ni,ij->nij", K, np.eye(dim))
    if K.shape == (n, dim, dim):
        return np.ascontiguousarray(K)
    raise ValueError(f"permeability of shape {K.shape} does not fit {n} particles in {dim}D")


def check_tensor_field(cloud: PointCloud, K: npt.NDArray[np.float64], name: str = "permeability") -> None:
    """Collective check: finite, symmetric and positive definite at every owned particle."""
    Ko = K[: cloud.n_owned]
    msg = None
    finite = np.all(np.isfinite(Ko.reshape(len(Ko), -1)), axis=1)
    tol = 1e-12 * np.abs(Ko).max(axis=(1, 2))[:, None, None] + 1e-300
    sym = np.all(np.abs(Ko - np.transpose(Ko, (0, 2, 1))) <= tol, axis=(1, 2))
    ev = np.full(len(Ko), -1.0)
    ok = finite & sym
    if ok.any():
        ev[ok] = np.linalg.eigvalsh(Ko[ok]).min(axis=1)
    bad = np.flatnonzero(~(ok & (ev > 0)))
    if bad.size:
        I = int(bad[0])
        what = "not finite" if not finite[I] else ("not symmetric" if not sym[I] else
                                                   f"not positive definite (smallest eigenvalue {ev[I]:.3g})")
        msg = (f"{name} tensor at particle {int(cloud.global_index[I])} at {cloud.x[I].tolist()} is {what}: "
               f"{Ko[I].tolist()}; {bad.size} particle(s) affected: K must be symmetric positive definite")
    raise_collectively(cloud.comm, msg)


def assemble_mmpfa(cloud: PointCloud, K: Any, scheme: str = "mmpfa", kernel: str = "cubic",
                   gradient: str = "standard", dirichlet: npt.ArrayLike | None = None,
                   neumann: npt.ArrayLike | None = None, diagonal_mean: str = "harmonic",
                   neighbours: Neighbours | None = None, diagonal_part: str = "consistent",
                   dirichlet_diagonal: float | str = 1.0, repair: bool = True) -> TensorOperator:
    """Assemble an MMPFA operator for ``-div(K grad u)`` into a distributed PETSc AIJ matrix.

    ``K``: a scalar, a (dim,) or (dim, dim) constant, or (n_local,), (n_local, dim), (n_local, dim, dim)
    values at all local particles (owned and ghosts). Rows as in :func:`~.isotropic.assemble_isotropic`.

    ``repair`` (Scheme III): rows that measure unsafe are replaced by a consistent positive stencil
    (:func:`repair_rows`); their number is ``n_repaired``.
    """
    if scheme not in TENSOR_SCHEMES:
        raise ValueError(f"unknown scheme {scheme!r}: choose one of {', '.join(TENSOR_SCHEMES)}")
    if scheme == "mmpfa-monotone":  # positive LP stencils with a per-row certificate (monotone.py)
        Kf = as_tensor_field(K, cloud.n_local, cloud.dim)
        check_tensor_field(cloud, Kf)
        return assemble_monotone(cloud, Kf, kernel=kernel, dirichlet=dirichlet, neumann=neumann,
                                 dirichlet_diagonal=dirichlet_diagonal)
    if diagonal_part not in ("consistent", "thesis"):
        raise ValueError(f"diagonal_part must be 'consistent' or 'thesis', got {diagonal_part!r}")
    if diagonal_mean not in ("harmonic", "arithmetic"):
        raise ValueError(f"diagonal_mean must be 'harmonic' (4.70a) or 'arithmetic' (4.70b), got {diagonal_mean!r}")
    k = get_kernel(kernel)
    gdef = gradient_id(gradient)
    comm = cloud.comm
    dim = cloud.dim
    Kf = as_tensor_field(K, cloud.n_local, dim)
    check_tensor_field(cloud, Kf)
    t0 = time.perf_counter()
    if neighbours is None:
        neighbours = find_neighbours(cloud, k.support)
    t1 = time.perf_counter()
    n = cloud.n_owned
    kind = row_kinds(n, dirichlet, neumann)
    counts = np.diff(neighbours.indptr) + 1
    ip = np.zeros(n + 1, np.int64)
    np.cumsum(counts, out=ip[1:])
    cols = np.empty(ip[-1], np.int64)
    vals = np.empty(ip[-1])
    gvals = np.empty(ip[-1] * dim)
    status = np.zeros(n, np.int64)
    fallback = np.zeros(n, np.int64)
    sid = TENSOR_SCHEMES[scheme]
    jit.assemble_tensor_rows(n, cloud.x, cloud.volume, cloud.h, Kf, cloud.global_index, neighbours.indptr,
                             neighbours.indices, k.kid, k.sigma(dim), gdef, sid,
                             jit.MEAN_HARMONIC if diagonal_mean == "harmonic" else jit.MEAN_ARITHMETIC,
                             diagonal_part == "consistent", kind, np.ascontiguousarray(cloud.normal), ip, cols,
                             vals, status, fallback, cols, gvals)
    t_rows = time.perf_counter()
    raise_collectively(comm, _status_message(cloud, status, scheme, kind))
    dscale = scale_dirichlet_rows(comm, ip, cols, vals, kind, dirichlet_diagonal,
                                  int(cloud.global_index[0]) if n else 0)
    Ko = None
    if sid in (jit.SCHEME_III, jit.SCHEME_DIV):
        Ko = Kf.copy()
        if sid == jit.SCHEME_III:
            for p in range(dim):
                Ko[:, p, p] = 0.0
        if comm.allreduce(float(np.abs(Ko[:n]).max()) if n else 0.0) == 0.0:
            Ko = None
    if Ko is None:
        t_product = time.perf_counter()
        A = create_aij(comm, n, cloud.n_global, ip, cols, vals)
    else:
        csr = _with_off_diagonal_part(cloud, neighbours, ip, cols, vals, gvals, Ko, kind)
        t_product = time.perf_counter()
        A = create_aij_split(comm, n, cloud.n_global, csr)
    n_rep, reasons = 0, {}
    if repair and sid == jit.SCHEME_III:
        A, n_rep, reasons = repair_rows(cloud, A, Kf, kind, fallback, neighbours, k.support)
    t2 = time.perf_counter()
    return TensorOperator(A=A, cloud=cloud, neighbours=neighbours, scheme=scheme, kernel=k.name,
                          gradient=gradient, row_kind=kind.astype(np.int8),
                          n_fallback=int(comm.allreduce(int(fallback.sum()))),
                          nnz=int(A.getInfo()["nz_used"]), time_neighbours=t1 - t0, time_assemble=t2 - t1,
                          dirichlet_scale=dscale,
                          time_stages={"neighbours": t1 - t0, "rows": t_rows - t1,
                                       "off-diagonal product": t_product - t_rows, "petsc": t2 - t_product},
                          n_repaired=n_rep, repair_reasons=reasons)


#: a scheme row is unsafe where an off-diagonal entry exceeds this multiple of the diagonal (lattice
#: rows of Scheme III: 0.65), ...
RATIO_MAX = 1.0
#: ... or where the centroid of its neighbourhood is this far off the particle, in support radii
#: (a one-sided neighbourhood at a corner; a half disc gives 0.42)
ECCENTRICITY_MAX = 0.5


def repair_rows(cloud: PointCloud, A: PETSc.Mat, Kf, kind, fallback, neighbours: Neighbours,
                support: float) -> tuple[PETSc.Mat, int, dict[str, int]]:
    """Self-diagnosis of Scheme III (issue 13).

    Per scheme row: the ratio of the largest off-diagonal entry to the diagonal (> :data:`RATIO_MAX`,
    or a diagonal <= 0), a near-singular correction tensor (the row fell back to the printed (4.69);
    counted, not repaired for that alone) and a one-sided neighbourhood (centroid offset >
    :data:`ECCENTRICITY_MAX`). Flagged rows are replaced by the positive stencil of
    :func:`~.monotone.positive_stencils` over the same neighbours (consistent with second moments
    ``2K`` and first moments ``div K`` where one exists, else the positive stencil of least defect:
    the row then is monotone, not less consistent than the corner row it replaces). Collective;
    returns ``(A, n_repaired, reasons)`` with ``A`` unchanged (same object) where no row is flagged."""
    comm = cloud.comm
    n = cloud.n_owned
    ai, aj, av = A.getValuesCSR()
    r0 = A.getOwnershipRange()[0]
    d = row_sign_diagnostics(ai, aj, av, np.arange(r0, r0 + n))
    rows = np.repeat(np.arange(n), np.diff(neighbours.indptr))
    dx = cloud.x[neighbours.indices] - cloud.x[rows]
    cnt = np.maximum(np.diff(neighbours.indptr), 1)
    cen = np.stack([np.bincount(rows, weights=dx[:, a], minlength=n) for a in range(cloud.dim)], axis=1)
    ecc = np.linalg.norm(cen, axis=1) / cnt / (support * cloud.h[:n])
    sch = kind == 0
    with np.errstate(invalid="ignore"):
        why = {"offdiag_ratio": sch & ~(d["offdiag_ratio"] <= RATIO_MAX),
               "correction_tensor": sch & (np.asarray(fallback) > 0),
               "one_sided": sch & (ecc > ECCENTRICITY_MAX)}
    # a row whose correction tensor is near-singular has already fallen back to the printed (4.69),
    # the consistent safe form that makes Scheme III the two-point scheme on cell layouts with a
    # mirror layer (tests/test_mirror.py): it is counted, and repaired only if it still measures unsafe
    flag = why["offdiag_ratio"] | why["one_sided"]
    reasons = {k: int(comm.allreduce(int(v.sum()))) for k, v in why.items()}
    n_rep = int(comm.allreduce(int(flag.sum())))
    if n_rep == 0:
        return A, 0, reasons
    fr = np.flatnonzero(flag)
    div = divergence_of_tensor(cloud, Kf, neighbours)
    sip, scols, sT, _, _ = positive_stencils(cloud, Kf, fr, div, support, widen=(1.0,))
    gidx = np.asarray(cloud.global_index)
    ai, aj = np.asarray(ai, np.int64), np.asarray(aj, np.int64)
    counts = np.diff(ai)
    counts[fr] = np.diff(sip) + 1
    ip = np.zeros(n + 1, np.int64)
    np.cumsum(counts, out=ip[1:])
    cols = np.empty(ip[-1], np.int64)
    vals = np.empty(ip[-1])
    keep = ~flag
    src = np.repeat(keep, np.diff(ai))
    dst = np.repeat(keep, counts)
    cols[dst], vals[dst] = aj[src], av[src]
    for k_, I in enumerate(fr):
        a, b = sip[k_], sip[k_ + 1]
        gc = np.concatenate([[gidx[I]], gidx[scols[a:b]]])
        gv = np.concatenate([[sT[a:b].sum()], -sT[a:b]])
        o = np.argsort(gc, kind="stable")
        cols[ip[I]:ip[I + 1]], vals[ip[I]:ip[I + 1]] = gc[o], gv[o]
    A.destroy()
    return create_aij(comm, n, cloud.n_global, ip, cols, vals), n_rep, reasons


def _with_off_diagonal_part(cloud, neighbours, ip, cols, vals, gvals, Ko, kind) -> SplitCSR:
    """``A - D (K_o G)``, Eqs. (4.71)-(4.72), as split CSR rows: D only on scheme rows.

    ``H = K_o G`` row by row on G's pattern (rows of ghost particles from their owners), then row I of
    the product is ``sum_(J, a) D[I, (J, a)] H[(J, a), :]`` over the entries J of row I, with
    ``D[I, (J, a)]`` = ``G[(I, a), J]`` (V_J g*_a), summed in a dense accumulator over the global
    columns and written sorted, row after row, into the split arrays PETSc adopts (the two-ring
    stencil; no PETSc product, no per-pair Python objects)."""
    n, N, dim = cloud.n_owned, cloud.n_global, cloud.dim
    gidx = np.asarray(cloud.global_index)
    rstart = int(gidx[0]) if n else 0
    hv = np.empty(len(gvals))
    jit.velocity_rows(n, ip, gvals, Ko, hv)
    loc = np.empty(len(cols), np.int64)
    jit.entry_particles(n, neighbours.indptr, neighbours.indices, ip, cols, gidx, loc)
    h_ip, h_cols, h_vals, hrow = _rows_with_ghosts(cloud, ip, cols, hv)
    if hrow is not None:
        loc = hrow[loc]
    bits = np.zeros(N // 32 + 1, np.int64)
    acc = np.empty(N)
    # first guess of the two-ring's size: 6 times the one-ring's (about 5.5 on 3D lattices)
    own = (cols >= rstart) & (cols < rstart + n)
    cap_d = 6 * int(own.sum()) + 16
    cap_o = 6 * int(len(cols) - own.sum()) + 16
    it = PETSc.IntType
    ind_d, cols_d, vals_d, ind_o, cols_o, vals_o = jit.product_rows(
        n, dim, rstart, ip, cols, vals, gvals, kind == 0, loc, h_ip, h_cols, h_vals, bits, acc,
        np.empty(cap_d, it), np.empty(cap_d), np.empty(cap_o, it), np.empty(cap_o))
    return SplitCSR(ind_d, cols_d, vals_d, ind_o, cols_o, vals_o)


def _rows_with_ghosts(cloud, ip, cols, hv):
    """The rows of ``H`` (pattern of G, ``dim`` values an entry) of every local particle: ``(indptr,
    columns, values, hrow)`` where ``hrow`` maps a local particle to its row (None: the identity).

    Ghost rows come from their owners (``MatCreateSubMatrices`` of a matrix with the columns
    ``(K, a) -> dim K + a``), on one rank from the owned row of the same global index."""
    n, N, dim, nl = cloud.n_owned, cloud.n_global, cloud.dim, cloud.n_local
    comm = cloud.comm
    if comm.size == 1 and nl == n:
        return ip, cols, hv, None
    gidx = np.asarray(cloud.global_index)
    rstart = int(gidx[0]) if n else 0
    hrow = np.arange(nl, dtype=np.int64)
    if comm.size == 1:
        hrow[n:] = gidx[n:] - rstart
        return ip, cols, hv, hrow
    # collective from here on (every rank, with or without ghosts)
    ghosts, inverse = np.unique(gidx[n:], return_inverse=True)
    hrow[n:] = n + inverse
    M = create_aij(comm, n, N, ip * dim, (cols[:, None] * dim + np.arange(dim)[None, :]).ravel(), hv.copy(),
                   col_sizes=(n * dim, N * dim))
    isr = PETSc.IS().createGeneral(ghosts.astype(PETSc.IntType), comm=PETSc.COMM_SELF)
    isc = PETSc.IS().createStride(N * dim, 0, 1, comm=PETSc.COMM_SELF)
    sub = M.createSubMatrices(isr, isc)[0]
    si, sj, sv = sub.getValuesCSR()
    for obj in (sub, M, isr, isc):
        obj.destroy()
    si, sj = np.asarray(si, np.int64), np.asarray(sj, np.int64)
    row = np.repeat(np.arange(len(ghosts)), np.diff(si))
    col = sj // dim
    key = row * N + col
    new = np.ones(len(key), bool)
    new[1:] = key[1:] != key[:-1]
    grp = np.cumsum(new) - 1
    g_cols = col[new]
    g_vals = np.zeros(len(g_cols) * dim)
    g_vals[grp * dim + sj % dim] = sv
    g_ip = np.zeros(len(ghosts) + 1, np.int64)
    np.cumsum(np.bincount(row[new], minlength=len(ghosts)), out=g_ip[1:])
    h_ip = np.concatenate([ip[:n], ip[n] + g_ip])
    return h_ip, np.concatenate([cols, g_cols]), np.concatenate([hv, g_vals]), hrow
