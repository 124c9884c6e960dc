"""Run a scene: build the cloud, evaluate the coefficient, assemble, solve with PETSc, measure error and time.

:func:`run_scene` returns a :class:`SceneResult`: the JSON record that ``python -m meshless_plugin run``
writes (``result.record``: keys ``scene, method, n_dofs, n_ranks, error.{l2_rel, l2_rel_4_81, l2,
max_abs, measured_at}, times.{cloud, coefficient, assemble, rhs, setup, solve, total, wall},
solver.{iterations, converged, reason, ...}``, plus ``nnz``, ``memory``, ``diagnostics``) and the data
behind it (cloud, solution, points, control volumes, cell values).

Errors come from :mod:`.errors`, at the method's own unknowns with their control volumes, the
Dirichlet unknowns left out: ``l2_rel`` is the discrete L2 error relative to the exact solution's
norm, ``l2_rel_4_81`` the thesis' Eq. (4.81) (``None`` where ``|u|`` comes near zero).
``times.total`` is what the method costs (``cloud + coefficient + assemble + rhs + setup + solve``);
``times.wall`` also counts evaluating the exact solution and the errors.

The steps, each a function: :func:`~.build.build_cloud`, :func:`coefficient`, :func:`meshless_problem`
(the :class:`~meshless_plugin.operators.LinearProblem` of the scene: assembly, right-hand side, solve),
:func:`scene_errors`, :func:`finish_record`. Only what the task needs is built: the ``operator`` task
assembles no right-hand side and runs no solver.
"""

from __future__ import annotations

import time
from typing import Any

import numpy as np
import numpy.typing as npt
from mpi4py import MPI

from ..cloud import PointCloud
from ..operators import LinearProblem, create_vector, matrix_diagnostics, solve_linear_system
from .build import (
    SceneResult,
    boundary_functions,
    build_cloud,
    exact_solution_of,
    finish_record,
    gmsh_mesh,
)
from .diagnostics import data_range_of
from .errors import error_record, l2_error, max_abs, relative_l2, rms
from .exact import ExactSolution
from .permeability import permeability_at_particles
from .reference_runner import run_reference_scene
from .scene import MESHLESS_ISOTROPIC, REFERENCE, Scene, SceneError

__all__ = ["run_scene", "SceneResult", "build_cloud", "gmsh_mesh", "exact_solution_of", "coefficient",
           "meshless_problem", "scene_errors", "finish_record", "l2_error"]

def coefficient(problem: LinearProblem, scene: Scene) -> Any:
    """The permeability at every local particle, as the problem's scheme takes it (a tensor that is a
    multiple of the identity becomes a scalar for the isotropic schemes; any other is refused)."""
    try:
        return problem.mobility_values()
    except ValueError as err:
        raise SceneError(f"[method] scheme = {scene.method['scheme']!r}: {err}") from None


def _is_mirror(cloud: PointCloud) -> bool:
    return cloud.origin.get("boundary_layer") == "mirror"


def meshless_problem(scene: Scene, cloud: PointCloud, exact: ExactSolution | None, mobility: Any = None,
                     prefix: str = "scene_") -> LinearProblem:
    """The scene's :class:`~meshless_plugin.operators.LinearProblem` (not yet assembled).

    Dirichlet and Neumann rows on the scene's sides (task ``solve``); with a mirror boundary layer the
    ghost cells get identity rows instead, eliminated after assembly (:mod:`.mirror`).
    """
    m = scene.method
    b = scene.boundary
    solve = scene.task == "solve"
    gD, gN, q = boundary_functions(scene, exact) if solve else (None, None, None)
    dirichlet = b["dirichlet"] if solve and b["dirichlet"] else None
    neumann = b["neumann"] if solve and b["neumann"] else None
    if neumann is not None and gN is None:
        raise SceneError("[boundary] neumann_value is needed: the exact solution has no flux")
    if _is_mirror(cloud):
        dirichlet, neumann, gD, gN = ~np.asarray(cloud.fields["is_cell"][: cloud.n_owned], bool), None, 0.0, None
    if scene.method["scheme"] in MESHLESS_ISOTROPIC:
        opts = dict(gamma_star_fallback=m["gamma_star_fallback"], normalization=m["normalization"],
                    allow_zero_rows=scene.task == "operator")
    else:
        opts = dict(diagonal_mean=m["diagonal_mean"], diagonal_part=m["diagonal_part"])
    return LinearProblem(cloud, mobility, scheme=m["scheme"], kernel=m["kernel"], gradient=m["gradient"],
                         dirichlet=dirichlet, dirichlet_values=gD if gD is not None else 0.0,
                         neumann=neumann, neumann_values=gN, source=q if q is not None else 0.0,
                         petsc_options=dict(scene.solver) if scene.solver else None,  # None: DEFAULT_PETSC_OPTIONS
                         petsc_options_prefix=prefix, dirichlet_diagonal="auto", **opts)


def _mirror_reduction(scene: Scene, exact: ExactSolution | None, cloud: PointCloud, A: Any, perm: Any):
    """Eliminate the mirrored ghost cells of ``A`` (``[particles] boundary_layer = "mirror"``)."""
    from .mirror import mirror_closure, reduce_mirror_ghosts

    b = scene.boundary
    n, dim = cloud.n_owned, cloud.dim
    gD, gN, _ = boundary_functions(scene, exact)
    P = np.asarray(perm)[:n]
    Kn = np.einsum("nii->ni", P) if P.ndim == 3 else np.repeat(np.broadcast_to(P, (n,))[:, None], dim, axis=1)
    try:
        closure = mirror_closure(cloud, scene.domain["box"], b["dirichlet"], gD if b["dirichlet"] else None,
                                 gN if b["neumann"] else None, Kn)
    except ValueError as err:
        raise SceneError(f"[boundary] {err}") from None
    return reduce_mirror_ghosts(A, cloud, closure)


def _solve(problem: LinearProblem, scene: Scene, exact: ExactSolution | None, perm: Any,
           rec: dict[str, Any], diagnostics: dict[str, Any]) -> npt.NDArray[np.float64]:
    """Right-hand side and solve (with the mirror elimination where the cloud has one)."""
    cloud = problem.cloud
    try:
        if not _is_mirror(cloud):
            return problem.solve(as_function=False)
        problem.assemble_rhs()
        t0 = time.perf_counter()
        red = _mirror_reduction(scene, exact, cloud, problem.A, perm)
        bred = red.rhs(problem.b)
        problem.times["assemble"] += time.perf_counter() - t0
        try:
            x, problem.solver = solve_linear_system(red.A, bred, problem.petsc_options, problem.prefix)
            problem.times.update(setup=problem.solver["setup"], solve=problem.solver["solve"])
            uh = red.expand(x)
            x.destroy()
        finally:
            bred.destroy()
        rec["n_dofs"] = red.n_global
        rec["nnz"] = int(red.A.getInfo()["nz_used"])
        diagnostics["mean_neighbours"] = rec["nnz"] / red.n_global - 1.0
        red.destroy()
        return uh
    except ValueError as err:
        if isinstance(err, SceneError):
            raise
        raise SceneError(str(err)) from None


def scene_errors(cloud: PointCloud, uh: npt.ArrayLike, exact: ExactSolution,
                 mask: npt.ArrayLike) -> dict[str, Any]:
    """The error table of a meshless solve (:func:`.errors.error_record` with the particle volumes)."""
    n = cloud.n_owned
    return error_record(cloud.comm, uh, exact.u(cloud.x[:n]), cloud.volume[:n], mask,
                        measured_at="cells" if "is_cell" in cloud.fields else "non-Dirichlet")


def _operator_task(scene: Scene, cloud: PointCloud, exact: ExactSolution, op: Any) -> dict[str, Any]:
    """Apply the assembled operator to the exact field; the error of ``A u`` against the source."""
    comm, n = cloud.comm, cloud.n_owned
    if exact.source is None:
        raise SceneError("[exact] solution: task 'operator' needs an expression with a known Laplacian")
    uv = create_vector(comm, exact.u(cloud.x)[:n], cloud.n_global)
    y = op.A.createVecLeft()
    op.A.mult(uv, y)
    q = exact.source(cloud.x[:n])
    Au = np.array(y.getArray(readonly=True))  # A ~ -div(m grad u) = source
    for v in (uv, y):
        v.destroy()
    V = cloud.volume[:n]
    try:
        rel = relative_l2(comm, Au, q, V)
    except ValueError:
        rel = None  # zero source: a relative error is undefined
    return {"l2_rel": rel, "l2": rms(comm, Au - q, V), "max_abs": max_abs(comm, Au - q), "measured_at": "all"}


def run_scene(scene: Scene, comm: Any = None, prefix: str = "scene_") -> SceneResult:
    """Solve (or apply the operator of) a scene; the record and the data behind it."""
    comm = comm if comm is not None else MPI.COMM_WORLD
    if scene.method["scheme"] in REFERENCE:
        return run_reference_scene(scene, comm, prefix)
    t_start = time.perf_counter()
    cloud = build_cloud(scene, comm)
    times = {"cloud": time.perf_counter() - t_start}
    n = cloud.n_owned
    exact = exact_solution_of(scene)
    t0 = time.perf_counter()
    problem = meshless_problem(scene, cloud, exact, permeability_at_particles(scene, cloud), prefix)
    perm = coefficient(problem, scene)
    times["coefficient"] = time.perf_counter() - t0
    try:
        op = problem.assemble_operator(perm)
        times["assemble"] = problem.times["assemble"]
        rec: dict[str, Any] = {
            "scene": scene.name, "task": scene.task,
            "method": {"scheme": op.scheme, "kernel": op.kernel, "gradient": op.gradient,
                       "smoothing_factor": cloud.smoothing_factor, "layout": scene.particles["layout"]},
            "n_dofs": cloud.n_global, "n_ranks": comm.size, "nnz": op.nnz,
        }
        diagnostics = {"n_gamma_star_fallback": op.n_fallback, "mean_neighbours": op.nnz / cloud.n_global - 1.0,
                       "time_neighbours": comm.allreduce(op.time_neighbours, op=MPI.MAX),
                       "time_matrix": comm.allreduce(op.time_assemble, op=MPI.MAX),
                       "n_repaired": getattr(op, "n_repaired", 0),
                       **matrix_diagnostics(op.A, np.asarray(op.row_kind) == 1)}
        if scene.task == "operator":
            rec["error"] = _operator_task(scene, cloud, exact, op)
            rec["solver"] = {"iterations": 0, "converged": True, "reason": "not solved (task operator)"}
            return SceneResult(finish_record(rec, comm, times, t_start, diagnostics), cloud=cloud,
                               points=cloud.x[:n], weights=cloud.volume[:n])
        row_kind = np.asarray(op.row_kind).copy()
        uh = _solve(problem, scene, exact, perm, rec, diagnostics)
        times.update({k: problem.times[k] for k in ("assemble", "rhs", "setup", "solve")})
        s = problem.solver
        rec["solver"] = {k: s[k] for k in ("iterations", "converged", "reason", "ksp_type", "pc_type",
                                           "residual_norm", "true_residual", "residual_tolerance", "max_it",
                                           "checks", "credible") if k in s}
    finally:
        problem.destroy()
    is_cell = np.asarray(cloud.fields["is_cell"][:n], bool) if "is_cell" in cloud.fields else None
    if exact is not None:
        mask = is_cell if is_cell is not None else row_kind != 1
        rec["error"] = scene_errors(cloud, uh, exact, mask)
    uc = uh[is_cell] if _is_mirror(cloud) else uh  # mirrored ghosts are no solution
    diagnostics["solution_min"] = comm.allreduce(float(uc.min()) if len(uc) else np.inf, op=MPI.MIN)
    diagnostics["solution_max"] = comm.allreduce(float(uc.max()) if len(uc) else -np.inf, op=MPI.MAX)
    diagnostics.update(data_range_of(scene, exact, comm, uc))
    res = SceneResult(finish_record(rec, comm, times, t_start, diagnostics), cloud=cloud, solution=uh,
                      points=cloud.x[:n], weights=cloud.volume[:n])
    if is_cell is not None:
        res.cell_ids, res.cell_values = cloud.fields["cell"][:n][is_cell], uh[is_cell]
    return res
