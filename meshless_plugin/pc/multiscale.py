r"""Meshless multiscale preconditioners: MsMBM (5.49)-(5.51) and the ADMMS variants (5.41)-(5.47).

MsMBM (:class:`MultiscalePC`) is a two-level cycle: ``nu1`` pre-smoothing steps (5.48), the coarse
correction ``z = P A_C^{-1} R r`` with ``A_C = R A P`` (5.50), ``nu2`` post-smoothing steps (5.51).
``P`` is the meshless prolongation of Eqs. (5.32)-(5.34), optionally smoothed by the restricted
Jacobi iteration of MsRSB (5.25)-(5.27); ``R = P^T`` (option (I) of (5.38)) or any other option.

ADMMS (:class:`ADMMSPC`) couples the multiscale coarse space with a deflation space ``Z``:

- ``decoupled`` (5.44): ``M^{-1} = P R Z D^{-1} Z^T R^T R + P A_C^{-1} R``, ``D = Z^T R^T A_C R Z``
  (``-admms_deflation_level fine``: ``Z (Z^T A Z)^{-1} Z^T + P A_C^{-1} R``, the (5.43) structure);
- ``mixed`` (5.45)-(5.47): ``P^ = [P Z]`` (dependent columns removed), ``R = P^^T``, the coarse
  operator ``P^^T A P^``;
- ``fully`` (5.41)-(5.42): the coarse system ``A_C`` itself solved by a Krylov method deflated with
  ``R Z`` (PETSc ``PCDEFLATION`` on the coarse level), plus the deflation term of (5.42).

All apply the smoothing steps (5.48) around the coarse correction.
"""

from __future__ import annotations

import logging
from typing import Any

import numpy as np
from petsc4py import PETSc

from .._parallel import raise_collectively, transpose
from .base import PCBase
from .coarse import (
    check_coarse_solver,
    create_coarse_solver,
    galerkin_coarse_operator,
    restriction_smoothed_basis,
)
from .deflation import build_deflation_space, coarse_points_from_options
from .spaces import check_full_rank, mixed_vectors
from .transfer import (
    build_prolongation,
    build_restriction,
    coarse_spacing,
    transfer_pair,
)

logger = logging.getLogger(__name__)

__all__ = ["ADMMSPC", "MultiscalePC"]


class MultiscalePC(PCBase):
    r"""Two-level meshless multiscale preconditioner MsMBM, Eqs. (5.48)-(5.51) of [Thesis]_.

    Parameters
    ----------
    coordinates : (nloc, dim) array, optional
        Owned fine-point coordinates (or :func:`~meshless_plugin.pc.set_coordinates`).
    P : PETSc.Mat, optional
        A prolongation to use instead of the meshless one (then ``coordinates`` are not needed).
    coarse_points : (N_C, dim) array, optional
        User coarse points (the same on every rank).

    Notes
    -----
    Options, relative to ``<pc prefix>ms_``:

    - coarse points: ``n_coarse`` (default: one per ``coarse_ratio`` = 64 fine points),
      ``coarse_points`` (``lattice``/``kmeans``/``subdomain``);
    - prolongation: ``order`` (1: Eq. (5.33); 0: Eq. (5.32)), ``h_factor`` (1.0: ``h_C`` in coarse
      spacings), ``kernel`` (``cubic``), ``transfer`` (``I``..``VII`` of (5.38), default ``I``),
      ``smooth_basis`` (MsRSB iterations (5.25)-(5.27), default 0), ``omega`` (2/3);
      for the options with ``W^R``: ``h_fine`` (``h_F``), ``restriction_order`` (0: (5.35), 1:
      the first-order (5.36)-(5.37));
    - smoothing: ``pre_smooth`` / ``post_smooth`` (1 / 1 sweeps), smoother PC ``pc_type``
      (default ``sor``; ``-ms_pc_type bjacobi``, ILU(0) per rank, takes 91 CG iterations against
      SOR's 145 on the 48 x 48 islands at 1e6, but right-preconditioned GMRES with it stalls at an
      error of 3e-6 on the 32 x 32 islands at 1e6);
    - coarse solver: ``coarse_ksp_type``, ``coarse_pc_type`` (``preonly``/``lu``, MUMPS in
      parallel; an inner iterative KSP is allowed).

    A second set-up with an unchanged pattern reuses ``P`` and ``R`` (and the smoothed basis unless
    ``resmooth`` is set) and refills ``A_C`` in place.
    """

    _prefix = "ms_"
    OPTIONS = (
        ("n_coarse", "N / coarse_ratio", "number of coarse points (at least 4)"),
        ("coarse_ratio", 64, "fine points per coarse point when n_coarse is not given"),
        ("coarse_points", "lattice", "lattice, kmeans or subdomain"),
        ("order", 1, "prolongation: 1 Eq. (5.33), 0 Eq. (5.32)"),
        ("h_factor", 1.0, "support radius h_C in coarse spacings"),
        ("kernel", "cubic", "kernel of the prolongation"),
        ("transfer", "I", "transfer option I..VII of (5.38)"),
        ("smooth_basis", 0, "MsRSB smoothing iterations of the basis (5.25)-(5.27)"),
        ("omega", 2.0 / 3.0, "Jacobi weight of the basis smoothing"),
        ("h_fine", 0.0, "h_F of the restriction W^R (options with W^R; 0: 1.2 fine spacings)"),
        ("restriction_order", 0, "0: (5.35), 1: first order (5.36)-(5.37)"),
        ("pre_smooth", 1, "smoothing sweeps before the coarse correction"),
        ("post_smooth", 1, "smoothing sweeps after the coarse correction"),
        ("resmooth", False, "rebuild the smoothed basis when the operator values change"),
        ("pc_type", "sor", "smoother PC; its options under this prefix (e.g. -ms_pc_type bjacobi)"),
        ("coarse_ksp_type", "preonly", "coarse solver of A_C = R A P"),
        ("coarse_pc_type", "lu", "coarse PC (MUMPS in parallel)"),
    )
    _owned = ("_P", "_R", "_Ac", "_coarse", "_smoother", "_cr", "_cx", "_res", "_tmp")

    def __init__(self, **appctx: Any) -> None:
        super().__init__(**appctx)
        self.transfer_builds = 0

    # -- set-up --------------------------------------------------------------
    def _build_transfer(self, pc: PETSc.PC, A: PETSc.Mat) -> tuple[PETSc.Mat, PETSc.Mat]:
        o = self.options(pc)
        comm = pc.comm.tompi4py()
        P = self.get(pc, "P")
        option = o.getString("transfer", "I")
        if P is not None:
            P0 = P.copy()
            Wr = None
        else:
            X = self._require_coordinates(pc)
            N = A.getSize()[0]
            n_coarse = o.getInt("n_coarse", max(4, N // o.getInt("coarse_ratio", 64)))
            Y = self.get(pc, "coarse_points")
            if Y is None:
                Y = coarse_points_from_options(X, n_coarse, o.getString("coarse_points", "lattice"), comm)
            kernel = o.getString("kernel", "cubic")
            P0 = build_prolongation(X, np.asarray(Y, float), comm, order=o.getInt("order", 1),
                                    h_factor=o.getReal("h_factor", 1.0), kernel=kernel)
            Wr = None
            if option.upper() != "I":
                hf = o.getReal("h_fine", 0.0) or 1.2 * coarse_spacing(X)
                hf = max(hf, 0.5 * coarse_spacing(np.asarray(Y, float)))
                Wr = build_restriction(X, np.asarray(Y, float), comm, h=hf, kernel=kernel,
                                       order=o.getInt("restriction_order", 0))  # (5.35) or (5.36)
        nsm = o.getInt("smooth_basis", 0)
        if nsm > 0:
            Ps = restriction_smoothed_basis(A, P0, nsm, o.getReal("omega", 2.0 / 3.0))  # (5.25)-(5.27)
            P0.destroy()
            P0 = Ps
        Pm, Rm = transfer_pair(P0, Wr, option)
        P0.destroy()
        if Wr is not None:
            Wr.destroy()
        self.transfer_builds += 1
        return Pm, Rm

    def _setup_smoother(self, pc: PETSc.PC, A: PETSc.Mat, P_mat: PETSc.Mat) -> None:
        self._smoother = PETSc.PC().create(comm=pc.comm)
        self._smoother.incrementTabLevel(1, parent=pc)
        self._smoother.setOptionsPrefix(self.prefix(pc))
        self._smoother.setOperators(A, P_mat)
        self._smoother.setType("sor")
        self._smoother.setFromOptions()
        self._smoother.setUp()

    def _setup_coarse(self, pc: PETSc.PC, P_mat: PETSc.Mat) -> None:
        self._Ac = galerkin_coarse_operator(P_mat, self._P, self._R)  # Eq. (5.50)
        self._coarse = create_coarse_solver(self._Ac, self.prefix(pc) + "coarse_", parent=pc)
        check_coarse_solver(self._coarse, "multiscale coarse matrix A_C = R A P")

    def initialize(self, pc: PETSc.PC) -> None:
        A, P_mat = pc.getOperators()
        o = self.options(pc)
        self.nu1 = o.getInt("pre_smooth", 1)
        self.nu2 = o.getInt("post_smooth", 1)
        self.resmooth = o.getBool("resmooth", False)
        self._P, self._R = self._build_transfer(pc, P_mat)
        self._setup_smoother(pc, A, P_mat)
        self._setup_coarse(pc, P_mat)
        self._cr, self._cx = self._Ac.createVecs()
        self._res, self._tmp = P_mat.createVecs()

    def update(self, pc: PETSc.PC) -> None:
        A, P_mat = pc.getOperators()
        if self.resmooth and self.options(pc).getInt("smooth_basis", 0) > 0:
            for name in ("_P", "_R", "_Ac", "_coarse"):
                getattr(self, name).destroy()
            self._P, self._R = self._build_transfer(pc, P_mat)
            self._setup_coarse(pc, P_mat)
        else:
            galerkin_coarse_operator(P_mat, self._P, self._R, E=self._Ac)
            self._coarse.setOperators(self._Ac)
            check_coarse_solver(self._coarse, "multiscale coarse matrix A_C = R A P")
        self._smoother.setOperators(A, P_mat)
        self._smoother.setUp()

    # -- application -----------------------------------------------------------
    def _smooth(self, A: PETSc.Mat, r: PETSc.Vec, y: PETSc.Vec, steps: int, first: bool,
                transpose: bool = False) -> bool:
        """``steps`` sweeps of Eq. (5.48): ``y += S^{-1}(r - A y)``; ``first``: ``y`` is still zero."""
        res, tmp = self._res, self._tmp
        for _ in range(steps):
            if first:
                (self._smoother.applyTranspose if transpose else self._smoother.apply)(r, y)
                first = False
                continue
            (A.multTranspose if transpose else A.mult)(y, res)
            res.aypx(-1.0, r)
            (self._smoother.applyTranspose if transpose else self._smoother.apply)(res, tmp)
            y.axpy(1.0, tmp)
        return first

    def _coarse_correction(self, A: PETSc.Mat, r: PETSc.Vec, y: PETSc.Vec, first: bool,
                           transpose: bool = False) -> None:
        """``y += P A_C^{-1} R (r - A y)`` (Eq. (5.50)), or its transpose."""
        res = self._res
        if first:
            res = r
        else:
            (A.multTranspose if transpose else A.mult)(y, self._res)
            self._res.aypx(-1.0, r)
        if transpose:
            self._P.multTranspose(res, self._cr)
            self._coarse.solveTranspose(self._cr, self._cx)
            if first:
                self._R.multTranspose(self._cx, y)
            else:
                self._R.multTransposeAdd(self._cx, y, y)
        else:
            self._R.mult(res, self._cr)
            self._coarse.solve(self._cr, self._cx)
            if first:
                self._P.mult(self._cx, y)
            else:
                self._P.multAdd(self._cx, y, y)

    def apply(self, pc: PETSc.PC, x: PETSc.Vec, y: PETSc.Vec) -> None:
        A, _ = pc.getOperators()
        y.set(0.0)
        first = self._smooth(A, x, y, self.nu1, True)
        self._coarse_correction(A, x, y, first)
        self._smooth(A, x, y, self.nu2, False)  # Eq. (5.51)

    def applyTranspose(self, pc: PETSc.PC, x: PETSc.Vec, y: PETSc.Vec) -> None:
        A, _ = pc.getOperators()
        y.set(0.0)
        first = self._smooth(A, x, y, self.nu2, True, transpose=True)
        self._coarse_correction(A, x, y, first, transpose=True)
        self._smooth(A, x, y, self.nu1, False, transpose=True)

    def levels(self) -> list[tuple[int, int]]:
        if not self.initialized or self._P is None:
            return []
        A = self._smoother.getOperators()[1]
        nz = [int(M.getInfo(PETSc.Mat.InfoType.GLOBAL_SUM)["nz_used"]) for M in (A, self._Ac)]
        return [(A.getSize()[0], nz[0]), (self._Ac.getSize()[0], nz[1])]

    def describe(self) -> str:
        if not self.initialized or self._P is None:
            return "not set up"
        nf, nc = self._P.getSize()
        nnz = int(self._P.getInfo(PETSc.Mat.InfoType.GLOBAL_SUM)["nz_used"])
        return (f"fine {nf}, coarse {nc}, nnz(P) {nnz}, smoothing {self.nu1}+{self.nu2} with "
                f"{self._smoother.getType()}, set-ups {self.setup_count}, transfer builds {self.transfer_builds}")

    def view(self, pc: PETSc.PC, viewer: PETSc.Viewer | None = None) -> None:
        if viewer is None:
            return
        viewer.printfASCII(f"{type(self).__name__} (MsMBM, Eq. (5.50)-(5.51)): {self.describe()}\n")
        viewer.printfASCII(f"  {self.summary()}\n")
        if self.initialized:
            viewer.pushASCIITab()
            viewer.printfASCII("smoother:\n")
            self._smoother.view(viewer)
            viewer.printfASCII("coarse solver:\n")
            self._coarse.view(viewer)
            viewer.popASCIITab()


class ADMMSPC(MultiscalePC):
    r"""Adaptive deflated meshless multiscale preconditioner, Eqs. (5.41)-(5.47) of [Thesis]_.

    Parameters
    ----------
    Z : PETSc.Mat, optional
        Fine-level deflation space (otherwise from ``-admms_space``, see
        :func:`~meshless_plugin.pc.deflation.build_deflation_space`).

    Notes
    -----
    Options relative to ``<pc prefix>admms_``: ``variant`` (``decoupled`` (5.44), ``mixed``
    (5.45)-(5.47), ``fully`` (5.41)-(5.42)), ``space`` (default ``auto``: physics with labels,
    else one vector per cluster of strong couplings of the matrix: no labels needed) and its parameters (as for
    :class:`~meshless_plugin.pc.DeflationPC`, e.g. ``n_parts``, ``partition`` = ``lattice`` /
    ``kmeans`` / ``metis``, ``partition_weights``), plus everything of
    :class:`MultiscalePC` under the same prefix (``n_coarse``, ``pre_smooth``, ``pc_type``, ...).
    ``R Z`` keeps only columns whose relative distance to the span of the previous ones exceeds
    ``sqrt(coarse_rank_tol)`` (1e-3), so ``D`` stays well conditioned when ``d`` approaches ``N_C``.
    ``deflation_level`` (decoupled only): ``coarse`` (default) is (5.44) as printed, the deflation
    term ``P (R Z) D^{-1} (R Z)^T R``; it equals ``P A_C^{-1} R`` and no longer depends on ``Z``
    once ``R Z`` has rank ``N_C``. ``fine`` reads (5.44) with the additive structure of (5.43):
    ``M^{-1} = P A_C^{-1} R + Z E^{-1} Z^T``, ``E = Z^T A Z`` (5.16), the fine-level deflation
    vectors kept as they are (a reading, not the printed formula).
    The deflated coarse matrix ``D`` is solved under ``<prefix>admms_defl_``; the fully variant's
    coarse Krylov method is ``<prefix>admms_coarse_`` (default ``gmres`` + ``PCDEFLATION``).
    """

    _prefix = "admms_"
    OPTIONS = MultiscalePC.OPTIONS + (
        ("variant", "decoupled", "decoupled (5.44), mixed (5.45)-(5.47) or fully (5.41)-(5.42)"),
        ("space", "auto", "fine deflation space (as -deflation_space; auto: physics with labels, else "
                          "clusters of strong couplings, no labels needed)"),
        ("cluster_threshold", 10.0, "clusters: a coupling is strong at this many times the median one"),
        ("cluster_min_size", 2, "clusters: fewest unknowns of a cluster"),
        ("n_parts", 16, "subdomain spaces: number of parts"),
        ("n_levels", 2, "level-set spaces: bands of log10(coefficient)"),
        ("partition", "lattice", "subdomain spaces: lattice, kmeans or metis"),
        ("partition_weights", "coefficient", "metis edge weights: coefficient or none"),
        ("rank_tol", 1e-10, "a space with numerically dependent columns is an error"),
        ("deflation_level", "coarse", "decoupled: coarse (5.44 as printed) or fine"),
        ("coarse_rank_tol", 1e-3, "R Z keeps columns at this relative distance from the others"),
    )
    _owned = MultiscalePC._owned + ("_Zf", "_Zc", "_D", "_dsolver", "_dv1", "_dv2", "_cx2", "_AZf")

    def __init__(self, Z: PETSc.Mat | None = None, **appctx: Any) -> None:
        super().__init__(Z=Z, **appctx)

    def _fine_space(self, pc: PETSc.PC, A: PETSc.Mat) -> PETSc.Mat:
        Z = self.get(pc, "Z")
        if Z is not None:
            return Z.copy()
        o = self.options(pc)
        return build_deflation_space(
            o.getString("space", "auto"), A,
            coordinates=self.get(pc, "coordinates"), labels=self.get(pc, "labels"),
            coefficient=self.get(pc, "coefficient"),
            n_coarse=o.getInt("n_parts", 16), n_parts=o.getInt("n_parts", 16),
            n_levels=o.getInt("n_levels", 2), partition=o.getString("partition", "lattice"),
            partition_weights=o.getString("partition_weights", "coefficient"),
            cluster_threshold=o.getReal("cluster_threshold", 10.0),
            cluster_min_size=o.getInt("cluster_min_size", 2),
        )

    def initialize(self, pc: PETSc.PC) -> None:
        A, P_mat = pc.getOperators()
        o = self.options(pc)
        self.variant = o.getString("variant", self.appctx.get("variant") or "decoupled")
        raise_collectively(
            pc.comm.tompi4py(),
            None if self.variant in ("decoupled", "mixed", "fully")
            else f"unknown ADMMS variant {self.variant!r}: use decoupled, mixed or fully",
        )
        self.nu1 = o.getInt("pre_smooth", 1)
        self.nu2 = o.getInt("post_smooth", 1)
        self.resmooth = False
        Zf = self._fine_space(pc, P_mat)
        check_full_rank(Zf, o.getReal("rank_tol", 1e-10), "Z")
        P, R = self._build_transfer(pc, P_mat)
        self._Zf = Zf
        self._D = self._dsolver = self._dv1 = self._dv2 = self._Zc = self._cx2 = self._AZf = None
        # decoupled (5.44): deflation term on the coarse level through R Z (as printed, default) or
        # on the fine level, Z (Z^T A Z)^{-1} Z^T, the additive structure of (5.43)
        self.deflation_level = o.getString("deflation_level", self.appctx.get("deflation_level") or "coarse")
        raise_collectively(
            pc.comm.tompi4py(),
            None if self.deflation_level in ("coarse", "fine") and (
                self.deflation_level == "coarse" or self.variant == "decoupled")
            else f"ADMMS deflation_level {self.deflation_level!r} (variant {self.variant!r}): use 'coarse', "
                 "or 'fine' with the decoupled variant",
        )
        self._fine_defl = self.variant == "decoupled" and self.deflation_level == "fine"
        if self.variant == "mixed":  # Eq. (5.45)-(5.46)
            Ph = mixed_vectors([P, Zf])
            P.destroy()
            R.destroy()
            self._P, self._R = Ph, transpose(Ph)
        elif self._fine_defl:
            self._P, self._R = P, R
        else:
            self._P, self._R = P, R
            RZ = self._R.matMult(Zf)  # R Z, coarse deflation vectors
            # keep a well-conditioned independent subset: R Z is N_C x d, d may exceed N_C
            self._Zc = mixed_vectors([RZ], o.getReal("coarse_rank_tol", 1e-3))
            RZ.destroy()
        self._setup_smoother(pc, A, P_mat)
        self._Ac = galerkin_coarse_operator(P_mat, self._P, self._R)
        prefix = self.prefix(pc)
        self._coarse = PETSc.KSP().create(comm=pc.comm)
        if self.variant == "fully":  # Eq. (5.41): deflated Krylov method on the coarse level
            self._coarse.incrementTabLevel(1, parent=pc)
            self._coarse.setOptionsPrefix(prefix + "coarse_")
            self._coarse.setOperators(self._Ac)
            self._coarse.setType("gmres")
            self._coarse.setTolerances(rtol=1e-6, max_it=200)
            cpc = self._coarse.getPC()
            cpc.setType("deflation")
            cpc.setDeflationSpace(self._Zc, False)
            self._coarse.setFromOptions()
            self._coarse.setUp()
        else:
            self._coarse.destroy()
            self._coarse = create_coarse_solver(self._Ac, prefix + "coarse_", parent=pc)
            check_coarse_solver(self._coarse, "ADMMS coarse matrix")
        if self._fine_defl:
            self._AZf = P_mat.matMult(Zf)
            self._D = Zf.transposeMatMult(self._AZf)  # E = Z^T A Z, Eq. (5.16)
            self._dsolver = create_coarse_solver(self._D, prefix + "defl_", parent=pc)
            check_coarse_solver(self._dsolver, "ADMMS fine-level deflation matrix E = Z^T A Z")
            self._dv1, self._dv2 = self._D.createVecs()
        elif self.variant != "mixed":
            self._D = galerkin_coarse_operator(self._Ac, self._Zc)  # D = Z^T R^T A_C R Z
            self._dsolver = create_coarse_solver(self._D, prefix + "defl_", parent=pc)
            check_coarse_solver(self._dsolver, "ADMMS deflation matrix D = Z^T R^T A_C R Z")
            self._dv1, self._dv2 = self._D.createVecs()
            self._cx2 = self._Ac.createVecLeft()
        self._cr, self._cx = self._Ac.createVecs()
        self._res, self._tmp = P_mat.createVecs()

    def update(self, pc: PETSc.PC) -> None:
        A, P_mat = pc.getOperators()
        galerkin_coarse_operator(P_mat, self._P, self._R, E=self._Ac)
        self._coarse.setOperators(self._Ac)
        if self.variant == "fully":
            self._coarse.setUp()
        else:
            check_coarse_solver(self._coarse, "ADMMS coarse matrix")
        if self._fine_defl:
            P_mat.matMult(self._Zf, result=self._AZf)
            self._Zf.transposeMatMult(self._AZf, result=self._D)
            self._D.stateIncrease()
            self._dsolver.setOperators(self._D)
            check_coarse_solver(self._dsolver, "ADMMS fine-level deflation matrix E")
        elif self._D is not None:
            galerkin_coarse_operator(self._Ac, self._Zc, E=self._D)
            self._dsolver.setOperators(self._D)
            check_coarse_solver(self._dsolver, "ADMMS deflation matrix D")
        self._smoother.setOperators(A, P_mat)
        self._smoother.setUp()

    def _coarse_correction(self, A: PETSc.Mat, r: PETSc.Vec, y: PETSc.Vec, first: bool,
                           transpose: bool = False) -> None:
        if self.variant == "mixed" or transpose:
            if transpose and self.variant != "mixed":
                raise NotImplementedError("ADMMSPC: the transpose is available for the mixed variant only")
            super()._coarse_correction(A, r, y, first, transpose)
            return
        res = r
        if not first:
            A.mult(y, self._res)
            self._res.aypx(-1.0, r)
            res = self._res
        self._R.mult(res, self._cr)  # R r
        if self.variant == "fully":
            self._coarse.solve(self._cr, self._cx)  # deflated Krylov solve of A_C, (5.41)
        else:
            self._coarse.solve(self._cr, self._cx)  # A_C^{-1} R r, (5.44)
        if self._fine_defl:  # y += P A_C^{-1} R r + Z E^{-1} Z^T r
            if first:
                self._P.mult(self._cx, y)
            else:
                self._P.multAdd(self._cx, y, y)
            self._Zf.multTranspose(res, self._dv1)
            self._dsolver.solve(self._dv1, self._dv2)
            self._Zf.multAdd(self._dv2, y, y)
            return
        # deflation term P (R Z) D^{-1} (R Z)^T (R r), Eqs. (5.42), (5.44)
        self._Zc.multTranspose(self._cr, self._dv1)
        self._dsolver.solve(self._dv1, self._dv2)
        self._Zc.multAdd(self._dv2, self._cx, self._cx)
        if first:
            self._P.mult(self._cx, y)
        else:
            self._P.multAdd(self._cx, y, y)

    def describe(self) -> str:
        if not self.initialized or self._P is None:
            return "not set up"
        d = self._Zf.getSize()[1]
        return f"variant {self.variant}, {d} deflation vectors, " + super().describe()
