"""Krylov solvers and preconditioners on one SPE10 scene's meshless system (default: spe10_box60).

The shipped ``spe10_box60`` (f = 1.001, face particles, Scheme III with the consistent diagonal part)
is not an M-matrix at kz/kx = 1e-4 (docs/readings.md): GMRES(200) + BoomerAMG breaks down. This
assembles the scene's system once (face layout; Dirichlet rows scaled as in the runner) and runs
each candidate to rtol 1e-10 (at most 600 iterations), printing the reason, iterations, the true
relative residual, the times and the solution range.

Usage (from the repository root; ~15 min for the 60^3 box on one core)::

    ./setup.sh -- python comparisons/darcy/spe10_box60_solvers.py meshless_plugin/problems/scenes/spe10_box60.toml
    ./setup.sh -- python comparisons/darcy/spe10_box60_solvers.py SCENE.toml thesis 0,3

Arguments: scene file, optional ``[method] diagonal_part``, optional comma-separated candidate indices.
"""
import sys, time, copy, tomllib
import numpy as np
from mpi4py import MPI
from petsc4py import PETSc
from meshless_plugin.problems import parse_scene
from meshless_plugin.problems.runner import build_cloud, _field
from meshless_plugin.problems.permeability import permeability_at_particles
from meshless_plugin.operators import assemble_mmpfa, create_vector
from meshless_plugin._parallel import pushed_options

raw = tomllib.loads(open(sys.argv[1]).read())
if len(sys.argv) > 2:
    raw["method"]["diagonal_part"] = sys.argv[2]
comm = MPI.COMM_WORLD
sc = parse_scene(raw)
t0 = time.perf_counter()
cloud = build_cloud(sc, comm)
K = permeability_at_particles(sc, cloud)
n = cloud.n_owned
d = cloud.boundary_mask(sc.boundary["dirichlet"])[:n]
nm = cloud.boundary_mask(sc.boundary["neumann"])[:n] & ~d
op = assemble_mmpfa(cloud, K, dirichlet=d, neumann=nm, diagonal_part=sc.method["diagonal_part"], dirichlet_diagonal="auto")
rhs = np.zeros(n)
dr = op.row_kind == 1
rhs[dr] = _field(sc, "g", sc.boundary["dirichlet_value"], cloud)[:n][dr] * op.dirichlet_scale
b = create_vector(comm, rhs, cloud.n_global)
print(f"assembled {cloud.n_global} in {time.perf_counter()-t0:.1f}s, fallback {op.n_fallback}", flush=True)
base = {"ksp_rtol": 1e-10, "ksp_atol": 1e-50, "ksp_max_it": 600}
cands = {
 "gmres200+boomeramg(default)": {"ksp_type": "gmres", "ksp_gmres_restart": 200, "pc_type": "hypre", "pc_hypre_type": "boomeramg"},
 "fgmres+boomeramg(strong0.5,HMIS,ext+i,l1GS)": {"ksp_type": "fgmres", "ksp_gmres_restart": 100, "pc_type": "hypre", "pc_hypre_type": "boomeramg",
      "pc_hypre_boomeramg_strong_threshold": 0.5, "pc_hypre_boomeramg_coarsen_type": "HMIS", "pc_hypre_boomeramg_interp_type": "ext+i",
      "pc_hypre_boomeramg_relax_type_all": "l1scaled-SOR/Jacobi"},
 "bcgs+boomeramg(strong0.5,HMIS,ext+i)": {"ksp_type": "bcgs", "pc_type": "hypre", "pc_hypre_type": "boomeramg",
      "pc_hypre_boomeramg_strong_threshold": 0.5, "pc_hypre_boomeramg_coarsen_type": "HMIS", "pc_hypre_boomeramg_interp_type": "ext+i"},
 "gmres100+ilu0": {"ksp_type": "gmres", "ksp_gmres_restart": 100, "pc_type": "bjacobi" if comm.size > 1 else "ilu"},
}
only = sys.argv[3].split(",") if len(sys.argv) > 3 else None
for i, (name, opts) in enumerate(cands.items()):
    if only and str(i) not in only:
        continue
    x = op.A.createVecRight()
    ksp = PETSc.KSP().create(comm)
    pre = f"s{i}_"
    with pushed_options(pre, {**base, **opts}):
        ksp.setOptionsPrefix(pre); ksp.setOperators(op.A); ksp.setFromOptions()
        t1 = time.perf_counter(); ksp.setUp(); t2 = time.perf_counter(); ksp.solve(b, x); t3 = time.perf_counter()
    r = op.A.createVecLeft(); op.A.mult(x, r); r.axpy(-1, b)
    print(f"{name}: reason {ksp.getConvergedReason()} its {ksp.getIterationNumber()} true rel res {r.norm()/b.norm():.2e} setup {t2-t1:.1f}s solve {t3-t2:.1f}s", flush=True)
    xs = x.getArray()
    print("   min/max", xs.min(), xs.max(), flush=True)
    for o in (ksp, x, r): o.destroy()
