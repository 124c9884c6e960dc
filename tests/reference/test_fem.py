"""FEM references through dolfinx: linear exactness, convergence orders, timings/KSP record."""

import importlib.util
from pathlib import Path

import numpy as np
import pytest
from mpi4py import MPI

from meshless_plugin.reference.fem import create_dg0_tensor, l2_error, solve_fem, solve_mixed_rt
from meshless_plugin.reference.grids import create_distorted_grid, grid_to_dolfinx

_spec = importlib.util.spec_from_file_location("_problems", Path(__file__).with_name("_problems.py"))
P = importlib.util.module_from_spec(_spec)
_spec.loader.exec_module(P)

comm = MPI.COMM_WORLD
SIDES2 = ("xmin", "xmax", "ymin", "ymax")


def _tri(n):
    import dolfinx.mesh as dm

    return dm.create_rectangle(comm, [[0.0, 0.0], [1.0, 1.0]], [n, n], dm.CellType.triangle)


def _rate(h, e):
    return np.polyfit(np.log(h), np.log(e), 1)[0]


@pytest.mark.parametrize("kind", ["triangles", "distorted quads"])
def test_p1_linear_exact_full_tensor(kind):
    u, q_for = P.linear([1.0, -2.0])
    K = P.K_FULL
    if kind == "triangles":
        mesh = _tri(5)
    else:
        mesh = grid_to_dolfinx(create_distorted_grid([[0, 1], [0, 1]], (5, 5), 0.25, seed=3), comm)
    r = solve_fem(mesh, K, {"xmin": u, "xmax": u, "ymin": u}, {"ymax": q_for(K)}, None, degree=1,
                  petsc_options_prefix="test_fem_lin_")
    err = comm.allreduce(np.abs(r.cell_values - u(r.cell_centres)).max(initial=0.0), op=MPI.MAX)
    assert err < 1e-10
    assert np.abs(r.dof_values - u(r.dof_coordinates)).max(initial=0.0) < 1e-10
    assert r.converged_reason > 0 and r.iterations >= 1
    assert set(r.timings) == {"forms", "assemble", "setup", "solve"}


@pytest.mark.parametrize("degree, order", [(1, 2.0), (2, 3.0)])
def test_lagrange_convergence_full_tensor(degree, order):
    u, f, q = P.smooth_2d()
    hs, errs = [], []
    for n in (4, 8, 16):
        r = solve_fem(_tri(n), P.K_FULL, {s: u for s in SIDES2[:3]}, {"ymax": q}, f, degree=degree,
                      petsc_options_prefix=f"test_fem_p{degree}_")
        hs.append(1.0 / n)
        errs.append(l2_error(r.u, u))
    assert _rate(hs, errs) == pytest.approx(order, abs=0.2)


def test_rt0_pressure_converges_first_order():
    u, f, q = P.smooth_2d()
    hs, errs = [], []
    for n in (4, 8, 16):
        r = solve_mixed_rt(_tri(n), P.K_FULL, {s: u for s in SIDES2[:3]}, {"ymax": q}, f, degree=1)
        hs.append(1.0 / n)
        errs.append(l2_error(r.u, u))
    assert _rate(hs, errs) == pytest.approx(1.0, abs=0.15)
    assert r.flux is not None


def test_cellwise_K_and_bad_K():
    g = create_distorted_grid([[0, 1], [0, 1]], (4, 4), 0.2, seed=1)
    mesh = grid_to_dolfinx(g, comm)
    Kc = np.tile(P.K_FULL, (g.num_cells, 1, 1))
    Kf = create_dg0_tensor(mesh, Kc)
    u, q_for = P.linear([0.5, 1.0])
    r = solve_fem(mesh, Kf, {"xmin": u, "xmax": u}, {"ymin": q_for(P.K_FULL), "ymax": q_for(P.K_FULL)})
    assert comm.allreduce(np.abs(r.cell_values - u(r.cell_centres)).max(initial=0.0), op=MPI.MAX) < 1e-10
    Kc[5, 0, 0] = np.nan
    with pytest.raises(ValueError, match="cell 5 is not finite"):
        create_dg0_tensor(mesh, Kc)
    with pytest.raises(ValueError, match="unknown dirichlet boundary side 'top'"):
        solve_fem(mesh, 1.0, {"top": 0.0})


def test_serial_and_parallel_agree():
    """The same P1 problem on COMM_WORLD and on COMM_SELF (LU both): values per original cell agree."""
    u, f, q = P.smooth_2d()
    g = create_distorted_grid([[0, 1], [0, 1]], (6, 5), 0.2, seed=2)
    lu = {"ksp_type": "preonly", "pc_type": "lu", "pc_factor_mat_solver_type": "mumps"}
    args = (P.K_FULL, {"xmin": u, "ymin": u}, {"xmax": q, "ymax": q}, f)
    r = solve_fem(grid_to_dolfinx(g, comm), *args, petsc_options=lu, petsc_options_prefix="test_fem_par_")
    r1 = solve_fem(grid_to_dolfinx(g, MPI.COMM_SELF), *args, petsc_options=lu, petsc_options_prefix="test_fem_ser_")
    ref = np.empty(g.num_cells)
    ref[r1.cell_ids] = r1.cell_values
    assert np.abs(r.cell_values - ref[r.cell_ids]).max(initial=0.0) < 1e-10
