"""PETSc matrices and vectors from owned-row CSR arrays."""

from __future__ import annotations

from typing import Any

import numba
import numpy as np
import numpy.typing as npt
from petsc4py import PETSc

__all__ = ["create_aij", "create_aij_split", "create_vector", "scale_dirichlet_rows",
           "row_kinds", "SplitCSR"]


def row_kinds(n_owned: int, dirichlet: npt.ArrayLike | None, neumann: npt.ArrayLike | None) -> npt.NDArray[np.int64]:
    """Kind of each owned row: 0 scheme, 1 Dirichlet, 2 Neumann (Dirichlet wins where both are set)."""
    kind = np.zeros(n_owned, np.int64)
    if neumann is not None:
        kind[np.asarray(neumann, bool)[:n_owned]] = 2
    if dirichlet is not None:
        kind[np.asarray(dirichlet, bool)[:n_owned]] = 1
    return kind


@numba.njit(cache=True)
def _row_diagonals(indptr, cols, vals, col_offset):
    """The diagonal entry of every CSR row (0 where a row has none)."""
    n = indptr.size - 1
    d = np.zeros(n)
    for i in range(n):
        for k in range(indptr[i], indptr[i + 1]):
            if cols[k] == i + col_offset:
                d[i] = vals[k]
                break
    return d


@numba.njit(cache=True)
def _scale_rows(indptr, vals, mask, D):
    for i in range(indptr.size - 1):
        if mask[i]:
            for k in range(indptr[i], indptr[i + 1]):
                vals[k] *= D


def scale_dirichlet_rows(comm: Any, indptr, cols, vals, row_kind, dirichlet_diagonal,
                         col_offset: int = 0) -> float:
    """Scale the identity rows of Dirichlet particles in place; returns the factor D.

    Row ``i``'s diagonal entry is the one in column ``col_offset + i`` (``col_offset`` = 0 for a
    diagonal block in local numbering, the rank's first global row for global columns).

    ``dirichlet_diagonal`` is a number, or ``"auto"``: the mean diagonal of the scheme rows, so that
    the Dirichlet rows ``D u_I = D g_I`` are of the size of the others (unpreconditioned or ILU
    Krylov methods then see a well-scaled matrix; the solution does not change if the right-hand
    side of those rows is multiplied by D too).
    """
    kind = np.asarray(row_kind)
    if isinstance(dirichlet_diagonal, str):
        if dirichlet_diagonal != "auto":
            raise ValueError(f"dirichlet_diagonal must be a number or 'auto', got {dirichlet_diagonal!r}")
        diag_sum = _row_diagonals(np.asarray(indptr), np.asarray(cols), vals, int(col_offset))
        sch = kind == 0
        tot = comm.allreduce(float(np.sum(diag_sum[sch])))
        cnt = comm.allreduce(int(np.sum(sch)))
        D = tot / cnt if cnt and tot > 0 else 1.0
    else:
        D = float(dirichlet_diagonal)
        if not (np.isfinite(D) and D > 0):
            raise ValueError(f"dirichlet_diagonal must be positive, got {dirichlet_diagonal!r}")
    if D != 1.0:
        _scale_rows(np.asarray(indptr), vals, kind == 1, D)
    return D


def create_aij(comm: Any, n_owned: int, n_global: int, indptr: npt.NDArray[np.int64],
               cols: npt.NDArray[np.int64], vals: npt.NDArray[np.float64],
               col_sizes: tuple[int, int] | None = None) -> PETSc.Mat:
    """Distributed AIJ (MPIAIJ; SeqAIJ on one rank) matrix from the CSR rows this rank owns.

    ``col_sizes = (local, global)`` makes a rectangular matrix (default: square).
    Preallocation comes from the CSR itself (``MatCreateMPIAIJWithArrays``), so no entry is inserted
    outside the neighbour pattern and nothing is reallocated; on one rank the SeqAIJ matrix uses the
    arrays themselves (``MatCreateSeqAIJWithArrays``; they must not be reused by the caller).
    """
    ii = np.ascontiguousarray(indptr, dtype=PETSc.IntType)
    jj = np.ascontiguousarray(cols, dtype=PETSc.IntType)
    aa = np.ascontiguousarray(vals, dtype=PETSc.ScalarType)
    csize = col_sizes if col_sizes is not None else (n_owned, n_global)
    if comm.size == 1:
        # SeqAIJ adopts the arrays (petsc4py keeps them alive with the matrix): no copy
        A = PETSc.Mat().createAIJWithArrays(size=((n_owned, n_global), csize), csr=(ii, jj, aa), comm=comm)
    else:
        A = PETSc.Mat().createAIJ(size=((n_owned, n_global), csize), csr=(ii, jj, aa), comm=comm)
    A.assemble()
    return A


class SplitCSR:
    """Owned rows split as PETSc's MPIAIJ stores them: the diagonal block (columns of owned
    unknowns, local numbering) and the off-diagonal block (columns of other ranks' unknowns,
    global numbering), each row sorted. Arrays in ``PETSc.IntType`` / ``ScalarType``; on one rank
    the off-diagonal block is empty."""

    __slots__ = ("indptr_d", "cols_d", "vals_d", "indptr_o", "cols_o", "vals_o")

    def __init__(self, indptr_d, cols_d, vals_d, indptr_o, cols_o, vals_o):
        self.indptr_d, self.cols_d, self.vals_d = indptr_d, cols_d, vals_d
        self.indptr_o, self.cols_o, self.vals_o = indptr_o, cols_o, vals_o

    @property
    def nnz(self) -> int:
        return int(self.cols_d.size + self.cols_o.size)


def create_aij_split(comm: Any, n_owned: int, n_global: int, csr: SplitCSR) -> PETSc.Mat:
    """Distributed AIJ matrix that adopts split CSR arrays without copying them
    (``MatCreateSeqAIJWithArrays`` on one rank, ``MatCreateMPIAIJWithSplitArrays`` on several; the
    arrays must not be reused by the caller: PETSc compacts the off-diagonal columns in place)."""
    it, st = PETSc.IntType, PETSc.ScalarType
    d = tuple(np.ascontiguousarray(a, dtype=t) for a, t in
              ((csr.indptr_d, it), (csr.cols_d, it), (csr.vals_d, st)))
    size = ((n_owned, n_global), (n_owned, n_global))
    if comm.size == 1:
        A = PETSc.Mat().createAIJWithArrays(size=size, csr=d, comm=comm)
    else:
        o = tuple(np.ascontiguousarray(a, dtype=t) for a, t in
                  ((csr.indptr_o, it), (csr.cols_o, it), (csr.vals_o, st)))
        A = PETSc.Mat().createAIJWithArrays(size=size, csr=(d, o), comm=comm)
    A.assemble()
    return A


def create_vector(comm: Any, values_owned: npt.ArrayLike, n_global: int) -> PETSc.Vec:
    """A distributed vector holding ``values_owned`` (copied)."""
    v = np.ascontiguousarray(values_owned, dtype=PETSc.ScalarType)
    b = PETSc.Vec().createMPI((v.size, n_global), comm=comm)
    b.setArray(v)
    return b

