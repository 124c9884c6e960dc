"""Private: finite-volume data shared by TPFA and MPFA (cell/face arrays, boundary data, CSR -> PETSc)."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, Callable, Mapping

import numpy as np
import numpy.typing as npt
from petsc4py import PETSc

from .._parallel import raise_collectively
from .grids import SIDE_NAMES, CartesianGrid

__all__ = [
    "FVData",
    "boundary_masks",
    "create_aij",
    "create_vec",
    "evaluate",
    "fv_from_dolfinx",
    "fv_from_grid",
    "source_vector",
]


@dataclass
class FVData:
    """Cells known to this rank (owned rows ``[r0, r1)`` of ``N``) and the faces that touch owned cells.

    ``gid`` are global cell ids of the known cells; faces reference known cells by local index
    (``fb == -1`` on the boundary); ``S`` is the area vector pointing out of ``fa``.
    """

    dim: int
    N: int
    r0: int
    r1: int
    gid: npt.NDArray[np.int64]
    xc: npt.NDArray[np.float64]
    vol: npt.NDArray[np.float64]
    fa: npt.NDArray[np.int64]
    fb: npt.NDArray[np.int64]
    xf: npt.NDArray[np.float64]
    S: npt.NDArray[np.float64]
    side: npt.NDArray[np.int64]  # SIDE_NAMES index of boundary faces on a box side, else -1
    tag: npt.NDArray[np.int64]  # facet tag of boundary faces (dolfinx meshes), else -1


def evaluate(fun: Any, m: int, *args: Any) -> npt.NDArray[np.float64]:
    """Evaluate boundary/source data: a constant or a callable of ``(x, ...)`` -> ``(m,)`` values."""
    if m == 0:
        return np.zeros(0)
    val = fun(*args) if callable(fun) else fun
    return np.broadcast_to(np.asarray(val, dtype=np.float64), (m,)).copy()


def fv_from_grid(grid: CartesianGrid, comm: Any) -> FVData:
    """FV data of a :class:`CartesianGrid`: rows are PETSc's default contiguous split."""
    from .._parallel import ownership_range

    N = grid.num_cells
    r0, r1 = ownership_range(N, comm)
    fc = grid.face_cells
    own = lambda c: (c >= r0) & (c < r1)  # noqa: E731
    keep = own(fc[:, 0]) | own(fc[:, 1])
    return FVData(
        dim=grid.dim,
        N=N,
        r0=r0,
        r1=r1,
        gid=np.arange(N, dtype=np.int64),
        xc=grid.cell_centres,
        vol=grid.volumes,
        fa=fc[keep, 0],
        fb=fc[keep, 1],
        xf=grid.face_centres[keep],
        S=grid.face_area_vectors[keep],
        side=grid.face_sides[keep],
        tag=np.full(int(keep.sum()), -1, np.int64),
    )


def fv_from_dolfinx(mesh: Any, facet_tags: Any = None) -> FVData:
    """FV data of a dolfinx mesh (cell-centred at the cell midpoints, faces = the mesh's facets).

    Owned rows follow the cell index map; in parallel the mesh needs ``GhostMode.shared_facet``.
    Facets on the faces of the mesh's global bounding box get box side labels.
    """
    import dolfinx.fem
    import dolfinx.mesh
    import ufl

    comm = mesh.comm
    tdim = mesh.topology.dim
    gdim = mesh.geometry.dim
    imap = mesh.topology.index_map(tdim)
    nown, nghost = imap.size_local, imap.num_ghosts
    nk = nown + nghost
    r0, r1 = imap.local_range
    N = imap.size_global
    gid = imap.local_to_global(np.arange(nk, dtype=np.int32)).astype(np.int64)
    cells = np.arange(nk, dtype=np.int32)
    xc = dolfinx.mesh.compute_midpoints(mesh, tdim, cells)[:, :gdim]
    V0 = dolfinx.fem.functionspace(mesh, ("DG", 0))
    vol_form = dolfinx.fem.form(ufl.TestFunction(V0) * ufl.dx)
    vvec = dolfinx.fem.assemble_vector(vol_form)
    dofs = V0.dofmap.list[:, 0]
    vol = vvec.array[dofs[:nown]]
    vol = np.concatenate([vol, np.zeros(nghost)])  # ghost volumes are never used
    mesh.topology.create_connectivity(tdim - 1, tdim)
    f2c = mesh.topology.connectivity(tdim - 1, tdim)
    nf = mesh.topology.index_map(tdim - 1).size_local + mesh.topology.index_map(tdim - 1).num_ghosts
    off = f2c.offsets
    cnt = np.diff(off)[:nf]
    arr = f2c.array
    first = arr[off[:nf]]
    second = np.where(cnt == 2, arr[np.minimum(off[:nf] + 1, len(arr) - 1)], -1)
    ext = np.zeros(nf, bool)
    ext[dolfinx.mesh.exterior_facet_indices(mesh.topology)] = True
    missing = (cnt == 1) & ~ext
    # a facet with one local cell that is not exterior touches an owned cell only if ghosts are missing
    missing &= first < nown
    raise_collectively(
        comm,
        (
            f"dolfinx mesh facet {int(np.flatnonzero(missing)[0])} has its neighbour cell on another rank: "
            "create the mesh with ghost_mode=GhostMode.shared_facet for cell-centred schemes"
        )
        if missing.any()
        else None,
    )
    keep = (first < nown) | ((second >= 0) & (second < nown))
    keep &= (cnt == 2) | ext
    facets = np.flatnonzero(keep).astype(np.int32)
    fa = first[facets].astype(np.int64)
    fb = second[facets].astype(np.int64)
    geo = dolfinx.mesh.entities_to_geometry(mesh, tdim - 1, facets)
    X = mesh.geometry.x[:, :gdim][geo]  # (nf, nv, gdim)
    xf = X.mean(axis=1)
    if tdim == 2:
        t = X[:, 1] - X[:, 0]
        S = np.stack([t[:, 1], -t[:, 0]], axis=1)
    elif X.shape[1] == 3:
        S = 0.5 * np.cross(X[:, 1] - X[:, 0], X[:, 2] - X[:, 0])
    else:  # quadrilateral facet, vertices in tensor order
        S = 0.5 * np.cross(X[:, 3] - X[:, 0], X[:, 2] - X[:, 1])
    flip = np.einsum("fi,fi->f", S, xf - xc[fa]) < 0.0
    S[flip] *= -1.0
    # box side labels from the global bounding box
    x_all = mesh.geometry.x[:, :gdim]
    lo, hi = np.empty(gdim), np.empty(gdim)
    xmin = x_all.min(axis=0) if len(x_all) else np.full(gdim, np.inf)
    xmax = x_all.max(axis=0) if len(x_all) else np.full(gdim, -np.inf)
    comm.Allreduce(np.ascontiguousarray(xmin), lo, op=_min_op())
    comm.Allreduce(np.ascontiguousarray(xmax), hi, op=_max_op())
    tol = 1e-10 * float(np.max(hi - lo))
    side = np.full(len(facets), -1, np.int64)
    bnd = fb < 0
    for a in range(gdim):
        on_lo = bnd & (np.abs(X[:, :, a] - lo[a]) <= tol).all(axis=1)
        on_hi = bnd & (np.abs(X[:, :, a] - hi[a]) <= tol).all(axis=1)
        side[on_lo] = 2 * a
        side[on_hi] = 2 * a + 1
    tag = np.full(len(facets), -1, np.int64)
    if facet_tags is not None:
        lookup = np.full(nf, -1, np.int64)
        lookup[facet_tags.indices] = facet_tags.values
        tag = np.where(bnd, lookup[facets], -1)
    return FVData(tdim, N, r0, r1, gid, xc, vol, fa, fb, xf, S, side, tag)


def _min_op() -> Any:
    from mpi4py import MPI

    return MPI.MIN


def _max_op() -> Any:
    from mpi4py import MPI

    return MPI.MAX


def boundary_masks(
    fv: FVData, bcs: Mapping[Any, Any] | None, kind: str, comm: Any
) -> list[tuple[Any, npt.NDArray[np.bool_], Any]]:
    """Resolve BC keys (box side names, or integer facet tags) to masks over ``fv``'s faces."""
    out: list[tuple[Any, npt.NDArray[np.bool_], Any]] = []
    msg = None
    names = SIDE_NAMES[: 2 * fv.dim]
    for key, fun in (bcs or {}).items():
        if isinstance(key, str):
            if key not in names:
                msg = f"unknown {kind} boundary side {key!r}: choose from {', '.join(names)} or a facet tag"
                break
            mask = fv.side == SIDE_NAMES.index(key)
        elif isinstance(key, (int, np.integer)) and not isinstance(key, bool):
            mask = fv.tag == int(key)
        else:
            msg = f"{kind} boundary key {key!r} must be a side name ({', '.join(names)}) or an int facet tag"
            break
        if not (callable(fun) or np.isscalar(fun)):
            msg = f"{kind} boundary data for {key!r} must be a callable or a number, got {type(fun).__name__}"
            break
        out.append((key, mask & (fv.fb < 0), fun))
    raise_collectively(comm, msg)
    return out


def create_aij(
    comm: Any,
    fv: FVData,
    rows: npt.NDArray[np.int64],
    cols: npt.NDArray[np.int64],
    vals: npt.NDArray[np.float64],
) -> PETSc.Mat:
    """MPIAIJ matrix from COO triplets of owned rows (global ids); duplicates are summed."""
    import scipy.sparse as sp

    nloc = fv.r1 - fv.r0
    M = sp.coo_matrix((vals, (rows - fv.r0, cols)), shape=(nloc, fv.N)).tocsr()
    M.sum_duplicates()
    M.sort_indices()
    A = PETSc.Mat().createAIJ(
        size=((nloc, fv.N), (nloc, fv.N)),
        csr=(M.indptr.astype(PETSc.IntType), M.indices.astype(PETSc.IntType), M.data),
        comm=comm,
    )
    A.assemble()
    return A


def create_vec(comm: Any, fv: FVData, values: npt.NDArray[np.float64]) -> PETSc.Vec:
    """PETSc vector with the owned values."""
    b = PETSc.Vec().createMPI((fv.r1 - fv.r0, fv.N), comm=comm)
    b.array[:] = values
    return b


def source_vector(fv: FVData, source: Callable[..., Any] | float | None) -> npt.NDArray[np.float64]:
    """Midpoint-rule cell integrals ``f(x_I) V_I`` of owned cells."""
    nloc = fv.r1 - fv.r0
    own = (fv.gid >= fv.r0) & (fv.gid < fv.r1)
    b = np.zeros(nloc)
    if source is not None:
        idx = np.flatnonzero(own)
        b[fv.gid[idx] - fv.r0] = evaluate(source, len(idx), fv.xc[idx]) * fv.vol[idx]
    return b
