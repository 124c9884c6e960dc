"""MPFA-O (Aavatsmark's O-method), section 4.1.1 of [Thesis]_, on logically Cartesian grids.

Cell-centred finite volumes for ``-div(K grad u) = f`` (Eq. (4.3)) with a full tensor ``K`` per cell. Every
cell corner ("cell-corner" of the interaction region of a grid node) reconstructs a linear ``u`` from the
cell value and the values at the continuity points of its ``dim`` sub-faces (half-edges in 2D,
quarter-faces in 3D; continuity points at the face centres, the O(0) method). The sub-face fluxes
``F = -S . K grad u`` are made continuous across every interior sub-face; this local system per node is
solved and eliminated, leaving a cell-centred matrix with the 9-point (2D) / 27-point (3D) stencil.

The method is exact for linear ``u`` with a constant full tensor on any (valid) quadrilateral or
hexahedral grid: the sub-face area vectors of a face sum to its area vector, which depends only on the
face's boundary loop, so every cell is closed. On a smooth grid the pressure converges with second order.

Sign conventions as :func:`~meshless_plugin.reference.tpfa.assemble_tpfa`: row ``I`` sums the outward
fluxes of ``-K grad u`` from cell ``I``, so ``A`` approximates ``-div(K grad u)`` integrated over cells.
``A`` is not symmetric in general (use GMRES or LU).

References
----------
.. [Thesis] A. Lukyanov, Meshless numerical methods applied to multiphysics and multiscale
   problems, PhD thesis, TU Delft, 2019.
"""

from __future__ import annotations

from typing import Any, Callable, Mapping

import numpy as np
import numpy.typing as npt
import scipy.sparse as sp
from mpi4py import MPI
from petsc4py import PETSc

from .._parallel import raise_collectively
from ._fv import evaluate
from .grids import SIDE_NAMES, CartesianGrid, _tensor_bits
from .tensors import as_cell_tensors

__all__ = ["assemble_mpfa"]


def _subface_vectors(
    grid: CartesianGrid, fk: npt.NDArray[np.int64], lv: npt.NDArray[np.int64]
) -> npt.NDArray[np.float64]:
    """Unoriented area vectors of the sub-faces (face ``fk``, local vertex ``lv``), along the face normal."""
    S_face = grid.face_area_vectors[fk]
    if grid.dim == 2:
        return 0.5 * S_face
    X = grid.node_coordinates[grid.face_nodes[fk]]  # (..., 4, 3)
    take = lambda idx: np.take_along_axis(X, idx[..., None, None], axis=-2)[..., 0, :]  # noqa: E731
    xv = take(lv)
    m1 = 0.5 * (xv + take(lv ^ 1))
    m2 = 0.5 * (xv + take(lv ^ 2))
    S = 0.5 * np.cross(grid.face_centres[fk] - xv, m2 - m1)
    sgn = np.sign(np.einsum("...i,...i->...", S, S_face))
    return S * sgn[..., None]


def assemble_mpfa(
    grid: CartesianGrid,
    K: Any,
    dirichlet: Mapping[str, Callable[..., Any] | float] | None = None,
    neumann: Mapping[str, Callable[..., Any] | float] | None = None,
    source: Callable[[npt.NDArray[np.float64]], Any] | float | None = None,
    comm: Any = None,
) -> tuple[PETSc.Mat, PETSc.Vec]:
    """Assemble the MPFA-O system ``A u = b`` on a :class:`~meshless_plugin.reference.grids.CartesianGrid`.

    Parameters
    ----------
    grid : CartesianGrid
        2D quadrilateral or 3D hexahedral grid, Cartesian or distorted.
    K, dirichlet, neumann, source, comm :
        As :func:`~meshless_plugin.reference.tpfa.assemble_tpfa` (box side names only). Dirichlet data
        are taken at the continuity points (face centres), Neumann data ``q(x, n) = n . K grad u`` there
        too, times the sub-face area.

    Returns
    -------
    A : PETSc.Mat
        MPIAIJ, rows = owned cells (PETSc's contiguous split of the x-slowest numbering).
    b : PETSc.Vec

    Notes
    -----
    Every rank builds the local systems of all nodes (the grid is small and replicated) and keeps the
    rows of its own cells; the result does not depend on the number of ranks.
    """
    comm = comm if comm is not None else MPI.COMM_WORLD
    if not isinstance(grid, CartesianGrid):
        raise_collectively(
            comm,
            "assemble_mpfa supports CartesianGrid only (dolfinx meshes: use TPFA or FEM)",
            NotImplementedError,
        )
    from .._parallel import ownership_range

    d = grid.dim
    m = 2**d
    nvf = 2 ** (d - 1)
    N, F = grid.num_cells, grid.num_faces
    Kc = as_cell_tensors(K, N, d, x=grid.cell_centres, comm=comm)
    # side -> kind, data
    names = SIDE_NAMES[: 2 * d]
    side_kind = np.zeros(2 * d, np.int64)  # 0 no-flow Neumann, 1 Dirichlet, 2 Neumann
    side_fun: dict[int, Any] = {}
    msg = None
    for kind, bcs in ((1, dirichlet), (2, neumann)):
        for key, fun in (bcs or {}).items():
            if key not in names:
                which = "dirichlet" if kind == 1 else "neumann"
                msg = f"unknown {which} boundary side {key!r}: choose from {', '.join(names)}"
                break
            si = names.index(key)
            if side_kind[si] == 0:
                side_kind[si], side_fun[si] = kind, fun
    raise_collectively(comm, msg)

    # cell corners: (N, m) vertices; sub-faces per corner and direction: (N, m, d)
    cells = np.arange(N)
    bits = _tensor_bits(m, d)  # (m, d)
    v = grid.cell_nodes  # (N, m)
    fk = grid.cell_faces[cells[:, None, None], 2 * np.arange(d)[None, None, :] + bits[None, :, :]]
    fn = grid.face_nodes[fk]  # (N, m, d, nvf)
    lv = np.argmax(fn == v[:, :, None, None], axis=-1)
    s_id = fk * nvf + lv  # global sub-face ids (N, m, d)
    xs = grid.face_centres[fk]  # continuity points (N, m, d, dim)
    X = xs - grid.cell_centres[:, None, None, :]
    sgn = np.where(grid.face_cells[fk, 0] == cells[:, None, None], 1.0, -1.0)
    S = _subface_vectors(grid, fk, lv) * sgn[..., None]  # outward from the cell (N, m, d, dim)
    G = np.linalg.inv(X)  # grad u = G (u_s - u_c)
    T = -np.einsum("cmki,cij,cmjl->cmkl", S, Kc, G)  # F_k = sum_j T_kj (u_sj - u_c)

    R = N * m * d
    rows = np.arange(R).reshape(N, m, d)
    Fu = sp.csr_matrix(
        (T.ravel(), (np.repeat(rows.ravel(), d), np.broadcast_to(s_id[:, :, None, :], T.shape).ravel())),
        shape=(R, F * nvf),
    )
    Fc = sp.csr_matrix((-T.sum(axis=3).ravel(), (rows.ravel(), np.repeat(cells, m * d))), shape=(R, N))
    P = sp.csr_matrix((np.ones(R), (s_id.ravel(), rows.ravel())), shape=(F * nvf, R))

    # classify sub-faces
    sub_face = np.arange(F * nvf) // nvf
    side = grid.face_sides[sub_face]
    kind = np.where(side >= 0, side_kind[np.maximum(side, 0)], -1)  # -1 interior
    D_ids = np.flatnonzero(kind == 1)
    U_ids = np.flatnonzero(kind != 1)
    x_sub = grid.face_centres[sub_face]
    gD = np.zeros(len(D_ids))
    rU = np.zeros(len(U_ids))
    # sub-face areas of boundary sub-faces (one corner each)
    area = np.zeros(F * nvf)
    area[s_id.ravel()] = np.linalg.norm(S, axis=-1).ravel()
    for si, fun in side_fun.items():
        sel = side[D_ids] == si
        if side_kind[si] == 1:
            gD[sel] = evaluate(fun, int(sel.sum()), x_sub[D_ids[sel]])
        else:
            selU = side[U_ids] == si
            ids = U_ids[selU]
            n = grid.face_normals[sub_face[ids]]
            rU[selU] = -evaluate(fun, len(ids), x_sub[ids], n) * area[ids]

    Fu_c = Fu.tocsc()
    FuU, FuD = Fu_c[:, U_ids].tocsr(), Fu_c[:, D_ids].tocsr()
    PU = P[U_ids]
    B = (PU @ FuU).tocoo()
    Binv = _block_inverse(B, grid.face_nodes[sub_face[U_ids], U_ids % nvf])
    C = PU @ Fc
    E = PU @ FuD

    r0, r1 = ownership_range(N, comm)
    own_rows = rows[r0:r1].ravel()
    q_rows = np.repeat(np.arange(r1 - r0), m * d)
    Q = sp.csr_matrix((np.ones(len(own_rows)), (q_rows, own_rows)), shape=(r1 - r0, R))
    QFuU_Binv = (Q @ FuU) @ Binv
    A = (Q @ Fc - QFuU_Binv @ C).tocsr()
    fV = np.zeros(r1 - r0)
    if source is not None:
        fV = evaluate(source, r1 - r0, grid.cell_centres[r0:r1]) * grid.volumes[r0:r1]
    b = fV - Q @ (FuD @ gD) - QFuU_Binv @ (rU - E @ gD)
    A.sum_duplicates()
    A.eliminate_zeros()
    A.sort_indices()
    Ap = PETSc.Mat().createAIJ(
        size=((r1 - r0, N), (r1 - r0, N)),
        csr=(A.indptr.astype(PETSc.IntType), A.indices.astype(PETSc.IntType), A.data),
        comm=comm,
    )
    Ap.assemble()
    bv = PETSc.Vec().createMPI((r1 - r0, N), comm=comm)
    bv.array[:] = b
    return Ap, bv


def _block_inverse(B: sp.coo_matrix, vertex: npt.NDArray[np.int64]) -> sp.csr_matrix:
    """Inverse of a matrix that is block diagonal by ``vertex`` (the node of each unknown)."""
    n = B.shape[0]
    order = np.argsort(vertex, kind="stable")
    vs = vertex[order]
    starts = np.flatnonzero(np.r_[True, vs[1:] != vs[:-1]])
    sizes = np.diff(np.r_[starts, n])
    blk = np.empty(n, np.int64)
    loc = np.empty(n, np.int64)
    blk[order] = np.repeat(np.arange(len(starts)), sizes)
    loc[order] = np.arange(n) - np.repeat(starts, sizes)
    mmax = int(sizes.max()) if n else 0
    dense = np.zeros((len(starts), mmax, mmax))
    if mmax:
        pad = np.arange(mmax)[None, :] >= sizes[:, None]
        dense[:, np.arange(mmax), np.arange(mmax)] = pad.astype(float)  # identity on unused slots
    if np.any(blk[B.row] != blk[B.col]):
        raise RuntimeError("MPFA local systems are not block diagonal by node (internal error)")
    np.add.at(dense, (blk[B.row], loc[B.row], loc[B.col]), B.data)
    inv = np.linalg.inv(dense)
    # entries (i, j) of unknowns in the same block, grouped by block size
    rows, cols, vals = [], [], []
    for size in np.unique(sizes):
        ks = np.flatnonzero(sizes == size)
        idx = order[starts[ks][:, None] + np.arange(size)[None, :]]  # (nb, size) unknown ids
        li = loc[idx]  # local positions
        rr = np.repeat(idx, size, axis=1)
        cc = np.tile(idx, (1, size))
        vv = inv[ks[:, None, None], li[:, :, None], li[:, None, :]].reshape(len(ks), -1)
        rows.append(rr.ravel())
        cols.append(cc.ravel())
        vals.append(vv.ravel())
    return sp.csr_matrix((np.concatenate(vals), (np.concatenate(rows), np.concatenate(cols))), shape=(n, n))
