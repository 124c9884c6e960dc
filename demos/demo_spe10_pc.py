# ---
# jupytext:
#   text_representation:
#     extension: .py
#     format_name: light
# ---

# # Darcy flow on SPE10 layer 85 with a meshless multiscale preconditioner
#
# A dolfinx P1 discretisation of $-\nabla\cdot(K\nabla p) = 0$ on layer 85 of SPE10 model 2
# (60 x 220 cells of 6.096 m x 3.048 m, $K$ = `kx`, cell-wise), $p = 1$ on the left and $p = 0$ on
# the right. The linear system is solved with CG three times: preconditioned by hypre BoomerAMG,
# by the two-level meshless multiscale method MsMBM of [Thesis]_ Eqs. (5.49)-(5.51) (the
# prolongation of Eqs. (5.32)-(5.34) from a lattice of coarse points to the mesh nodes, $R = P^T$,
# a Galerkin coarse matrix solved by LU, SOR pre- and post-smoothing), and by the deflation PC of
# Algorithm 2 (Eqs. (5.16)-(5.23)) with subdomain vectors (5.24) around a PETSc GAMG.
#
# The only difference between the runs is `petsc_options`. All attach the node coordinates to
# the PC (`set_coordinates`), which hypre ignores.
#
# Run: `./setup.sh -- python demos/demo_spe10_pc.py` (or under `mpirun -n 2`).

# +
import time
from pathlib import Path

import numpy as np
import ufl
from dolfinx import fem, mesh
from dolfinx.fem.petsc import LinearProblem
from mpi4py import MPI

from meshless_plugin.io.spe10 import SPE10_CELL_SIZE_M, SPE10_SHAPE, load_spe10_layer
from meshless_plugin.pc import coordinates_from_function_space, set_coordinates

comm = MPI.COMM_WORLD
out = Path("out_spe10_pc")
(nx, ny, _), (dx, dy, _) = SPE10_SHAPE, SPE10_CELL_SIZE_M
kx = load_spe10_layer(85)[:, :, 0] / 1000.0  # kx in mD -> Darcy; layer 85 is shipped with the package
msh = mesh.create_rectangle(comm, [[0.0, 0.0], [nx * dx, ny * dy]], [nx, ny], mesh.CellType.quadrilateral)
# -

# Cell-wise permeability from the SPE10 grid:

# +
Q = fem.functionspace(msh, ("DG", 0))
K = fem.Function(Q)
tdim = msh.topology.dim
ncells = msh.topology.index_map(tdim).size_local + msh.topology.index_map(tdim).num_ghosts
mid = mesh.compute_midpoints(msh, tdim, np.arange(ncells, dtype=np.int32))
i = np.clip((mid[:, 0] / dx).astype(int), 0, nx - 1)
j = np.clip((mid[:, 1] / dy).astype(int), 0, ny - 1)
K.x.array[Q.dofmap.list[:, 0]] = kx[i, j]
# -

# P1 Darcy problem:

# +
V = fem.functionspace(msh, ("Lagrange", 1))
p, q = ufl.TrialFunction(V), ufl.TestFunction(V)
a = ufl.inner(K * ufl.grad(p), ufl.grad(q)) * ufl.dx
L = fem.Constant(msh, 0.0) * q * ufl.dx
fdim = tdim - 1
left = fem.locate_dofs_geometrical(V, lambda x: np.isclose(x[0], 0.0))
right = fem.locate_dofs_geometrical(V, lambda x: np.isclose(x[0], nx * dx))
bcs = [fem.dirichletbc(1.0, left, V), fem.dirichletbc(0.0, right, V)]

common = {"ksp_type": "cg", "ksp_rtol": 1e-8, "ksp_norm_type": "unpreconditioned"}
runs = {
    "hypre": {**common, "pc_type": "hypre"},
    "MsMBM": {**common, "pc_type": "python", "pc_python_type": "meshless_plugin.pc.MultiscalePC",
              "ms_pc_type": "sor"},
    # deflation (Algorithm 2) with 16 subdomain vectors (5.24) around smoothed-aggregation GAMG
    # with one incomplete-Cholesky sweep per level (block Jacobi ICC in parallel)
    "Deflation+GAMG": {**common, "pc_type": "python", "pc_python_type": "meshless_plugin.pc.DeflationPC",
                       "deflation_space": "subdomain", "deflation_n_parts": 16,
                       "deflation_pc_type": "gamg", "deflation_pc_gamg_threshold": 0.02,
                       "deflation_pc_gamg_agg_nsmooths": 1, "deflation_mg_levels_ksp_type": "richardson",
                       "deflation_mg_levels_pc_type": "bjacobi", "deflation_mg_levels_sub_pc_type": "icc",
                       "deflation_mg_levels_ksp_max_it": 1},
}
solutions = {}
for name, options in runs.items():
    problem = LinearProblem(a, L, bcs=bcs, petsc_options=options)
    set_coordinates(problem.solver.getPC(), coordinates_from_function_space(V))
    t0 = time.perf_counter()
    ph = problem.solve()
    t = comm.allreduce(time.perf_counter() - t0, op=MPI.MAX)
    its = problem.solver.getIterationNumber()
    reason = problem.solver.getConvergedReason()
    if comm.rank == 0:
        print(f"{name:14s}: {its:3d} CG iterations (reason {reason}), {t:.3f} s (assembly + set-up + solve)")
    solutions[name] = ph.x.array.copy()
diff = comm.allreduce(max(np.abs(solutions["hypre"] - s).max() for s in solutions.values()), op=MPI.MAX)
if comm.rank == 0:
    print(f"max |p_hypre - p_other| over the other PCs = {diff:.2e}")
# -

# Plot the pressure (serial only):

# +
try:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    if comm.size == 1:
        out.mkdir(exist_ok=True)
        X = V.tabulate_dof_coordinates()
        fig, ax = plt.subplots(1, 2, figsize=(6, 6))
        ax[0].scatter(mid[:, 0], mid[:, 1], c=np.log10(K.x.array[Q.dofmap.list[:, 0]]), s=1, marker="s")
        ax[0].set_title("log10 K (D)")
        ax[1].tricontourf(X[:, 0], X[:, 1], solutions["MsMBM"], 20)
        ax[1].set_title("p (MsMBM)")
        fig.savefig(out / "spe10_layer85.png", dpi=100)
except ImportError:
    pass
# -
