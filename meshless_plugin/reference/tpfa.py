"""Two-point flux approximation (TPFA), Eqs. (4.4)-(4.5) of [Thesis]_.

Cell-centred finite volumes for ``-div(K grad u) = f``. The flux out of cell ``I`` through an interior
face ``f`` to cell ``J`` is ``T_f (u_I - u_J)`` with the harmonic transmissibility (Eq. (4.5))

.. math:: T_f = \\left[ t_{f,I}^{-1} + t_{f,J}^{-1} \\right]^{-1}, \\qquad
          t_{f,I} = \\frac{\\mathbf S_{f,I} \\cdot \\mathbf K_I \\mathbf r_{f,I}}{\\|\\mathbf r_{f,I}\\|^2},

where ``r_{f,I}`` runs from the centre of ``I`` to the face centre and ``S_{f,I}`` is the area vector of
``f`` pointing out of ``I``. For a scalar or diagonal K on a Cartesian grid (K-orthogonal), this is the
usual second-order scheme; for a full tensor, or a distorted grid, it keeps only the projection
``n . K r`` and is inconsistent (it does not converge): that is what the comparison with MPFA shows.

Two entry points build the same scheme:

- :func:`assemble_tpfa` works face by face on any :class:`~meshless_plugin.reference.grids.CartesianGrid`
  (also distorted) or dolfinx mesh, with tensors and data given as callables of the face and cell
  centres: the reference of chapter 4.
- :func:`assemble_cartesian_tpfa` is the vectorised form for a uniform Cartesian grid given as cell
  arrays (``shape``, ``lengths``, a scalar ``K`` per cell, constant boundary data per side), with
  optional extra two-point connections between any unknowns (embedded fractures): one unknown per cell,
  no per-face geometry stored, so that it assembles the full SPE10 field (1.1 million cells) in seconds.
  On a uniform grid, ``r_{f,I}`` and ``S_{f,I}`` are parallel to an axis and Eq. (4.5) reduces to
  ``T_f = |f| / (h/2/K_I + h/2/K_J)``; both use :func:`harmonic_transmissibility`, and
  ``tests/pc/test_tpfa_crosscheck.py`` checks that they assemble the same matrix.

References
----------
.. [Thesis] A. Lukyanov, Meshless numerical methods applied to multiphysics and multiscale
   problems, PhD thesis, TU Delft, 2019.
"""

from __future__ import annotations

import logging
from collections.abc import Callable, Mapping, Sequence
from typing import Any

import numpy as np
import numpy.typing as npt
import scipy.sparse as sp
from mpi4py import MPI
from petsc4py import PETSc

from .._parallel import mat_from_local_csr, ownership_range, raise_collectively
from ._fv import (
    FVData,
    boundary_masks,
    create_aij,
    create_vec,
    evaluate,
    fv_from_dolfinx,
    fv_from_grid,
    source_vector,
)
from .grids import SIDE_NAMES, CartesianGrid
from .tensors import as_cell_tensors

__all__ = [
    "assemble_cartesian_tpfa",
    "assemble_tpfa",
    "fv_data",
    "half_transmissibilities",
    "harmonic_transmissibility",
]

logger = logging.getLogger(__name__)

BoundaryData = Mapping[Any, Callable[..., Any] | float]


def fv_data(grid: Any, comm: Any = None, facet_tags: Any = None) -> FVData:
    """Finite-volume cell and face arrays of a :class:`CartesianGrid` or a dolfinx mesh."""
    if isinstance(grid, CartesianGrid):
        return fv_from_grid(grid, comm if comm is not None else MPI.COMM_WORLD)
    if hasattr(grid, "topology") and hasattr(grid, "geometry"):
        return fv_from_dolfinx(grid, facet_tags)
    raise TypeError(f"grid must be a CartesianGrid or a dolfinx Mesh, got {type(grid).__name__}")


def half_transmissibilities(
    K: npt.NDArray[np.float64],
    xc: npt.NDArray[np.float64],
    xf: npt.NDArray[np.float64],
    S: npt.NDArray[np.float64],
) -> npt.NDArray[np.float64]:
    """One-sided transmissibilities ``t = S . K r / |r|^2``, ``r = xf - xc`` (the terms of Eq. (4.5)).

    Examples
    --------
    >>> K = np.eye(2)[None]
    >>> half_transmissibilities(K, np.zeros((1, 2)), np.array([[0.5, 0.0]]), np.array([[1.0, 0.0]])).tolist()
    [2.0]
    """
    r = xf - xc
    return np.einsum("fi,fij,fj->f", S, K, r) / np.einsum("fi,fi->f", r, r)


def harmonic_transmissibility(
    ta: npt.NDArray[np.float64], tb: npt.NDArray[np.float64]
) -> npt.NDArray[np.float64]:
    """Face transmissibility ``T_f = (1/t_a + 1/t_b)^-1`` from the two one-sided ones, Eq. (4.5).

    Examples
    --------
    >>> harmonic_transmissibility(np.array([2.0, 1.0]), np.array([2.0, 3.0])).tolist()
    [1.0, 0.75]
    """
    return 1.0 / (1.0 / ta + 1.0 / tb)


def assemble_tpfa(
    grid: Any,
    K: Any,
    dirichlet: BoundaryData | None = None,
    neumann: BoundaryData | None = None,
    source: Callable[[npt.NDArray[np.float64]], Any] | float | None = None,
    comm: Any = None,
    facet_tags: Any = None,
    negative: str = "abs",
) -> tuple[PETSc.Mat, PETSc.Vec]:
    """Assemble the TPFA system ``A u = b`` of Eqs. (4.4)-(4.5).

    Parameters
    ----------
    grid : CartesianGrid or dolfinx.mesh.Mesh
        Cartesian/distorted grid (rows: PETSc's contiguous split of the x-slowest cell numbering), or a
        dolfinx mesh (rows: its cell index map; in parallel it needs ``GhostMode.shared_facet``).
    K : float, array or callable
        Permeability, see :func:`~meshless_plugin.reference.tensors.as_cell_tensors`: scalar,
        ``(dim, dim)``, or per cell ``(N,)``, ``(N, dim)`` (diagonal) or ``(N, dim, dim)``
        (full), or ``K(x)`` of cell centres. Cell ids: grid cell numbers, or for a dolfinx mesh the
        ``original_cell_index`` (input order of the cells). On a dolfinx mesh ``K`` may also be a
        cell-wise (DG0) scalar or tensor Function, e.g. from
        :func:`~meshless_plugin.reference.geometry.tensor_from_cell_tags`.
    dirichlet : dict, optional
        ``{side: g}``, ``g(x)`` of face centres ``(m, dim)`` or a number. Sides are box side names
        ("xmin", ..., "zmax") or, on dolfinx meshes, integer facet tags of ``facet_tags``.
    neumann : dict, optional
        ``{side: q}``, ``q(x, n)`` the prescribed outward flux density ``n . K grad u`` at face centres
        ``x`` with unit outward normals ``n``. Boundary faces in neither dict are no-flow.
    source : callable or float, optional
        ``f(x)`` of cell centres; the right-hand side is ``f(x_I) |V_I|``.
    comm : MPI communicator, optional
        For a grid (default ``COMM_WORLD``); a dolfinx mesh brings its own.
    facet_tags : dolfinx.mesh.MeshTags, optional
        Facet tags for integer boundary keys.
    negative : {"abs", "raise"}
        What to do with a non-positive one-sided transmissibility ``t_{f,I}`` (a face far from
        K-orthogonal: skewed cell, strong anisotropy): ``"abs"`` uses ``|t_{f,I}|`` (logged as a warning,
        the matrix stays an M-matrix), ``"raise"`` raises ``ValueError`` naming the cell.

    Returns
    -------
    A : PETSc.Mat
        MPIAIJ, rows = owned cells; ``(A u)_I = sum_f`` outward flux of ``-K grad u`` from ``I``, so ``A``
        approximates ``-div(K grad u)`` integrated over cells; symmetric, and positive definite if
        some Dirichlet face exists. Destroy it after use.
    b : PETSc.Vec
        Source integrals plus boundary terms. Destroy it after use.

    Raises
    ------
    ValueError
        Non-SPD/NaN tensors (naming the cell), unknown boundary keys, or (``negative="raise"``) a
        non-positive one-sided transmissibility (names the face's cell).

    Notes
    -----
    Dirichlet faces use the half transmissibility from the cell centre to the face centre,
    ``t_{f,I} (u_I - g(x_f))`` (Eq. (4.5) with one term). Neumann faces add ``q |S_f|`` to ``b``.
    """
    if hasattr(grid, "topology"):
        comm = grid.comm
    comm = comm if comm is not None else MPI.COMM_WORLD
    fv = fv_data(grid, comm, facet_tags)
    Kc = _tensors_for(grid, fv, K, comm)
    Sa = fv.S
    ta = half_transmissibilities(Kc[fv.fa], fv.xc[fv.fa], fv.xf, Sa)
    interior = fv.fb >= 0
    tb = np.ones_like(ta)
    fbi = fv.fb[interior]
    tb[interior] = half_transmissibilities(Kc[fbi], fv.xc[fbi], fv.xf[interior], -Sa[interior])
    bad = ~((ta > 0.0) & (tb > 0.0))
    if negative not in ("abs", "raise"):
        raise_collectively(comm, f"negative must be 'abs' or 'raise', got {negative!r}")
    zero = (ta == 0.0) | (tb == 0.0)
    stop = bad if negative == "raise" else zero
    raise_collectively(
        comm,
        (
            f"TPFA: non-positive one-sided transmissibility at a face of cell {int(fv.gid[fv.fa[stop][0]])} "
            f"(face centre {fv.xf[stop][0].tolist()}): the grid is too far from K-orthogonal for TPFA"
        )
        if stop.any()
        else None,
    )
    nbad = comm.allreduce(int(bad.sum()))
    if nbad:
        logger.warning("TPFA: %d one-sided transmissibilities <= 0 replaced by their absolute value", nbad)
        ta, tb = np.abs(ta), np.abs(tb)
    Ti = harmonic_transmissibility(ta[interior], tb[interior])  # Eq. (4.5)
    ga, gb = fv.gid[fv.fa[interior]], fv.gid[fv.fb[interior]]
    rows = [ga, ga, gb, gb]
    cols = [ga, gb, gb, ga]
    vals = [Ti, -Ti, Ti, -Ti]  # Eq. (4.4): flux T (u_I - u_J) out of I
    b = source_vector(fv, source)
    nbnd = np.zeros(len(fv.fa), bool)
    for key, mask, g in boundary_masks(fv, dirichlet, "dirichlet", comm):
        mask = mask & ~nbnd
        nbnd |= mask
        c = fv.gid[fv.fa[mask]]
        t = ta[mask]
        rows.append(c)
        cols.append(c)
        vals.append(t)
        gv = evaluate(g, int(mask.sum()), fv.xf[mask])
        _add_owned(b, fv, c, t * gv)
    for key, mask, q in boundary_masks(fv, neumann, "neumann", comm):
        mask = mask & ~nbnd
        nbnd |= mask
        area = np.linalg.norm(Sa[mask], axis=1)
        n = Sa[mask] / area[:, None] if mask.any() else np.zeros((0, fv.dim))
        qv = evaluate(q, int(mask.sum()), fv.xf[mask], n)
        _add_owned(b, fv, fv.gid[fv.fa[mask]], qv * area)
    r = np.concatenate(rows)
    c = np.concatenate(cols)
    v = np.concatenate(vals)
    own = (r >= fv.r0) & (r < fv.r1)
    A = create_aij(comm, fv, r[own], c[own], v[own])
    return A, create_vec(comm, fv, b)


def _add_owned(
    b: npt.NDArray[np.float64], fv: FVData, gids: npt.NDArray[np.int64], vals: npt.NDArray[np.float64]
) -> None:
    own = (gids >= fv.r0) & (gids < fv.r1)
    np.add.at(b, gids[own] - fv.r0, vals[own])


def _tensors_for(grid: Any, fv: FVData, K: Any, comm: Any) -> npt.NDArray[np.float64]:
    """Full tensors of the cells known to this rank (grid: all cells; dolfinx: owned + ghosts)."""
    if hasattr(K, "function_space") and not isinstance(grid, CartesianGrid):  # a DG0 Function
        nk = len(fv.gid)
        dofs = K.function_space.dofmap.list[:nk, 0]
        bs = K.function_space.dofmap.index_map_bs
        vals = K.x.array.reshape(-1, bs)[dofs]
        vals = vals[:, 0] if bs == 1 else vals.reshape(nk, fv.dim, fv.dim)
        orig = np.asarray(grid.topology.original_cell_index, dtype=np.int64)[:nk]
        return as_cell_tensors(vals, nk, fv.dim, comm=comm, cell_ids=orig)
    if isinstance(grid, CartesianGrid) or callable(K) or np.ndim(K) == 0:
        return as_cell_tensors(K, len(fv.gid), fv.dim, x=fv.xc, comm=comm, cell_ids=fv.gid)
    a = np.asarray(K, dtype=np.float64)
    if a.shape == (fv.dim, fv.dim):
        return as_cell_tensors(a, len(fv.gid), fv.dim, comm=comm, cell_ids=fv.gid)
    orig = np.asarray(grid.topology.original_cell_index, dtype=np.int64)[: len(fv.gid)]
    return as_cell_tensors(a[orig], len(fv.gid), fv.dim, comm=comm, cell_ids=orig)


def assemble_cartesian_tpfa(
    shape: Sequence[int],
    lengths: Sequence[float],
    K: npt.NDArray[np.float64],
    comm: Any = None,
    *,
    viscosity: float = 1.0e-3,
    dirichlet: Mapping[str, float] | None = None,
    neumann: Mapping[str, float] | None = None,
    source: npt.NDArray[np.float64] | None = None,
    extra_connections: tuple[npt.NDArray[np.int64], npt.NDArray[np.int64], npt.NDArray[np.float64]] | None = None,
    n_extra: int = 0,
    return_csr: bool = False,
    scale: float = 1.0,
) -> tuple[PETSc.Mat, PETSc.Vec] | tuple[sp.csr_matrix, npt.NDArray[np.float64]]:
    r"""TPFA (Eqs. (4.4)-(4.5)) for :math:`-\nabla\cdot(K/\mu\,\nabla p) = q` on a uniform Cartesian grid.

    Parameters
    ----------
    shape : (nx, ny[, nz])
    lengths : domain size per direction (m); the grid is ``[0, lengths]``
    K : (N,) array, the whole grid's cell permeabilities (m^2), x-slowest numbering
    comm : MPI communicator, default ``COMM_WORLD``
    viscosity : Pa s
    dirichlet : side name (``"xmin"``, ``"xmax"``, ...) -> pressure (Pa); half-cell transmissibility
    neumann : side name -> total inflow through that side (m^3/s), split over its faces by area
    source : (N,) volumetric source per cell (m^3/s), optional
    extra_connections : ``(a, b, T)`` two-point connections between any unknowns (global indices,
        each listed once), e.g. fracture-fracture and matrix-fracture transmissibilities
    n_extra : number of unknowns appended after the grid cells (fracture cells)
    return_csr : return the owned rows as scipy CSR and the owned rhs instead of PETSc objects
    scale : both ``A`` and ``b`` are multiplied by it (the solution is unchanged); the benchmark
        problems pass ``mu / K_matrix`` so that the entries are O(1) instead of O(1e-12) in SI units,
        which keeps absolute tolerances (zero pivots, AMG thresholds) meaningful

    Returns
    -------
    A, b : PETSc.Mat (MPIAIJ, symmetric, rows split by ``ownership_range``) and PETSc.Vec, or
        with ``return_csr`` the owned rows as ``scipy.sparse.csr_matrix`` and a NumPy array

    Notes
    -----
    The face transmissibility between cells ``a`` and ``b`` is the harmonic average
    ``T = |f| / (mu (dx/2/K_a + dx/2/K_b))``. Sides without a condition are no-flow.

    Examples
    --------
    >>> A, b = assemble_cartesian_tpfa((2, 1), (2.0, 1.0), np.ones(2), viscosity=1.0,
    ...                                return_csr=True, dirichlet={"xmax": 1.0})
    >>> A.toarray().tolist(), b.tolist()
    ([[1.0, -1.0], [-1.0, 3.0]], [0.0, 2.0])
    """
    comm = comm if comm is not None else MPI.COMM_WORLD
    shape = tuple(int(s) for s in shape)
    dim = len(shape)
    ncell = int(np.prod(shape))
    N = ncell + int(n_extra)
    K = np.asarray(K, dtype=np.float64).ravel()
    raise_collectively(
        comm,
        None if K.size == ncell else f"K has {K.size} values; the grid {shape} has {ncell} cells",
    )
    h = np.asarray(lengths, float) / np.asarray(shape)
    r0, r1 = ownership_range(N, comm)
    c0, c1 = min(r0, ncell), min(r1, ncell)
    cells = np.arange(c0, c1)
    ijk = np.unravel_index(cells, shape)
    strides = np.array([int(np.prod(shape[a + 1 :])) for a in range(dim)])
    rows_l, cols_l, vals_l = [], [], []
    diag = np.zeros(r1 - r0)
    rhs = np.zeros(r1 - r0)
    Kc = K[cells]
    dirichlet = dirichlet or {}
    neumann = neumann or {}
    for a in range(dim):
        area = float(np.prod(np.delete(h, a)))
        t_own = area * Kc / (viscosity * 0.5 * h[a])  # one-sided transmissibilities, Eq. (4.5)
        for sgn, side in ((-1, SIDE_NAMES[2 * a]), (1, SIDE_NAMES[2 * a + 1])):
            nb_i = ijk[a] + sgn
            inside = (nb_i >= 0) & (nb_i < shape[a])
            nb = cells + sgn * strides[a]
            t_nb = area * K[np.where(inside, nb, cells)] / (viscosity * 0.5 * h[a])
            T = harmonic_transmissibility(t_own, t_nb)
            rows_l.append(cells[inside])
            cols_l.append(nb[inside])
            vals_l.append(-T[inside])
            diag[: cells.size][inside] += T[inside]
            bnd = ~inside
            if side in dirichlet:
                diag[: cells.size][bnd] += t_own[bnd]
                rhs[: cells.size][bnd] += t_own[bnd] * dirichlet[side]
            if side in neumann:
                side_area = float(np.prod(np.asarray(lengths, float))) / float(lengths[a])
                rhs[: cells.size][bnd] += neumann[side] * area / side_area
    if source is not None:
        rhs[: cells.size] += np.asarray(source)[cells]
    if extra_connections is not None:
        ea, eb, eT = (np.asarray(v) for v in extra_connections)
        for p, q in ((ea, eb), (eb, ea)):
            own = (p >= r0) & (p < r1)
            rows_l.append(p[own])
            cols_l.append(q[own])
            vals_l.append(-eT[own])
            np.add.at(diag, p[own] - r0, eT[own])
    owned = np.arange(r0, r1)
    rows = np.concatenate(rows_l + [owned]) - r0
    cols = np.concatenate(cols_l + [owned])
    vals = np.concatenate(vals_l + [diag])
    csr = sp.csr_matrix((vals * scale, (rows, cols)), shape=(r1 - r0, N))
    csr.sum_duplicates()
    rhs = rhs * scale
    if return_csr:
        return csr, rhs
    A = mat_from_local_csr(csr, N, comm)
    A.setOption(PETSc.Mat.Option.SYMMETRIC, True)  # TPFA is symmetric
    A.setOption(PETSc.Mat.Option.SYMMETRY_ETERNAL, True)
    b = A.createVecLeft()
    b.setArray(rhs)
    return A, b
