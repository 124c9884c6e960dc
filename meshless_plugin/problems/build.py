"""What every method's run of a scene builds from it (the point cloud, the gmsh mesh, the exact solution,
the boundary data) and what it gives back (:class:`SceneResult`); shared by :mod:`.runner` and
:mod:`.reference_runner`."""

from __future__ import annotations

import resource
import time
from dataclasses import dataclass
from typing import Any, Callable

import numpy as np
import numpy.typing as npt
from mpi4py import MPI

from ..cloud import PointCloud, create_box_cloud, create_cell_cloud
from ..kernels import get_kernel
from .exact import SERIES, ExactSolution, expression_function, expression_solution
from .permeability import is_cellwise
from .scene import Scene, SceneError, gmsh_path

__all__ = ["SceneResult", "finish_record", "build_cloud", "gmsh_mesh", "exact_solution_of", "boundary_functions",
           "scene_field"]


@dataclass
class SceneResult:
    """The outcome of :func:`~.runner.run_scene`, for every method.

    Attributes
    ----------
    record : dict
        The JSON-ready result record (keys in :mod:`.runner`).
    cloud : PointCloud or None
        The particles (meshless runs; ``None`` for the reference methods).
    solution : (n_owned,) array or None
        The solution at the owned unknowns (particles, cells or dofs; ``None`` for task ``operator``).
    points, weights : arrays or None
        Coordinates and control volumes of the owned unknowns (what the errors are measured with).
    cell_ids, cell_values : arrays or None
        Global cell indices and solution values of the owned grid cells (cell layouts and references),
        for comparisons cell by cell.
    """

    record: dict[str, Any]
    cloud: PointCloud | None = None
    solution: npt.NDArray[np.float64] | None = None
    points: npt.NDArray[np.float64] | None = None
    weights: npt.NDArray[np.float64] | None = None
    cell_ids: npt.NDArray[np.int64] | None = None
    cell_values: npt.NDArray[np.float64] | None = None


def finish_record(rec: dict[str, Any], comm: Any, times: dict[str, float], t_start: float,
                  diagnostics: dict[str, Any]) -> dict[str, Any]:
    """Total and wall time (max over ranks), peak memory and diagnostics: the common record tail of
    every method. ``times`` holds the timed steps; ``total`` is their sum (what the method costs: not
    the exact solution or the error evaluation), ``wall`` the time since ``t_start``."""
    steps = ("cloud", "coefficient", "assemble", "rhs", "setup", "solve")
    # each step's time is its maximum over the ranks; total = what the method costs, the sum of the
    # steps (not the exact solution or the error evaluation), so the steps add up to it on any rank count
    t = {k: float(comm.allreduce(float(times.get(k, 0.0)), op=MPI.MAX)) for k in steps}
    t["total"] = sum(t[k] for k in steps)
    t["wall"] = float(comm.allreduce(time.perf_counter() - t_start, op=MPI.MAX))
    rec["times"] = t
    peak = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss * 1024.0
    rec["memory"] = {"peak_rss_bytes_max_rank": float(comm.allreduce(peak, op=MPI.MAX))}
    rec["diagnostics"] = diagnostics
    return rec


def build_cloud(scene: Scene, comm: Any) -> PointCloud:
    """The point cloud of a scene's ``[domain]`` and ``[particles]``."""
    p = scene.particles
    support = get_kernel(scene.method["kernel"]).support
    if scene.is_gmsh:
        from ..cloud import create_cloud_from_mesh

        mesh = gmsh_mesh(scene, comm)[0]
        return create_cloud_from_mesh(mesh, "vertices", smoothing_factor=float(p["smoothing_factor"]),
                                      kernel_support=support)
    if p["layout"] == "cells":
        return create_cell_cloud(scene.domain["box"], p["n"], smoothing_factor=float(p["smoothing_factor"]),
                                 kernel_support=support, comm=comm,
                                 boundary_layer=p.get("boundary_layer", "faces"))
    return create_box_cloud(scene.domain["box"], p["n"], smoothing_factor=float(p["smoothing_factor"]),
                            perturbation=float(p["perturbation"]), seed=int(p["seed"]),
                            kernel_support=support, comm=comm, rotation=np.deg2rad(float(p["rotation"])))


def gmsh_mesh(scene: Scene, comm: Any):
    """``(mesh, cell_tags, facet_tags)`` of a gmsh scene (meshed with ``[domain] mesh_size``)."""
    from ..reference.geometry import load_gmsh_mesh

    ms = scene.domain.get("mesh_size")
    return load_gmsh_mesh(gmsh_path(scene), comm, dim=scene.dim, mesh_size=float(ms) if ms else None)


def exact_solution_of(scene: Scene) -> ExactSolution | None:
    """The scene's exact solution, with symbolic gradient and source for expressions."""
    sol = scene.exact.get("solution")
    if sol is None:
        return None
    if sol in SERIES:
        box = np.asarray(scene.domain["box"], float)
        kw = {"L": box[0, 1] - box[0, 0], "H": box[1, 1] - box[1, 0], "origin": tuple(box[:, 0])}
        if "psi" in scene.exact:
            kw["psi"] = tuple(scene.exact["psi"])
        return SERIES[sol](**kw)
    perm = scene.physics["permeability"]
    if is_cellwise(perm):
        raise SceneError("[exact] solution: an exact solution needs an analytic [physics] permeability, "
                         f"not {perm!r}")
    return expression_solution(sol, scene.dim, mobility=perm)


def scene_field(value: Any, key: str, dim: int) -> Callable:
    """A scene's number or expression as a function of points ``(n, dim)`` (``SceneError`` names ``key``)."""
    try:
        return expression_function(value, key, dim)
    except ValueError as err:
        raise SceneError(str(err)) from None


def boundary_functions(scene: Scene, exact: ExactSolution | None) -> tuple[Callable | None, Callable | None,
                                                                            Callable | None]:
    """``(g_D(x), g_N(x, normal), q(x))`` of a scene: its ``[boundary]`` values and ``[physics] source``,
    else the exact solution's value, flux and source (``None`` where neither gives one)."""
    b = scene.boundary
    dim = scene.dim
    gD = None
    if "dirichlet_value" in b:
        gD = scene_field(b["dirichlet_value"], "[boundary] dirichlet_value", dim)
    elif exact is not None:
        gD = exact.dirichlet if exact.dirichlet is not None else exact.u
    gN = None
    if "neumann_value" in b:
        fN = scene_field(b["neumann_value"], "[boundary] neumann_value", dim)

        def gN(x, normal):
            return np.broadcast_to(np.asarray(fN(x), float), (len(x),))
    elif exact is not None and exact.flux is not None:
        gN = exact.flux
    src = scene.physics.get("source")
    if src is not None:
        q = scene_field(src, "[physics] source", dim)
    else:
        q = exact.source if exact is not None and exact.source is not None else None
    return gD, gN, q
