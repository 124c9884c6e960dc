"""Scenes solved by the reference discretizations (TPFA, MPFA-O, FEM P1/P2 on triangles or tetrahedra,
Q1/Q2 on quadrilaterals or hexahedra, RT/DG0 on quadrilaterals).

Geometry: for ``layout = "cells"`` the grid has ``n`` cells per direction; for the lattice layouts
(``"grid"``/``"perturbed"``) it has ``n - 1`` cells, so that the mesh vertices are the lattice
particles and FEM P1 has as many unknowns as the meshless schemes. Errors (:mod:`.errors`) are taken
at each method's unknowns with their control volumes: the cell centres with the cell volumes (TPFA,
MPFA-O, RT0/DG0), the dofs with the lumped FEM mass ``int phi_i dx`` (FEM), Dirichlet dofs left out.
The record has the keys of the meshless runs (:mod:`.runner`).
"""

from __future__ import annotations

import time
from typing import Any

import numpy as np
from mpi4py import MPI

from ..operators import matrix_diagnostics
from .build import SceneResult, boundary_functions, exact_solution_of, finish_record, gmsh_mesh
from .diagnostics import data_range_of
from .errors import continuous_relative_l2, error_record, lumped_mass
from .permeability import cell_array, is_cellwise
from .scene import SIDES, Scene, SceneError

__all__ = ["run_reference_scene", "reference_grid_shape", "simplex_mesh"]


def reference_grid_shape(scene: Scene) -> list[int]:
    n = [int(k) for k in scene.particles["n"]]
    return n if scene.particles["layout"] == "cells" else [k - 1 for k in n]


def _finish(rec, comm, scene, exact, points, values, weights, t_start, mask=None, measured_at="cells",
            cells=(None, None)) -> SceneResult:
    """Errors against the exact solution, total time, memory: the common record tail."""
    if exact is not None:
        ue = exact.u(points[:, : scene.dim])
        rec["error"] = error_record(comm, values, ue, weights, mask, measured_at=measured_at)
    finish_record(rec, comm, rec.pop("times"), t_start,
                  {**rec.pop("diagnostics", {}), **data_range_of(scene, exact, comm, values)})
    return SceneResult(rec, solution=np.asarray(values), points=np.asarray(points), weights=np.asarray(weights),
                       cell_ids=None if cells[0] is None else np.asarray(cells[0]),
                       cell_values=None if cells[1] is None else np.asarray(cells[1]))


def _fem_unknowns(res: Any, scene: Scene, all_boundary: bool = False) -> tuple[np.ndarray, np.ndarray]:
    """``(lumped mass, non-Dirichlet mask)`` of the owned dofs of a FEM solution."""
    V = res.u.function_space
    w = lumped_mass(V)
    n = len(w)
    keep = np.ones(n, bool)
    if all_boundary:
        import dolfinx.fem as fem
        import dolfinx.mesh as dmesh

        mesh = V.mesh
        fdim = mesh.topology.dim - 1
        mesh.topology.create_connectivity(fdim, mesh.topology.dim)
        dofs = fem.locate_dofs_topological(V, fdim, dmesh.exterior_facet_indices(mesh.topology))
        keep[dofs[dofs < n]] = False
    else:
        box = np.asarray(scene.domain["box"], float)
        x = np.asarray(res.dof_coordinates)[:n]
        tol = 1e-9 * float(np.max(box[:, 1] - box[:, 0]))
        for side in scene.boundary["dirichlet"]:
            a, hi = divmod(SIDES.index(side), 2)
            keep &= np.abs(x[:, a] - box[a, hi]) > tol
    return w, keep


def simplex_mesh(box: Any, shape: Any, comm: Any) -> Any:
    """The box split into ``shape`` squares (cubes), each cut into right-diagonal triangles
    (``dolfinx.mesh.create_rectangle``, ``DiagonalType.right``) or six tetrahedra (``create_box``):
    the mesh of ``fem-p1``/``fem-p2``, with the grid's vertices."""
    import dolfinx.mesh as dmesh

    b = np.asarray(box, float)
    mode = dmesh.GhostMode.shared_facet
    if len(shape) == 2:
        return dmesh.create_rectangle(comm, [b[:, 0], b[:, 1]], list(shape), dmesh.CellType.triangle,
                                      diagonal=dmesh.DiagonalType.right, ghost_mode=mode)
    return dmesh.create_box(comm, [b[:, 0], b[:, 1]], list(shape), dmesh.CellType.tetrahedron, ghost_mode=mode)


def _grid_mesh(grid: Any, comm: Any) -> Any:
    """The grid's quadrilaterals/hexahedra as a dolfinx mesh (``fem-q1``, ``fem-q2``, ``fem-rt``)."""
    from ..reference.grids import grid_to_dolfinx

    return grid_to_dolfinx(grid, comm)


def _cell_lookup(values: np.ndarray, box: np.ndarray, shape: Any) -> Any:
    """``K(x)``: the value of the uniform grid cell (x fastest) that holds each point."""
    sh = np.asarray(shape, int)

    def K(x: np.ndarray) -> np.ndarray:
        idx = np.floor((x[:, : len(sh)] - box[:, 0]) / (box[:, 1] - box[:, 0]) * sh).astype(int)
        idx = np.clip(idx, 0, sh - 1)
        flat = idx[:, 0].copy()
        stride = 1
        for a in range(1, len(sh)):
            stride *= sh[a - 1]
            flat += idx[:, a] * stride
        return values[flat]

    return K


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
    """Dirichlet and Neumann data per side, for the reference assemblers."""
    gD, gN, _ = boundary_functions(scene, exact)
    b = scene.boundary
    dirichlet = {s: gD for s in b["dirichlet"]}
    neumann = {s: gN for s in b["neumann"] if s not in b["dirichlet"]}
    return dirichlet, neumann


def run_reference_scene(scene: Scene, comm: Any = None, prefix: str = "scene_") -> SceneResult:
    """Solve a scene with the reference method named in ``[method] scheme``."""
    comm = comm if comm is not None else MPI.COMM_WORLD
    scheme = scene.method["scheme"]
    if scene.task != "solve":
        raise SceneError(f"[method] scheme = {scheme!r} supports task = 'solve' only")
    if scene.particles["layout"] == "perturbed":
        raise SceneError(f"[method] scheme = {scheme!r} needs a grid: use layout 'grid' or 'cells'")
    if scene.is_gmsh:
        return _run_on_gmsh_mesh(scene, comm, prefix)
    from ..reference.grids import create_cartesian_grid

    t_start = time.perf_counter()
    shape = reference_grid_shape(scene)
    grid = create_cartesian_grid(scene.domain["box"], shape)
    times: dict[str, float] = {"cloud": time.perf_counter() - t_start}
    exact = exact_solution_of(scene) if "solution" in scene.exact else None  # not timed: not the method's cost
    dirichlet, neumann = _bc(scene, exact)
    src = boundary_functions(scene, exact)[2]
    options = dict(scene.solver) if scene.solver else None
    rec: dict[str, Any] = {"scene": scene.name, "task": scene.task,
                           "method": {"scheme": scheme, "grid": shape, "layout": scene.particles["layout"]},
                           "n_ranks": comm.size}
    if scheme in ("tpfa", "mpfa-o"):
        from ..reference.solve import solve_system

        t0 = time.perf_counter()
        K = _permeability(scene, grid.cell_centres)
        t1 = time.perf_counter()
        if scheme == "tpfa":
            from ..reference.tpfa import assemble_tpfa

            A, b = assemble_tpfa(grid, K, dirichlet=dirichlet, neumann=neumann, source=src, comm=comm)
        else:
            from ..reference.mpfa import assemble_mpfa as assemble_mpfa_o

            A, b = assemble_mpfa_o(grid, K, dirichlet=dirichlet, neumann=neumann, source=src, comm=comm)
        t2 = time.perf_counter()
        opts = options or ({"ksp_type": "cg", "pc_type": "hypre", "ksp_rtol": 1e-12} if scheme == "tpfa"
                           else {"ksp_type": "gmres", "pc_type": "hypre", "ksp_rtol": 1e-12, "ksp_max_it": 3000})
        uh, info = solve_system(A, b, opts, prefix)
        lo, hi = A.getOwnershipRange()
        rec["nnz"] = int(A.getInfo()["nz_used"])
        rec["diagnostics"] = matrix_diagnostics(A)  # Dirichlet data eliminated: no Dirichlet rows
        A.destroy()
        b.destroy()
        rec["n_dofs"] = int(grid.num_cells)
        # the assemblers build matrix and right-hand side together: "rhs" is inside "assemble"
        times.update(coefficient=t1 - t0, assemble=t2 - t1, setup=info["setup_time"], solve=info["solve_time"])
        rec["times"] = times
        rec["solver"] = {"iterations": int(info["iterations"]), "converged": info["converged_reason"] > 0,
                         "reason": str(info["converged_reason"])}
        return _finish(rec, comm, scene, exact, grid.cell_centres[lo:hi], uh, grid.volumes[lo:hi], t_start,
                       cells=(np.arange(lo, hi), uh))
    if scheme in ("fem-p1", "fem-p2", "fem-q1", "fem-q2", "fem-rt"):
        from ..reference.fem import solve_fem, solve_mixed_rt

        simplex = scheme in ("fem-p1", "fem-p2")
        t0 = time.perf_counter()
        mesh = simplex_mesh(scene.domain["box"], shape, comm) if simplex else _grid_mesh(grid, comm)
        t1 = time.perf_counter()
        Kc = None
        if not is_cellwise(scene.physics["permeability"]):
            try:
                Kc = _ufl_permeability(scene, mesh)
            except (TypeError, ValueError, AttributeError):  # e.g. Piecewise: fall back to cell values
                Kc = None
        if Kc is None:
            Kc = _permeability(scene, grid.cell_centres)
            if simplex:  # each triangle/tetrahedron takes the value of the grid cell holding its midpoint
                Kc = _cell_lookup(Kc, np.asarray(scene.domain["box"], float), shape)
        t2 = time.perf_counter()
        kw = dict(dirichlet=dirichlet, neumann=neumann, source=src, petsc_options=options,
                  petsc_options_prefix=prefix)
        if scheme == "fem-rt":
            res = solve_mixed_rt(mesh, Kc, **kw)
        else:
            res = solve_fem(mesh, Kc, degree=1 if scheme in ("fem-p1", "fem-q1") else 2, **kw)
        tm = res.timings
        rec["n_dofs"] = int(res.num_dofs)
        times.update(cloud=times["cloud"] + t1 - t0, coefficient=t2 - t1,
                     assemble=tm.get("forms", 0.0) + tm.get("assemble", 0.0),
                     setup=tm.get("setup", 0.0), solve=tm.get("solve", 0.0))
        rec["times"] = times
        rec["solver"] = {"iterations": int(res.iterations), "converged": res.converged_reason > 0,
                         "reason": str(res.converged_reason)}
        rec["nnz"] = None
        # cell values by grid cell for the comparisons cell by cell (quadrilaterals/hexahedra only)
        cells = (None, None) if simplex else (res.cell_ids, res.cell_values)
        if scheme == "fem-rt":  # the DG0 pressure: cell centres with the cell volumes
            vol = np.full(len(res.cell_values), float(np.prod(np.diff(np.asarray(scene.domain["box"]), axis=1)))
                          / grid.num_cells)
            return _finish(rec, comm, scene, exact, res.cell_centres, res.cell_values, vol, t_start, cells=cells)
        w, keep = _fem_unknowns(res, scene)
        out = _finish(rec, comm, scene, exact, res.dof_coordinates, res.dof_values, w, t_start, keep,
                      measured_at="non-Dirichlet", cells=cells)
        if exact is not None:  # FEM's natural norm too (after the timers: not the method's cost)
            rec["error"]["l2_rel_fem"] = continuous_relative_l2(res.u, exact.u)
        return out
    raise SceneError(f"[method] scheme = {scheme!r} is not a reference method")  # pragma: no cover


def _run_on_gmsh_mesh(scene: Scene, comm: Any, prefix: str) -> SceneResult:
    """TPFA (cell-centred on the mesh) or FEM on a gmsh scene's mesh, Dirichlet on every facet tag."""
    scheme = scene.method["scheme"]
    if scheme not in ("tpfa", "fem-p1", "fem-p2"):
        raise SceneError(f"[method] scheme = {scheme!r} is not available on gmsh meshes (tpfa, fem-p1, fem-p2)")
    t_start = time.perf_counter()
    mesh, _, facet_tags = gmsh_mesh(scene, comm)
    times: dict[str, float] = {"cloud": time.perf_counter() - t_start}
    exact = exact_solution_of(scene) if "solution" in scene.exact else None
    gD, _, src = boundary_functions(scene, exact)
    tags = sorted({int(t) for t in comm.allgather(np.unique(facet_tags.values).tolist()) for t in t})
    dirichlet = {t: gD for t in tags}
    rec: dict[str, Any] = {"scene": scene.name, "task": scene.task, "n_ranks": comm.size,
                           "method": {"scheme": scheme, "mesh": scene.domain["gmsh"],
                                      "mesh_size": scene.domain.get("mesh_size")}}
    if scheme == "tpfa":
        from ..reference.solve import solve_system
        from ..reference.tpfa import assemble_tpfa, fv_data

        t1 = time.perf_counter()
        fv = fv_data(mesh, facet_tags=facet_tags)
        A, bv = assemble_tpfa(mesh, 1.0, dirichlet=dirichlet, source=src, facet_tags=facet_tags)
        t2 = time.perf_counter()
        uh, info = solve_system(A, bv, dict(scene.solver) if scene.solver else
                                {"ksp_type": "cg", "pc_type": "hypre", "ksp_rtol": 1e-12}, prefix)
        rec["nnz"] = int(A.getInfo()["nz_used"])
        rec["n_dofs"] = int(A.getSize()[0])
        A.destroy()
        bv.destroy()
        nown = fv.r1 - fv.r0
        times.update(assemble=t2 - t1, setup=info["setup_time"], solve=info["solve_time"])
        rec["times"] = times
        rec["solver"] = {"iterations": int(info["iterations"]), "converged": info["converged_reason"] > 0,
                         "reason": str(info["converged_reason"])}
        return _finish(rec, comm, scene, exact, fv.xc[:nown], uh, fv.vol[:nown], t_start)
    from ..reference.fem import solve_fem

    res = solve_fem(mesh, 1.0, dirichlet=dirichlet, source=src, degree=1 if scheme == "fem-p1" else 2,
                    facet_tags=facet_tags, petsc_options=dict(scene.solver) if scene.solver else None,
                    petsc_options_prefix=prefix)
    tm = res.timings
    rec["n_dofs"] = int(res.num_dofs)
    rec["nnz"] = None
    times.update(assemble=tm.get("forms", 0.0) + tm.get("assemble", 0.0), setup=tm.get("setup", 0.0),
                 solve=tm.get("solve", 0.0))
    rec["times"] = times
    rec["solver"] = {"iterations": int(res.iterations), "converged": res.converged_reason > 0,
                     "reason": str(res.converged_reason)}
    w, keep = _fem_unknowns(res, scene, all_boundary=True)
    out = _finish(rec, comm, scene, exact, res.dof_coordinates, res.dof_values, w, t_start, keep,
                  measured_at="non-Dirichlet", cells=(res.cell_ids, res.cell_values))
    if exact is not None:
        rec["error"]["l2_rel_fem"] = continuous_relative_l2(res.u, exact.u)
    return out
