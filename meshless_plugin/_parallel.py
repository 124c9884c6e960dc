"""The one low-level module: MPI and PETSc helpers that every room may use.

It imports nothing of the package (numpy, scipy, mpi4py and petsc4py only), so that any module can
take from it without making a circle:

* :func:`raise_collectively`: every bad-input check goes through it, so all ranks reach the same
  decision and none is left waiting in a collective call;
* :func:`as_comm`, :func:`ownership_range`: communicators and PETSc's default row split;
* :func:`mat_from_local_csr`, :func:`local_csr`, :func:`gather_dense`, :func:`transpose`:
  MPIAIJ matrices to and from scipy CSR blocks of owned rows;
* :func:`pushed_options`, :func:`unused_options`: the PETSc options database under a prefix.
"""

from __future__ import annotations

import ctypes
import re
import subprocess
from contextlib import contextmanager
from functools import lru_cache
from typing import Any, Iterator

import numpy as np
import numpy.typing as npt
import scipy.sparse as sp
from mpi4py import MPI
from petsc4py import PETSc

__all__ = [
    "world",
    "raise_collectively",
    "as_comm",
    "ownership_range",
    "mat_from_local_csr",
    "local_csr",
    "gather_dense",
    "transpose",
    "pushed_options",
    "unused_options",
]

world = MPI.COMM_WORLD


def raise_collectively(comm: Any, message: str | None, exc: type[Exception] = ValueError) -> None:
    """Raise ``exc`` on every rank if any rank passes a non-empty ``message``.

    The message of the lowest rank that has one is raised everywhere, without naming a rank, so that
    the text does not depend on the number of ranks: where every failing rank's message counts
    particles (``"...; 12 particle(s) ..."``), the count becomes the sum over the ranks. (With
    contiguous global numbering the lowest failing rank also holds the lowest failing particle.)
    """
    comm = as_comm(comm)
    flag = 1 if message else 0
    if comm.size == 1:
        if flag:
            raise exc(message)
        return
    if comm.allreduce(flag, op=MPI.MAX) == 0:
        return
    failing = [m for m in comm.allgather(message) if m]
    text = failing[0]
    counts = [_COUNT.search(m) for m in failing]
    if len(failing) > 1 and all(counts):
        total = sum(int(c.group(1)) for c in counts)  # type: ignore[union-attr]
        c0 = counts[0]
        text = f"{text[:c0.start(1)]}{total}{text[c0.end(1):]}"  # type: ignore[union-attr]
    raise exc(text)


_COUNT = re.compile(r"(\d+) particle\(s\)")


def as_comm(comm: Any) -> MPI.Comm:
    """An mpi4py communicator from ``None`` (COMM_WORLD), a PETSc communicator or an mpi4py one."""
    if comm is None:
        return world
    if isinstance(comm, PETSc.Comm):
        return comm.tompi4py()
    return comm


def ownership_range(n: int, comm: Any) -> tuple[int, int]:
    """PETSc's default split of ``n`` items: the first ``n % size`` ranks get one more.

    >>> ownership_range(10, MPI.COMM_SELF)
    (0, 10)
    """
    size, rank = comm.size, comm.rank
    q, r = divmod(n, size)
    start = rank * q + min(rank, r)
    return start, start + q + (1 if rank < r else 0)


def mat_from_local_csr(
    csr: sp.csr_matrix, ncols_global: int, comm: Any, ncols_local: int | None = None
) -> PETSc.Mat:
    """MPIAIJ matrix from the owned rows in CSR form (global column indices).

    The column layout is PETSc's contiguous split of ``ncols_global`` unless ``ncols_local`` says
    otherwise.
    """
    comm = as_comm(comm)
    csr = sp.csr_matrix(csr)
    csr.sort_indices()
    nloc = csr.shape[0]
    if ncols_local is None:
        c0, c1 = ownership_range(ncols_global, comm)
        ncols_local = c1 - c0
    nglob = comm.allreduce(nloc)
    M = PETSc.Mat().createAIJ(
        size=((nloc, nglob), (ncols_local, ncols_global)),
        csr=(
            csr.indptr.astype(PETSc.IntType),
            csr.indices.astype(PETSc.IntType),
            csr.data.astype(PETSc.ScalarType),
        ),
        comm=comm,
    )
    M.assemble()
    return M


def local_csr(M: PETSc.Mat) -> sp.csr_matrix:
    """Owned rows of an AIJ or dense PETSc matrix as scipy CSR (global column indices)."""
    if M.getType() in ("seqdense", "mpidense", "dense"):
        a = M.getDenseArray()
        return sp.csr_matrix(np.array(a))
    ai, aj, av = M.getValuesCSR()
    return sp.csr_matrix((av, aj, ai), shape=(M.getLocalSize()[0], M.getSize()[1]))


def gather_dense(M: PETSc.Mat) -> npt.NDArray[np.float64]:
    """The whole (small) matrix as a dense array on every rank."""
    comm = M.getComm().tompi4py()
    loc = local_csr(M).toarray()
    return np.vstack(comm.allgather(loc))


def transpose(M: PETSc.Mat) -> PETSc.Mat:
    """A new matrix holding ``M^T`` (petsc4py's ``Mat.transpose()`` without an argument works in place)."""
    T = PETSc.Mat()
    M.transpose(T)
    return T


def _fmt(v: Any) -> str | None:
    if isinstance(v, bool):
        return "true" if v else "false"
    if v is None:
        return None
    return str(v)


@contextmanager
def pushed_options(prefix: str, options: dict[str, Any]) -> Iterator[None]:
    """Set ``options`` under ``prefix`` in the global options database, delete them on exit
    (as dolfinx's ``LinearProblem`` does)."""
    db = PETSc.Options()
    keys = []
    try:
        for k, v in options.items():
            key = f"{prefix}{str(k).lstrip('-')}"
            db.setValue(key, _fmt(v))
            keys.append(key)
        yield
    finally:
        for key in keys:
            if db.hasName(key):
                db.delValue(key)


@lru_cache(maxsize=1)
def _libpetsc() -> Any:
    import petsc4py.PETSc as mod

    try:
        out = subprocess.run(["ldd", mod.__file__], capture_output=True, text=True, check=False).stdout
        path = next(line.split("=>")[1].split()[0] for line in out.splitlines() if "libpetsc" in line)
        lib = ctypes.CDLL(path)
        lib.PetscOptionsUsed.argtypes = [ctypes.c_void_p, ctypes.c_char_p, ctypes.POINTER(ctypes.c_int)]
        return lib
    except (OSError, StopIteration, IndexError, AttributeError):  # pragma: no cover
        return None


def unused_options(prefix: str, options: dict[str, Any]) -> list[str] | None:
    """Names (without prefix) of ``options`` that PETSc has not queried so far; ``None`` if unknown."""
    lib = _libpetsc()
    if lib is None:  # pragma: no cover
        return None
    unused = []
    for k in options:
        name = f"{prefix}{str(k).lstrip('-')}".encode()
        flag = ctypes.c_int(0)
        if lib.PetscOptionsUsed(None, name, ctypes.byref(flag)) != 0:  # pragma: no cover
            return None
        if not flag.value:
            unused.append(str(k))
    return unused
