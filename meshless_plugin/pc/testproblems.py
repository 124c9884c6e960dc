r"""Pressure test problems of section 5.4 of [Thesis]_ as distributed PETSc matrices.

Every generator returns a :class:`Problem` (the system scaled by ``mu / K_ref`` so that its
entries are O(1); pressures in Pa): the matrix ``A`` (MPIAIJ), the right-hand side ``b``,
the fine-point coordinates of the owned rows, the cell-wise permeability and integer labels of the
high-permeability structures (islands or fractures, ``-1`` elsewhere) that the physics-based
deflation vectors of section 5.4 need.

The discretisation is a cell-centred two-point flux approximation (TPFA) on a Cartesian grid with
harmonic transmissibilities; cells are numbered lexicographically with ``x`` slowest, and rows are
split by :func:`~meshless_plugin.cloud.ownership_range` (PETSc's contiguous split), so the assembled
system does not depend on the number of ranks.

Problems
--------
- :func:`create_islands_problem`: section 5.4.1, 64 symmetric high-permeability islands,
  Neumann inflow on the left, 50 bar on the right.
- :func:`create_fractured_problem`: section 5.4.2, 30 random fractures of permeability
  ``1e6`` times the matrix, one fracture cell per crossed matrix cell, appended after the matrix
  cells (embedded discrete fractures).
- :func:`create_spe10_problem`: SPE10 model 2, one layer (layer 85 by default) or a box of layers.
- :func:`impes_mobility_sequence`: the total mobility of a two-phase displacement at a sequence of
  times, to build a sequence of pressure matrices with a fixed pattern.

References
----------
.. [Thesis] A. Lukyanov, Meshless numerical methods applied to multiphysics and multiscale
   problems, PhD thesis, TU Delft, 2019.
"""

from __future__ import annotations

import gzip
import logging
import os
from dataclasses import dataclass, field
from typing import Any, Sequence

import numpy as np
import numpy.typing as npt
import scipy.sparse as sp
from mpi4py import MPI
from petsc4py import PETSc

from .._parallel import mat_from_local_csr, ownership_range, raise_collectively

logger = logging.getLogger(__name__)

__all__ = [
    "Problem",
    "BAR",
    "DARCY_M2_PER_MD",
    "assemble_cartesian_tpfa",
    "cell_centres",
    "create_islands_problem",
    "create_fractured_problem",
    "fracture_groups",
    "FRACTURE_CONFIGS",
    "THESIS_FRACTURES",
    "create_spe10_problem",
    "load_spe10_permeability",
    "impes_mobility_sequence",
    "island_labels",
    "mat_from_local_csr",
]

BAR = 1.0e5
DARCY_M2_PER_MD = 9.869233e-16
DAY = 86400.0
SPE10_DIR = os.environ.get("SPE10_DIR", "/work/shared/data/spe10")
SPE10_SHAPE = (60, 220, 85)
SPE10_CELL = (6.096, 3.048, 0.6096)


@dataclass
class Problem:
    """A distributed pressure system ``A p = b`` with what the preconditioners need to know.

    Attributes
    ----------
    A : PETSc.Mat
        System matrix (MPIAIJ), rows split by ``ownership_range``.
    b : PETSc.Vec
        Right-hand side.
    coordinates : (nloc, dim) array
        Coordinates of the owned unknowns (cell centres; fracture-cell midpoints).
    K : (nloc,) array
        Permeability of the owned unknowns (m^2).
    labels : (nloc,) int array
        Structure labels of the owned unknowns (island/fracture id, ``-1`` elsewhere).
    name : str
    shape : tuple
        Grid shape of the matrix cells.
    n_matrix_cells : int
        Global number of matrix (grid) cells; further unknowns are fracture cells.
    """

    A: PETSc.Mat
    b: PETSc.Vec
    coordinates: npt.NDArray[np.float64]
    K: npt.NDArray[np.float64]
    labels: npt.NDArray[np.int64]
    name: str
    shape: tuple[int, ...]
    n_matrix_cells: int
    extra: dict[str, Any] = field(default_factory=dict)

    def destroy(self) -> None:
        """Destroy the PETSc objects (collective)."""
        self.A.destroy()
        self.b.destroy()

    def __enter__(self) -> "Problem":
        return self

    def __exit__(self, *exc: object) -> None:
        self.destroy()

    def __repr__(self) -> str:
        n = self.A.getSize()[0]
        return f"Problem({self.name!r}, shape={self.shape}, N={n}, nnz={int(self.A.getInfo()['nz_used'])})"


def cell_centres(shape: Sequence[int], lengths: Sequence[float], rows: npt.NDArray[np.int64]) -> npt.NDArray[np.float64]:
    """Centres of cells ``rows`` of a Cartesian grid numbered with ``x`` slowest.

    Examples
    --------
    >>> cell_centres((2, 2), (2.0, 2.0), np.arange(4)).tolist()
    [[0.5, 0.5], [0.5, 1.5], [1.5, 0.5], [1.5, 1.5]]
    """
    idx = np.unravel_index(np.asarray(rows), tuple(shape))
    h = np.asarray(lengths, float) / np.asarray(shape)
    return np.stack([(i + 0.5) * h[a] for a, i in enumerate(idx)], axis=1)


def assemble_cartesian_tpfa(
    shape: Sequence[int],
    lengths: Sequence[float],
    K: npt.NDArray[np.float64],
    comm: Any = None,
    *,
    viscosity: float = 1.0e-3,
    dirichlet: dict[str, float] | None = None,
    neumann: dict[str, float] | None = None,
    source: npt.NDArray[np.float64] | None = None,
    extra_connections: tuple[npt.NDArray[np.int64], npt.NDArray[np.int64], npt.NDArray[np.float64]] | None = None,
    n_extra: int = 0,
    return_csr: bool = False,
    scale: float = 1.0,
) -> tuple[PETSc.Mat, PETSc.Vec] | tuple[sp.csr_matrix, npt.NDArray[np.float64]]:
    r"""Cell-centred TPFA for :math:`-\nabla\cdot(K/\mu\,\nabla p) = q` on a Cartesian grid.

    Parameters
    ----------
    shape : (nx, ny[, nz])
    lengths : domain size per direction (m)
    K : (N,) array, the whole grid's cell permeabilities (m^2), x-slowest numbering
    viscosity : Pa s
    dirichlet : side name (``"xmin"``, ``"xmax"``, ...) -> pressure (Pa); half-cell transmissibility
    neumann : side name -> total inflow through that side (m^3/s), split over its faces by area
    source : (N,) volumetric source per cell (m^3/s), optional
    extra_connections : ``(a, b, T)`` two-point connections between any unknowns (global indices,
        each listed once), e.g. fracture-fracture and matrix-fracture transmissibilities
    n_extra : number of unknowns appended after the grid cells (fracture cells)
    return_csr : return the owned rows as scipy CSR and the owned rhs instead of PETSc objects
    scale : both ``A`` and ``b`` are multiplied by it (the solution is unchanged); the generators
        below pass ``mu / K_matrix`` so that the entries are O(1) instead of O(1e-12) in SI units,
        which keeps absolute tolerances (zero pivots, AMG thresholds) meaningful

    Notes
    -----
    The face transmissibility between cells ``a`` and ``b`` is the harmonic average
    ``T = |f| / (mu (dx/2/K_a + dx/2/K_b))``. Sides without a condition are no-flow.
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
    side_names = (("xmin", "xmax"), ("ymin", "ymax"), ("zmin", "zmax"))
    dirichlet = dirichlet or {}
    neumann = neumann or {}
    for a in range(dim):
        area = float(np.prod(np.delete(h, a)))
        for sgn, side in ((-1, side_names[a][0]), (1, side_names[a][1])):
            nb_i = ijk[a] + sgn
            inside = (nb_i >= 0) & (nb_i < shape[a])
            nb = cells + sgn * strides[a]
            Kn = K[np.where(inside, nb, cells)]
            T = area / (viscosity * (0.5 * h[a] / Kc + 0.5 * h[a] / Kn))
            rows_l.append(cells[inside])
            cols_l.append(nb[inside])
            vals_l.append(-T[inside])
            diag[: cells.size][inside] += T[inside]
            bnd = ~inside
            if side in dirichlet:
                Tb = area * Kc[bnd] / (viscosity * 0.5 * h[a])
                diag[: cells.size][bnd] += Tb
                rhs[: cells.size][bnd] += Tb * dirichlet[side]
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


def island_labels(
    shape: Sequence[int], lengths: Sequence[float], n_per_side: int = 8, radius: float = 0.3
) -> npt.NDArray[np.int64]:
    """Labels of the 64 (``n_per_side**2``) circular islands of section 5.4.1, x-slowest order.

    Island centres form a lattice symmetric about the domain centre; ``radius`` is a fraction of the
    lattice spacing. Cells outside every island get ``-1``.

    Examples
    --------
    >>> lab = island_labels((16, 16), (1.0, 1.0), n_per_side=2, radius=0.3)
    >>> sorted(set(lab.tolist()))
    [-1, 0, 1, 2, 3]
    """
    x = cell_centres(shape[:2], lengths[:2], np.arange(int(np.prod(shape[:2]))))
    s = np.asarray(lengths[:2], float) / n_per_side
    ij = np.floor(x / s).astype(np.int64)
    ij = np.minimum(ij, n_per_side - 1)
    centre = (ij + 0.5) * s
    d = np.linalg.norm((x - centre) / s, axis=1)
    return np.where(d < radius, ij[:, 0] * n_per_side + ij[:, 1], -1).astype(np.int64)


def _bc_islands(lengths: Sequence[float]) -> tuple[dict[str, float], dict[str, float]]:
    return {"xmax": 50.0 * BAR}, {"xmin": 5000.0 / DAY}


def create_islands_problem(
    n: int = 100,
    contrast: float = 1.0e6,
    comm: Any = None,
    *,
    k_matrix_md: float = 1.0,
    n_per_side: int = 8,
    radius: float = 0.3,
    mobility: npt.NDArray[np.float64] | None = None,
    discretisation: str = "tpfa",
    **discretisation_options: Any,
) -> Problem:
    """The "islands" problem of section 5.4.1 on an ``n x n`` grid (100 x 100 in the thesis).

    10 x 10 m, 64 islands of permeability ``contrast * k_matrix``, 1 cP, Neumann inflow of
    5000 m^3/day through the left side, 50 bar on the right. ``mobility`` (N,) multiplies ``K``
    (for a sequence of IMPES pressure matrices). ``discretisation`` ``"fem"`` or ``"sph"`` builds
    the same problem with :func:`~meshless_plugin.pc.discretisations.problem_operator` (keyword
    options such as ``fem_cell`` or ``smoothing_factor`` are passed on).
    """
    comm = comm if comm is not None else MPI.COMM_WORLD
    shape, lengths = (n, n), (10.0, 10.0)
    lab = island_labels(shape, lengths, n_per_side, radius)
    K = np.where(lab >= 0, contrast, 1.0) * k_matrix_md * DARCY_M2_PER_MD
    Keff = K if mobility is None else K * mobility
    dir_, neu = _bc_islands(lengths)
    if discretisation != "tpfa" or discretisation_options:
        from .discretisations import problem_operator

        return problem_operator(discretisation, shape, lengths, Keff, (dir_, neu), comm,
                                scale=1.0e-3 / (k_matrix_md * DARCY_M2_PER_MD), labels=lab, K_data=K,
                                name="islands", extra={"contrast": contrast}, **discretisation_options)
    A, b = assemble_cartesian_tpfa(shape, lengths, Keff, comm, dirichlet=dir_, neumann=neu,
                                   scale=1.0e-3 / (k_matrix_md * DARCY_M2_PER_MD))
    r0, r1 = A.getOwnershipRange()
    rows = np.arange(r0, r1)
    return Problem(A, b, cell_centres(shape, lengths, rows), K[rows], lab[rows], "islands", shape, n * n,
                   {"lengths": lengths, "contrast": contrast})


#: fracture lengths (fractions of the domain size) of the generator configurations
FRACTURE_CONFIGS: dict[str, dict[str, float]] = {
    "default": {"min_len": 0.15, "max_len": 0.45},
    "thesis": {"min_len": 0.03, "max_len": 0.10},
}
#: the thesis-like configuration of section 5.4.2 (277 fracture cells for 30 fractures on 100 x 100)
THESIS_FRACTURES: dict[str, Any] = {"n_fractures": 30, "seed": 3, "config": "thesis"}


def _fracture_segments(n_fractures: int, lengths: Sequence[float], seed: int, min_len: float, max_len: float):
    rng = np.random.default_rng(seed)
    L = np.asarray(lengths[:2], float)
    mid = rng.uniform(0.1, 0.9, size=(n_fractures, 2)) * L
    ang = rng.uniform(0.0, np.pi, size=n_fractures)
    ln = rng.uniform(min_len, max_len, size=n_fractures) * L.min()
    d = np.stack([np.cos(ang), np.sin(ang)], axis=1) * (0.5 * ln)[:, None]
    p0 = np.clip(mid - d, 1e-9, L - 1e-9)
    p1 = np.clip(mid + d, 1e-9, L - 1e-9)
    return p0, p1


def create_fractured_problem(
    n: int = 100,
    contrast: float = 1.0e6,
    comm: Any = None,
    *,
    n_fractures: int = 30,
    seed: int = 3,
    k_matrix_md: float = 1.0,
    aperture_fraction: float = 0.01,
    min_len: float | None = None,
    max_len: float | None = None,
    mobility: npt.NDArray[np.float64] | None = None,
    config: str = "default",
) -> Problem:
    """The fractured reservoir of section 5.4.2: ``n_fractures`` random fractures on an ``n x n`` grid.

    Each fracture is a straight segment; every matrix cell it crosses gets one fracture cell
    (appended after the ``n*n`` matrix cells, ordered fracture by fracture). Connections:
    fracture-fracture along a fracture, ``T = K_f a / (mu l)``; matrix-fracture,
    ``T = K_m l / (mu d)`` with the crossing length ``l`` and ``d = h / 4``; fracture cells of
    different fractures in the same matrix cell are connected with ``T = K_f a / (mu h)``.
    ``K_f = contrast * K_m``, aperture ``a = aperture_fraction * h``. Boundary conditions as in the
    islands problem.

    Parameters
    ----------
    min_len, max_len : fracture lengths, uniform in ``[min_len, max_len]`` times the domain size
        (default: from ``config``)
    config : ``"default"`` (lengths 0.15-0.45: 1178 fracture cells on 100 x 100) or ``"thesis"``
        (:data:`THESIS_FRACTURES`, lengths 0.03-0.10: 277 fracture cells on 100 x 100 with the
        default seed, i.e. the 10277 x 10277 matrix of section 5.4.2, and 56 fracture pieces after
        a 10 x 10 grid partition, Fig. 5.6 shows 57)

    ``extra`` holds ``n_fracture_cells``, ``fracture_host_cell`` (the matrix cell of every
    fracture cell), ``fracture_id`` (its fracture) and ``segments``; see :func:`fracture_groups`
    for the fracture pieces of ``Z_db-f``.
    """
    comm = comm if comm is not None else MPI.COMM_WORLD
    if config not in FRACTURE_CONFIGS:
        raise ValueError(f"unknown fractured-problem config {config!r}: use {sorted(FRACTURE_CONFIGS)}")
    min_len = FRACTURE_CONFIGS[config]["min_len"] if min_len is None else min_len
    max_len = FRACTURE_CONFIGS[config]["max_len"] if max_len is None else max_len
    shape, lengths = (n, n), (10.0, 10.0)
    mu = 1.0e-3
    h = lengths[0] / n
    Km = k_matrix_md * DARCY_M2_PER_MD
    Kf = contrast * Km
    a = aperture_fraction * h
    p0, p1 = _fracture_segments(n_fractures, lengths, seed, min_len, max_len)
    fr_cell, fr_id, fr_len, fr_mid = [], [], [], []
    for f in range(n_fractures):  # loop over the 30 fractures, vectorised along each one
        seg = p1[f] - p0[f]
        L = float(np.linalg.norm(seg))
        ns = max(int(np.ceil(L / h * 40)), 2)
        t = (np.arange(ns) + 0.5) / ns
        pts = p0[f] + t[:, None] * seg
        ij = np.minimum((pts / h).astype(np.int64), n - 1)
        cell = ij[:, 0] * n + ij[:, 1]
        change = np.r_[True, cell[1:] != cell[:-1]]
        start = np.flatnonzero(change)
        counts = np.diff(np.r_[start, ns])
        fr_cell.append(cell[start])
        fr_id.append(np.full(start.size, f))
        fr_len.append(counts * L / ns)
        fr_mid.append(np.add.reduceat(pts, start, axis=0) / counts[:, None])
    fr_cell = np.concatenate(fr_cell)
    fr_id = np.concatenate(fr_id)
    fr_len = np.concatenate(fr_len)
    fr_mid = np.concatenate(fr_mid)
    nf = fr_cell.size
    ncell = n * n
    gidx = ncell + np.arange(nf)
    # fracture-fracture along each fracture
    same = fr_id[1:] == fr_id[:-1]
    la, lb = fr_len[:-1][same], fr_len[1:][same]
    T_ff = Kf * a / (mu * 0.5 * (la + lb))
    ea = [gidx[:-1][same]]
    eb = [gidx[1:][same]]
    eT = [T_ff]
    # matrix-fracture
    ea.append(fr_cell)
    eb.append(gidx)
    eT.append(Km * fr_len / (mu * 0.25 * h))
    # fracture-fracture intersections: fracture cells of different fractures in one matrix cell
    order = np.argsort(fr_cell, kind="stable")
    sc = fr_cell[order]
    pair = np.flatnonzero(sc[1:] == sc[:-1])
    fa, fb = order[pair], order[pair + 1]
    diff = fr_id[fa] != fr_id[fb]
    ea.append(gidx[fa[diff]])
    eb.append(gidx[fb[diff]])
    eT.append(np.full(int(diff.sum()), Kf * a / (mu * h)))
    K = np.full(ncell, Km)
    mob = np.ones(ncell + nf) if mobility is None else np.asarray(mobility, float)
    Kgrid = K * mob[:ncell]
    conn = (np.concatenate(ea), np.concatenate(eb), np.concatenate(eT))
    mob_e = np.sqrt(mob[conn[0]] * mob[conn[1]])
    conn = (conn[0], conn[1], conn[2] * mob_e)
    dir_, neu = _bc_islands(lengths)
    A, b = assemble_cartesian_tpfa(shape, lengths, Kgrid, comm, viscosity=mu, dirichlet=dir_, neumann=neu,
                                   extra_connections=conn, n_extra=nf, scale=mu / Km)
    r0, r1 = A.getOwnershipRange()
    rows = np.arange(r0, r1)
    allx = np.concatenate([cell_centres(shape, lengths, np.arange(ncell)), fr_mid])
    allK = np.concatenate([K, np.full(nf, Kf)])
    lab = np.concatenate([np.full(ncell, -1), fr_id])
    return Problem(A, b, allx[rows], allK[rows], lab[rows].astype(np.int64), "fractures", shape, ncell,
                   {"lengths": lengths, "contrast": contrast, "n_fracture_cells": nf,
                    "fracture_host_cell": fr_cell, "fracture_id": fr_id, "segments": (p0, p1),
                    "config": config})


def fracture_groups(
    problem: Problem,
    parts: npt.NDArray[np.int64] | None = None,
    n_groups: int | str | None = None,
) -> npt.NDArray[np.int64]:
    """Groups of fracture cells for the fracture-based deflation ``Z_db-f`` of section 5.4.2.

    A *piece* is the part of one fracture inside one grid subdomain (``parts``: the subdomain of
    every owned unknown, fracture cells included; with a partition aligned with the cells, e.g.
    ``m x m`` boxes of the domain, a fracture cell, whose midpoint lies in its host cell, gets the
    subdomain of its host cell). The groups are

    - ``n_groups=None``: the pieces themselves (Fig. 5.6: 57 fracture subdomains with 100 grid
      subdomains);
    - ``n_groups="fractures"``: one group per fracture (``parts`` ignored), as ``Z_1``;
    - an integer: the pieces merged into ``n_groups`` sets by Ward clustering of the piece
      centroids (every piece stays whole; fewer groups if there are fewer pieces).

    Returns the group of every owned unknown, ``-1`` on matrix cells; the labels are ``0..f-1`` and
    the same for any number of ranks (the clustering is done redundantly on every rank on the
    gathered piece centroids).
    """
    from scipy.cluster.hierarchy import fcluster, linkage

    comm = problem.A.getComm().tompi4py()
    fid = problem.labels
    frac = fid >= 0
    out = np.full(fid.size, -1, dtype=np.int64)
    if n_groups == "fractures":
        out[frac] = fid[frac]
        return out
    raise_collectively(comm, None if parts is not None else "fracture_groups: pieces need the grid parts")
    parts = np.asarray(parts, np.int64)
    raise_collectively(
        comm,
        None if parts.size == fid.size else f"parts has {parts.size} labels for {fid.size} owned unknowns",
    )
    n_parts = int(comm.allreduce(int(parts.max()) + 1 if parts.size else 0, op=MPI.MAX))
    key = fid[frac] * n_parts + parts[frac]
    keys = np.unique(np.concatenate(comm.allgather(np.unique(key))))
    piece = np.searchsorted(keys, key)
    npc = keys.size
    if n_groups is None or int(n_groups) >= npc:
        out[frac] = piece
        return out
    X = problem.coordinates[frac]
    s = np.zeros((npc, X.shape[1]))
    np.add.at(s, piece, X)
    c = np.bincount(piece, minlength=npc).astype(float)
    s = comm.allreduce(s, op=MPI.SUM)
    c = comm.allreduce(c, op=MPI.SUM)
    tree = linkage(s / c[:, None], method="ward")
    cluster = fcluster(tree, int(n_groups), criterion="maxclust") - 1
    _, cluster = np.unique(cluster, return_inverse=True)
    out[frac] = cluster[piece]
    return out


def load_spe10_permeability(layers: Sequence[int] | int = 85, directory: str = SPE10_DIR) -> npt.NDArray[np.float64]:
    """SPE10 model 2 ``kx`` (mD) of the given 1-based layers as a (60, 220, nl) array ``[i, j, k]``."""
    layers = [layers] if isinstance(layers, int) else list(layers)
    out = np.empty((SPE10_SHAPE[0], SPE10_SHAPE[1], len(layers)))
    for c, k in enumerate(layers):
        path = os.path.join(directory, "layers", f"layer_{k:02d}.csv.gz")
        with gzip.open(path, "rt") as fh:
            data = np.loadtxt(fh, delimiter=",")
        out[:, :, c] = data[:, 0].reshape(SPE10_SHAPE[1], SPE10_SHAPE[0]).T  # row r = i + 60 j
    return out


def create_spe10_problem(
    layers: Sequence[int] | int = 85,
    comm: Any = None,
    *,
    mobility: npt.NDArray[np.float64] | None = None,
    directory: str = SPE10_DIR,
    kx: npt.NDArray[np.float64] | None = None,
    discretisation: str = "tpfa",
    **discretisation_options: Any,
) -> Problem:
    """SPE10 model 2 pressure system on one layer (2D, 60 x 220) or several layers (3D).

    Boundary conditions as in section 5.4.1 (inflow 5000 m^3/day on ``xmin``, 50 bar on ``xmax``),
    1 cP; the permeability is ``kx`` (isotropic, as ``kx = ky``; ``kz`` is used in 3D).
    ``kx`` may be passed in (an ``(60, 220, nl)`` array in mD) to skip reading the files.
    ``discretisation`` ``"fem"`` or ``"sph"``: as in :func:`create_islands_problem`.
    """
    comm = comm if comm is not None else MPI.COMM_WORLD
    single = isinstance(layers, int)
    if kx is None:
        kx = load_spe10_permeability(layers, directory)
    if single or kx.shape[2] == 1:
        shape = SPE10_SHAPE[:2]
        lengths = (SPE10_SHAPE[0] * SPE10_CELL[0], SPE10_SHAPE[1] * SPE10_CELL[1])
        K = kx[:, :, 0].ravel() * DARCY_M2_PER_MD
    else:
        shape = (SPE10_SHAPE[0], SPE10_SHAPE[1], kx.shape[2])
        lengths = tuple(s * c for s, c in zip(shape, SPE10_CELL))
        K = kx.ravel() * DARCY_M2_PER_MD
    Keff = K if mobility is None else K * mobility
    dir_, neu = _bc_islands(lengths)
    if discretisation != "tpfa" or discretisation_options:
        from .discretisations import problem_operator

        return problem_operator(discretisation, shape, lengths, Keff, (dir_, neu), comm,
                                scale=1.0e-3 / DARCY_M2_PER_MD, K_data=K, name="spe10",
                                labels=np.where(K > 10 * np.exp(np.log(K).mean()), 0, -1),
                                **discretisation_options)
    A, b = assemble_cartesian_tpfa(shape, lengths, Keff, comm, dirichlet=dir_, neumann=neu,
                                   scale=1.0e-3 / DARCY_M2_PER_MD)
    r0, r1 = A.getOwnershipRange()
    rows = np.arange(r0, r1)
    lab = np.where(K[rows] > 10 * np.exp(np.log(K).mean()), 0, -1).astype(np.int64)
    return Problem(A, b, cell_centres(shape, lengths, rows), K[rows], lab, "spe10", tuple(shape), K.size,
                   {"lengths": lengths})


def impes_mobility_sequence(
    x: npt.NDArray[np.float64],
    n_steps: int = 20,
    *,
    length: float | None = None,
    mu_w: float = 1.0e-3,
    mu_o: float = 5.0e-3,
    front_width: float = 0.05,
) -> list[npt.NDArray[np.float64]]:
    r"""Relative total mobility :math:`\mu_w \lambda_t(S_w)` at ``n_steps`` times of a water flood.

    A saturation front moves from ``x = 0`` to ``x = length`` at constant speed (a prescribed
    front rather than a transport solve); ``S_w`` goes from 1 behind the front to 0 ahead of it over
    ``front_width * length``; quadratic Corey relative permeabilities; water viscosity ``mu_w``, oil
    ``mu_o``. Multiplying ``K`` by these gives the sequence of pressure matrices of an IMPES
    simulation: fixed sparsity pattern, coefficients changing by up to ``mu_o/mu_w`` between
    swept and unswept cells.

    Examples
    --------
    >>> m = impes_mobility_sequence(np.array([[0.0], [1.0]]), 2, length=1.0)
    >>> [round(float(v), 2) for v in m[0]], [round(float(v), 2) for v in m[1]]
    ([0.2, 0.2], [1.0, 0.17])
    """
    x0 = np.asarray(x)[:, 0]
    L = float(length if length is not None else x0.max())
    out = []
    for s in range(n_steps):
        xf = L * s / max(n_steps - 1, 1) * 0.9 + (0.05 * L if s else -L)
        Sw = 0.5 * (1.0 - np.tanh((x0 - xf) / (front_width * L)))
        lam = Sw**2 / mu_w + (1.0 - Sw) ** 2 / mu_o
        out.append(lam * mu_w)
    return out
