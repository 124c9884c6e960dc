r"""Two-stage Constrained Pressure Residual preconditioner, Algorithm 1 and Eqs. (5.2)-(5.4) of [Thesis]_.

For the block system (5.1) ``[[A_pp, A_ps], [A_sp, A_ss]]`` the quasi-IMPES reduction (5.3)
``Q = colsum(A_ps) colsum(A_ss)^{-1}`` (cell by cell) gives the pressure matrix
``A*_pp = C^T M_1 A C = A_pp - Q A_sp`` (5.4). One application of Algorithm 1 (line 5) is

.. math:: y = M_2^{-1}(r - A C x_p) + C x_p, \qquad x_p = (A^*_{pp})^{-1} C^T M_1 r,

with ``(A*_pp)^{-1}`` approximated by any PC (hypre, :class:`~meshless_plugin.pc.MultiscalePC`,
:class:`~meshless_plugin.pc.DeflationPC`, ...) and ``M_2`` ILU(0).

Cells and ranks
---------------
Cell ``k`` is the ``k``-th entry of the pressure index set and the ``k``-th entry of the secondary one
(global positions, ranks in order). The pressure system lives on the ranks that own the pressure rows;
a cell's secondary unknown may be owned by another rank (an odd per-rank split of an interlaced
system, or contiguous ordering on more than one rank): the cell's secondary row and value are fetched
through a PETSc scatter, so both cases work on any number of ranks.
"""

from __future__ import annotations

import logging
from typing import Any

import numpy as np
from petsc4py import PETSc

from .._parallel import raise_collectively
from .base import PCBase, set_appctx

logger = logging.getLogger(__name__)

__all__ = ["CELL_DATA", "CPRPC", "check_fields", "field_index_sets", "quasi_impes_pressure_matrix"]

#: application data handed on, cell by cell, to a Python pressure-stage PC
CELL_DATA = ("coordinates", "labels", "coefficient")

_FIX = ("pass fields=(is_p, is_s) (PETSc index sets of owned rows, one pressure and one secondary "
        "unknown per cell) or choose -cpr_ordering interlaced|contiguous with -cpr_block_size 2")


def field_index_sets(A: PETSc.Mat, ordering: str = "interlaced", block_size: int = 2) -> tuple[PETSc.IS, PETSc.IS]:
    """Index sets of the owned pressure and secondary rows of ``A``.

    ``interlaced``: ``block_size`` (= 2) unknowns per cell, pressure first; ``contiguous``: all
    pressures first (the first ``N / 2`` rows), then the rest. A rank may own the pressure of a cell
    whose secondary unknown is on another rank (odd per-rank splits, contiguous ordering in parallel).
    Refuses, on every rank, a block size other than 2, an odd global size and a matrix block size
    that contradicts ``block_size``.
    """
    comm = A.getComm().tompi4py()
    N = A.getSize()[0]
    msg = None
    if ordering not in ("interlaced", "contiguous"):
        msg = f"unknown CPR ordering {ordering!r}: use -cpr_ordering interlaced or contiguous"
    elif block_size != 2:
        msg = (f"CPR block size {block_size}: the quasi-IMPES weights (5.3) need one pressure and one "
               f"secondary unknown per cell, use -cpr_block_size 2 (or pass fields=(is_p, is_s))")
    elif A.getBlockSize() not in (1, block_size):
        msg = (f"the matrix has block size {A.getBlockSize()} but -cpr_block_size is {block_size}: "
               f"{_FIX}")
    elif N % 2:
        msg = f"a CPR system has 2 unknowns per cell, this one has an odd number of rows ({N}): {_FIX}"
    raise_collectively(comm, msg)
    r0, r1 = A.getOwnershipRange()
    rows = np.arange(r0, r1, dtype=PETSc.IntType)
    is_p = rows[rows % 2 == 0] if ordering == "interlaced" else rows[rows < N // 2]
    is_s = rows[rows % 2 == 1] if ordering == "interlaced" else rows[rows >= N // 2]
    c = A.getComm()
    return PETSc.IS().createGeneral(is_p, comm=c), PETSc.IS().createGeneral(is_s, comm=c)


def check_fields(A: PETSc.Mat, is_p: PETSc.IS, is_s: PETSc.IS) -> None:
    """Refuse (on every rank, with the fix named) index sets that cannot be the two CPR fields.

    Both must hold rows owned by this rank (``getSubVector`` works on owned entries), be disjoint,
    and have the same global size (one secondary unknown per pressure unknown: block size 2).
    """
    comm = A.getComm().tompi4py()
    r0, r1 = A.getOwnershipRange()
    p, s = is_p.getIndices(), is_s.getIndices()
    msg = None
    if is_p.getSize() != is_s.getSize():
        msg = (f"CPR fields: {is_p.getSize()} pressure but {is_s.getSize()} secondary unknowns; the "
               f"quasi-IMPES weights (5.3) need exactly one secondary unknown per cell (block size 2): {_FIX}")
    elif p.size and (p.min() < r0 or p.max() >= r1) or s.size and (s.min() < r0 or s.max() >= r1):
        msg = (f"CPR fields hold rows that this rank does not own (owned: [{r0}, {r1})): build each "
               f"index set from the owned rows, e.g. from A.getOwnershipRange()")
    elif np.intersect1d(p, s).size:
        msg = "CPR fields overlap: a row is both a pressure and a secondary unknown"
    raise_collectively(comm, msg)


def _cell_scatter(vs: PETSc.Vec, vp: PETSc.Vec) -> PETSc.Scatter:
    """Scatter from a vector in the secondary layout to one in the pressure layout, cell ``k`` to cell ``k``."""
    comm = vp.getComm().tompi4py()
    n = vp.getLocalSize()
    start = comm.exscan(n) or 0
    ix = PETSc.IS().createStride(n, first=start, step=1, comm=PETSc.COMM_SELF)
    sc = PETSc.Scatter().create(vs, ix, vp, None)
    ix.destroy()
    return sc


def _secondary_of_cells(is_p: PETSc.IS, is_s: PETSc.IS, comm: PETSc.Comm) -> PETSc.IS:
    """Global rows of the secondary unknowns of the cells whose pressure this rank owns (an IS in
    the pressure layout; entries may be owned by other ranks)."""
    vs = PETSc.Vec().createMPI((is_s.getLocalSize(), PETSc.DECIDE), comm=comm)
    vs.setArray(is_s.getIndices().astype(np.float64))
    vp = PETSc.Vec().createMPI((is_p.getLocalSize(), PETSc.DECIDE), comm=comm)
    sc = _cell_scatter(vs, vp)
    sc.scatter(vs, vp, PETSc.InsertMode.INSERT_VALUES, PETSc.ScatterMode.FORWARD)
    rows = np.rint(vp.getArray()).astype(PETSc.IntType)
    for o in (vs, vp, sc):
        o.destroy()
    return PETSc.IS().createGeneral(rows, comm=comm)


def quasi_impes_pressure_matrix(A: PETSc.Mat, is_p: PETSc.IS, is_s: PETSc.IS) -> tuple[PETSc.Mat, PETSc.Vec]:
    """``A*_pp = A_pp - Q A_sp`` with the quasi-IMPES ``Q = colsum(A_ps) / colsum(A_ss)``, Eqs. (5.3)-(5.4).

    Returns the pressure matrix and the diagonal of ``Q`` (one weight per cell, in the layout of the
    owned pressure rows). Cell ``k`` is the ``k``-th entry (globally) of ``is_p`` and of ``is_s``; the
    two need not be on the same rank.
    """
    check_fields(A, is_p, is_s)
    comm = A.getComm()
    s_of_p = _secondary_of_cells(is_p, is_s, comm)
    App = A.createSubMatrix(is_p, is_p)
    Aps = A.createSubMatrix(is_p, is_s)
    Ass = A.createSubMatrix(is_s, is_s)
    Asp = A.createSubMatrix(s_of_p, is_p)  # rows of the secondaries, in the pressure layout
    ones_p = App.createVecLeft()
    ones_p.set(1.0)
    ones_s = Ass.createVecLeft()
    ones_s.set(1.0)
    cs_ps = Aps.createVecRight()
    Aps.multTranspose(ones_p, cs_ps)  # colsum(A_ps), secondary layout
    cs_ss = Ass.createVecRight()
    Ass.multTranspose(ones_s, cs_ss)  # colsum(A_ss), secondary layout
    num, den = App.createVecLeft(), App.createVecLeft()
    sc = _cell_scatter(cs_ps, num)
    sc.scatter(cs_ps, num, PETSc.InsertMode.INSERT_VALUES, PETSc.ScatterMode.FORWARD)
    sc.scatter(cs_ss, den, PETSc.InsertMode.INSERT_VALUES, PETSc.ScatterMode.FORWARD)
    a = den.getArray()
    bad = int(np.sum(np.abs(a) == 0))
    raise_collectively(comm.tompi4py(), None if bad == 0 else
                       f"CPR: {bad} zero column sums of A_ss; quasi-IMPES Q (5.3) undefined")
    q = App.createVecLeft()
    q.setArray(num.getArray() / a)  # Eq. (5.3)
    Asp.diagonalScale(L=q)
    App.axpy(-1.0, Asp, structure=PETSc.Mat.Structure.DIFFERENT_NONZERO_PATTERN)  # Eq. (5.4)
    for o in (Aps, Asp, Ass, ones_p, ones_s, cs_ps, cs_ss, num, den, sc, s_of_p):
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
    parallel). Index sets may be passed as ``fields=(is_p, is_s)`` (checked by :func:`check_fields`).

    The cell data ``coordinates``, ``labels`` and ``coefficient`` (:data:`CELL_DATA`) are handed on
    to a Python pressure PC: one row per owned pressure unknown (in ``is_p`` order), or one row per
    owned row of the block matrix (the pressure rows are then taken).
    """

    _prefix = "cpr_"
    OPTIONS = (
        ("ordering", "interlaced", "interlaced (pressure first in each cell) or contiguous (all pressures first)"),
        ("block_size", 2, "unknowns per cell (the quasi-IMPES weights (5.3) need 2)"),
        ("pressure_pc_type", "hypre", "pressure-stage PC (gamg without hypre), options under cpr_pressure_"),
        ("pc_type", "ilu", "second stage M_2 (bjacobi ILU(0) in parallel), options under this prefix"),
    )
    _owned = ("_is_p", "_is_s", "_App", "_q", "_ppc", "_m2", "_rp", "_xp", "_xs", "_z", "_w", "_s_of_p",
              "_sc")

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
        data = self._cell_data(pc, P_mat)
        if data:
            set_appctx(self._ppc, **data)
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
        self._xs = self._rp.duplicate()
        self._z, self._w = P_mat.createVecs()
        self._s_of_p = _secondary_of_cells(self._is_p, self._is_s, P_mat.getComm())
        self._sc = PETSc.Scatter().create(self._z, self._s_of_p, self._xs, None)

    def _cell_data(self, pc: PETSc.PC, P_mat: PETSc.Mat) -> dict[str, Any]:
        """The cell data for the pressure PC, one row per owned pressure unknown (refused otherwise)."""
        n_p, n_rows = self._is_p.getLocalSize(), P_mat.getLocalSize()[0]
        rows = self._is_p.getIndices() - P_mat.getOwnershipRange()[0]
        out, msg = {}, None
        for key in CELL_DATA:
            v = self.get(pc, key)
            if v is None:
                continue
            v = np.asarray(v)
            if v.shape[0] == n_p:
                out[key] = v
            elif v.shape[0] == n_rows:
                out[key] = v[rows]
            else:
                msg = (f"CPR: {key} has {v.shape[0]} rows; give one per owned pressure unknown ({n_p}) "
                       f"or one per owned row of the block matrix ({n_rows})")
        raise_collectively(pc.comm.tompi4py(), msg)
        return out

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
        self._sc.scatter(x, self._xs, PETSc.InsertMode.INSERT_VALUES, PETSc.ScatterMode.FORWARD)
        xp = x.getSubVector(self._is_p)
        self._rp.pointwiseMult(self._q, self._xs)
        self._rp.aypx(-1.0, xp)  # C^T M_1 r = r_p - Q r_s, Eq. (5.2)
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

    def levels(self) -> list[tuple[int, int]]:
        if not self.initialized or self._App is None:
            return []
        A = self._m2.getOperators()[1]
        return [(M.getSize()[0], int(M.getInfo(PETSc.Mat.InfoType.GLOBAL_SUM)["nz_used"])) for M in (A, self._App)]

    def describe(self) -> str:
        if not self.initialized or self._App is None:
            return "not set up"
        return (f"pressure stage {self._ppc.getType()} on {self._App.getSize()[0]} unknowns, "
                f"second stage {self._m2.getType()}")

    def view(self, pc: PETSc.PC, viewer: PETSc.Viewer | None = None) -> None:
        if viewer is None:
            return
        viewer.printfASCII(f"CPRPC (Algorithm 1, quasi-IMPES (5.3)): {self.describe()}\n")
        viewer.printfASCII(f"  {self.summary()} (block system -> pressure system)\n")
        if self.initialized:
            viewer.pushASCIITab()
            viewer.printfASCII("pressure stage:\n")
            self._ppc.view(viewer)
            viewer.printfASCII("second stage:\n")
            self._m2.view(viewer)
            viewer.popASCIITab()
