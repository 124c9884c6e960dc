"""The distributed assembly and solve give the serial answer (1, 2 and 3 ranks)."""

import numpy as np
import pytest
from mpi4py import MPI
from petsc4py import PETSc

from meshless_plugin.cloud import create_box_cloud
from meshless_plugin.operators import assemble_isotropic, create_vector


def solve_on(comm, scheme, pert, dim):
    n = [19, 17] if dim == 2 else [9, 8, 7]
    c = create_box_cloud([[0, 1]] * dim, n, smoothing_factor=1.3, perturbation=pert, seed=7, comm=comm)
    x = c.x[: c.n_owned]
    m = 1.0 + 0.5 * np.sin(3 * c.x[:, 0])  # evaluated on ghosts too
    ue = np.exp(x[:, 0]) * np.cos(x[:, 1])
    d = c.boundary_mask(["xmin", "xmax", "ymin"])[: c.n_owned]
    nm = c.boundary_mask()[: c.n_owned] & ~d
    op = assemble_isotropic(c, m, scheme, dirichlet=d, neumann=nm)
    rhs = np.where(d, ue, np.where(nm, 0.3 / c.h[: c.n_owned], 1.0))
    b = create_vector(comm, rhs, c.n_global)
    u = op.A.createVecRight()
    ksp = PETSc.KSP().create(comm)
    ksp.setOperators(op.A)
    ksp.setType("gmres")
    ksp.setGMRESRestart(300)
    ksp.getPC().setType("jacobi")
    ksp.setTolerances(rtol=1e-14, atol=1e-30, max_it=5000)
    ksp.solve(b, u)
    assert ksp.getConvergedReason() > 0
    out = c.gather_owned(u.getArray())
    Aloc = op.A.getValuesCSR()
    for o in (ksp, b, u):
        o.destroy()
    op.destroy()
    return out, Aloc, c


@pytest.mark.mpi3
@pytest.mark.parametrize("scheme", ["m-sph", "schwaiger", "m-sph-harmonic"])
@pytest.mark.parametrize("pert,dim", [(0.0, 2), (0.25, 2), (0.2, 3)])
def test_same_solution_on_any_number_of_ranks(scheme, pert, dim):
    world = MPI.COMM_WORLD
    u_par, (ai, aj, av), c = solve_on(world, scheme, pert, dim)
    u_ser, (si, sj, sv), _ = solve_on(MPI.COMM_SELF, scheme, pert, dim)
    assert np.linalg.norm(u_par - u_ser) <= 1e-10 * np.linalg.norm(u_ser)
    # the owned rows of the distributed matrix equal the same rows of the serial one
    lo = int(c.global_index[0]) if c.n_owned else 0
    rows = slice(si[lo], si[lo + c.n_owned])
    np.testing.assert_array_equal(aj, sj[rows])
    np.testing.assert_allclose(av, sv[rows], rtol=1e-12, atol=1e-12 * np.abs(sv).max())
