r"""Deflation preconditioner with meshless, subdomain, level-set and physics-based spaces.

Algorithm 2 of [Thesis]_ right-preconditions GMRES with the deflated operator
``P_2 A M^{-1}``, ``P_2 = I - A Z E^{-1} Z^T`` (5.20), ``E = Z^T A Z`` (5.16), and corrects the result
with ``P_1 = I - Z E^{-1} Z^T A`` (5.18) and ``x* = Z E^{-1} Z^T b`` (5.23). As a preconditioner for
any PETSc Krylov method this becomes one of the "adapted deflation" operators (Tang et al. 2009):

- ``bnn`` (default): ``y = P_1 M^{-1} P_2 r + Q r``, ``Q = Z E^{-1} Z^T`` (symmetric for symmetric
  ``A`` and ``M``, so safe with CG; two coarse solves and two products with ``A`` per application);
- ``adef2``: ``y = P_1 M^{-1} r + Q r = M^{-1} r + Q (r - A M^{-1} r)`` (cheaper, for GMRES/FGMRES;
  with CG it can stagnate because the operator is not symmetric);
- ``adef1``: ``y = M^{-1} P_2 r + Q r``;
- ``petsc``: hand ``Z`` to PETSc's ``PCDEFLATION`` (``PCDeflationSetSpace``) and let it apply.

Each reproduces the solution of the deflated system (5.21) corrected by (5.23) in exact arithmetic
and needs no change of the Krylov method.
"""

from __future__ import annotations

import logging
from typing import Any

import numpy as np
import numpy.typing as npt
import scipy.linalg as sla
from mpi4py import MPI
from petsc4py import PETSc

from .._parallel import gather_dense, local_csr, raise_collectively
from .base import PCBase
from .clusters import strong_clusters
from .coarse import check_coarse_solver, create_coarse_solver
from .partition import PARTITION_WEIGHTS, partition_graph
from .spaces import (
    check_full_rank,
    levelset_vectors,
    meshless_vectors,
    mixed_vectors,
    physics_vectors,
    subdomain_levelset_vectors,
    subdomain_vectors,
)
from .transfer import (
    build_prolongation,
    kmeans_coarse_points,
    lattice_coarse_points,
    partition_points,
    subdomain_coarse_points,
)

logger = logging.getLogger(__name__)


def default_inner_pc() -> str:
    """The default inner preconditioner: BoomerAMG when PETSc has hypre, else GAMG."""
    return "hypre" if PETSc.Sys.hasExternalPackage("hypre") else "gamg"

__all__ = ["SPACE_NAMES", "DeflationPC", "build_deflation_space", "coarse_points_from_options"]

SPACE_NAMES = ("auto", "clusters", "meshless", "subdomain", "levelset", "subdomain_levelset", "physics",
               "physics_complement")
VARIANTS = ("adef2", "adef1", "bnn", "petsc")
PARTITION_METHODS = ("lattice", "kmeans", "metis")


def coarse_points_from_options(
    X: npt.NDArray[np.float64], n_coarse: int, method: str, comm: Any
) -> npt.NDArray[np.float64]:
    """Coarse point set by name: ``lattice``, ``kmeans`` or ``subdomain`` (centroids of a partition)."""
    if method == "lattice":
        return lattice_coarse_points(X, n_coarse, comm)
    if method == "kmeans":
        return kmeans_coarse_points(X, n_coarse, comm)
    if method == "subdomain":
        return subdomain_coarse_points(X, partition_points(X, n_coarse, comm, method="kmeans"), comm=comm)
    raise ValueError(f"unknown coarse point method {method!r}: use lattice, kmeans or subdomain")


def build_deflation_space(
    names: str | list[str],
    A: PETSc.Mat,
    *,
    coordinates: npt.NDArray[np.float64] | None = None,
    labels: npt.NDArray[np.int64] | None = None,
    coefficient: npt.NDArray[np.float64] | None = None,
    n_coarse: int = 64,
    n_parts: int | None = None,
    coarse_points: str = "lattice",
    order: int = 1,
    h_factor: float = 1.0,
    kernel: str = "cubic",
    n_levels: int = 2,
    meshless_option: str = "I",
    partition: str = "lattice",
    partition_weights: str = "coefficient",
    cluster_threshold: float = 10.0,
    cluster_min_size: int = 2,
) -> PETSc.Mat:
    """Deflation space from names (comma-separated for a mixed set ``[Z1 Z2 ...]``).

    ``meshless`` (Eq. (5.40), option ``meshless_option`` with the prolongation of
    :func:`~meshless_plugin.pc.transfer.build_prolongation`), ``subdomain`` (Eq. (5.24), ``n_parts``
    parts), ``levelset`` / ``subdomain_levelset`` (bands of ``log10(coefficient)``), ``physics``
    (one vector per label), ``physics_complement`` (the same plus the rest of the domain),
    ``clusters`` (one vector per connected cluster of strong couplings of ``A``, or of high
    ``coefficient`` cells when given: :func:`~meshless_plugin.pc.clusters.strong_clusters` with
    ``cluster_threshold`` and ``cluster_min_size``; the constant vector when there is no cluster),
    ``auto`` (``physics`` when labels are given, else ``clusters``: needs neither labels nor
    coordinates).
    The subdomains come from ``partition``: ``lattice``/``kmeans`` boxes or Voronoi cells of the
    coordinates (:func:`~meshless_plugin.pc.transfer.partition_points`), or ``metis``, a graph
    partition of ``A`` (:func:`~meshless_plugin.pc.partition.partition_graph`, edge weights
    ``partition_weights``: ``coefficient`` (default: strong connections are not cut, so that
    high-permeability regions stay in one subdomain) or ``none``; needs ``pymetis``, no coordinates).
    A mixed set has its dependent columns removed (:func:`~meshless_plugin.pc.spaces.mixed_vectors`).
    """
    comm = A.getComm().tompi4py()
    names = [n.strip() for n in names.split(",")] if isinstance(names, str) else list(names)
    n_parts = n_coarse if n_parts is None else n_parts
    bad = [n for n in names if n not in SPACE_NAMES]
    raise_collectively(comm, None if not bad else f"unknown deflation space(s) {bad}: choose from {SPACE_NAMES}")
    raise_collectively(comm, None if partition in PARTITION_METHODS else (
        f"unknown value {partition!r} of option 'partition': choose from {PARTITION_METHODS}"))
    raise_collectively(comm, None if partition_weights in PARTITION_WEIGHTS else (
        f"unknown value {partition_weights!r} of option 'partition_weights': choose from {PARTITION_WEIGHTS}"))

    def need(what: str, value: Any, name: str) -> Any:
        raise_collectively(
            comm,
            None if value is not None else (
                f"deflation space '{name}' needs {what}: pass it to the PC constructor or call "
                f"set_appctx(pc, {what}=...)"
            ),
        )
        return value

    blocks = []
    for name in names:
        if name == "auto":
            name = "physics" if labels is not None else "clusters"
        if name == "clusters":
            lab = strong_clusters(A, coefficient, threshold=cluster_threshold, min_size=cluster_min_size)
            if comm.allreduce(int(lab.max()) if lab.size else -1, op=MPI.MAX) < 0:
                lab = np.zeros_like(lab)  # no structure: the constant vector
            blocks.append(physics_vectors(lab, comm))
        elif name == "meshless":
            X = need("coordinates", coordinates, name)
            Y = coarse_points_from_options(X, n_coarse, coarse_points, comm)
            P = build_prolongation(X, Y, comm, order=order, h_factor=h_factor, kernel=kernel)
            blocks.append(meshless_vectors(P, meshless_option, A=A))
            P.destroy()
        elif name in ("subdomain", "subdomain_levelset"):
            if partition == "metis":
                parts = partition_graph(A, n_parts, comm=comm, weights=partition_weights)  # type: ignore[arg-type]
            else:
                X = need("coordinates", coordinates, name)
                parts = partition_points(X, n_parts, comm, method=partition)  # type: ignore[arg-type]
            if name == "subdomain":
                blocks.append(subdomain_vectors(parts, comm))
            else:
                c = need("coefficient", coefficient, name)
                blocks.append(subdomain_levelset_vectors(parts, c, comm, n_levels=n_levels))
        elif name == "levelset":
            blocks.append(levelset_vectors(need("coefficient", coefficient, name), comm, n_levels=n_levels))
        else:
            lab = need("labels", labels, name)
            blocks.append(physics_vectors(lab, comm, complement=name == "physics_complement"))
    if len(blocks) == 1:
        return blocks[0]
    Z = mixed_vectors(blocks)
    for b in blocks:
        b.destroy()
    return Z


class DeflationPC(PCBase):
    r"""Deflated preconditioner of Algorithm 2 of [Thesis]_, Eqs. (5.16), (5.18), (5.20), (5.23).

    Parameters
    ----------
    Z : PETSc.Mat, optional
        Deflation space (``N x d``, AIJ or dense, full column rank). Otherwise built from the
        options (``space``) and the data ``coordinates``, ``labels``, ``coefficient``.
    **appctx
        ``coordinates=X`` (owned rows), ``labels=`` (island/fracture ids), ``coefficient=`` (K).

    Notes
    -----
    Options, relative to ``<pc prefix>deflation_``:

    - ``space`` (``auto``: physics with labels, else clusters of strong couplings derived from the
      matrix (or the coefficient); comma-separated names for a mixed set, see
      :func:`build_deflation_space`), ``n_coarse`` (64), ``n_parts``, ``coarse_points``
      (``lattice``/``kmeans``/``subdomain``), ``order`` (1), ``h_factor`` (1.0), ``kernel``
      (``cubic``), ``n_levels`` (2), ``meshless_option`` (``I``, ``IV``, ``V``), ``partition``
      (subdomains of ``subdomain``/``subdomain_levelset``: ``lattice`` (default), ``kmeans`` or
      ``metis``), ``partition_weights`` (METIS edge weights: ``coefficient`` (default) or ``none``),
      ``cluster_threshold`` (10) and ``cluster_min_size`` (2) of the ``clusters`` space;
    - ``variant``: ``bnn`` (default), ``adef2``, ``adef1``, ``petsc`` (PCDEFLATION with ``W = Z``);
    - the inner preconditioner ``M``: ``pc_type`` etc. (default ``hypre`` BoomerAMG, GAMG without
      hypre), e.g. ``-deflation_pc_type gamg``;
    - the coarse solver for ``E``: ``coarse_ksp_type``/``coarse_pc_type`` (``preonly``/``lu``,
      MUMPS in parallel);
    - ``reuse_inner`` (false): keep the inner PC of the first set-up when the operator values
      change (lagged inner set-up for a sequence of solves; ``E`` is always rebuilt);
    - ``rank_tol`` (1e-10): a space with numerically dependent columns is an error;
    - ``coarse_dense_max`` (1000): up to this many columns, ``E`` is factorised densely on every
      rank (LAPACK LU, relative zero-pivot test) and applied without a coarse KSP; beyond it the
      coarse KSP is used;
    - over a sequence of matrices: ``inner_lag`` (1: set the inner PC up for every matrix; k: every
      k-th; 0: the first only, as ``reuse_inner``), ``inner_rebuild_ratio`` (0 = off; r >= 1: set
      the inner PC up again when a solve needed more than r times the inner applications of the
      first solve after its last set-up, i.e. lag while the lagged AMG still pays), ``inner_copy``
      (true: the inner PC works on a private copy of the operator, refilled per matrix, so that
      ``-deflation_pc_gamg_reuse_interpolation`` keeps its prolongators even when every solve
      passes a new Mat; default for GAMG: the copy is made once the caller passes a different
      Mat, none while one Mat is refilled in place; false: never);
    - ``symmetric``: use ``A Z`` for ``A^T Z`` (default: ``MatIsSymmetricKnown``, else checked once
      on ``Z``: ``||A^T Z - A Z|| <= 1e-12 ||A Z||``).

    The application makes no product with ``A``: ``Z^T A t = (A^T Z)^T t``, with ``A Z`` (and
    ``A^T Z``) of the preconditioning matrix, which is also the one ``E`` is built from.

    A second set-up with an unchanged pattern keeps ``Z`` and refills ``E`` and ``AZ`` in place.
    """

    _prefix = "deflation_"
    OPTIONS = (
        ("space", "auto", "deflation space: auto (physics with labels, else clusters), clusters, physics, "
                          "physics_complement, meshless, subdomain, levelset, subdomain_levelset; "
                          "comma-separated for a mixed set"),
        ("cluster_threshold", 10.0, "clusters: a coupling is strong at this many times the median one"),
        ("cluster_min_size", 2, "clusters: fewest unknowns of a cluster"),
        ("n_coarse", 64, "meshless space: number of coarse points"),
        ("n_parts", "n_coarse", "subdomain spaces: number of parts"),
        ("coarse_points", "lattice", "meshless space: lattice, kmeans or subdomain"),
        ("order", 1, "meshless space: order of the prolongation (5.32)/(5.33)"),
        ("h_factor", 1.0, "meshless space: support radius in coarse spacings"),
        ("kernel", "cubic", "meshless space: kernel"),
        ("n_levels", 2, "level-set spaces: bands of log10(coefficient)"),
        ("meshless_option", "I", "meshless space: option I, IV or V of (5.40)"),
        ("partition", "lattice", "subdomain spaces: lattice, kmeans or metis"),
        ("partition_weights", "coefficient", "metis edge weights: coefficient or none"),
        ("variant", "bnn", "bnn (symmetric, CG), adef2, adef1 or petsc (PCDEFLATION)"),
        ("pc_type", "hypre", "inner preconditioner M (gamg without hypre); its options under this prefix"),
        ("reuse_inner", False, "keep the inner PC of the first set-up over a sequence"),
        ("inner_lag", 1, "set the inner PC up every k-th matrix (0: first only; 0 with reuse_inner)"),
        ("inner_rebuild_ratio", 0.0, "set the inner PC up again when a solve needs r times the iterations"),
        ("inner_copy", "auto", "inner PC on a private copy of the operator (auto: for GAMG once needed)"),
        ("symmetric", "detected", "use A Z for A^T Z (default: MatIsSymmetricKnown, else checked on Z)"),
        ("rank_tol", 1e-10, "a space with numerically dependent columns is an error"),
        ("coarse_dense_max", 1000, "up to this many columns E is factorised densely on every rank"),
        ("coarse_ksp_type", "preonly", "coarse solver of E = Z^T A Z (beyond coarse_dense_max)"),
        ("coarse_pc_type", "lu", "coarse PC (MUMPS in parallel)"),
    )
    _owned = ("_Z", "_AZ", "_E", "_coarse", "_inner", "_cv", "_cv2", "_w", "_t", "_Ain", "_AtZ", "_cv3",
              "_toall", "_cfull", "_cols_is", "_rows_is", "_sub", "_subvec")
    #: zero-pivot test of ``E``: a pivot ``|U_jj|`` at most this times ``sum_i |A_ii| Z_ij^2`` (the
    #: size of the terms that make up ``E_jj``) is zero (cancellation, as in ``Z^T A Z`` with
    #: ``A Z = 0``)
    PIVOT_TOL = 1e-13

    def __init__(self, Z: PETSc.Mat | None = None, **appctx: Any) -> None:
        super().__init__(Z=Z, **appctx)
        self.space_builds = 0
        self.variant = "bnn"

    # -- set-up --------------------------------------------------------------
    def _space(self, pc: PETSc.PC, A: PETSc.Mat) -> PETSc.Mat:
        Z = self.get(pc, "Z")
        if Z is not None:
            return Z.copy()
        o = self.options(pc)
        X = self.get(pc, "coordinates")
        self.space_builds += 1
        return build_deflation_space(
            o.getString("space", "auto"),
            A,
            coordinates=X,
            labels=self.get(pc, "labels"),
            coefficient=self.get(pc, "coefficient"),
            n_coarse=o.getInt("n_coarse", 64),
            n_parts=o.getInt("n_parts", o.getInt("n_coarse", 64)),
            coarse_points=o.getString("coarse_points", "lattice"),
            order=o.getInt("order", 1),
            h_factor=o.getReal("h_factor", 1.0),
            kernel=o.getString("kernel", "cubic"),
            n_levels=o.getInt("n_levels", 2),
            meshless_option=o.getString("meshless_option", "I"),
            partition=o.getString("partition", "lattice"),
            partition_weights=o.getString("partition_weights", "coefficient"),
            cluster_threshold=o.getReal("cluster_threshold", 10.0),
            cluster_min_size=o.getInt("cluster_min_size", 2),
        )

    def initialize(self, pc: PETSc.PC) -> None:
        A, P_mat = pc.getOperators()
        o = self.options(pc)
        prefix = self.prefix(pc)
        self.variant = o.getString("variant", self.appctx.get("variant") or "bnn")
        raise_collectively(
            pc.comm.tompi4py(),
            None if self.variant in VARIANTS else f"unknown deflation variant {self.variant!r}: use {VARIANTS}",
        )
        self.reuse_inner = o.getBool("reuse_inner", False)
        # lagged inner set-up: rebuild the inner PC every ``inner_lag`` set-ups (0: first only)
        # adaptive lag: keep the inner PC until a solve needs more than ``inner_rebuild_ratio``
        # times the inner applications of the first solve after its last set-up (0: off)
        self.rebuild_ratio = o.getReal("inner_rebuild_ratio", 0.0)
        raise_collectively(
            pc.comm.tompi4py(),
            None if self.rebuild_ratio == 0.0 or self.rebuild_ratio >= 1.0 else
            f"deflation_inner_rebuild_ratio must be 0 (off) or >= 1, got {self.rebuild_ratio}",
        )
        lag_default = 0 if (self.reuse_inner or self.rebuild_ratio) else 1
        self.inner_lag = o.getInt("inner_lag", lag_default)
        self.inner_builds = 0
        self.applications = 0  # inner applications since the last matrix (= iterations + 1)
        self._fresh_applications = 0
        self._Ain = None
        Z = self._space(pc, A)
        if Z.getType() in ("seqdense", "mpidense"):
            Zd = Z
            Z = Zd.convert("aij")
        check_full_rank(Z, o.getReal("rank_tol", 1e-10))
        self._Z = Z
        self._Zsq_t = None  # scipy copies of Z's owned rows, made on first use
        self._inner = PETSc.PC().create(comm=pc.comm)
        self._inner.incrementTabLevel(1, parent=pc)
        self._inner.setOptionsPrefix(prefix)
        self._inner.setOperators(A, P_mat)
        self.inner_builds = 1
        self._since_inner = 0
        if self.variant == "petsc":
            self._inner.setType("deflation")
            self._inner.setDeflationSpace(Z, False)
            self._inner.setFromOptions()
            self._inner.setUp()
            self._E = self._AZ = self._coarse = None
            self._cv = self._cv2 = self._w = self._t = None
            return
        self._inner.setType(default_inner_pc())
        self._inner.setFromOptions()
        # a PC which can reuse its set-up on the same matrix (GAMG: -pc_gamg_reuse_interpolation)
        # must see one matrix with one nonzero pattern through the whole sequence: with
        # inner_copy it works on a private copy of the operator, refilled on update; by default
        # (GAMG) the copy is made only once the caller passes a different Mat, because a second
        # copy of the matrix costs memory bandwidth in every application (10-20 % here)
        self._copy_mode = ("always" if o.getBool("inner_copy") else "never") if o.hasName("inner_copy") \
            else ("auto" if self._inner.getType() == "gamg" else "never")
        self._inner_handle = P_mat.handle
        if self._copy_mode == "always":
            self._Ain = P_mat.copy()
            self._inner.setOperators(self._Ain, self._Ain)
        self._inner.setUp()
        self._AZ = P_mat.matMult(Z)
        self._E = Z.transposeMatMult(self._AZ)  # E = Z^T (A Z), Eq. (5.16)
        # Z^T A t = (A^T Z)^T t replaces a product with A in every application; A^T Z = A Z when
        # A is symmetric on the span of Z (checked once here, or -deflation_symmetric)
        known, flag = P_mat.isSymmetricKnown()
        if o.hasName("symmetric") or known:
            self.symmetric = o.getBool("symmetric", bool(flag))
            self._AtZ = None if self.symmetric else P_mat.transposeMatMult(Z)
        else:
            self._AtZ = P_mat.transposeMatMult(Z)
            diff = self._AtZ.copy()
            diff.axpy(-1.0, self._AZ, PETSc.Mat.Structure.DIFFERENT_NONZERO_PATTERN)
            self.symmetric = bool(diff.norm(PETSc.NormType.FROBENIUS)
                                  <= 1e-12 * self._AZ.norm(PETSc.NormType.FROBENIUS))
            diff.destroy()
            if self.symmetric:
                self._AtZ.destroy()
                self._AtZ = None
        self._mpi = pc.comm.tompi4py()
        scale = self._term_scale(P_mat)
        self._coarse = create_coarse_solver(self._E, prefix + "coarse_", parent=pc,
                                            zeropivot=self.PIVOT_TOL * scale.min())
        # a small E is factorised densely and redundantly on every rank: the application then
        # needs two reductions of d numbers and no coarse KSP (which with MUMPS in parallel costs
        # more than the products with Z); larger spaces use the coarse KSP
        self.dense_max = o.getInt("coarse_dense_max", 1000)
        self.dense = self._Z.getSize()[1] <= self.dense_max
        self._toall = self._cfull = None
        self._rows = None
        if self.variant == "bnn":
            self._compress()
        if self.dense:
            if self._mpi.size > 1:  # the whole coarse vector on every rank
                probe = self._E.createVecRight()
                self._toall, self._cfull = PETSc.Scatter.toAll(probe)
                probe.destroy()
            self._refresh_dense(P_mat, scale)
        else:
            check_coarse_solver(self._coarse, "deflation coarse matrix E = Z^T A Z")
        self._cv, self._cv2 = self._E.createVecs()
        self._cv3 = self._cv.duplicate()
        self._w, self._t = P_mat.createVecs()

    def _update_inner(self, pc: PETSc.PC, A: PETSc.Mat, P_mat: PETSc.Mat) -> None:
        """Set the inner PC up again every ``inner_lag`` set-ups (0: never), or, with
        ``inner_rebuild_ratio r``, when the last solve needed more than ``r`` times the
        applications of the first solve after the inner PC's last set-up; in between it is lagged."""
        self._since_inner += 1
        last, self.applications = self.applications, 0
        if self._since_inner == 1:
            self._fresh_applications = last
        slow = self.rebuild_ratio > 0 and last > self.rebuild_ratio * self._fresh_applications
        if self.variant == "petsc" or slow or (self.inner_lag > 0 and self._since_inner >= self.inner_lag):
            self._inner.setReusePreconditioner(False)
            if self._Ain is None and self._copy_mode == "auto" and P_mat.handle != self._inner_handle:
                self._Ain = P_mat.copy()  # from now on the inner PC keeps one Mat
            if self._Ain is not None:  # same Mat object, same nonzero state: GAMG reuses its P
                P_mat.copy(self._Ain, PETSc.Mat.Structure.SAME_NONZERO_PATTERN)
                # PETSc 3.22: MatCopy into an assembled SeqAIJ keeps SOR's cached inverse diagonal
                # (SOR then returns inf); an assembly resets it
                self._Ain.assemble()
                self._inner.setOperators(self._Ain, self._Ain)
            else:
                self._inner.setOperators(A, P_mat)
                self._inner_handle = P_mat.handle
            self._inner.setUp()
            self.inner_builds += 1
            self._since_inner = 0
        else:
            # lagged: PCApply would set the inner PC up again when the values of its matrix change
            # in place (a simulator refilling one matrix), unless told to reuse it
            self._inner.setReusePreconditioner(True)

    def update(self, pc: PETSc.PC) -> None:
        A, P_mat = pc.getOperators()
        self._update_inner(pc, A, P_mat)
        if self.variant == "petsc":
            return
        P_mat.matMult(self._Z, result=self._AZ)
        self._Z.transposeMatMult(self._AZ, result=self._E)
        self._E.stateIncrease()  # the coarse LU is refactorised
        if self._AtZ is not None:
            P_mat.transposeMatMult(self._Z, result=self._AtZ)
        self._refresh_compressed()
        self._coarse.setOperators(self._E)
        if self.dense:
            self._refresh_dense(P_mat)
        else:
            self._coarse.getPC().setFactorPivot(zeropivot=self.PIVOT_TOL * self._term_scale(P_mat).min())
            check_coarse_solver(self._coarse, "deflation coarse matrix E = Z^T A Z")

    def _compress(self) -> None:
        """Submatrices of ``Z``, ``A Z`` (and ``A^T Z``) on the rows where they have entries.

        A physics or subdomain space touches a few per cent of the rows (the fractures and their
        neighbours); applying ``A Z`` or ``Z`` to the whole vector costs a pass over all rows each
        time, which with a cheap inner AMG is a noticeable part of an application. Used by
        ``bnn`` when the supports cover at most half of the rows (on every rank).
        """
        self._rows = None
        mats = {"z": self._Z, "az": self._AZ}
        if self._AtZ is not None:
            mats["atz"] = self._AtZ
        nloc = self._Z.getLocalSize()[0]
        rows = {k: np.flatnonzero(np.diff(local_csr(M).indptr)).astype(PETSc.IntType) for k, M in mats.items()}
        if not self._mpi.allreduce(max(len(r) for r in rows.values()) <= nloc // 2, op=MPI.LAND):
            return
        r0 = self._Z.getOwnershipRange()[0]
        c0, c1 = self._Z.getOwnershipRangeColumn()
        comm = self._Z.getComm()
        self._cols_is = PETSc.IS().createStride(c1 - c0, c0, 1, comm=comm)
        self._rows_is = {k: PETSc.IS().createGeneral(r0 + r, comm=comm) for k, r in rows.items()}
        self._sub = {k: M.createSubMatrix(self._rows_is[k], self._cols_is) for k, M in mats.items()}
        self._subvec = {k: self._sub[k].createVecLeft() for k in mats}
        self._rows = rows

    def _refresh_compressed(self) -> None:
        if self._rows is None:
            return
        for k, M in (("az", self._AZ), ("atz", self._AtZ)):
            if k in self._sub:
                M.createSubMatrix(self._rows_is[k], self._cols_is, submat=self._sub[k])

    def _apply_bnn_compressed(self, x: PETSc.Vec, y: PETSc.Vec) -> None:
        """``bnn`` as in :meth:`apply`, with the fine-level products restricted to the supports."""
        rows, sub, vec = self._rows, self._sub, self._subvec
        zx, c, ztat = self._cv3, self._cv2, self._cv
        r = x.getArray(readonly=True)
        vec["z"].setArray(r[rows["z"]])
        sub["z"].multTranspose(vec["z"], zx)  # Z^T r
        self._csolve(zx, c)
        sub["az"].mult(c, vec["az"])
        with self._w as w:
            w[:] = r
            w[rows["az"]] -= vec["az"].getArray(readonly=True)  # P_2 r, Eq. (5.20)
        self._inner.apply(self._w, self._t)  # t = M^{-1} P_2 r
        t = self._t.getArray(readonly=True)
        k = "atz" if "atz" in sub else "az"
        vec[k].setArray(t[rows[k]])
        sub[k].multTranspose(vec[k], ztat)
        ztat.aypx(-1.0, zx)  # Z^T (r - A t)
        self._csolve(ztat, c)
        sub["z"].mult(c, vec["z"])
        with y as ya:
            ya[:] = t
            ya[rows["z"]] += vec["z"].getArray(readonly=True)  # t + Q (r - A t), Eq. (5.18)

    def _term_scale(self, A: PETSc.Mat) -> npt.NDArray[np.float64]:
        """``sum_i |A_ii| Z_ij^2`` per column ``j``: the size of the terms summed into ``E_jj``."""
        if getattr(self, "_Zsq_t", None) is None:  # Z does not change over a sequence
            Zl = local_csr(self._Z)
            self._Zsq_t = Zl.multiply(Zl).T.tocsr()
        d = A.getDiagonal()
        out = self._Zsq_t @ np.abs(d.getArray(readonly=True))
        d.destroy()
        if self._mpi.size > 1:
            self._mpi.Allreduce(MPI.IN_PLACE, out, op=MPI.SUM)
        return out

    def _refresh_dense(self, A: PETSc.Mat, scale: npt.NDArray[np.float64] | None = None) -> None:
        """The LU factors of ``E`` on every rank; a (numerically) zero pivot raises on all ranks
        alike (the same ``E`` everywhere)."""
        scale = self._term_scale(A) if scale is None else scale
        E = gather_dense(self._E)
        ok = bool(np.isfinite(E).all()) and bool((scale > 0).all())
        if ok:
            self._lu = sla.lu_factor(E, check_finite=False)
            ok = bool((np.abs(np.diag(self._lu[0])) > self.PIVOT_TOL * scale).all())
        if not ok:
            raise RuntimeError(
                "the deflation coarse matrix E = Z^T A Z could not be factorised (zero pivot or "
                "non-finite entry): it is singular, usually because the deflation space is rank deficient"
            )

    def _csolve(self, src: PETSc.Vec, dst: PETSc.Vec, transpose: bool = False) -> None:
        """``dst = E^{-1} src`` (or ``E^{-T}``): the redundant dense LU, or the coarse KSP."""
        if not self.dense:
            (self._coarse.solveTranspose if transpose else self._coarse.solve)(src, dst)
            return
        if self._toall is None:
            full = src.getArray(readonly=True)
        else:
            self._toall.scatter(src, self._cfull, PETSc.InsertMode.INSERT_VALUES, PETSc.ScatterMode.FORWARD)
            full = self._cfull.getArray(readonly=True)
        c = sla.lu_solve(self._lu, full, trans=1 if transpose else 0, check_finite=False)
        r0, r1 = dst.getOwnershipRange()
        dst.setArray(c[r0:r1])

    # -- application -----------------------------------------------------------
    def _Q(self, r: PETSc.Vec, transpose: bool = False) -> PETSc.Vec:
        """``c2 = E^{-1} Z^T r`` (or with ``E^T``); returns the coarse vector ``c2``."""
        self._Z.multTranspose(r, self._cv)
        self._csolve(self._cv, self._cv2, transpose)
        return self._cv2

    def apply(self, pc: PETSc.PC, x: PETSc.Vec, y: PETSc.Vec) -> None:
        self.applications += 1
        if self.variant == "petsc":
            self._inner.apply(x, y)
            return
        w, t = self._w, self._t
        AtZ = self._AtZ if self._AtZ is not None else self._AZ
        zx, c, ztat = self._cv3, self._cv2, self._cv
        if self.variant == "adef2":
            self._inner.apply(x, t)  # M^{-1} r
            self._Z.multTranspose(x, zx)
            AtZ.multTranspose(t, ztat)
            ztat.aypx(-1.0, zx)  # Z^T (r - A M^{-1} r)
            self._csolve(ztat, c)
            self._Z.multAdd(c, t, y)  # y = M^{-1} r + Q(r - A M^{-1} r)
        elif self.variant == "adef1":
            c = self._Q(x)
            self._AZ.mult(c, w)
            w.aypx(-1.0, x)  # P_2 r, Eq. (5.20)
            self._inner.apply(w, t)
            self._Z.multAdd(c, t, y)  # M^{-1} P_2 r + Q r
        elif self._rows is not None:  # bnn on the row supports of Z and A Z (sparse spaces)
            self._apply_bnn_compressed(x, y)
        else:  # bnn: one product with Z, Z^T, A Z and (A Z)^T each, no product with A
            self._Z.multTranspose(x, zx)  # Z^T r
            self._csolve(zx, c)
            self._AZ.mult(c, w)
            w.aypx(-1.0, x)  # P_2 r
            self._inner.apply(w, t)  # t = M^{-1} P_2 r
            AtZ.multTranspose(t, ztat)
            ztat.aypx(-1.0, zx)  # Z^T (r - A t)
            self._csolve(ztat, c)
            self._Z.multAdd(c, t, y)  # t + Q(r - A t) = P_1 t + Q r, Eq. (5.18)

    def applyTranspose(self, pc: PETSc.PC, x: PETSc.Vec, y: PETSc.Vec) -> None:
        self.applications += 1
        if self.variant == "petsc":
            self._inner.applyTranspose(x, y)
            return
        A, _ = pc.getOperators()
        w, t = self._w, self._t
        if self.variant == "adef2":  # (M^{-1} + Q - Q A M^{-1})^T = M^{-T} (I - A^T Q^T) + Q^T
            c = self._Q(x, transpose=True)
            self._Z.mult(c, t)
            A.multTranspose(t, w)
            w.aypx(-1.0, x)
            self._inner.applyTranspose(w, y)
            y.axpy(1.0, t)
        elif self.variant == "adef1":  # (M^{-1} - M^{-1} A Q + Q)^T = M^{-T} + Q^T (I - A^T M^{-T})
            self._inner.applyTranspose(x, t)
            A.multTranspose(t, w)
            w.aypx(-1.0, x)
            c = self._Q(w, transpose=True)
            self._Z.multAdd(c, t, y)
        else:
            c = self._Q(x, transpose=True)
            self._Z.mult(c, t)
            A.multTranspose(t, w)
            w.aypx(-1.0, x)
            self._inner.applyTranspose(w, t)
            A.multTranspose(t, w)
            w.aypx(-1.0, x)
            c = self._Q(w, transpose=True)
            self._Z.multAdd(c, t, y)

    def levels(self) -> list[tuple[int, int]]:
        if not self.initialized or self._Z is None:
            return []
        nnz = int(self._inner.getOperators()[1].getInfo(PETSc.Mat.InfoType.GLOBAL_SUM)["nz_used"])
        d = self._Z.getSize()[1]  # E is dense (d x d)
        return [(self._Z.getSize()[0], nnz), (d, d * d)]

    def describe(self) -> str:
        if not self.initialized or self._Z is None:
            return "not set up"
        n, d = self._Z.getSize()
        return (f"variant {self.variant}, deflation space {n} x {d}, inner PC "
                f"{self._inner.getType()}, set-ups {self.setup_count}, space builds {self.space_builds}")

    def view(self, pc: PETSc.PC, viewer: PETSc.Viewer | None = None) -> None:
        if viewer is None:
            return
        viewer.printfASCII(f"DeflationPC (Eq. (5.16)-(5.23)): {self.describe()}\n")
        viewer.printfASCII(f"  {self.summary()} (the inner PC's own levels below)\n")
        if self.initialized and self._inner is not None:
            viewer.pushASCIITab()
            viewer.printfASCII("inner preconditioner M:\n")
            self._inner.view(viewer)
            if self._coarse is not None and self.dense:
                viewer.printfASCII("coarse solver for E = Z^T A Z: dense LU (LAPACK), redundant on every rank\n")
            elif self._coarse is not None:
                viewer.printfASCII("coarse solver for E = Z^T A Z:\n")
                self._coarse.view(viewer)
            viewer.popASCIITab()
