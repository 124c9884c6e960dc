"""Krylov solvers and preconditioners on one SPE10 scene's meshless system (default: spe10_box60).

The shipped ``spe10_box60`` (f = 1.001, face particles, Scheme III with the consistent diagonal part)
is not an M-matrix at kz/kx = 1e-4 (docs/reports/readings.md): GMRES(200) + BoomerAMG breaks down. This
assembles the scene's system once (face layout; Dirichlet rows scaled as in the runner) and runs
each candidate to rtol 1e-10 (at most 600 iterations), printing the reason, iterations, the true
relative residual, the times and the solution range.

Usage (from the repository root; ~15 min for the 60^3 box on one core)::

    ./setup.sh -- python comparisons/darcy/spe10_box60_solvers.py meshless_plugin/problems/scenes/spe10_box60.toml
    ./setup.sh -- python comparisons/darcy/spe10_box60_solvers.py SCENE.toml thesis 0,3

Arguments: scene file, optional ``[method] diagonal_part``, optional comma-separated candidate indices.
"""
import sys
import time
import tomllib

from mpi4py import MPI
from petsc4py import PETSc

from meshless_plugin.operators import solve_linear_system
from meshless_plugin.problems import parse_scene
from meshless_plugin.problems.permeability import permeability_at_particles
from meshless_plugin.problems.runner import build_cloud, exact_solution_of, meshless_problem

with open(sys.argv[1], "rb") as fh:
    raw = tomllib.load(fh)
if len(sys.argv) > 2:
    raw["method"]["diagonal_part"] = sys.argv[2]
comm = MPI.COMM_WORLD
sc = parse_scene(raw)
t0 = time.perf_counter()
cloud = build_cloud(sc, comm)
if cloud.origin.get("boundary_layer") == "mirror":
    sys.exit("spe10_box60_solvers: mirrored ghost cells are eliminated by the runner, not here; "
             "run this scene with `python -m meshless_plugin run`")
# the scene's system as the runner assembles it (Dirichlet rows scaled, Neumann rows, source)
problem = meshless_problem(sc, cloud, exact_solution_of(sc), mobility=permeability_at_particles(sc, cloud))
A, b = problem.assemble()
op = problem.operator
PETSc.Sys.Print(f"assembled {cloud.n_global} in {time.perf_counter() - t0:.1f}s, fallback {op.n_fallback}")
base = {"ksp_rtol": 1e-10, "ksp_atol": 1e-50, "ksp_max_it": 600}
BOOMERAMG = {"pc_type": "hypre", "pc_hypre_type": "boomeramg"}
TUNED = {"pc_hypre_boomeramg_strong_threshold": 0.5, "pc_hypre_boomeramg_coarsen_type": "HMIS",
         "pc_hypre_boomeramg_interp_type": "ext+i"}
cands = {
    "gmres200+boomeramg(default)": {"ksp_type": "gmres", "ksp_gmres_restart": 200, **BOOMERAMG},
    "fgmres+boomeramg(strong0.5,HMIS,ext+i,l1GS)": {
        "ksp_type": "fgmres", "ksp_gmres_restart": 100, **BOOMERAMG, **TUNED,
        "pc_hypre_boomeramg_relax_type_all": "l1scaled-SOR/Jacobi",
    },
    "bcgs+boomeramg(strong0.5,HMIS,ext+i)": {"ksp_type": "bcgs", **BOOMERAMG, **TUNED},
    "gmres100+ilu0": {"ksp_type": "gmres", "ksp_gmres_restart": 100,
                      "pc_type": "bjacobi" if comm.size > 1 else "ilu"},
}
only = sys.argv[3].split(",") if len(sys.argv) > 3 else None
for i, (name, opts) in enumerate(cands.items()):
    if only and str(i) not in only:
        continue
    x, info = solve_linear_system(A, b, {**base, **opts}, prefix=f"s{i}_")
    r = A.createVecLeft()
    A.mult(x, r)
    r.axpy(-1, b)
    PETSc.Sys.Print(f"{name}: reason {info['reason']} its {info['iterations']} true rel res "
                    f"{r.norm() / b.norm():.2e} setup {info['setup']:.1f}s solve {info['solve']:.1f}s")
    PETSc.Sys.Print(f"   min/max {x.min()[1]} {x.max()[1]}")
    for o in (x, r):
        o.destroy()
problem.destroy()
