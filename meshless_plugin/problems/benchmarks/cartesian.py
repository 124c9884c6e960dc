r"""The pressure test problems of section 5.4 of [Thesis]_ on Cartesian grids, as distributed PETSc matrices.

Every generator returns a :class:`~meshless_plugin.problems.benchmarks.problem.Problem` (the system
scaled by ``mu / K_ref`` so that its entries are O(1); pressures in Pa): the matrix ``A`` (MPIAIJ), the
right-hand side ``b``, the coordinates of the owned unknowns, the permeability and the integer labels of
the high-permeability structures (islands or fractures, ``-1`` elsewhere) that the physics-based
deflation vectors of section 5.4 need. The preconditioners of :mod:`meshless_plugin.pc` take these
arrays; they never see the generators.

The default discretisation is the cell-centred two-point flux approximation
(:func:`~meshless_plugin.reference.tpfa.assemble_cartesian_tpfa`, Eqs. (4.4)-(4.5)); cells are numbered
lexicographically with ``x`` slowest and rows split by PETSc's contiguous split, so the assembled system
does not depend on the number of ranks. The islands and SPE10 problems also come as FEM or meshless
(M-SPH) systems, see :mod:`.discretisations`.

Problems
--------
- :func:`create_islands_problem`: section 5.4.1, 64 symmetric high-permeability islands,
  Neumann inflow on the left, 50 bar on the right.
- :func:`create_fractured_problem`: section 5.4.2, 30 random fractures of permeability
  ``1e6`` times the matrix, one fracture cell per crossed matrix cell, appended after the matrix
  cells (embedded discrete fractures).
- :func:`create_spe10_problem`: SPE10 model 2, one layer (layer 85 by default, shipped with the
  package) or a box of layers (read by :mod:`meshless_plugin.io.spe10`: the full field needs
  ``MESHLESS_SPE10_PATH``).
- :func:`impes_mobility_sequence`: the total mobility of a two-phase displacement at a sequence of
  times, to build a sequence of pressure matrices with a fixed pattern.

References
----------
.. [Thesis] A. Lukyanov, Meshless numerical methods applied to multiphysics and multiscale
   problems, PhD thesis, TU Delft, 2019.
"""

from __future__ import annotations

import os
from collections.abc import Sequence
from typing import Any

import numpy as np
import numpy.typing as npt
from mpi4py import MPI

from ..._parallel import raise_collectively
from ...io.spe10 import MILLIDARCY, SPE10_CELL_SIZE_M, SPE10_SHAPE, load_spe10_layer
from ...reference.tpfa import assemble_cartesian_tpfa
from .discretisations import problem_operator
from .problem import Problem, cell_centres, section_54_bc

__all__ = [
    "FRACTURE_CONFIGS",
    "THESIS_FRACTURES",
    "create_fractured_problem",
    "create_islands_problem",
    "create_spe10_problem",
    "fracture_groups",
    "impes_mobility_sequence",
    "island_labels",
    "spe10_kx",
]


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
    the same problem with :func:`~meshless_plugin.problems.benchmarks.discretisations.problem_operator` (keyword
    options such as ``fem_cell`` or ``smoothing_factor`` are passed on).
    """
    comm = comm if comm is not None else MPI.COMM_WORLD
    shape, lengths = (n, n), (10.0, 10.0)
    lab = island_labels(shape, lengths, n_per_side, radius)
    K = np.where(lab >= 0, contrast, 1.0) * k_matrix_md * MILLIDARCY
    Keff = K if mobility is None else K * mobility
    return problem_operator(discretisation, shape, lengths, Keff, section_54_bc(), comm,
                            scale=1.0e-3 / (k_matrix_md * MILLIDARCY), labels=lab, K_data=K,
                            name="islands", extra={"contrast": contrast}, **discretisation_options)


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
    Km = k_matrix_md * MILLIDARCY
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
    dir_, neu = section_54_bc()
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


def spe10_kx(layers: Sequence[int] | int = 85, path: str | os.PathLike[str] | None = None) -> npt.NDArray[np.float64]:
    """SPE10 model 2 ``kx`` (mD) of the given 1-based layers as a ``(60, 220, nl)`` array ``[i, j, k]``.

    Read with :func:`meshless_plugin.io.spe10.load_spe10_layer`: layer 85 is shipped with the package,
    the others need ``MESHLESS_SPE10_PATH`` (or ``path``) pointing to the full data set.

    Examples
    --------
    >>> spe10_kx(85).shape
    (60, 220, 1)
    """
    layers = [layers] if isinstance(layers, (int, np.integer)) else list(layers)
    out = np.empty((SPE10_SHAPE[0], SPE10_SHAPE[1], len(layers)))
    for c, k in enumerate(layers):
        out[:, :, c] = load_spe10_layer(k, path)[:, :, 0]
    return out


def create_spe10_problem(
    layers: Sequence[int] | int = 85,
    comm: Any = None,
    *,
    mobility: npt.NDArray[np.float64] | None = None,
    path: str | os.PathLike[str] | None = None,
    kx: npt.NDArray[np.float64] | None = None,
    discretisation: str = "tpfa",
    **discretisation_options: Any,
) -> Problem:
    """SPE10 model 2 pressure system on one layer (2D, 60 x 220) or several layers (3D).

    Boundary conditions as in section 5.4.1 (inflow 5000 m^3/day on ``xmin``, 50 bar on ``xmax``),
    1 cP; the permeability is ``kx``, isotropic (``kx = ky`` in SPE10; ``kz`` is not used).
    ``kx`` may be passed in (an ``(60, 220, nl)`` array in mD) to skip reading the files; otherwise
    :func:`spe10_kx` reads ``layers`` (from ``path``, ``MESHLESS_SPE10_PATH`` or the shipped
    layer 85). ``discretisation`` ``"fem"`` or ``"sph"``: as in :func:`create_islands_problem`.
    The labels mark the cells with ``K`` above 10 times the geometric mean (the channels).
    """
    comm = comm if comm is not None else MPI.COMM_WORLD
    single = isinstance(layers, (int, np.integer))
    if kx is None:
        kx = spe10_kx(layers, path)
    if single or kx.shape[2] == 1:
        shape = SPE10_SHAPE[:2]
        lengths = (SPE10_SHAPE[0] * SPE10_CELL_SIZE_M[0], SPE10_SHAPE[1] * SPE10_CELL_SIZE_M[1])
        K = kx[:, :, 0].ravel() * MILLIDARCY
    else:
        shape = (SPE10_SHAPE[0], SPE10_SHAPE[1], kx.shape[2])
        lengths = tuple(s * c for s, c in zip(shape, SPE10_CELL_SIZE_M))
        K = kx.ravel() * MILLIDARCY
    Keff = K if mobility is None else K * mobility
    labels = np.where(K > 10 * np.exp(np.log(K).mean()), 0, -1).astype(np.int64)
    return problem_operator(discretisation, shape, lengths, Keff, section_54_bc(), comm,
                            scale=1.0e-3 / MILLIDARCY, K_data=K, name="spe10", labels=labels,
                            **discretisation_options)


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
