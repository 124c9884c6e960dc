"""PETSc matrices and vectors from owned-row CSR arrays."""

from __future__ import annotations

from typing import Any

import numpy as np
import numpy.typing as npt
from petsc4py import PETSc

__all__ = ["create_aij", "create_vector", "vector_to_owned"]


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


def create_vector(comm: Any, values_owned: npt.ArrayLike, n_global: int) -> PETSc.Vec:
    """A distributed vector holding ``values_owned`` (copied)."""
    v = np.ascontiguousarray(values_owned, dtype=PETSc.ScalarType)
    b = PETSc.Vec().createMPI((v.size, n_global), comm=comm)
    b.setArray(v)
    return b


def vector_to_owned(v: PETSc.Vec) -> npt.NDArray[np.float64]:
    """Copy of the owned entries of a PETSc vector."""
    return np.array(v.getArray(readonly=True), copy=True)
