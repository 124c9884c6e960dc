"""Clouds from dolfinx meshes, and the meshless solution handed back as a dolfinx Function."""

import numpy as np
import pytest
from mpi4py import MPI
from petsc4py import PETSc

dolfinx = pytest.importorskip("dolfinx")

from meshless_plugin.cloud import create_cloud_from_mesh, to_function  # noqa: E402
from meshless_plugin.operators import assemble_isotropic, create_vector  # noqa: E402


@pytest.mark.parametrize("cell", [dolfinx.mesh.CellType.triangle, dolfinx.mesh.CellType.quadrilateral])
def test_vertices_cloud_solves_and_returns_a_function(cell):
    mesh = dolfinx.mesh.create_unit_square(MPI.COMM_WORLD, 16, 16, cell_type=cell)
    c = create_cloud_from_mesh(mesh, "vertices", smoothing_factor=1.6)
    assert c.n_global == 17 * 17
    assert abs(c.comm.allreduce(c.volume[: c.n_owned].sum()) - 1.0) < 1e-12
    x = c.x[: c.n_owned]
    d = c.boundary_mask()[: c.n_owned]
    assert c.comm.allreduce(int(d.sum())) == 64
    ue = 1 + 2 * x[:, 0] - x[:, 1]
    op = assemble_isotropic(c, 1.0, "m-sph", dirichlet=d)
    b = create_vector(c.comm, np.where(d, ue, 0.0), c.n_global)
    u = op.A.createVecRight()
    ksp = PETSc.KSP().create(c.comm)
    ksp.setOperators(op.A)
    ksp.setType("gmres")
    ksp.getPC().setType("jacobi")
    ksp.setTolerances(rtol=1e-13, max_it=3000)
    ksp.solve(b, u)
    f = to_function(c, u)
    # linear solution reproduced; the Function holds it at its dof coordinates
    xd = f.function_space.tabulate_dof_coordinates()
    assert np.abs(f.x.array - (1 + 2 * xd[:, 0] - xd[:, 1])).max() < 1e-8
    for o in (ksp, b, u):
        o.destroy()
    op.destroy()


def test_cell_midpoint_cloud():
    mesh = dolfinx.mesh.create_unit_square(MPI.COMM_WORLD, 8, 8)
    c = create_cloud_from_mesh(mesh, "cells", smoothing_factor=1.5)
    assert c.n_global == 128
    np.testing.assert_allclose(c.volume[: c.n_owned], 1.0 / 128)
