"""TPFA, Eqs. (4.4)-(4.5): exactness on K-orthogonal grids, symmetry, checks and rank independence."""

import numpy as np
import pytest
from mpi4py import MPI

from meshless_plugin.cloud import ownership_range
from meshless_plugin.reference.grids import (
    SIDE_NAMES,
    create_cartesian_grid,
    create_distorted_grid,
    grid_to_dolfinx,
)
from meshless_plugin.reference.solve import solve_system
from meshless_plugin.reference.tpfa import assemble_tpfa

comm = MPI.COMM_WORLD
LU = {"ksp_type": "preonly", "pc_type": "lu", "pc_factor_mat_solver_type": "mumps"}


def _gather(u, r0, N):
    full = np.zeros(N)
    full[r0 : r0 + len(u)] = u
    return comm.allreduce(full)


@pytest.mark.parametrize("dim", [2, 3])
def test_linear_solution_exact_diagonal_K(dim):
    g = create_cartesian_grid([[0, 1], [0, 2], [-1, 0]][:dim], (5, 4, 3)[:dim])
    a = np.array([1.0, -2.0, 0.5])[:dim]
    Kd = np.array([2.0, 3.0, 0.5])[:dim]
    ue = lambda x: 1.0 + x @ a  # noqa: E731
    sides = SIDE_NAMES[: 2 * dim]
    A, b = assemble_tpfa(g, Kd, {s: ue for s in sides[:-1]}, {sides[-1]: lambda x, n: (n * Kd) @ a}, 0.0, comm)
    u, info = solve_system(A, b, LU, "test_tpfa_")
    r0, r1 = ownership_range(g.num_cells, comm)
    assert np.abs(u - ue(g.cell_centres[r0:r1])).max() < 1e-10
    A.destroy()
    b.destroy()


def test_matrix_symmetric_and_positive():
    g = create_cartesian_grid([[0, 1], [0, 1]], (6, 5))
    K = np.exp(np.random.default_rng(3).normal(size=g.num_cells))
    A, b = assemble_tpfa(g, K, {"xmin": 0.0}, None, 1.0, comm)
    assert A.isSymmetric(1e-13)
    assert A.getSize() == (30, 30)
    row_sums = A.getRowSum()
    assert row_sums.min()[1] >= -1e-12  # diagonally dominant M-matrix
    row_sums.destroy()
    A.destroy()
    b.destroy()


def test_full_tensor_on_cartesian_grid_is_inconsistent():
    """TPFA keeps n.K.r only: u = xy with off-diagonal K (f = -2 K_xy) is not approximated."""
    g = create_cartesian_grid([[0, 1], [0, 1]], (8, 8))
    K = np.array([[3.0, 1.0], [1.0, 2.0]])
    ue = lambda x: x[:, 0] * x[:, 1]  # noqa: E731
    A, b = assemble_tpfa(g, K, {s: ue for s in SIDE_NAMES[:4]}, None, -2.0 * K[0, 1], comm)
    u, _ = solve_system(A, b, LU, "test_tpfa_")
    r0, r1 = ownership_range(g.num_cells, comm)
    err = comm.allreduce(np.abs(u - ue(g.cell_centres[r0:r1])).max(initial=0.0), op=MPI.MAX)
    assert err > 1e-2
    A.destroy()
    b.destroy()


def test_negative_transmissibility_policy():
    g = create_distorted_grid([[0, 1], [0, 1]], (6, 6), 0.4, seed=2)
    K = np.array([[100.0, 0.0], [0.0, 0.01]])
    with pytest.raises(ValueError, match="non-positive one-sided transmissibility at a face of cell"):
        assemble_tpfa(g, K, {"xmin": 0.0}, None, None, comm, negative="raise")
    A, b = assemble_tpfa(g, K, {"xmin": 0.0}, None, None, comm)
    assert A.isSymmetric(1e-12)
    A.destroy()
    b.destroy()


@pytest.mark.parametrize(
    "K, match",
    [
        (lambda x: np.where(x[:, 0] > 0.6, np.nan, 1.0), "cell 2"),
        (np.array([[2.0, 50.0], [50.0, 200.0]]), "not positive definite"),
        (np.array([[1.0, 0.5], [0.0, 1.0]]), "not symmetric"),
        (np.zeros((3, 7)), "shape"),
    ],
)
def test_bad_tensors_are_rejected_collectively(K, match):
    g = create_cartesian_grid([[0, 1], [0, 1]], (3, 1))
    with pytest.raises(ValueError, match=match):
        assemble_tpfa(g, K, {"xmin": 0.0}, None, None, comm)


def test_bad_boundary_key():
    g = create_cartesian_grid([[0, 1], [0, 1]], (2, 2))
    with pytest.raises(ValueError, match="'zmax'"):
        assemble_tpfa(g, 1.0, {"zmax": 0.0}, None, None, comm)


def test_heterogeneous_rank_independent_reference():
    """Same matrix/solution on any number of ranks: compared with a serial scipy solve of the same system."""
    import scipy.sparse as sp
    import scipy.sparse.linalg as spla

    g = create_distorted_grid([[0, 1], [0, 1]], (7, 6), 0.2, seed=5)
    K = np.exp(np.random.default_rng(1).normal(size=(g.num_cells, 2)))
    f = lambda x: np.sin(3 * x[:, 0]) + x[:, 1]  # noqa: E731
    A, b = assemble_tpfa(g, K, {"xmin": 1.0, "ymax": lambda x: x[:, 0]}, {"xmax": 0.3}, f, comm)
    u, _ = solve_system(A, b, LU, "test_tpfa_")
    r0, r1 = A.getOwnershipRange()
    full = _gather(u, r0, g.num_cells)
    # rebuild the serial matrix on COMM_SELF
    A1, b1 = assemble_tpfa(g, K, {"xmin": 1.0, "ymax": lambda x: x[:, 0]}, {"xmax": 0.3}, f, MPI.COMM_SELF)
    ip, ix, v = A1.getValuesCSR()
    ref = spla.spsolve(sp.csr_matrix((v, ix, ip), shape=A1.getSize()).tocsc(), b1.array)
    assert np.abs(full - ref).max() < 1e-10
    for o in (A, b, A1, b1):
        o.destroy()


@pytest.mark.parametrize("dim", [2, 3])
def test_dolfinx_mesh_matches_grid(dim):
    g = create_cartesian_grid([[0, 1], [0, 1], [0, 1]][:dim], (5, 4, 3)[:dim])
    mesh = grid_to_dolfinx(g, comm)
    rng = np.random.default_rng(2)
    K = np.exp(rng.normal(size=(g.num_cells, dim)))
    bc = {"xmin": 1.0, "xmax": lambda x: x[:, 1]}
    A, b = assemble_tpfa(mesh, K, bc, {"ymin": 0.5}, 2.0)
    u, _ = solve_system(A, b, LU, "test_tpfa_")
    A1, b1 = assemble_tpfa(g, K, bc, {"ymin": 0.5}, 2.0, MPI.COMM_SELF)
    u1, _ = solve_system(A1, b1, LU, "test_tpfa_self_")
    nown = mesh.topology.index_map(dim).size_local
    orig = np.asarray(mesh.topology.original_cell_index)[:nown]
    assert np.abs(u - u1[orig]).max(initial=0.0) < 1e-10
    for o in (A, b, A1, b1):
        o.destroy()


def test_dolfinx_tetrahedra_linear_diagonal_on_uniform_mesh():
    """Simplices: TPFA runs on a tetrahedral mesh; the discrete maximum principle holds."""
    import dolfinx.mesh as dm

    mesh = dm.create_unit_cube(comm, 3, 3, 3, dm.CellType.tetrahedron, ghost_mode=dm.GhostMode.shared_facet)
    A, b = assemble_tpfa(mesh, 1.0, {"xmin": 1.0, "xmax": 0.0}, None, None)
    u, _ = solve_system(A, b, LU, "test_tpfa_tet_")
    lo = comm.allreduce(u.min(initial=np.inf), op=MPI.MIN)
    hi = comm.allreduce(u.max(initial=-np.inf), op=MPI.MAX)
    assert 0.0 < lo and hi < 1.0
    A.destroy()
    b.destroy()
