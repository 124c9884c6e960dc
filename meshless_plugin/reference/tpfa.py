"""Two-point flux approximation (TPFA), Eqs. (4.4)-(4.5) of [Thesis]_.

Cell-centred finite volumes for ``-div(K grad u) = f``. The flux out of cell ``I`` through an interior
face ``f`` to cell ``J`` is ``T_f (u_I - u_J)`` with the harmonic transmissibility (Eq. (4.5))

.. math:: T_f = \\left[ t_{f,I}^{-1} + t_{f,J}^{-1} \\right]^{-1}, \\qquad
          t_{f,I} = \\frac{\\mathbf S_{f,I} \\cdot \\mathbf K_I \\mathbf r_{f,I}}{\\|\\mathbf r_{f,I}\\|^2},

where ``r_{f,I}`` runs from the centre of ``I`` to the face centre and ``S_{f,I}`` is the area vector of
``f`` pointing out of ``I``. For a scalar or diagonal K on a Cartesian grid (K-orthogonal), this is the
usual second-order scheme; for a full tensor, or a distorted grid, it keeps only the projection
``n . K r`` and is inconsistent (it does not converge): that is what the comparison with MPFA shows.

References
----------
.. [Thesis] A. Lukyanov, Meshless numerical methods applied to multiphysics and multiscale
   problems, PhD thesis, TU Delft, 2019.
"""

from __future__ import annotations

import logging
from typing import Any, Callable, Mapping

import numpy as np
import numpy.typing as npt
from mpi4py import MPI
from petsc4py import PETSc

from .._parallel import raise_collectively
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
from .grids import CartesianGrid
from .tensors import as_cell_tensors

__all__ = ["assemble_tpfa", "half_transmissibilities", "fv_data"]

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
    Ti = 1.0 / (1.0 / ta[interior] + 1.0 / tb[interior])  # Eq. (4.5)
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
