r"""Two-stage Constrained Pressure Residual preconditioner, Algorithm 1 and Eqs. (5.2)-(5.4) of [Thesis]_.

For the block system (5.1) ``[[A_pp, A_ps], [A_sp, A_ss]]`` the quasi-IMPES reduction (5.3)
``Q = colsum(A_ps) colsum(A_ss)^{-1}`` (cell by cell) gives the pressure matrix
``A*_pp = C^T M_1 A C = A_pp - Q A_sp`` (5.4). One application of Algorithm 1 (line 5) is

.. math:: y = M_2^{-1}(r - A C x_p) + C x_p, \qquad x_p = (A^*_{pp})^{-1} C^T M_1 r,

with ``(A*_pp)^{-1}`` approximated by any PC (hypre, :class:`~meshless_plugin.pc.MultiscalePC`,
:class:`~meshless_plugin.pc.DeflationPC`, ...) and ``M_2`` ILU(0).
"""

from __future__ import annotations

import logging

import numpy as np
from petsc4py import PETSc

from .._parallel import raise_collectively
from .base import PCBase, set_appctx

logger = logging.getLogger(__name__)

__all__ = ["CPRPC", "field_index_sets", "quasi_impes_pressure_matrix"]


def field_index_sets(A: PETSc.Mat, ordering: str = "interlaced", block_size: int = 2) -> tuple[PETSc.IS, PETSc.IS]:
    """Index sets of the pressure and the other unknowns of the owned rows.

    ``interlaced``: ``block_size`` unknowns per cell, pressure first; ``contiguous``: all pressures
    first (the first ``N / 2`` rows), then the rest.
    """
    r0, r1 = A.getOwnershipRange()
    N = A.getSize()[0]
    rows = np.arange(r0, r1, dtype=PETSc.IntType)
    if ordering == "interlaced":
        is_p = rows[rows % block_size == 0]
    elif ordering == "contiguous":
        is_p = rows[rows < N // 2]
    else:
        raise ValueError(f"unknown CPR ordering {ordering!r}: use interlaced or contiguous")
    is_s = np.setdiff1d(rows, is_p).astype(PETSc.IntType)
    comm = A.getComm()
    return PETSc.IS().createGeneral(is_p, comm=comm), PETSc.IS().createGeneral(is_s, comm=comm)


def quasi_impes_pressure_matrix(A: PETSc.Mat, is_p: PETSc.IS, is_s: PETSc.IS) -> tuple[PETSc.Mat, PETSc.Vec]:
    """``A*_pp = A_pp - Q A_sp`` with the quasi-IMPES ``Q = colsum(A_ps) / colsum(A_ss)``, Eqs. (5.3)-(5.4).

    Returns the pressure matrix and the diagonal of ``Q`` (one weight per cell; the pressure and
    the secondary unknown of a cell must have the same local position in ``is_p`` and ``is_s``).
    """
    App = A.createSubMatrix(is_p, is_p)
    Aps = A.createSubMatrix(is_p, is_s)
    Asp = A.createSubMatrix(is_s, is_p)
    Ass = A.createSubMatrix(is_s, is_s)
    ones_p = App.createVecLeft()
    ones_p.set(1.0)
    ones_s = Ass.createVecLeft()
    ones_s.set(1.0)
    cs_ps = Aps.createVecRight()
    Aps.multTranspose(ones_p, cs_ps)  # colsum(A_ps)
    cs_ss = Ass.createVecRight()
    Ass.multTranspose(ones_s, cs_ss)  # colsum(A_ss)
    a = cs_ss.getArray()
    bad = int(np.sum(np.abs(a) == 0))
    comm = A.getComm().tompi4py()
    raise_collectively(comm, None if bad == 0 else f"CPR: {bad} zero column sums of A_ss; quasi-IMPES Q undefined")
    q = App.createVecLeft()
    q.setArray(cs_ps.getArray() / a)  # Eq. (5.3)
    Asp.diagonalScale(L=q)
    App.axpy(-1.0, Asp, structure=PETSc.Mat.Structure.DIFFERENT_NONZERO_PATTERN)  # Eq. (5.4)
    for o in (Aps, Asp, Ass, ones_p, ones_s, cs_ps, cs_ss):
        o.destroy()
    return App, q


class CPRPC(PCBase):
    r"""Two-stage CPR preconditioner (Algorithm 1, quasi-IMPES (5.2)-(5.4)).

    Notes
    -----
    Options relative to ``<pc prefix>cpr_``: ``ordering`` (``interlaced``, block size
    ``block_size`` = 2, pressure first; or ``contiguous``), the pressure-stage PC under
    ``cpr_pressure_`` (default ``hypre``; e.g. ``-cpr_pressure_pc_type python
    -cpr_pressure_pc_python_type meshless_plugin.pc.MultiscalePC``; its options prefix is then
    ``cpr_pressure_ms_``), the second stage under ``cpr_`` (default ILU(0), block Jacobi ILU(0) in
    parallel). Index sets may be passed as ``fields=(is_p, is_s)``; ``coordinates`` of the pressure
    unknowns are handed on to a Python pressure PC.
    """

    _prefix = "cpr_"
    _owned = ("_is_p", "_is_s", "_App", "_q", "_ppc", "_m2", "_rp", "_xp", "_z", "_w")

    def initialize(self, pc: PETSc.PC) -> None:
        A, P_mat = pc.getOperators()
        o = self.options(pc)
        fields = self.get(pc, "fields")
        if fields is not None:
            self._is_p, self._is_s = fields[0].duplicate(), fields[1].duplicate()
        else:
            self._is_p, self._is_s = field_index_sets(P_mat, o.getString("ordering", "interlaced"),
                                                      o.getInt("block_size", 2))
        self._App, self._q = quasi_impes_pressure_matrix(P_mat, self._is_p, self._is_s)
        prefix = self.prefix(pc)
        self._ppc = PETSc.PC().create(comm=pc.comm)
        self._ppc.incrementTabLevel(1, parent=pc)
        self._ppc.setOptionsPrefix(prefix + "pressure_")
        self._ppc.setOperators(self._App)
        X = self.get(pc, "coordinates")
        if X is not None:
            set_appctx(self._ppc, coordinates=X)
        self._ppc.setType("hypre" if PETSc.Sys.hasExternalPackage("hypre") else "gamg")
        self._ppc.setFromOptions()
        self._ppc.setUp()
        self._m2 = PETSc.PC().create(comm=pc.comm)
        self._m2.incrementTabLevel(1, parent=pc)
        self._m2.setOptionsPrefix(prefix)
        self._m2.setOperators(A, P_mat)
        self._m2.setType("ilu" if pc.comm.getSize() == 1 else "bjacobi")
        self._m2.setFromOptions()
        self._m2.setUp()
        self._rp, self._xp = self._App.createVecs()
        self._z, self._w = P_mat.createVecs()

    def update(self, pc: PETSc.PC) -> None:
        A, P_mat = pc.getOperators()
        App, q = quasi_impes_pressure_matrix(P_mat, self._is_p, self._is_s)
        self._App.destroy()
        self._q.destroy()
        self._App, self._q = App, q
        self._ppc.setOperators(self._App)
        self._ppc.setUp()
        self._m2.setOperators(A, P_mat)
        self._m2.setUp()

    def apply(self, pc: PETSc.PC, x: PETSc.Vec, y: PETSc.Vec) -> None:
        A, _ = pc.getOperators()
        xs = x.getSubVector(self._is_s)
        xp = x.getSubVector(self._is_p)
        self._rp.pointwiseMult(self._q, xs)
        self._rp.aypx(-1.0, xp)  # C^T M_1 r = r_p - Q r_s, Eq. (5.2)
        x.restoreSubVector(self._is_s, xs)
        x.restoreSubVector(self._is_p, xp)
        self._ppc.apply(self._rp, self._xp)  # x_p = (A*_pp)^{-1} C^T M_1 r
        self._z.set(0.0)
        zp = self._z.getSubVector(self._is_p)
        self._xp.copy(zp)
        self._z.restoreSubVector(self._is_p, zp)  # C x_p
        A.mult(self._z, self._w)
        self._w.aypx(-1.0, x)  # r - A C x_p
        self._m2.apply(self._w, y)
        y.axpy(1.0, self._z)  # Algorithm 1, line 5

    def describe(self) -> str:
        if not self.initialized or self._App is None:
            return "not set up"
        return (f"pressure stage {self._ppc.getType()} on {self._App.getSize()[0]} unknowns, "
                f"second stage {self._m2.getType()}")

    def view(self, pc: PETSc.PC, viewer: PETSc.Viewer | None = None) -> None:
        if viewer is None:
            return
        viewer.printfASCII(f"CPRPC (Algorithm 1, quasi-IMPES (5.3)): {self.describe()}\n")
        if self.initialized:
            viewer.pushASCIITab()
            viewer.printfASCII("pressure stage:\n")
            self._ppc.view(viewer)
            viewer.printfASCII("second stage:\n")
            self._m2.view(viewer)
            viewer.popASCIITab()
