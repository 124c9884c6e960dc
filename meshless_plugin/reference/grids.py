"""Logically Cartesian grids (quadrilaterals in 2D, hexahedra in 3D) for the reference schemes.

Cells are numbered lexicographically with x slowest, ``c = i*ny*nz + j*nz + k``, the numbering of
:func:`meshless_plugin.cloud.ownership_range` slabs, so that matrices assembled on such a grid do not depend
on the number of ranks. Every rank holds the whole (small) geometry.

Geometry is that of the isoparametric Q1 map of each cell: volumes and centroids are integrated exactly
with 2-point Gauss rules; face area vectors of (possibly non-planar) bilinear faces are exact
integrals of the surface normal, so the area vectors of every cell sum to zero.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, Sequence

import numpy as np
import numpy.typing as npt

__all__ = [
    "SIDE_NAMES",
    "CartesianGrid",
    "create_cartesian_grid",
    "create_distorted_grid",
    "grid_to_dolfinx",
]

SIDE_NAMES = ("xmin", "xmax", "ymin", "ymax", "zmin", "zmax")
"""Boundary side labels; side ``s`` of direction ``a = s // 2`` is the low side if ``s`` is even."""

_GAUSS = np.array([0.5 - 0.5 / np.sqrt(3.0), 0.5 + 0.5 / np.sqrt(3.0)])


@dataclass
class CartesianGrid:
    """A logically Cartesian grid: node coordinates plus derived cell and face geometry.

    Attributes
    ----------
    box : (dim, 2) array
        Bounding box ``[[xmin, xmax], ...]``.
    shape : tuple of int
        Cells per direction.
    nodes : (nx+1, ny+1[, nz+1], dim) array
        Node coordinates.
    cell_nodes : (N, 2**dim) int array
        Node ids (flat, x slowest) of each cell in tensor order, x fastest locally (the dolfinx
        ordering of quadrilateral/hexahedral vertices).
    cell_centres, volumes : (N, dim), (N,) arrays
        Centroids and volumes (areas in 2D).
    cell_faces : (N, 2*dim) int array
        Face ids of each cell, ordered xmin, xmax, ymin, ymax(, zmin, zmax) of the cell.
    face_cells : (F, 2) int array
        The cells on either side; ``face_cells[:, 1] == -1`` on the boundary. Face normals point from
        ``face_cells[:, 0]`` to ``face_cells[:, 1]`` (outward on the boundary).
    face_nodes : (F, 2**(dim-1)) int array
        Node ids of each face in tensor order.
    face_centres, face_area_vectors, face_areas, face_normals : arrays
        Centroids ``(F, dim)``, area vectors ``S_f`` (Eq. (4.5)) ``(F, dim)``, areas ``|S_f|`` and
        unit normals.
    face_sides : (F,) int array
        Index into :data:`SIDE_NAMES` of boundary faces, ``-1`` for interior faces.
    """

    box: npt.NDArray[np.float64]
    shape: tuple[int, ...]
    nodes: npt.NDArray[np.float64]
    cell_nodes: npt.NDArray[np.int64]
    cell_centres: npt.NDArray[np.float64]
    volumes: npt.NDArray[np.float64]
    cell_faces: npt.NDArray[np.int64]
    face_cells: npt.NDArray[np.int64]
    face_nodes: npt.NDArray[np.int64]
    face_centres: npt.NDArray[np.float64]
    face_area_vectors: npt.NDArray[np.float64]
    face_areas: npt.NDArray[np.float64]
    face_normals: npt.NDArray[np.float64]
    face_sides: npt.NDArray[np.int64]

    @property
    def dim(self) -> int:
        """Spatial dimension."""
        return len(self.shape)

    @property
    def num_cells(self) -> int:
        """Number of cells ``N``."""
        return int(np.prod(self.shape))

    @property
    def num_faces(self) -> int:
        """Number of faces ``F``."""
        return int(self.face_cells.shape[0])

    @property
    def node_coordinates(self) -> npt.NDArray[np.float64]:
        """Node coordinates as a flat ``(n_nodes, dim)`` array."""
        return self.nodes.reshape(-1, self.dim)

    def side_faces(self, side: str) -> npt.NDArray[np.int64]:
        """Ids of the boundary faces on ``side`` (one of :data:`SIDE_NAMES`)."""
        return np.flatnonzero(self.face_sides == _side_index(side, self.dim))

    def __repr__(self) -> str:
        return (
            f"CartesianGrid(dim={self.dim}, shape={self.shape}, cells={self.num_cells}, "
            f"faces={self.num_faces}, box={self.box.tolist()})"
        )


def _side_index(side: str, dim: int) -> int:
    if side not in SIDE_NAMES[: 2 * dim]:
        raise ValueError(f"unknown boundary side {side!r}: choose from {', '.join(SIDE_NAMES[: 2 * dim])}")
    return SIDE_NAMES.index(side)


def _check_box_shape(box: Any, shape: Any) -> tuple[npt.NDArray[np.float64], tuple[int, ...]]:
    b = np.asarray(box, dtype=np.float64)
    if b.ndim != 2 or b.shape[1] != 2 or b.shape[0] not in (2, 3):
        raise ValueError(f"box must be [[xmin, xmax], [ymin, ymax](, [zmin, zmax])], got {box!r}")
    if np.any(b[:, 1] <= b[:, 0]):
        raise ValueError(f"box sides must have max > min, got {box!r}")
    sh = tuple(int(n) for n in shape)
    if len(sh) != b.shape[0] or any(n < 1 for n in sh):
        raise ValueError(f"shape must have {b.shape[0]} entries >= 1, got {shape!r}")
    return b, sh


def _lattice(b: npt.NDArray[np.float64], sh: tuple[int, ...]) -> npt.NDArray[np.float64]:
    axes = [np.linspace(b[a, 0], b[a, 1], sh[a] + 1) for a in range(len(sh))]
    return np.stack(np.meshgrid(*axes, indexing="ij"), axis=-1)


def _tensor_bits(m: int, n: int) -> npt.NDArray[np.int64]:
    """Local tensor-order offsets: row l holds the bits of l, first direction fastest."""
    return (np.arange(m)[:, None] >> np.arange(n)[None, :]) & 1


def _q1(points: npt.NDArray[np.float64], xi: npt.NDArray[np.float64]) -> npt.NDArray[np.float64]:
    """Q1 shape functions (n_pts, 2**d) at reference points xi (n_pts, d) and their gradients."""
    d = xi.shape[1]
    bits = _tensor_bits(2**d, d)
    fac = np.where(bits[None], xi[:, None, :], 1.0 - xi[:, None, :])  # (q, m, d)
    N = fac.prod(axis=2)
    dN = np.empty(fac.shape)
    for a in range(d):
        sign = np.where(bits[:, a] == 1, 1.0, -1.0)
        others = np.delete(fac, a, axis=2).prod(axis=2) if d > 1 else np.ones(fac.shape[:2])
        dN[:, :, a] = sign[None] * others
    return N, dN


def _gauss(d: int) -> tuple[npt.NDArray[np.float64], npt.NDArray[np.float64]]:
    pts = np.stack(np.meshgrid(*([_GAUSS] * d), indexing="ij"), axis=-1).reshape(-1, d)
    return pts, np.full(len(pts), 0.5**d)


def _build(b: npt.NDArray[np.float64], nodes: npt.NDArray[np.float64]) -> CartesianGrid:
    dim = nodes.shape[-1]
    sh = tuple(s - 1 for s in nodes.shape[:-1])
    nsh = tuple(s + 1 for s in sh)
    ncell = int(np.prod(sh))
    X = nodes.reshape(-1, dim)
    # cells and their nodes (tensor order, x fastest locally)
    ijk = np.array(np.unravel_index(np.arange(ncell), sh)).T
    bits = _tensor_bits(2**dim, dim)
    cell_nodes = np.ravel_multi_index(tuple((ijk[:, None, :] + bits[None]).transpose(2, 0, 1)), nsh)
    Xc = X[cell_nodes]  # (N, m, dim)
    pts, w = _gauss(dim)
    N, dN = _q1(pts, pts)
    J = np.einsum("cmi,qma->cqia", Xc, dN)
    detJ = np.linalg.det(J)
    if np.any(detJ <= 0.0):
        bad = int(np.flatnonzero((detJ <= 0.0).any(axis=1))[0])
        raise ValueError(
            f"grid cell {bad} (ijk={tuple(int(v) for v in ijk[bad])}) is inverted or degenerate "
            f"(Jacobian <= 0): reduce the distortion"
        )
    volumes = detJ @ w
    xq = np.einsum("qm,cmi->cqi", N, Xc)
    centres = np.einsum("cqi,cq,q->ci", xq, detJ, w) / volumes[:, None]
    # faces, direction by direction
    face_cells, face_nodes, face_sides, cell_faces = [], [], [], np.empty((ncell, 2 * dim), np.int64)
    offset = 0
    fbits = _tensor_bits(2 ** (dim - 1), dim - 1)
    for a in range(dim):
        fsh = list(sh)
        fsh[a] += 1
        nf = int(np.prod(fsh))
        fijk = np.array(np.unravel_index(np.arange(nf), fsh)).T
        others = [o for o in range(dim) if o != a]
        nb = np.zeros((nf, 2 ** (dim - 1), dim), np.int64)
        nb[:] = fijk[:, None, :]
        for t, o in enumerate(others):
            nb[:, :, o] += fbits[None, :, t]
        face_nodes.append(np.ravel_multi_index(tuple(nb.transpose(2, 0, 1)), nsh))
        lo = fijk.copy()
        lo[:, a] -= 1  # cell on the low side
        hi = fijk.copy()  # cell on the high side
        has_lo = fijk[:, a] > 0
        has_hi = fijk[:, a] < sh[a]
        lo_id = np.where(has_lo, np.ravel_multi_index(tuple(np.maximum(lo, 0).T), sh), -1)
        hi_id = np.where(has_hi, np.ravel_multi_index(tuple(np.minimum(hi, np.array(sh) - 1).T), sh), -1)
        # owner = low cell if it exists (normal +e_a), else the high cell (normal -e_a, side a-min)
        fc = np.where(has_lo[:, None], np.stack([lo_id, hi_id], 1), np.stack([hi_id, lo_id], 1))
        face_cells.append(fc)
        sides = np.full(nf, -1, np.int64)
        sides[~has_lo] = 2 * a
        sides[~has_hi] = 2 * a + 1
        face_sides.append(sides)
        ids = offset + np.arange(nf)
        cell_faces[lo_id[has_lo], 2 * a + 1] = ids[has_lo]
        cell_faces[hi_id[has_hi], 2 * a] = ids[has_hi]
        offset += nf
    face_cells_a = np.concatenate(face_cells)
    face_nodes_a = np.concatenate(face_nodes)
    face_sides_a = np.concatenate(face_sides)
    centres_f, S = _face_geometry(X[face_nodes_a], dim)
    # orient S from face_cells[:, 0] outwards
    flip = np.einsum("fi,fi->f", S, centres_f - centres[face_cells_a[:, 0]]) < 0.0
    S[flip] *= -1.0
    areas = np.linalg.norm(S, axis=1)
    return CartesianGrid(
        box=b,
        shape=sh,
        nodes=nodes,
        cell_nodes=cell_nodes.astype(np.int64),
        cell_centres=centres,
        volumes=volumes,
        cell_faces=cell_faces,
        face_cells=face_cells_a,
        face_nodes=face_nodes_a.astype(np.int64),
        face_centres=centres_f,
        face_area_vectors=S,
        face_areas=areas,
        face_normals=S / areas[:, None],
        face_sides=face_sides_a,
    )


def _face_geometry(
    Xf: npt.NDArray[np.float64], dim: int
) -> tuple[npt.NDArray[np.float64], npt.NDArray[np.float64]]:
    """Centroids and (unoriented) area vectors of segments (2D) or bilinear quadrilaterals (3D)."""
    if dim == 2:
        t = Xf[:, 1] - Xf[:, 0]
        return Xf.mean(axis=1), np.stack([t[:, 1], -t[:, 0]], axis=1)
    pts, w = _gauss(2)
    N, dN = _q1(pts, pts)
    xu = np.einsum("fmi,qm->fqi", Xf, dN[:, :, 0])
    xv = np.einsum("fmi,qm->fqi", Xf, dN[:, :, 1])
    cr = np.cross(xu, xv)
    S = np.einsum("fqi,q->fi", cr, w)
    jac = np.linalg.norm(cr, axis=2)
    xq = np.einsum("qm,fmi->fqi", N, Xf)
    c = np.einsum("fqi,fq,q->fi", xq, jac, w) / np.einsum("fq,q->f", jac, w)[:, None]
    return c, S


def create_cartesian_grid(box: Sequence[Sequence[float]], shape: Sequence[int]) -> CartesianGrid:
    """Uniform Cartesian grid of ``shape`` cells on an axis-aligned box (K-orthogonal for diagonal K).

    Parameters
    ----------
    box : [[xmin, xmax], [ymin, ymax](, [zmin, zmax])]
    shape : cells per direction

    Examples
    --------
    >>> g = create_cartesian_grid([[0, 1], [0, 2]], (2, 4))
    >>> g.num_cells, g.num_faces, round(float(g.volumes.sum()), 12)
    (8, 22, 2.0)
    >>> g.cell_centres[1].tolist()  # cell (i, j) = (0, 1): x slowest
    [0.25, 0.75]
    """
    b, sh = _check_box_shape(box, shape)
    return _build(b, _lattice(b, sh))


def create_distorted_grid(
    box: Sequence[Sequence[float]],
    shape: Sequence[int],
    distortion: float,
    seed: int = 0,
    kind: str = "random",
) -> CartesianGrid:
    """Logically Cartesian grid with perturbed interior nodes (quadrilaterals/hexahedra).

    Parameters
    ----------
    box, shape :
        As :func:`create_cartesian_grid`.
    distortion : float
        ``kind="random"``: every node moves by a uniform random amount in ``[-d, d] * h_a`` along each
        direction ``a`` (``h_a`` the spacing), ``0 <= d < 0.5``; nodes on the boundary only slide along
        their side and box corners stay. ``kind="smooth"``: ``x_a += d * L_a * prod_b sin(2 pi t_b)``
        with ``t`` the reference coordinates in ``[0, 1]``, a smooth map that fixes the boundary
        (cells stay valid for ``d`` below about ``1 / (2 pi)``).
    seed : int
        Seed of ``numpy.random.default_rng`` (random kind); the whole grid is drawn at once, so it
        does not depend on the number of ranks.
    kind : {"random", "smooth"}

    Raises
    ------
    ValueError
        If a cell gets inverted (names the cell).

    Examples
    --------
    >>> g = create_distorted_grid([[0, 1], [0, 1]], (4, 4), 0.2, seed=1)
    >>> round(float(g.volumes.sum()), 12)
    1.0
    """
    b, sh = _check_box_shape(box, shape)
    nodes = _lattice(b, sh)
    d = float(distortion)
    h = (b[:, 1] - b[:, 0]) / np.asarray(sh)
    if kind == "random":
        if not (0.0 <= d < 0.5):
            raise ValueError(f"random distortion must be in [0, 0.5) of the spacing, got {distortion}")
        rng = np.random.default_rng(seed)
        shift = rng.uniform(-d, d, size=nodes.shape) * h
        idx = np.stack(np.meshgrid(*[np.arange(n + 1) for n in sh], indexing="ij"), axis=-1)
        on_side = (idx == 0) | (idx == np.asarray(sh))
        shift[on_side] = 0.0  # boundary nodes slide along their sides only
        nodes = nodes + shift
    elif kind == "smooth":
        if not (0.0 <= d < 0.5 / np.pi):
            raise ValueError(f"smooth distortion must be in [0, 1/(2 pi)), got {distortion}")
        t = (nodes - b[:, 0]) / (b[:, 1] - b[:, 0])
        bump = np.prod(np.sin(2.0 * np.pi * t), axis=-1)
        nodes = nodes + d * (b[:, 1] - b[:, 0]) * bump[..., None]
    else:
        raise ValueError(f"unknown distortion kind {kind!r}: choose 'random' or 'smooth'")
    return _build(b, nodes)


def grid_to_dolfinx(grid: CartesianGrid, comm: Any, ghosted: bool = True) -> Any:
    """The grid as a dolfinx quadrilateral/hexahedral mesh with the same nodes.

    Parameters
    ----------
    grid : CartesianGrid
    comm : MPI communicator
    ghosted : bool
        Create the mesh with ``GhostMode.shared_facet`` (needed by the cell-centred schemes on
        dolfinx meshes in parallel).

    Returns
    -------
    dolfinx.mesh.Mesh
        ``mesh.topology.original_cell_index`` maps local cells to grid cell ids.

    Notes
    -----
    The cells are passed on rank 0 and distributed by dolfinx's partitioner.
    """
    import basix.ufl
    import dolfinx.mesh
    import ufl

    cell = "quadrilateral" if grid.dim == 2 else "hexahedron"
    element = ufl.Mesh(basix.ufl.element("Lagrange", cell, 1, shape=(grid.dim,)))
    if comm.rank == 0:
        cells = grid.cell_nodes.astype(np.int64)
        x = grid.node_coordinates
    else:
        cells = np.empty((0, grid.cell_nodes.shape[1]), np.int64)
        x = np.empty((0, grid.dim))
    mode = dolfinx.mesh.GhostMode.shared_facet if ghosted else dolfinx.mesh.GhostMode.none
    partitioner = dolfinx.mesh.create_cell_partitioner(mode)
    return dolfinx.mesh.create_mesh(comm, cells, x, element, partitioner=partitioner)
