"""Run a scene: build the cloud, assemble, solve with PETSc, measure error and time.

:func:`run_scene` returns the result record that ``python -m meshless_plugin run`` writes as JSON
(keys ``scene, method, n_dofs, n_ranks, error.{l2_rel, l2, max_abs}, times.{assemble, setup, solve,
total}, solver.{iterations, converged, reason}``, plus ``nnz``, ``memory``, ``diagnostics``).
``times.total`` is what the method costs (``cloud + assemble + setup + solve``); ``times.wall`` also
counts evaluating the exact solution and the errors.
Only what the task needs is built: the ``operator`` task assembles no right-hand side and runs no
solver; no per-pair tables are stored; diagnostics are counts gathered while assembling.
"""

from __future__ import annotations

import resource
import time
from typing import Any

import numpy as np
import numpy.typing as npt
from mpi4py import MPI
from petsc4py import PETSc

from .._parallel import raise_collectively
from .._parallel import pushed_options, unused_options
from ..cloud import PointCloud, create_box_cloud, create_cell_cloud
from ..kernels import get_kernel
from ..operators import assemble_isotropic, assemble_mmpfa, create_vector
from .exact import ExactSolution, SERIES, expression_function, expression_solution
from .permeability import is_cellwise, permeability_at_particles
from .scene import MESHLESS_ISOTROPIC, MESHLESS_TENSOR, REFERENCE, Scene, SceneError

__all__ = ["run_scene", "build_cloud", "exact_solution_of", "relative_l2_error", "l2_error",
           "DEFAULT_SOLVER"]

#: solver used when a scene gives none: GMRES + BoomerAMG to a tight tolerance
DEFAULT_SOLVER = {"ksp_type": "gmres", "ksp_gmres_restart": 200, "pc_type": "hypre",
                  "pc_hypre_type": "boomeramg", "ksp_rtol": 1e-10, "ksp_atol": 1e-50, "ksp_max_it": 2000}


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
    from .scene import gmsh_path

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


def l2_error(cloud: PointCloud, e: npt.ArrayLike, mask: npt.ArrayLike | None = None) -> float:
    """Volume-weighted L2 norm of owned values, Eq. (4.77) (over ``mask`` if given)."""
    e = np.asarray(e)[: cloud.n_owned]
    V = cloud.volume[: cloud.n_owned]
    if mask is not None:
        m = np.asarray(mask, bool)[: cloud.n_owned]
        e, V = e[m], V[m]
    num = cloud.comm.allreduce(float(np.sum(V * e * e)))
    den = cloud.comm.allreduce(float(np.sum(V)))
    return float(np.sqrt(num / den))


def relative_l2_error(cloud: PointCloud, u: npt.ArrayLike, u_ref: npt.ArrayLike,
                      mask: npt.ArrayLike | None = None) -> float:
    """Eq. (4.81): volume-weighted L2 norm of the pointwise relative error.

    Where the reference vanishes somewhere (pointwise relative error undefined), the normalised
    error ``||u - u_ref|| / ||u_ref||`` is returned instead (reported as ``l2_norm_rel`` too).
    """
    u = np.asarray(u)[: cloud.n_owned]
    r = np.asarray(u_ref)[: cloud.n_owned]
    m = np.ones(cloud.n_owned, bool) if mask is None else np.asarray(mask, bool)[: cloud.n_owned]
    zero = cloud.comm.allreduce(int(np.sum(np.abs(r[m]) <= 1e-300)))
    if zero:
        return l2_error(cloud, u - r, m) / max(l2_error(cloud, r, m), 1e-300)
    with np.errstate(divide="ignore", invalid="ignore"):
        rel = np.where(m, (u - r) / np.where(m, r, 1.0), 0.0)
    return l2_error(cloud, rel, m)


def _mirror_reduction(scene: Scene, exact: ExactSolution | None, cloud: PointCloud, op: Any, perm: Any):
    """Eliminate the mirrored ghost cells of ``op.A`` (``[particles] boundary_layer = "mirror"``)."""
    from .mirror import mirror_closure, reduce_mirror_ghosts

    b = scene.boundary
    n, dim = cloud.n_owned, cloud.dim
    g = None
    if b["dirichlet"]:
        if "dirichlet_value" in b:
            g = expression_function(b["dirichlet_value"], "[boundary] dirichlet_value", dim)
        else:
            g = exact.dirichlet or exact.u
    q = None
    if b["neumann"]:
        if "neumann_value" in b:
            qf = expression_function(b["neumann_value"], "[boundary] neumann_value", dim)

            def q(pts, nrm):
                return np.broadcast_to(qf(pts), (len(pts),))
        elif exact is not None and exact.flux is not None:
            q = exact.flux
    P = np.asarray(perm)[:n]
    Kn = np.einsum("nii->ni", P) if P.ndim == 3 else np.repeat(P[:, None], dim, axis=1)
    try:
        closure = mirror_closure(cloud, scene.domain["box"], b["dirichlet"], g, q, Kn)
    except ValueError as err:
        raise SceneError(f"[boundary] {err}") from None
    return reduce_mirror_ghosts(op.A, cloud, closure)


def _field(scene: Scene, key: str, value: Any, cloud: PointCloud) -> npt.NDArray[np.float64]:
    try:
        f = expression_function(value, key, cloud.dim)
    except ValueError as err:
        raise SceneError(str(err)) from None
    return f(cloud.x)


def run_scene(scene: Scene, comm: Any = None, prefix: str = "scene_") -> dict[str, Any]:
    """Solve (or apply the operator of) a scene and return its result record."""
    comm = comm if comm is not None else MPI.COMM_WORLD
    if scene.method["scheme"] in REFERENCE:
        from .reference_runner import run_reference_scene

        return run_reference_scene(scene, comm, prefix)
    t_start = time.perf_counter()
    m_cfg = scene.method
    cloud = build_cloud(scene, comm)
    t_cloud = time.perf_counter() - t_start
    n = cloud.n_owned
    xo = cloud.x[:n]
    perm = permeability_at_particles(scene, cloud)
    scheme = m_cfg["scheme"]
    if scheme in MESHLESS_ISOTROPIC and perm.ndim == 3:
        diag = np.einsum("nii->ni", perm)
        iso = np.allclose(perm, diag[:, :1, None] * np.eye(cloud.dim)[None], rtol=1e-14, atol=0.0)
        if not cloud.comm.allreduce(bool(iso), op=MPI.LAND):
            raise SceneError(f"[method] scheme = {scheme!r} needs a scalar permeability; this one is a "
                             "tensor: use scheme = 'mmpfa'")
        perm = diag[:, 0].copy()
    exact = exact_solution_of(scene)
    b = scene.boundary
    dsides = "all" if b["dirichlet"] == "all" else b["dirichlet"]
    dmask = cloud.boundary_mask(dsides)[:n] if scene.task == "solve" and b["dirichlet"] else None
    nmask = cloud.boundary_mask(b["neumann"])[:n] if scene.task == "solve" and b["neumann"] else None
    if dmask is not None and nmask is not None:
        nmask = nmask & ~dmask  # corners shared with a Dirichlet side are Dirichlet
    mirror = cloud.origin.get("boundary_layer") == "mirror"
    if mirror:  # mirrored ghost cells: identity rows here, eliminated after assembly (problems/mirror.py)
        dmask = ~np.asarray(cloud.fields["is_cell"][:n], bool)
        nmask = None
    t0 = time.perf_counter()
    if scheme in MESHLESS_TENSOR:
        op = assemble_mmpfa(cloud, perm, scheme=scheme, kernel=m_cfg["kernel"], gradient=m_cfg["gradient"],
                            dirichlet=dmask, neumann=nmask, diagonal_mean=m_cfg["diagonal_mean"],
                            diagonal_part=m_cfg["diagonal_part"], dirichlet_diagonal="auto")
    else:
        op = assemble_isotropic(cloud, perm, scheme=scheme, kernel=m_cfg["kernel"],
                                gradient=m_cfg["gradient"], dirichlet=dmask, neumann=nmask,
                                gamma_star_fallback=m_cfg["gamma_star_fallback"],
                                normalization=m_cfg["normalization"],
                                allow_zero_rows=scene.task == "operator", dirichlet_diagonal="auto")
    result: dict[str, Any] = {
        "scene": scene.name, "task": scene.task,
        "method": {"scheme": op.scheme, "kernel": op.kernel, "gradient": op.gradient,
                   "smoothing_factor": cloud.smoothing_factor,
                   "layout": scene.particles["layout"]},
        "n_dofs": cloud.n_global, "n_ranks": comm.size, "nnz": op.nnz,
    }
    A = op.A
    diagnostics = {"n_gamma_star_fallback": op.n_fallback,
                   "mean_neighbours": op.nnz / cloud.n_global - 1.0,
                   "time_neighbours": comm.allreduce(op.time_neighbours, op=MPI.MAX),
                   "time_matrix": comm.allreduce(op.time_assemble, op=MPI.MAX)}
    err_mask = cloud.fields["is_cell"][:n] if "is_cell" in cloud.fields else None
    if scene.task == "operator":
        u = exact.u(cloud.x)
        if exact.source is None:
            raise SceneError("[exact] solution: task 'operator' needs an expression with a known Laplacian")
        uv = create_vector(comm, u[:n], cloud.n_global)
        y = A.createVecLeft()
        A.mult(uv, y)
        t1 = time.perf_counter()
        e = y.getArray(readonly=True) - exact.source(xo)  # A ~ -div(m grad u) = source
        result["error"] = {"l2": l2_error(cloud, e),
                           "max_abs": float(comm.allreduce(float(np.max(np.abs(e))) if n else 0.0, op=MPI.MAX)),
                           "l2_rel": l2_error(cloud, e) / max(l2_error(cloud, exact.source(xo)), 1e-300)}
        result["times"] = {"assemble": t1 - t0, "setup": 0.0, "solve": 0.0}
        result["solver"] = {"iterations": 0, "converged": True, "reason": "not solved (task operator)"}
        for v in (uv, y):
            v.destroy()
    else:
        rhs = np.zeros(n)
        src = scene.physics.get("source")
        interior = op.row_kind == 0
        if src is not None:
            rhs[interior] = _field(scene, "[physics] source", src, cloud)[:n][interior]
        elif exact is not None and exact.source is not None:
            rhs[interior] = exact.source(xo[interior])
        drows = op.row_kind == 1
        if drows.any() and not mirror:
            if "dirichlet_value" in b:
                rhs[drows] = _field(scene, "[boundary] dirichlet_value", b["dirichlet_value"], cloud)[:n][drows]
            else:
                rhs[drows] = (exact.dirichlet or exact.u)(xo[drows])
            rhs[drows] *= op.dirichlet_scale  # the Dirichlet rows are D u = D g
        nrows = op.row_kind == 2
        if nrows.any():
            if "neumann_value" in b:
                g = _field(scene, "[boundary] neumann_value", b["neumann_value"], cloud)[:n][nrows]
            else:
                if exact.flux is None:
                    raise SceneError("[boundary] neumann_value is needed: the exact solution has no flux")
                g = exact.flux(xo[nrows], cloud.normal[:n][nrows])
            rhs[nrows] = g / cloud.h[:n][nrows]  # rows of Eq. (4.85) are divided by h_I
        bvec = create_vector(comm, rhs, cloud.n_global)
        red = None
        if mirror:
            red = _mirror_reduction(scene, exact, cloud, op, perm)
            A = red.A
            full_b, bvec = bvec, red.rhs(bvec)
            full_b.destroy()
            result["n_dofs"] = red.n_global
            result["nnz"] = int(A.getInfo()["nz_used"])
            diagnostics["mean_neighbours"] = result["nnz"] / red.n_global - 1.0
        xvec = A.createVecRight()
        t1 = time.perf_counter()
        options = dict(scene.solver) if scene.solver else dict(DEFAULT_SOLVER)
        ksp = PETSc.KSP().create(comm)
        with pushed_options(prefix, options):
            ksp.setOptionsPrefix(prefix)
            ksp.setOperators(A)
            ksp.setFromOptions()
            ksp.setUp()
            t2 = time.perf_counter()
            ksp.solve(bvec, xvec)
            unused = unused_options(prefix, options)  # after the solve: -ksp_view etc. count too
        if unused:
            ksp.destroy()
            raise SceneError(f"[solver] unknown or unused PETSc option(s): {', '.join(unused)} "
                             f"(ksp_type = {options.get('ksp_type', 'default')}, "
                             f"pc_type = {options.get('pc_type', 'default')})")
        t3 = time.perf_counter()
        reason = ksp.getConvergedReason()
        reason_name = next((k for k, v in vars(PETSc.KSP.ConvergedReason).items()
                            if isinstance(v, int) and v == reason and not k.startswith("_")), str(reason))
        uh = red.expand(xvec) if red is not None else np.array(xvec.getArray(readonly=True))
        result["solver"] = {"iterations": int(ksp.getIterationNumber()), "converged": bool(reason > 0),
                            "reason": reason_name, "ksp_type": ksp.getType(),
                            "pc_type": ksp.getPC().getType(),
                            "residual_norm": float(ksp.getResidualNorm())}
        result["times"] = {"assemble": t1 - t0, "setup": t2 - t1, "solve": t3 - t2}
        if exact is not None:
            ue = exact.u(xo)
            err = uh - ue
            em = np.ones(n, bool) if err_mask is None else err_mask
            result["error"] = {
                "l2_rel": relative_l2_error(cloud, uh, ue, em),
                "l2_norm_rel": l2_error(cloud, err, em) / max(l2_error(cloud, ue, em), 1e-300),
                "l2": l2_error(cloud, err, em),
                "max_abs": float(comm.allreduce(float(np.max(np.abs(err[em]))) if em.any() else 0.0, op=MPI.MAX)),
            }
        uc = uh[np.asarray(cloud.fields["is_cell"][:n], bool)] if mirror else uh  # ghosts are no solution
        umin = comm.allreduce(float(uc.min()) if len(uc) else np.inf, op=MPI.MIN)
        umax = comm.allreduce(float(uc.max()) if len(uc) else -np.inf, op=MPI.MAX)
        diagnostics.update({"solution_min": umin, "solution_max": umax})
        result["_solution"] = uh  # owned values, removed before writing JSON
        if "is_cell" in cloud.fields:
            ic = cloud.fields["is_cell"][:n]
            result["_cell_ids"], result["_cell_values"] = cloud.fields["cell"][:n][ic], uh[ic]
        ksp.destroy()
        for v in (bvec, xvec):
            v.destroy()
        if red is not None:
            red.destroy()
    op.destroy()
    # total = what the method costs: cloud + assemble + setup + solve (not the exact solution/error)
    result["times"]["cloud"] = t_cloud
    result["times"]["total"] = t_cloud + sum(result["times"][k] for k in ("assemble", "setup", "solve"))
    result["times"]["wall"] = time.perf_counter() - t_start
    result["times"] = {k: float(comm.allreduce(v, op=MPI.MAX)) for k, v in result["times"].items()}
    peak = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss * 1024.0
    result["memory"] = {"peak_rss_bytes_max_rank": float(comm.allreduce(peak, op=MPI.MAX))}
    result["diagnostics"] = diagnostics
    result["_cloud"] = cloud
    return result
