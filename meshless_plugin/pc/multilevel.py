r"""Meshless two-level method with the cycle in PETSc: PCMG with a restriction-smoothed meshless interpolation.

A first step towards item 1 of issue 12 (a coarse space that adapts to the coefficient): the meshless
prolongation of Eq. (5.32) on lattice coarse points, smoothed against the operator by restricted
Jacobi sweeps (MsRSB, Eqs. (5.25)-(5.27), :func:`~meshless_plugin.pc.coarse.restriction_smoothed_basis`)
so that the basis functions follow the coefficient, is handed to PETSc's ``PCMG`` as the
interpolation; the coarse operator is PETSc's Galerkin product ``P^T A P`` and the smoothers and the
coarse solver come from the options database (``-mmg_mg_levels_*``, ``-mmg_mg_coarse_*``).

Measured (comparisons/pc/meshless_mg_probe.py, islands at contrast 1e6, CG to rtol 1e-8, Chebyshev/Jacobi
smoothing, one run at load average 8 on 2 shared cores): 21 / 38 / 39 iterations on 64^2 / 128^2 / 256^2
against hypre's 9 / 10 / 10 (10 / 16 / 16 against 6 to an error of 1e-6; the same counts on 2 ranks),
and 104-169 without the sweeps: the basis adapts to the coefficient. It does not pay: the 100 sweeps
(one PETSc product ``A P`` each, refilled in place) take 1.1 / 4.0 / 16.6 s of set-up against
hypre's 0.03-0.3 s for the whole solve, and the iterations still grow from 64^2 to 128^2.
"""

from __future__ import annotations

from typing import Any

import numpy as np
from petsc4py import PETSc

from .base import PCBase
from .coarse import restriction_smoothed_basis
from .transfer import build_prolongation, lattice_coarse_points

__all__ = ["MeshlessMGPC"]


class MeshlessMGPC(PCBase):
    r"""``PCMG`` (two levels) with the MsRSB-smoothed meshless interpolation; needs the coordinates.

    Options relative to ``<pc prefix>mmg_`` (listed by ``-help``), and PCMG's own under the same
    prefix (``-mmg_mg_levels_ksp_type``, ``-mmg_pc_mg_type``, ...).
    """

    _prefix = "mmg_"
    _owned = ("_P", "_mg")
    OPTIONS = (
        ("coarse_ratio", 16, "fine points per coarse (lattice) point"),
        ("h_factor", 1.5, "support radius of the meshless basis (5.32) in coarse spacings"),
        ("smooth_basis", 100, "restricted Jacobi sweeps of the basis against A (MsRSB (5.25)-(5.27))"),
        ("omega", 2.0 / 3.0, "Jacobi weight of the sweeps"),
        ("smooth_tol", 1e-6, "stop the sweeps when the largest relative increment is below this"),
    )

    def initialize(self, pc: PETSc.PC) -> None:
        A, P_mat = pc.getOperators()
        o = self.options(pc)
        comm = pc.comm.tompi4py()
        X = self._require_coordinates(pc)
        N = A.getSize()[0]
        Y = lattice_coarse_points(X, max(4, N // o.getInt("coarse_ratio", 16)), comm)
        P0 = build_prolongation(X, np.asarray(Y, float), comm, order=0, h_factor=o.getReal("h_factor", 1.5))
        nsm = o.getInt("smooth_basis", 100)
        if nsm > 0:
            self._P = restriction_smoothed_basis(P_mat, P0, nsm, o.getReal("omega", 2.0 / 3.0),
                                                 tol=o.getReal("smooth_tol", 1e-6))
            P0.destroy()
        else:
            self._P = P0
        self._mg = PETSc.PC().create(comm=pc.comm)
        self._mg.incrementTabLevel(1, parent=pc)
        self._mg.setOptionsPrefix(self.prefix(pc))
        self._mg.setOperators(A, P_mat)
        self._mg.setType("mg")
        self._mg.setMGLevels(2)
        self._mg.setMGInterpolation(1, self._P)
        opts = PETSc.Options(self.prefix(pc))
        pushed = not opts.hasName("pc_mg_galerkin")
        if pushed:  # A_C = P^T A P by PETSc (petsc4py 3.22 has no PCMGSetGalerkin)
            opts["pc_mg_galerkin"] = "both"
        try:
            self._mg.setFromOptions()
        finally:
            if pushed:
                opts.delValue("pc_mg_galerkin")
        self._mg.setUp()

    def update(self, pc: PETSc.PC) -> None:
        A, P_mat = pc.getOperators()
        self._mg.setOperators(A, P_mat)  # the basis is kept, the Galerkin product redone
        self._mg.setUp()

    def apply(self, pc: PETSc.PC, x: PETSc.Vec, y: PETSc.Vec) -> None:
        self._mg.apply(x, y)

    def applyTranspose(self, pc: PETSc.PC, x: PETSc.Vec, y: PETSc.Vec) -> None:
        self._mg.applyTranspose(x, y)

    def levels(self) -> list[tuple[int, int]]:
        if not self.initialized or self._mg is None:
            return []
        out = []
        for lvl in range(self._mg.getMGLevels() - 1, -1, -1):
            M = self._mg.getMGSmoother(lvl).getOperators()[1] if lvl else self._mg.getMGCoarseSolve().getOperators()[1]
            out.append((M.getSize()[0], int(M.getInfo(PETSc.Mat.InfoType.GLOBAL_SUM)["nz_used"])))
        return out

    def describe(self) -> str:
        if not self.initialized or self._P is None:
            return "not set up"
        nf, nc = self._P.getSize()
        return f"PCMG, meshless MsRSB interpolation {nf} x {nc}, set-ups {self.setup_count}"

    def view(self, pc: PETSc.PC, viewer: Any = None) -> None:
        if viewer is None:
            return
        viewer.printfASCII(f"MeshlessMGPC: {self.describe()}\n  {self.summary()}\n")
        if self.initialized:
            viewer.pushASCIITab()
            self._mg.view(viewer)
            viewer.popASCIITab()
