"""The maximum-principle diagnostics of a scene's solution (shared by :mod:`.runner` and
:mod:`.reference_runner`): for a source-free box scene (q = 0) with Dirichlet data and no inflow
through its Neumann sides, the unknowns outside the range of the Dirichlet data
(:func:`~meshless_plugin.operators.diagnostics.data_range_diagnostics`). The data range is taken
from the Dirichlet function sampled on the Dirichlet sides of the box (the same points for every
method, so meshless and reference records compare)."""

from __future__ import annotations

from typing import Any

import numpy as np
import numpy.typing as npt

from ..operators.diagnostics import data_range_diagnostics
from .build import boundary_functions
from .exact import ExactSolution
from .scene import SIDES, Scene

__all__ = ["side_points", "data_range_of"]

#: sample points along each direction of a side (2D: a segment, 3D: a square)
N_SAMPLES = {2: 1025, 3: 129}


def side_points(box: npt.ArrayLike, side: str, n: int) -> tuple[npt.NDArray[np.float64], npt.NDArray[np.float64]]:
    """``(points, outward normals)`` of an ``n``-point (per direction) lattice on one side of a box."""
    box = np.asarray(box, float)
    dim = len(box)
    i = SIDES.index(side)
    axis, end = divmod(i, 2)
    axes = [np.linspace(box[a, 0], box[a, 1], n) if a != axis else np.array([box[a, end]]) for a in range(dim)]
    pts = np.stack([g.ravel() for g in np.meshgrid(*axes, indexing="ij")], axis=1)
    normal = np.zeros_like(pts)
    normal[:, axis] = 1.0 if end else -1.0
    return pts, normal


def _zero(v: Any, n: int) -> bool:
    return bool(np.all(np.broadcast_to(np.asarray(v, float), (n,)) == 0.0))


def data_range_of(scene: Scene, exact: ExactSolution | None, comm: Any, u: npt.ArrayLike) -> dict[str, Any]:
    """The data-range diagnostics of the solution ``u`` (this rank's unknowns) of a source-free box
    scene; ``{}`` where the maximum principle does not bound the solution by the Dirichlet data (a
    source, a Neumann inflow, no Dirichlet side, a gmsh scene, task ``operator``). Collective."""
    b = scene.boundary
    if scene.task != "solve" or scene.is_gmsh or not b["dirichlet"]:
        return {}
    gD, gN, q = boundary_functions(scene, exact)
    if gD is None:
        return {}
    box = np.asarray(scene.domain["box"], float)
    dim = len(box)
    n = N_SAMPLES.get(dim, 65)
    if q is not None:
        axes = [np.linspace(lo, hi, 17) for lo, hi in box]
        inner = np.stack([g.ravel() for g in np.meshgrid(*axes, indexing="ij")], axis=1)
        if not _zero(q(inner), len(inner)):
            return {}
    for s in b["neumann"]:
        if s in b["dirichlet"]:
            continue
        if gN is None:
            return {}
        pts, nor = side_points(box, s, n)
        if not _zero(gN(pts, nor), len(pts)):
            return {}
    vals = [np.broadcast_to(np.asarray(gD(p), float), (len(p),)) for p in
            (side_points(box, s, n)[0] for s in b["dirichlet"])]
    return data_range_diagnostics(comm, u, np.concatenate(vals))
