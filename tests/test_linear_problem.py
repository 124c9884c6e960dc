"""operators.LinearProblem, the meshless analogue of dolfinx.fem.petsc.LinearProblem (serial and on 2 ranks)."""

import numpy as np
import pytest
from mpi4py import MPI
from petsc4py import PETSc

from meshless_plugin.cloud import create_box_cloud
from meshless_plugin.operators import (
    LinearProblem,
    assemble_isotropic,
    assemble_mmpfa,
    create_vector,
)
from meshless_plugin.problems import parse_scene, run_scene
from meshless_plugin.problems.build import build_cloud, exact_solution_of

LU = {"ksp_type": "preonly", "pc_type": "lu", "pc_factor_mat_solver_type": "mumps"}


def _by_hand(cloud, mobility, scheme, d, nm, g, q, flux):
    """The scene runner's former path, written out: assembly with the "auto" Dirichlet diagonal, rows
    D u = D g, (4.85)/h on Neumann rows, the source elsewhere, a direct solve."""
    n = cloud.n_owned
    x = cloud.x[:n]
    asm = assemble_mmpfa if scheme.startswith("mmpfa") else assemble_isotropic
    op = asm(cloud, mobility, scheme=scheme, dirichlet=d, neumann=nm, dirichlet_diagonal="auto")
    rhs = q(x).copy()
    rhs[op.row_kind == 1] = g(x)[op.row_kind == 1] * op.dirichlet_scale
    k2 = op.row_kind == 2
    rhs[k2] = flux(x[k2], cloud.normal[:n][k2]) / cloud.h[:n][k2]
    b = create_vector(cloud.comm, rhs, cloud.n_global)
    u = op.A.createVecRight()
    ksp = PETSc.KSP().create(cloud.comm)
    ksp.setOperators(op.A)
    ksp.setType("preonly")
    ksp.getPC().setType("lu")
    ksp.getPC().setFactorSolverType("mumps")
    ksp.solve(b, u)
    out = np.array(u.getArray(readonly=True))
    for o in (ksp, b, u):
        o.destroy()
    op.destroy()
    return out


@pytest.mark.parametrize("scheme", ["m-sph", "schwaiger", "mmpfa"])
def test_same_answer_as_the_assembly_by_hand(scheme):
    comm = MPI.COMM_WORLD
    c = create_box_cloud([[0, 1], [0, 1]], [15, 13], perturbation=0.2, seed=3, comm=comm)
    m = 1.0 + 0.5 * np.sin(3 * c.x[:, 0]) * np.cos(2 * c.x[:, 1])
    n = c.n_owned
    d = c.boundary_mask(["xmin", "ymin"])[:n]
    nm = c.boundary_mask(["xmax", "ymax"])[:n] & ~d

    def g(x):
        return np.exp(x[:, 0]) * x[:, 1] + 1

    def q(x):
        return 1.0 + x[:, 0]

    def flux(x, nrm):
        return 0.3 * nrm[:, 0]

    ref = _by_hand(c, m, scheme, d, nm, g, q, flux)
    p = LinearProblem(c, m, scheme=scheme, dirichlet=["xmin", "ymin"], dirichlet_values=g,
                      neumann=["xmax", "ymax"], neumann_values=flux, source=q, petsc_options=LU)
    u = p.solve()
    assert p.solver["converged"] and set(p.times) >= {"coefficient", "assemble", "rhs", "setup", "solve"}
    np.testing.assert_allclose(u, ref, rtol=0, atol=1e-10 * np.abs(ref).max())
    p.destroy()


def test_serial_and_parallel_answers_agree():
    """The problem on COMM_WORLD (1 or 2 ranks) gives the COMM_SELF answer."""
    def solve(comm):
        c = create_box_cloud([[0, 1], [0, 1]], [17, 11], perturbation=0.15, seed=5, comm=comm)
        with LinearProblem(c, lambda x: 1 + x[:, 0] * x[:, 1], scheme="m-sph-harmonic", dirichlet="all",
                           dirichlet_values=lambda x: np.sin(x[:, 0]) + x[:, 1], source=2.0,
                           petsc_options={"ksp_type": "gmres", "pc_type": "jacobi", "ksp_rtol": 1e-13,
                                          "ksp_max_it": 5000}) as p:
            return c.gather_owned(p.solve())

    par, ser = solve(MPI.COMM_WORLD), solve(MPI.COMM_SELF)
    assert np.linalg.norm(par - ser) <= 1e-9 * np.linalg.norm(ser)


def test_the_scene_runner_uses_it():
    """run_scene's solution is the LinearProblem's on the scene's cloud (tensor, mixed conditions)."""
    comm = MPI.COMM_WORLD
    raw = {"name": "lp", "domain": {"box": [[0, 1], [0, 2]]}, "particles": {"n": [9, 13]},
           "physics": {"permeability": [[2.0, 0.5], [0.5, 1.0]]}, "exact": {"solution": "x + 2*y + x*y"},
           "boundary": {"dirichlet": ["ymin", "ymax"], "neumann": ["xmin", "xmax"]},
           "method": {"scheme": "mmpfa"}, "solver": LU}
    sc = parse_scene(raw)
    res = run_scene(sc, comm)
    ex = exact_solution_of(sc)
    c = build_cloud(sc, comm)
    with LinearProblem(c, np.array([[2.0, 0.5], [0.5, 1.0]]), scheme="mmpfa", dirichlet=["ymin", "ymax"],
                       dirichlet_values=ex.u, neumann=["xmin", "xmax"], neumann_values=ex.flux,
                       source=ex.source, petsc_options=LU) as p:
        u = p.solve()
    np.testing.assert_allclose(res.solution, u, rtol=0, atol=1e-10)
    assert res.record["error"]["l2_rel"] < 1e-2  # and it converges to the exact solution: 9 x 13 particles


def test_options_are_pushed_and_removed_and_unused_ones_refused():
    c = create_box_cloud([[0, 1], [0, 1]], [7, 7], comm=MPI.COMM_WORLD)
    p = LinearProblem(c, 1.0, dirichlet="all", dirichlet_values=1.0, petsc_options=LU,
                      petsc_options_prefix="lp_test_")
    u = p.solve()
    assert np.allclose(u, 1.0) and p.solver["ksp_type"] == "preonly" and p.solver["pc_type"] == "lu"
    assert not PETSc.Options().hasName("lp_test_ksp_type")
    p.destroy()
    p = LinearProblem(c, 1.0, dirichlet="all", petsc_options={**LU, "ksp_rtoll": 1e-3})
    with pytest.raises(ValueError, match=r"unknown or unused PETSc option\(s\): ksp_rtoll"):
        p.solve()
    p.destroy()


def test_bad_input_is_refused():
    c = create_box_cloud([[0, 1], [0, 1]], [7, 7], comm=MPI.COMM_WORLD)
    with pytest.raises(ValueError, match="unknown scheme 'sph'"):
        LinearProblem(c, 1.0, scheme="sph")
    with pytest.raises(ValueError, match="boolean mask"):
        LinearProblem(c, 1.0, dirichlet=np.zeros(3))
    aniso = np.broadcast_to(np.diag([1.0, 2.0]), (c.n_local, 2, 2))
    with pytest.raises(ValueError, match="needs a scalar mobility"):
        LinearProblem(c, aniso, scheme="m-sph", dirichlet="all").assemble()
    p = LinearProblem(c, 1.0, dirichlet=["xmin"], neumann=["xmax"])
    with pytest.raises(ValueError, match="neumann_values are needed"):
        p.assemble()
    p.destroy()
    with pytest.raises(TypeError, match="PointCloud, a dolfinx mesh or function space"):
        LinearProblem(np.zeros((3, 2)), 1.0)


def test_from_a_dolfinx_mesh_returns_a_function():
    dolfinx = pytest.importorskip("dolfinx")
    mesh = dolfinx.mesh.create_unit_square(MPI.COMM_WORLD, 12, 12)
    with LinearProblem(mesh, 1.0, scheme="m-sph", dirichlet="all", smoothing_factor=1.6,
                       dirichlet_values=lambda x: 1 + 2 * x[:, 0] - x[:, 1], petsc_options=LU) as p:
        uh = p.solve()
        xd = uh.function_space.tabulate_dof_coordinates()
        assert isinstance(uh, dolfinx.fem.Function)
        assert np.abs(uh.x.array - (1 + 2 * xd[:, 0] - xd[:, 1])).max() < 1e-8  # linear field reproduced
        assert p.solve(as_function=False).shape == (p.cloud.n_owned,)
