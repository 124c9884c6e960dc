"""Factories for :class:`~meshless_plugin.cloud.PointCloud`: box grids, perturbed grids, arrays.

Grid particles are numbered lexicographically with x slowest, so that the contiguous ownership ranges
of PETSc are slabs in x, and the numbering (hence the assembled matrix) does not depend on the number
of ranks. Random perturbations are drawn for the whole grid from one seeded generator and then sliced,
for the same reason.
"""

from __future__ import annotations

from typing import Any, Sequence

import numpy as np
import numpy.typing as npt
from mpi4py import MPI

from .._parallel import ownership_range, raise_collectively
from .pointcloud import PointCloud, assemble_cloud, side_bit

__all__ = ["create_box_cloud", "create_cell_cloud", "create_cloud_from_points", "ownership_range",
           "box_boundary"]


def box_boundary(
    x: npt.NDArray[np.float64], box: npt.NDArray[np.float64], tol: float
) -> tuple[npt.NDArray[np.int64], npt.NDArray[np.float64]]:
    """Side tags and unit outward normals of points on the faces of an axis-aligned box."""
    n, dim = x.shape
    tags = np.zeros(n, np.int64)
    nrm = np.zeros((n, dim))
    for a in range(dim):
        on_lo = np.abs(x[:, a] - box[a, 0]) <= tol
        on_hi = np.abs(x[:, a] - box[a, 1]) <= tol
        tags[on_lo] |= side_bit(("xmin", "ymin", "zmin")[a])
        tags[on_hi] |= side_bit(("xmax", "ymax", "zmax")[a])
        nrm[on_lo, a] -= 1.0
        nrm[on_hi, a] += 1.0
    length = np.linalg.norm(nrm, axis=1)
    nz = length > 0
    nrm[nz] /= length[nz, None]
    return tags, nrm


def create_box_cloud(
    box: Sequence[Sequence[float]],
    n: Sequence[int],
    smoothing_factor: float = 1.2,
    perturbation: float = 0.0,
    seed: int = 0,
    kernel_support: float = 2.0,
    comm: Any = None,
    rotation: float = 0.0,
) -> PointCloud:
    """Particles on a lattice of ``n[a]`` points per direction, boundary points included.

    Parameters
    ----------
    box : [[xmin, xmax], [ymin, ymax](, [zmin, zmax])]
    n : particles per direction (>= 2 each)
    smoothing_factor : ``f`` of ``h = f * h_p`` (Eq. (2.5)); ``h_p`` is the largest lattice spacing
    perturbation : random shift of every coordinate, uniform in ``[-p, p] * spacing``; boundary
        particles move only along their faces and corners stay (the "random" layouts of section 4.4)
    seed : seed of the perturbation (``numpy.random.default_rng``)
    kernel_support : support of the kernel in units of ``h``; sets the ghost layer width
    rotation : rotate the lattice by this angle (radians) about the box centre, 2D only (the
        45-degree patch of section 4.4.2); rotated clouds carry no boundary tags

    Notes
    -----
    Every particle has the volume ``prod(spacing)``, the lattice cell size.
    """
    comm = comm if comm is not None else MPI.COMM_WORLD
    b = np.asarray(box, dtype=np.float64)
    n = [int(k) for k in n]
    msg = None
    if b.ndim != 2 or b.shape[1] != 2 or not (1 <= b.shape[0] <= 3):
        msg = f"box must be [[min, max], ...] for 1 to 3 directions, got {box!r}"
    elif len(n) != b.shape[0]:
        msg = f"n has {len(n)} entries but the box has {b.shape[0]} directions"
    elif any(k < 2 for k in n):
        msg = f"n must be >= 2 in every direction, got {n}"
    elif np.any(b[:, 1] <= b[:, 0]):
        msg = f"box sides must have max > min, got {box!r}"
    elif not (0.0 <= perturbation < 0.5):
        msg = f"perturbation must be in [0, 0.5) of the spacing, got {perturbation}"
    raise_collectively(comm, msg)
    dim = b.shape[0]
    spacing = (b[:, 1] - b[:, 0]) / (np.asarray(n) - 1)
    n_total = int(np.prod(n))
    start, stop = ownership_range(n_total, comm)
    idx = np.arange(start, stop, dtype=np.int64)
    ijk = np.array(np.unravel_index(idx, n)).T  # x slowest
    x = b[:, 0] + ijk * spacing
    x[ijk == (np.asarray(n) - 1)] = np.broadcast_to(b[:, 1], x.shape)[ijk == (np.asarray(n) - 1)]
    tol = 1e-9 * float(spacing.min())
    tags, nrm = box_boundary(x, b, tol)
    if perturbation > 0.0:
        rng = np.random.default_rng(seed)
        shift = rng.uniform(-perturbation, perturbation, size=(n_total, dim))[start:stop] * spacing
        on_face = np.zeros_like(shift, dtype=bool)
        for a in range(dim):
            on_face[:, a] = (ijk[:, a] == 0) | (ijk[:, a] == n[a] - 1)
        shift[on_face] = 0.0  # boundary particles slide along their faces only
        x = x + shift
    if rotation:
        if dim != 2:
            raise_collectively(comm, "rotation is only supported for 2D boxes")
        c = b.mean(axis=1)
        cr, sr = np.cos(rotation), np.sin(rotation)
        d = x - c
        x = c + np.stack([cr * d[:, 0] - sr * d[:, 1], sr * d[:, 0] + cr * d[:, 1]], axis=1)
        tags[:] = 0
        nrm[:] = 0.0
    hp = float(spacing.max())
    return assemble_cloud(
        comm,
        x,
        volume_owned=float(np.prod(spacing)),
        spacing_owned=hp,
        smoothing_factor=smoothing_factor,
        ghost_radius_factor=kernel_support,
        boundary_tags=tags,
        normals=nrm,
        origin={"layout": "perturbed" if perturbation else "grid", "box": b.tolist(), "n": n,
                "perturbation": perturbation, "seed": seed, "spacing": spacing.tolist()},
        global_offset=start,
    )


def create_cloud_from_points(
    x: npt.ArrayLike,
    volume: npt.ArrayLike | None = None,
    spacing: npt.ArrayLike | None = None,
    smoothing_factor: float = 1.2,
    kernel_support: float = 2.0,
    boundary_tags: npt.ArrayLike | None = None,
    normals: npt.ArrayLike | None = None,
    comm: Any = None,
    box: Sequence[Sequence[float]] | None = None,
) -> PointCloud:
    """A cloud from plain arrays of the points this rank owns.

    ``volume`` defaults to the box volume (or the bounding box) divided by the global number of
    points; ``spacing`` defaults to ``volume ** (1 / dim)``. When ``box`` is given, points on its faces
    are tagged with their sides and get outward normals, unless ``boundary_tags`` is given.
    """
    comm = comm if comm is not None else MPI.COMM_WORLD
    x = np.ascontiguousarray(np.atleast_2d(np.asarray(x, dtype=np.float64)))
    dim = x.shape[1]
    n_global = comm.allreduce(x.shape[0])
    if volume is None:
        if box is not None:
            bb = np.asarray(box, float)
        else:
            lo = np.min(comm.allgather(x.min(axis=0) if len(x) else np.full(dim, np.inf)), axis=0)
            hi = np.max(comm.allgather(x.max(axis=0) if len(x) else np.full(dim, -np.inf)), axis=0)
            bb = np.stack([lo, hi], axis=1)
        volume = float(np.prod(bb[:, 1] - bb[:, 0])) / max(n_global, 1)
    vol = np.broadcast_to(np.asarray(volume, np.float64), (x.shape[0],)).copy()
    sp = vol ** (1.0 / dim) if spacing is None else np.broadcast_to(np.asarray(spacing, float), vol.shape)
    tags, nrm = boundary_tags, normals
    if box is not None and boundary_tags is None:
        tol = 1e-9 * float(np.min(sp)) if len(sp) else 0.0
        tol = comm.allreduce(tol, op=MPI.MAX)
        tags, nrm = box_boundary(x, np.asarray(box, float), tol)
    return assemble_cloud(comm, x, vol, sp, smoothing_factor, kernel_support, tags, nrm,
                          origin={"layout": "points"})


def create_cell_cloud(
    box: Sequence[Sequence[float]],
    cells: Sequence[int],
    smoothing_factor: float = 1.2,
    kernel_support: float = 2.0,
    comm: Any = None,
    boundary_particles: bool = True,
    boundary_layer: str = "faces",
) -> PointCloud:
    """Particles at the cell centres of a Cartesian grid of ``cells`` cells, plus one particle at
    the centre of every boundary face (section 2.2: particles at cell centres of the grid).

    ``boundary_layer = "mirror"`` replaces the face particles by mirrored ghost cells: the cells of
    the grid extended by as many layers as the kernel support reaches (``kernel_support * f *
    max(spacing)``), at their cell centres outside the box and with the full cell volume; only those
    within the support of some cell centre are kept. Each carries the index of the cell it mirrors
    across the faces it lies beyond (``fields["cell"]``), that cell's centre (``fields["mirror_x"]``)
    and the crossed axes as bits (``fields["mirror_flip"]``, bit ``a`` for axis ``a``); ghosts get
    the side tags of the faces they lie beyond. Their values are not unknowns: the scene runner
    eliminates them with ``u_G = +-u_M + c`` (antisymmetric about a Dirichlet value, symmetric with
    the Neumann flux, see :mod:`meshless_plugin.problems.mirror`), so the system has one unknown per
    cell, as TPFA.

    Cell particles come first, numbered as the grid's cells (x slowest: ``i*ny*nz + j*nz + k``), so
    cell-wise data (SPE10, ``.npy`` arrays) and the reference discretizations (TPFA, MPFA-O) index
    them in the same order; the boundary-face particles follow, side by side (xmin, xmax, ymin, ...).
    Cell particles have the cell volume, face particles half of it; every particle has
    ``h = f * max(spacing)``. ``cloud.fields["cell"]`` is the cell of each particle (the adjacent
    cell for face particles), ``cloud.fields["is_cell"]`` marks the cell particles.
    """
    comm = comm if comm is not None else MPI.COMM_WORLD
    b = np.asarray(box, dtype=np.float64)
    nc = [int(k) for k in cells]
    msg = None
    if b.ndim != 2 or b.shape[1] != 2 or len(nc) != b.shape[0] or any(k < 1 for k in nc):
        msg = f"cells {cells!r} do not fit the box {box!r} (one count >= 1 per direction)"
    elif boundary_layer not in ("faces", "mirror"):
        msg = f"boundary_layer must be 'faces' or 'mirror', got {boundary_layer!r}"
    raise_collectively(comm, msg)
    dim = b.shape[0]
    sp = (b[:, 1] - b[:, 0]) / np.asarray(nc)
    n_cells = int(np.prod(nc))
    parts_x, parts_tag, parts_nrm, parts_cell, parts_vol = [], [], [], [], []
    # global list: cells, then the faces of each side
    ijk = np.array(np.unravel_index(np.arange(n_cells), nc)).T
    parts_x.append(b[:, 0] + (ijk + 0.5) * sp)
    parts_tag.append(np.zeros(n_cells, np.int64))
    parts_nrm.append(np.zeros((n_cells, dim)))
    parts_cell.append(np.arange(n_cells))
    parts_vol.append(np.full(n_cells, float(np.prod(sp))))
    parts_mx, parts_flip = [parts_x[0].copy()], [np.zeros(n_cells, np.int64)]
    mirror = boundary_layer == "mirror"
    if mirror and boundary_particles:
        gx, gtag, gcell, gmx, gflip = _mirror_ghosts(b, nc, sp, kernel_support * smoothing_factor * float(sp.max()))
        parts_x.append(gx)
        parts_tag.append(gtag)
        parts_nrm.append(np.zeros((len(gx), dim)))
        parts_cell.append(gcell)
        parts_vol.append(np.full(len(gx), float(np.prod(sp))))
        parts_mx.append(gmx)
        parts_flip.append(gflip)
    elif boundary_particles:
        for a in range(dim):
            for hi in (0, 1):
                on = ijk[:, a] == (nc[a] - 1 if hi else 0)
                xc = b[:, 0] + (ijk[on] + 0.5) * sp
                xc[:, a] = b[a, hi]
                parts_x.append(xc)
                side = ("xmin", "xmax", "ymin", "ymax", "zmin", "zmax")[2 * a + hi]
                parts_tag.append(np.full(len(xc), side_bit(side)))
                nn = np.zeros((len(xc), dim))
                nn[:, a] = 1.0 if hi else -1.0
                parts_nrm.append(nn)
                parts_cell.append(np.flatnonzero(on))
                parts_vol.append(np.full(len(xc), 0.5 * float(np.prod(sp))))
                parts_mx.append(xc)
                parts_flip.append(np.zeros(len(xc), np.int64))
    X = np.concatenate(parts_x)
    start, stop = ownership_range(len(X), comm)
    sl = slice(start, stop)
    is_cell = np.arange(len(X)) < n_cells
    return assemble_cloud(
        comm, X[sl], np.concatenate(parts_vol)[sl], float(sp.max()), smoothing_factor, kernel_support,
        boundary_tags=np.concatenate(parts_tag)[sl], normals=np.concatenate(parts_nrm)[sl],
        origin={"layout": "cells", "box": b.tolist(), "cells": nc, "n_cells": n_cells, "spacing": sp.tolist(),
                "boundary_layer": boundary_layer if boundary_particles else "none"},
        global_offset=start,
        extra_fields={"cell": np.concatenate(parts_cell)[sl].astype(np.int64), "is_cell": is_cell[sl],
                      "mirror_x": np.concatenate(parts_mx)[sl], "mirror_flip": np.concatenate(parts_flip)[sl]},
    )


def _mirror_ghosts(b, nc, sp, radius):
    """Ghost cells of the grid extended across its faces, within ``radius`` of a cell centre.

    Returns centres, side tags, mirrored cell index (x slowest), mirrored centre, crossed-axis bits.
    Ghosts are numbered in lexicographic order of their extended index (x slowest).
    """
    dim = len(nc)
    depth = [int(np.floor(radius / sp[a] * (1.0 + 1e-12))) for a in range(dim)]
    axes = [np.arange(-depth[a], nc[a] + depth[a]) for a in range(dim)]
    ijk = np.array(np.meshgrid(*axes, indexing="ij")).reshape(dim, -1).T
    n_arr = np.asarray(nc)
    below, above = ijk < 0, ijk >= n_arr
    outside = np.any(below | above, axis=1)
    excess = np.where(below, -ijk, np.where(above, ijk - n_arr + 1, 0)) * sp
    keep = outside & (np.linalg.norm(excess, axis=1) <= radius * (1.0 + 1e-12))
    ijk, below, above = ijk[keep], below[keep], above[keep]
    mir = np.where(below, -1 - ijk, np.where(above, 2 * n_arr - 1 - ijk, ijk))
    x = b[:, 0] + (ijk + 0.5) * sp
    mx = b[:, 0] + (mir + 0.5) * sp
    tags = np.zeros(len(ijk), np.int64)
    flip = np.zeros(len(ijk), np.int64)
    for a in range(dim):
        tags[below[:, a]] |= side_bit(("xmin", "ymin", "zmin")[a])
        tags[above[:, a]] |= side_bit(("xmax", "ymax", "zmax")[a])
        flip[below[:, a] | above[:, a]] |= 1 << a
    cell = np.ravel_multi_index(tuple(mir.T), nc)
    return x, tags, cell.astype(np.int64), mx, flip
