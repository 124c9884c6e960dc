# ---
# jupytext:
#   text_representation:
#     extension: .py
#     format_name: light
# ---

# # Meshless Darcy flow next to FEM on the same dolfinx mesh
#
# We solve $-\nabla\cdot(m\nabla u) = g$ on the unit square with the heterogeneous mobility
# $m = 1 + \tfrac12\sin(2\pi x)\cos(\pi y)$ and the exact solution $u = 2 + \sin(\pi x)e^y$, twice:
#
# * with the meshless M-SPH scheme, Eqs. (4.44)-(4.46) of the thesis, on particles placed at the
#   vertices of a dolfinx mesh (the P1 dofs), assembled straight into a PETSc matrix;
# * with dolfinx's P1 finite elements on the same mesh.
#
# The meshless solution comes back as a dolfinx `Function`, so everything downstream (errors, I/O,
# plotting) is the usual dolfinx workflow.

# +
from pathlib import Path

import dolfinx
import dolfinx.fem.petsc
import numpy as np
import ufl
from mpi4py import MPI

from meshless_plugin.cloud import create_cloud_from_mesh
from meshless_plugin.operators import LinearProblem
from meshless_plugin.problems import expression_solution

comm = MPI.COMM_WORLD
out = Path("out_meshless_darcy")
mesh = dolfinx.mesh.create_unit_square(comm, 32, 32)
exact = expression_solution("2 + np.sin(np.pi*x)*np.exp(y)", 2,
                            mobility="1 + 0.5*np.sin(2*np.pi*x)*np.cos(np.pi*y)")
# -

# ## Meshless: particles at the mesh vertices
#
# `create_cloud_from_mesh` distributes the particles as dolfinx distributes the P1 dofs, adds one
# ghost layer, and sets $h = f\,h_p$ with $h_p$ the local spacing (Eq. (2.5)). `LinearProblem` is the
# meshless analogue of `dolfinx.fem.petsc.LinearProblem`: it assembles the M-SPH operator straight into a
# PETSc matrix, puts the Dirichlet values on the boundary particles (dofs on exterior facets) and the
# source elsewhere, solves with the given PETSc options, and hands the solution back as a dolfinx
# `Function` on the P1 space the particles came from.

# +
cloud = create_cloud_from_mesh(mesh, "vertices", smoothing_factor=1.6)
mobility = lambda x: 1 + 0.5 * np.sin(2 * np.pi * x[:, 0]) * np.cos(np.pi * x[:, 1])  # noqa: E731
problem_sph = LinearProblem(cloud, mobility, scheme="m-sph", dirichlet="all", dirichlet_values=exact.u,
                            source=exact.source, petsc_options_prefix="demo_meshless_darcy_",
                            petsc_options={"ksp_type": "gmres", "pc_type": "hypre", "ksp_rtol": 1e-10})
uh_sph = problem_sph.solve()
uh_sph.name = "u_msph"
# -

# ## FEM P1 on the same mesh

# +
V = uh_sph.function_space
X = ufl.SpatialCoordinate(mesh)
m_ufl = 1 + 0.5 * ufl.sin(2 * ufl.pi * X[0]) * ufl.cos(ufl.pi * X[1])
u_ex_ufl = 2 + ufl.sin(ufl.pi * X[0]) * ufl.exp(X[1])
f_ufl = -ufl.div(m_ufl * ufl.grad(u_ex_ufl))
uD = dolfinx.fem.Function(V)
uD.interpolate(lambda p: exact.u(p[:2].T))
mesh.topology.create_connectivity(1, 2)
bdofs = dolfinx.fem.locate_dofs_topological(V, 1, dolfinx.mesh.exterior_facet_indices(mesh.topology))
u, v = ufl.TrialFunction(V), ufl.TestFunction(V)
problem = dolfinx.fem.petsc.LinearProblem(
    ufl.inner(m_ufl * ufl.grad(u), ufl.grad(v)) * ufl.dx, f_ufl * v * ufl.dx,
    bcs=[dolfinx.fem.dirichletbc(uD, bdofs)],
    petsc_options={"ksp_type": "cg", "pc_type": "hypre", "ksp_rtol": 1e-10})
uh_fem = problem.solve()
# -

# ## Errors at the vertices

# +
xd = V.tabulate_dof_coordinates()[: cloud.n_owned, :2]
ue = exact.u(xd)
n_own = V.dofmap.index_map.size_local
for name, uh in (("M-SPH", uh_sph), ("FEM P1", uh_fem)):
    e = uh.x.array[:n_own] - ue
    err = np.sqrt(comm.allreduce(float(np.sum(e * e))) / comm.allreduce(float(np.sum(ue * ue))))
    if comm.rank == 0:
        print(f"{name:7s} relative nodal L2 error {err:.3e}")
try:
    with dolfinx.io.VTXWriter(comm, out / "solution.bp", [uh_sph]) as w:
        w.write(0.0)
except Exception as err:  # pragma: no cover - ADIOS2 may be missing
    if comm.rank == 0:
        print("no VTX output:", err)
problem_sph.destroy()
# -
