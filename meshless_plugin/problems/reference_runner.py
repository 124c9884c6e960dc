"""Scenes solved by the reference discretizations (TPFA, MPFA-O, FEM P1/P2, RT/DG0).

Geometry: for ``layout = "cells"`` the grid has ``n`` cells per direction; for the lattice layouts
(``"grid"``/``"perturbed"``) it has ``n - 1`` cells, so that the mesh vertices are the lattice
particles and FEM P1 has as many unknowns as the meshless schemes. Errors are Eq. (4.81) at the cell
centres (TPFA, MPFA-O, RT) or at the dofs (P1/P2). The record has the keys of the meshless runs.
"""

from __future__ import annotations

import resource
import time
from typing import Any

import numpy as np
from mpi4py import MPI

from .exact import SERIES
from .permeability import cell_array, is_cellwise
from .scene import Scene, SceneError

__all__ = ["run_reference_scene", "reference_grid_shape"]


def reference_grid_shape(scene: Scene) -> list[int]:
    n = [int(k) for k in scene.particles["n"]]
    return n if scene.particles["layout"] == "cells" else [k - 1 for k in n]


def _finish(rec, comm, scene, exact, points, values, weights) -> dict[str, Any]:
    """Errors (Eq. (4.81)) against the exact solution, total time, memory; the common record tail."""
    if exact is not None:
        ue = exact.u(points[:, : scene.dim])
        rel, l2, mx = _rel_l2(comm, weights, values, ue)
        rec["error"] = {"l2_rel": rel, "l2": l2, "max_abs": mx}
    rec["times"]["total"] = sum(rec["times"].values())
    rec["times"] = {k: float(comm.allreduce(v, op=MPI.MAX)) for k, v in rec["times"].items()}
    peak = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss * 1024.0
    rec["memory"] = {"peak_rss_bytes_max_rank": float(comm.allreduce(peak, op=MPI.MAX))}
    rec["diagnostics"] = {}
    rec["_points"] = points
    rec["_solution"] = values
    return rec


def _rel_l2(comm, vol, uh, ue) -> tuple[float, float, float]:
    e = uh - ue
    den = comm.allreduce(float(np.sum(vol)))
    zero = comm.allreduce(int(np.sum(np.abs(ue) <= 1e-300)))
    if zero:
        rel = np.sqrt(comm.allreduce(float(np.sum(vol * e * e)))) / max(
            np.sqrt(comm.allreduce(float(np.sum(vol * ue * ue)))), 1e-300)
    else:
        rel = np.sqrt(comm.allreduce(float(np.sum(vol * (e / ue) ** 2))) / den)
    l2 = np.sqrt(comm.allreduce(float(np.sum(vol * e * e))) / den)
    mx = comm.allreduce(float(np.max(np.abs(e))) if len(e) else 0.0, op=MPI.MAX)
    return float(rel), float(l2), float(mx)


def _permeability(scene: Scene, centres: np.ndarray) -> Any:
    from .exact import expression_function

    spec = scene.physics["permeability"]
    dim = scene.dim
    if is_cellwise(spec):
        flat = cell_array(spec, scene)
        return flat if flat.ndim != 2 else flat[:, :dim]
    if isinstance(spec, list):
        n = len(centres)
        K = np.zeros((n, dim, dim))
        if all(isinstance(r, list) for r in spec):
            for a in range(dim):
                for b in range(dim):
                    K[:, a, b] = expression_function(spec[a][b], "[physics] permeability", dim)(centres)
        else:
            for a in range(dim):
                K[:, a, a] = expression_function(spec[a], "[physics] permeability", dim)(centres)
        return K
    return expression_function(spec, "[physics] permeability", dim)(centres)


def _ufl_permeability(scene: Scene, mesh: Any) -> Any:
    """The scene's analytic permeability as a UFL expression (exact K for the FEM references)."""
    import sympy as sp
    import ufl

    from .exact import _sympify

    spec = scene.physics["permeability"]
    dim = scene.dim
    X = ufl.SpatialCoordinate(mesh)
    mods = [{"sin": ufl.sin, "cos": ufl.cos, "tan": ufl.tan, "exp": ufl.exp, "log": ufl.ln, "sqrt": ufl.sqrt,
             "sinh": ufl.sinh, "cosh": ufl.cosh, "tanh": ufl.tanh, "atan": ufl.atan, "Abs": abs, "pi": np.pi}]
    args = [X[a] if a < dim else 0.0 for a in range(3)]

    def conv(v: Any) -> Any:
        if isinstance(v, (int, float)):
            return float(v)
        e, syms = _sympify(v, "[physics] permeability")
        if e.free_symbols == set():
            return float(e)
        return sp.lambdify(syms, e, modules=mods)(*args)

    if isinstance(spec, list):
        if all(isinstance(r, list) for r in spec):
            return ufl.as_matrix([[conv(spec[a][b]) for b in range(dim)] for a in range(dim)])
        return ufl.as_matrix([[conv(spec[a]) if a == b else 0.0 for b in range(dim)] for a in range(dim)])
    return conv(spec) * ufl.Identity(dim)


def _bc(scene: Scene, exact):
    from .exact import expression_function

    b = scene.boundary
    dim = scene.dim
    if "dirichlet_value" in b:
        gD = expression_function(b["dirichlet_value"], "[boundary] dirichlet_value", dim)
    else:
        gD = exact.dirichlet if exact.dirichlet is not None else exact.u
    if "neumann_value" in b:
        fN = expression_function(b["neumann_value"], "[boundary] neumann_value", dim)
        gN = lambda x, n: fN(x)  # noqa: E731
    else:
        gN = exact.flux if exact is not None else None
    dirichlet = {s: gD for s in b["dirichlet"]}
    neumann = {s: gN for s in b["neumann"] if s not in b["dirichlet"]}
    return dirichlet, neumann


def run_reference_scene(scene: Scene, comm: Any = None, prefix: str = "scene_") -> dict[str, Any]:
    """Solve a scene with the reference method named in ``[method] scheme``."""
    from .runner import exact_solution_of

    comm = comm if comm is not None else MPI.COMM_WORLD
    scheme = scene.method["scheme"]
    if scene.task != "solve":
        raise SceneError(f"[method] scheme = {scheme!r} supports task = 'solve' only")
    if scene.particles["layout"] == "perturbed":
        raise SceneError(f"[method] scheme = {scheme!r} needs a grid: use layout 'grid' or 'cells'")
    if scene.is_gmsh:
        return _run_on_gmsh_mesh(scene, comm, prefix)
    from ..reference.grids import create_cartesian_grid

    t0 = time.perf_counter()
    shape = reference_grid_shape(scene)
    grid = create_cartesian_grid(scene.domain["box"], shape)
    exact = exact_solution_of(scene) if "solution" in scene.exact else None
    dirichlet, neumann = _bc(scene, exact)
    source = scene.physics.get("source")
    if source is not None:
        from .exact import expression_function

        src = expression_function(source, "[physics] source", scene.dim)
    else:
        src = exact.source if exact is not None and exact.source is not None else None
    options = dict(scene.solver) if scene.solver else None
    rec: dict[str, Any] = {"scene": scene.name, "task": scene.task,
                           "method": {"scheme": scheme, "grid": shape, "layout": scene.particles["layout"]},
                           "n_ranks": comm.size}
    if scheme in ("tpfa", "mpfa-o"):
        from ..reference.solve import solve_system

        K = _permeability(scene, grid.cell_centres)
        t1 = time.perf_counter()
        if scheme == "tpfa":
            from ..reference.tpfa import assemble_tpfa

            A, b = assemble_tpfa(grid, K, dirichlet=dirichlet, neumann=neumann, source=src, comm=comm)
        else:
            try:
                from ..reference.mpfa import assemble_mpfa as assemble_mpfa_o
            except ImportError as err:  # pragma: no cover
                raise SceneError(f"[method] scheme = 'mpfa-o' is not available: {err}") from None
            A, b = assemble_mpfa_o(grid, K, dirichlet=dirichlet, neumann=neumann, source=src, comm=comm)
        t2 = time.perf_counter()
        opts = options or ({"ksp_type": "cg", "pc_type": "hypre", "ksp_rtol": 1e-12} if scheme == "tpfa"
                           else {"ksp_type": "gmres", "pc_type": "hypre", "ksp_rtol": 1e-12, "ksp_max_it": 3000})
        uh, info = solve_system(A, b, opts, prefix)
        lo, hi = A.getOwnershipRange()
        rec["nnz"] = int(A.getInfo()["nz_used"])
        A.destroy()
        b.destroy()
        xc = grid.cell_centres[lo:hi]
        vol = grid.volumes[lo:hi]
        rec["n_dofs"] = int(grid.num_cells)
        rec["times"] = {"assemble": t2 - t1 + (t1 - t0), "setup": info["setup_time"], "solve": info["solve_time"]}
        rec["solver"] = {"iterations": int(info["iterations"]), "converged": info["converged_reason"] > 0,
                         "reason": str(info["converged_reason"])}
        points, values, weights = xc, uh, vol
        rec["_cell_ids"], rec["_cell_values"] = np.arange(lo, hi), uh
    elif scheme in ("fem-p1", "fem-p2", "fem-rt"):
        from ..reference.fem import solve_fem, solve_mixed_rt
        from ..reference.grids import grid_to_dolfinx

        mesh = grid_to_dolfinx(grid, comm)
        if is_cellwise(scene.physics["permeability"]):
            Kc = _permeability(scene, grid.cell_centres)
        else:
            try:
                Kc = _ufl_permeability(scene, mesh)
            except (TypeError, ValueError, AttributeError):  # e.g. Piecewise: fall back to cell values
                Kc = _permeability(scene, grid.cell_centres)
        t1 = time.perf_counter()
        kw = dict(dirichlet=dirichlet, neumann=neumann, source=src, petsc_options=options,
                  petsc_options_prefix=prefix)
        if scheme == "fem-rt":
            res = solve_mixed_rt(mesh, Kc, **kw)
            points, values = res.cell_centres, res.cell_values
        else:
            res = solve_fem(mesh, Kc, degree=1 if scheme == "fem-p1" else 2, **kw)
            points, values = res.dof_coordinates, res.dof_values
        rec["_cell_ids"], rec["_cell_values"] = np.asarray(res.cell_ids), np.asarray(res.cell_values)
        weights = np.ones(len(values)) * (np.prod(np.diff(np.asarray(scene.domain["box"]), axis=1)) /
                                          max(comm.allreduce(len(values)), 1))
        tm = res.timings
        rec["n_dofs"] = int(res.num_dofs)
        rec["times"] = {"assemble": tm.get("forms", 0.0) + tm.get("assemble", 0.0) + (t1 - t0),
                        "setup": tm.get("setup", 0.0), "solve": tm.get("solve", 0.0)}
        rec["solver"] = {"iterations": int(res.iterations), "converged": res.converged_reason > 0,
                         "reason": str(res.converged_reason)}
        rec["nnz"] = None
    else:  # pragma: no cover
        raise SceneError(f"[method] scheme = {scheme!r} is not a reference method")
    return _finish(rec, comm, scene, exact, points, values, weights)


def _run_on_gmsh_mesh(scene: Scene, comm: Any, prefix: str) -> dict[str, Any]:
    """TPFA (cell-centred on the mesh) or FEM on a gmsh scene's mesh, Dirichlet on every facet tag."""
    from .exact import expression_function
    from .runner import exact_solution_of, gmsh_mesh

    scheme = scene.method["scheme"]
    if scheme not in ("tpfa", "fem-p1", "fem-p2"):
        raise SceneError(f"[method] scheme = {scheme!r} is not available on gmsh meshes (tpfa, fem-p1, fem-p2)")
    t0 = time.perf_counter()
    mesh, _, facet_tags = gmsh_mesh(scene, comm)
    exact = exact_solution_of(scene) if "solution" in scene.exact else None
    b = scene.boundary
    gD = (expression_function(b["dirichlet_value"], "[boundary] dirichlet_value", scene.dim)
          if "dirichlet_value" in b else exact.u)
    tags = sorted({int(t) for t in comm.allgather(np.unique(facet_tags.values).tolist()) for t in t})
    dirichlet = {t: gD for t in tags}
    src = scene.physics.get("source")
    src = expression_function(src, "[physics] source", scene.dim) if src is not None else (
        exact.source if exact is not None else None)
    rec: dict[str, Any] = {"scene": scene.name, "task": scene.task, "n_ranks": comm.size,
                           "method": {"scheme": scheme, "mesh": scene.domain["gmsh"],
                                      "mesh_size": scene.domain.get("mesh_size")}}
    t1 = time.perf_counter()
    if scheme == "tpfa":
        from ..reference.solve import solve_system
        from ..reference.tpfa import assemble_tpfa, fv_data

        fv = fv_data(mesh, facet_tags=facet_tags)
        A, bv = assemble_tpfa(mesh, 1.0, dirichlet=dirichlet, source=src, facet_tags=facet_tags)
        t2 = time.perf_counter()
        uh, info = solve_system(A, bv, {"ksp_type": "cg", "pc_type": "hypre", "ksp_rtol": 1e-12}, prefix)
        rec["nnz"] = int(A.getInfo()["nz_used"])
        rec["n_dofs"] = int(A.getSize()[0])
        A.destroy()
        bv.destroy()
        nown = fv.r1 - fv.r0
        points = fv.xc[:nown]
        weights = getattr(fv, "vol", np.ones(nown))[:nown] if hasattr(fv, "vol") else np.ones(nown)
        values = uh
        rec["times"] = {"assemble": t2 - t0, "setup": info["setup_time"], "solve": info["solve_time"]}
        rec["solver"] = {"iterations": int(info["iterations"]), "converged": info["converged_reason"] > 0,
                         "reason": str(info["converged_reason"])}
    else:
        from ..reference.fem import solve_fem

        res = solve_fem(mesh, 1.0, dirichlet=dirichlet, source=src, degree=1 if scheme == "fem-p1" else 2,
                        facet_tags=facet_tags, petsc_options_prefix=prefix)
        points, values = res.dof_coordinates, res.dof_values
        weights = np.ones(len(values))
        tm = res.timings
        rec["n_dofs"] = int(res.num_dofs)
        rec["nnz"] = None
        rec["times"] = {"assemble": tm.get("forms", 0.0) + tm.get("assemble", 0.0) + (t1 - t0),
                        "setup": tm.get("setup", 0.0), "solve": tm.get("solve", 0.0)}
        rec["solver"] = {"iterations": int(res.iterations), "converged": res.converged_reason > 0,
                         "reason": str(res.converged_reason)}
    return _finish(rec, comm, scene, exact, points, values, weights)
