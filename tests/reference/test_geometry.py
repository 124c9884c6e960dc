"""gmsh geometries (L-shape, reservoir with fault and inclusion): tags, FEM and TPFA on them."""

import numpy as np
import pytest
from mpi4py import MPI

from meshless_plugin.reference.fem import solve_fem
from meshless_plugin.reference.geometry import geometry_path, load_gmsh_mesh, tensor_from_cell_tags
from meshless_plugin.reference.solve import solve_system
from meshless_plugin.reference.tpfa import assemble_tpfa

comm = MPI.COMM_WORLD
LU = {"ksp_type": "preonly", "pc_type": "lu", "pc_factor_mat_solver_type": "mumps"}


def _all_tags(tags):
    return sorted(set(comm.allreduce(set(np.unique(tags.values).tolist()), op=MPI.BOR)))


def test_lshape_tags_and_linear_fem():
    mesh, ct, ft = load_gmsh_mesh(geometry_path("lshape.geo"), comm, 2, mesh_size=0.2)
    assert _all_tags(ct) == [1]
    assert _all_tags(ft) == [11, 12, 13, 14, 15]
    import dolfinx.fem
    import ufl

    one = dolfinx.fem.form(dolfinx.fem.Constant(mesh, 1.0) * ufl.dx(domain=mesh))
    area = comm.allreduce(dolfinx.fem.assemble_scalar(one))
    assert area == pytest.approx(0.75)
    K = np.array([[2.0, 0.5], [0.5, 1.0]])
    u = lambda x: 2.0 + x[:, 0] - 3.0 * x[:, 1]  # noqa: E731
    q = lambda X, N: (N[0] * (K[0, 0] - 3 * K[0, 1]) + N[1] * (K[1, 0] - 3 * K[1, 1]))  # noqa: E731  (UFL, tags)
    r = solve_fem(mesh, K, {11: u, 15: u, 13: u}, {12: q, 14: q}, facet_tags=ft, petsc_options_prefix="test_geo_")
    err = comm.allreduce(np.abs(r.dof_values - u(r.dof_coordinates)).max(initial=0.0), op=MPI.MAX)
    assert err < 1e-10


def test_reservoir_fault_tpfa_and_fem():
    mesh, ct, ft = load_gmsh_mesh(geometry_path("reservoir_fault.geo"), comm, 2, mesh_size=40.0)
    assert _all_tags(ct) == [1, 2, 3] and _all_tags(ft) == [11, 12, 13, 14]
    K = tensor_from_cell_tags(mesh, ct, {1: 100.0, 2: 1e-3, 3: [1000.0, 500.0]})
    A, b = assemble_tpfa(mesh, K, {12: 1.0, 14: 0.0}, None, None, facet_tags=ft)
    x, _ = solve_system(A, b, LU, "test_geo_tpfa_")
    lo = comm.allreduce(x.min(initial=np.inf), op=MPI.MIN)
    hi = comm.allreduce(x.max(initial=-np.inf), op=MPI.MAX)
    assert 0.0 <= lo < 0.5 < hi <= 1.0  # monotone scheme: discrete maximum principle
    r = solve_fem(mesh, K, {12: 1.0, 14: 0.0}, None, facet_tags=ft, petsc_options_prefix="test_geo_fem_")
    assert comm.allreduce(r.dof_values.max(initial=-np.inf), op=MPI.MAX) <= 1.0 + 1e-8
    A.destroy()
    b.destroy()
    with pytest.raises(ValueError, match=r"no permeability for cell tag\(s\) \[3\]"):
        tensor_from_cell_tags(mesh, ct, {1: 1.0, 2: 1.0})
