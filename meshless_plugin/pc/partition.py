r"""Graph partitions of a matrix by METIS, for the subdomain deflation vectors of Eq. (5.24).

Section 5.4.1 of [Thesis]_ builds the subdomains ``Omega_j`` of the piecewise-constant deflation
vectors (5.24) with a METIS partition of the grid (Figure 5.4). :func:`partition_graph` does the
same for any assembled AIJ matrix: the vertices are the rows, the edges the off-diagonal pattern of
``A + A^T``. Unlike the geometric :func:`~meshless_plugin.pc.transfer.partition_points` it needs no
coordinates and follows the connectivity (fractures, unstructured clouds, inactive cells), and with
``weights="coefficient"`` it avoids cutting strong (high-transmissibility) connections, so that a
high-permeability region tends to stay inside one subdomain.

PETSc's own ``MatPartitioning`` would need ParMETIS or PT-Scotch, which the Debian PETSc build
lacks; serial METIS comes from the ``pymetis`` wheel (``pip install pymetis``, done by
``./setup.sh``). The graph is gathered on rank 0 and partitioned there by one serial METIS call:
this costs ``O(nnz)`` memory on rank 0 and is fine up to a few million rows, but it is not a
parallel partitioner.

References
----------
.. [Thesis] A. Lukyanov, Meshless numerical methods applied to multiphysics and multiscale
   problems, PhD thesis, TU Delft, 2019.
"""

from __future__ import annotations

import logging
import os
import sys
from typing import Any, Literal

import numpy as np
import numpy.typing as npt
import scipy.sparse as sp
from mpi4py import MPI
from petsc4py import PETSc
from scipy.sparse.csgraph import connected_components

from .._parallel import raise_collectively

logger = logging.getLogger(__name__)

__all__ = ["METIS_MISSING", "PARTITION_WEIGHTS", "partition_graph"]

PARTITION_WEIGHTS = ("none", "coefficient")
#: Largest METIS edge weight for ``weights="coefficient"`` (the weakest edges get 1).
MAX_EDGE_WEIGHT = 1_000_000
METIS_MISSING = (
    "METIS partitions need the optional package pymetis, which is not installed: "
    "run `pip install pymetis` (or `./setup.sh`, which installs it into .venv), or use a "
    "geometric partition (lattice, kmeans)"
)


_METIS_CHECK: str | None = None  # "" = works, otherwise what went wrong


def _load_pymetis() -> Any:
    """Import ``pymetis`` with its compiled part bound to its own METIS.

    The Debian stack loads the system ``libmetis.so.5`` (32-bit ``idx_t``, a dependency of
    PETSc/MUMPS/dolfinx) and, once dolfinx is imported, into the global symbol scope. pymetis'
    extension exports the same ``METIS_*`` symbols (64-bit ``idx_t``), and the dynamic linker would
    bind it to the system library ("Input Error: Incorrect ufactor.", garbage labels).
    ``RTLD_DEEPBIND`` makes the extension resolve its own symbols first. ``import pymetis`` loads
    the extension, so this must be the first import of pymetis in the process: this module calls it
    when it is imported (``import meshless_plugin.pc``); a pymetis imported by someone else after
    dolfinx is caught by :func:`_metis_problem`.
    """
    if "pymetis._internal" not in sys.modules and hasattr(os, "RTLD_DEEPBIND"):
        flags = sys.getdlopenflags()
        sys.setdlopenflags(flags | os.RTLD_DEEPBIND)
        try:
            import pymetis._internal  # noqa: F401
        finally:
            sys.setdlopenflags(flags)
    import pymetis

    return pymetis


def _metis_problem(pymetis: Any) -> str:
    """Partition a 4-vertex path into 2 parts once: ``""`` if right, else what pymetis did."""
    global _METIS_CHECK  # noqa: PLW0603
    if _METIS_CHECK is None:
        try:
            xadj, adjncy = np.array([0, 1, 3, 5, 6]), np.array([1, 0, 2, 1, 3, 2])
            part = _part_graph(pymetis, 2, xadj, adjncy, recursive=False)
            ok = np.bincount(part, minlength=2).tolist() == [2, 2] and part[0] == part[1]
            _METIS_CHECK = "" if ok else f"path graph split as {part.tolist()}"
        except Exception as e:
            _METIS_CHECK = f"{type(e).__name__}: {e}"
    return _METIS_CHECK


def _import_pymetis(comm: MPI.Comm) -> Any:
    """``pymetis`` on every rank (checked to work), or an ImportError on every rank."""
    try:
        pymetis = _load_pymetis()
    except ImportError:
        pymetis = None
    raise_collectively(comm, None if pymetis is not None else METIS_MISSING, ImportError)
    raise_collectively(
        comm,
        None if not (problem := _metis_problem(pymetis)) else (
            f"pymetis is installed but its METIS calls fail ({problem}): its extension is "
            "probably bound to another METIS library loaded earlier (e.g. the system libmetis.so.5). "
            "Let meshless_plugin import pymetis first (import meshless_plugin.pc before dolfinx "
            "or pymetis), or reinstall pymetis"
        ),
        ImportError,
    )
    return pymetis


def _part_graph(
    pymetis: Any,
    n_parts: int,
    xadj: npt.NDArray[np.integer],
    adjncy: npt.NDArray[np.integer],
    eweights: npt.NDArray[np.integer] | None = None,
    **kwargs: Any,
) -> npt.NDArray[np.int64]:
    """``pymetis.part_graph`` on CSR arrays in METIS' index type (any pymetis version)."""
    idx = pymetis.zero_copy_dtype() if hasattr(pymetis, "zero_copy_dtype") else np.dtype(np.int64)
    xadj, adjncy = np.asarray(xadj).astype(idx), np.asarray(adjncy).astype(idx)
    if hasattr(pymetis, "CSRAdjacency"):  # pymetis >= 2025.2 (xadj=/adjncy= are deprecated there)
        graph = {"adjacency": pymetis.CSRAdjacency(adj_starts=xadj, adjacent=adjncy)}
    else:
        graph = {"xadj": xadj, "adjncy": adjncy}
    ew = None if eweights is None else np.asarray(eweights).astype(idx)
    _, part = pymetis.part_graph(n_parts, **graph, eweights=ew, **kwargs)
    return np.asarray(part, dtype=np.int64)


Triplets = tuple[npt.NDArray[np.int64], npt.NDArray[np.int64], npt.NDArray[np.float64]]


def _local_rows(A: PETSc.Mat) -> Triplets:
    """Owned rows of ``A`` as (local row index, global column, |value|) triplets."""
    ai, aj, av = A.getValuesCSR()
    ai = np.asarray(ai, dtype=np.int64)
    rows = np.repeat(np.arange(ai.size - 1, dtype=np.int64), np.diff(ai))
    return rows, np.asarray(aj, dtype=np.int64), np.abs(np.asarray(av)).astype(np.float64)


def _gatherv(comm: MPI.Comm, a: npt.NDArray[Any], counts: npt.NDArray[np.int64]) -> Any:
    """Concatenate ``a`` of all ranks on rank 0 (``counts`` known there)."""
    if comm.size == 1:
        return a
    a = np.ascontiguousarray(a)
    out = np.empty(int(counts.sum()), dtype=a.dtype) if comm.rank == 0 else None
    comm.Gatherv(a, [out, counts] if comm.rank == 0 else None, root=0)
    return out


def _symmetric_graph(
    rows: npt.NDArray[np.int64], cols: npt.NDArray[np.int64], vals: npt.NDArray[np.float64], N: int
) -> sp.csr_matrix:
    """Off-diagonal pattern of ``G + G^T`` with the values ``(|g_ij| + |g_ji|) / 2``.

    Explicitly stored zeros stay edges (``sum_duplicates`` keeps them), so the graph is the
    structural pattern of the matrix, not its numerical one.
    """
    off = rows != cols
    r = np.concatenate([rows[off], cols[off]])
    c = np.concatenate([cols[off], rows[off]])
    v = np.concatenate([vals[off], vals[off]]) * 0.5
    S = sp.csr_matrix((v, (r, c)), shape=(N, N))
    S.sum_duplicates()
    S.sort_indices()
    return S


def _edge_weights(data: npt.NDArray[np.float64]) -> npt.NDArray[np.int64]:
    """Integer METIS weights ``1 + round(MAX_EDGE_WEIGHT |a_ij| / max |a|)`` (all >= 1)."""
    amax = float(data.max()) if data.size else 0.0
    if not np.isfinite(amax) or amax <= 0.0:
        return np.ones(data.size, dtype=np.int64)
    return 1 + np.rint(MAX_EDGE_WEIGHT * (data / amax)).astype(np.int64)


def partition_graph(
    A: PETSc.Mat,
    n_parts: int,
    *,
    seed: int = 0,
    comm: Any = None,
    weights: Literal["none", "coefficient"] = "none",
    contiguous: bool = True,
) -> npt.NDArray[np.int64]:
    r"""METIS partition of the rows of ``A`` into the subdomains of Eq. (5.24), a label per owned row.

    Parameters
    ----------
    A : PETSc.Mat
        Square AIJ matrix (``seqaij``/``mpiaij``); its rows are the graph's vertices and the
        off-diagonal entries of the pattern of ``A + A^T`` its edges (stored zeros count).
    n_parts : int
        Requested number of parts, ``1 <= n_parts <= N``.
    seed : int
        METIS random seed; the same seed gives the same labels on any number of ranks (the whole
        graph is partitioned on rank 0 in the global row numbering).
    comm : mpi4py communicator, optional
        Defaults to ``A``'s communicator.
    weights : ``"none"`` or ``"coefficient"``
        ``"none"``: unweighted graph (minimum number of cut matrix entries). ``"coefficient"``:
        edge ``(i, j)`` weighs ``1 + round(1e6 (|a_ij| + |a_ji|) / (2 max |a|))``, so that METIS
        prefers to cut weak (low-transmissibility) connections and keeps strongly coupled regions
        (high-permeability islands, fractures) inside one part. Vertices are always unweighted
        (balanced number of rows per part).
    contiguous : bool
        Ask METIS for connected parts (``METIS_OPTION_CONTIG``, k-way partitioning). Ignored, with
        a log message, when the graph itself is not connected.

    Returns
    -------
    (n_owned,) int64 array
        Labels ``0..n_parts'-1`` of the owned rows. Parts METIS leaves empty are dropped and the
        labels compressed (as :func:`~meshless_plugin.pc.transfer.partition_points` does), so
        ``n_parts' <= n_parts``.

    Raises
    ------
    ValueError
        On every rank: ``n_parts`` outside ``1..N``, ``A`` not square or not AIJ, ``weights``
        unknown.
    ImportError
        On every rank, when ``pymetis`` is not installed.

    Notes
    -----
    The partition is computed by one serial METIS call (``METIS_PartGraphKway``) on rank 0 after
    gathering the graph (``O(nnz)`` memory there); the labels are scattered back to the owners.
    Default METIS imbalance tolerance (3 %) applies.

    Examples
    --------
    >>> from meshless_plugin.reference.tpfa import assemble_cartesian_tpfa
    >>> A, _ = assemble_cartesian_tpfa((8, 8), (1.0, 1.0), np.ones(64), MPI.COMM_SELF)
    >>> lab = partition_graph(A, 4)  # doctest: +SKIP
    >>> np.bincount(lab).tolist()  # doctest: +SKIP
    [16, 16, 16, 16]
    """
    comm = A.getComm().tompi4py() if comm is None else comm
    if isinstance(comm, PETSc.Comm):
        comm = comm.tompi4py()
    M, N = A.getSize()
    mtype = A.getType()
    raise_collectively(comm, None if M == N else f"partition_graph needs a square matrix, got {M} x {N}")
    raise_collectively(comm, None if "aij" in mtype else (
        f"partition_graph needs an AIJ matrix (seqaij/mpiaij), got type {mtype!r}"))
    raise_collectively(
        comm,
        None if isinstance(n_parts, (int, np.integer)) and 1 <= int(n_parts) <= N else (
            f"partition_graph: n_parts={n_parts!r} must be an integer in 1..{N} (the number of rows)"
        ),
    )
    raise_collectively(
        comm,
        None if weights in PARTITION_WEIGHTS else (
            f"partition_graph: unknown weights {weights!r}: choose from {PARTITION_WEIGHTS}"
        ),
    )
    pymetis = _import_pymetis(comm)
    n_parts = int(n_parts)

    r0, r1 = A.getOwnershipRange()
    rows, cols, vals = _local_rows(A)
    counts = np.asarray(comm.allgather((r1 - r0, rows.size)), dtype=np.int64).reshape(-1, 2)
    counts_rows, counts_nnz = counts[:, 0], counts[:, 1]
    g_rows = _gatherv(comm, rows + r0, counts_nnz)
    g_cols = _gatherv(comm, cols, counts_nnz)
    g_vals = _gatherv(comm, vals, counts_nnz)

    labels_all = None
    error = None
    if comm.rank == 0:
        try:
            S = _symmetric_graph(g_rows, g_cols, g_vals, N)
            ew = _edge_weights(S.data) if weights == "coefficient" else None
            opts = pymetis.Options(seed=int(seed))
            use_contig = contiguous and n_parts > 1
            if use_contig and connected_components(S, directed=False)[0] > 1:
                logger.info("partition_graph: the graph of A is not connected: no METIS contiguity")
                use_contig = False
            if use_contig:
                opts.contig = 1
            part = _part_graph(pymetis, n_parts, S.indptr, S.indices, ew, options=opts,
                               recursive=False if use_contig else None)
            _, labels_all = np.unique(part, return_inverse=True)
            labels_all = labels_all.astype(np.int64)
            logger.info("partition_graph: %d rows into %d parts (%d requested), weights=%s",
                        N, int(labels_all.max()) + 1 if N else 0, n_parts, weights)
        except Exception as e:  # METIS failure: report it on every rank
            error = f"partition_graph: METIS failed on the gathered graph ({N} rows): {e}"
    raise_collectively(comm, error, RuntimeError)

    if comm.size == 1:
        return labels_all
    out = np.empty(r1 - r0, dtype=np.int64)
    comm.Scatterv([labels_all, counts_rows] if comm.rank == 0 else None, out, root=0)
    return out


try:  # bind pymetis to its own METIS before anything else imports it (see _load_pymetis)
    _load_pymetis()
except ImportError:  # optional dependency
    pass
