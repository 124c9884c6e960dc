"""MPFA-O: linear exactness with full tensors (also distorted grids), convergence, rank independence."""

import importlib.util
from pathlib import Path

import numpy as np
import pytest
from mpi4py import MPI

from meshless_plugin.cloud import ownership_range
from meshless_plugin.reference.grids import SIDE_NAMES, create_cartesian_grid, create_distorted_grid
from meshless_plugin.reference.mpfa import assemble_mpfa
from meshless_plugin.reference.solve import solve_system
from meshless_plugin.reference.tpfa import assemble_tpfa

_spec = importlib.util.spec_from_file_location("_problems", Path(__file__).with_name("_problems.py"))
P = importlib.util.module_from_spec(_spec)
_spec.loader.exec_module(P)

comm = MPI.COMM_WORLD
LU = {"ksp_type": "preonly", "pc_type": "lu", "pc_factor_mat_solver_type": "mumps"}

GRIDS = {
    "cartesian 2D": lambda: create_cartesian_grid([[0, 1], [0, 2]], (5, 4)),
    "random quads": lambda: create_distorted_grid([[0, 1], [0, 1]], (6, 5), 0.3, seed=4),
    "smooth quads": lambda: create_distorted_grid([[0, 1], [0, 1]], (6, 6), 0.1, kind="smooth"),
    "cartesian 3D": lambda: create_cartesian_grid([[0, 1], [0, 1], [0, 1]], (3, 4, 3)),
    "random hexahedra": lambda: create_distorted_grid([[0, 1], [0, 1], [0, 1]], (4, 3, 3), 0.2, seed=1),
}


def _max_err(u, x, exact):
    return comm.allreduce(np.abs(u - exact(x)).max(initial=0.0), op=MPI.MAX)


@pytest.mark.parametrize("name", list(GRIDS))
def test_linear_exact_full_tensor(name):
    g = GRIDS[name]()
    d = g.dim
    K = P.K_FULL if d == 2 else P.K_FULL_3D
    u, q_for = P.linear(np.array([1.0, -2.0, 0.5])[:d])
    sides = SIDE_NAMES[: 2 * d]
    A, b = assemble_mpfa(g, K, {s: u for s in sides[:-2]}, {s: q_for(K) for s in sides[-2:]}, 0.0, comm)
    x, _ = solve_system(A, b, LU, "test_mpfa_")
    r0, r1 = ownership_range(g.num_cells, comm)
    assert _max_err(x, g.cell_centres[r0:r1], u) < 1e-10
    A.destroy()
    b.destroy()


def test_second_order_on_smooth_grids_and_tpfa_inconsistent():
    u, f, q = P.smooth_2d()
    hs, e_mpfa, e_tpfa = [], [], []
    for n in (6, 12, 24):
        g = create_distorted_grid([[0, 1], [0, 1]], (n, n), 0.08, kind="smooth")
        r0, r1 = ownership_range(g.num_cells, comm)
        w = g.volumes[r0:r1]
        for assemble, errs in ((assemble_mpfa, e_mpfa), (assemble_tpfa, e_tpfa)):
            A, b = assemble(g, P.K_FULL, {s: u for s in SIDE_NAMES[:3]}, {"ymax": q}, f, comm)
            x, _ = solve_system(A, b, LU, "test_mpfa_conv_")
            errs.append(np.sqrt(comm.allreduce(float(np.sum(w * (x - u(g.cell_centres[r0:r1])) ** 2)))))
            A.destroy()
            b.destroy()
        hs.append(1.0 / n)
    rate = np.polyfit(np.log(hs), np.log(e_mpfa), 1)[0]
    print(f"MPFA-O rate {rate:.3f}, errors {e_mpfa}, TPFA errors {e_tpfa}")
    assert rate == pytest.approx(2.0, abs=0.3)
    assert e_tpfa[-1] > 10 * e_mpfa[-1]  # TPFA ignores the cross terms of K


def test_rank_independent():
    import scipy.sparse as sp
    import scipy.sparse.linalg as spla

    g = create_distorted_grid([[0, 1], [0, 1]], (7, 6), 0.25, seed=9)
    rng = np.random.default_rng(4)
    L = rng.normal(size=(g.num_cells, 2, 2))
    K = np.einsum("cij,ckj->cik", L, L) + 0.5 * np.eye(2)
    bc = ({"xmin": 1.0, "ymax": lambda x: x[:, 0]}, {"xmax": 0.2})
    A, b = assemble_mpfa(g, K, *bc, lambda x: x[:, 1], comm)
    x, _ = solve_system(A, b, LU, "test_mpfa_rank_")
    r0, r1 = A.getOwnershipRange()
    full = np.zeros(g.num_cells)
    full[r0:r1] = x
    full = comm.allreduce(full)
    A1, b1 = assemble_mpfa(g, K, *bc, lambda x: x[:, 1], MPI.COMM_SELF)
    ip, ix, v = A1.getValuesCSR()
    ref = spla.spsolve(sp.csr_matrix((v, ix, ip), shape=A1.getSize()).tocsc(), b1.array)
    assert np.abs(full - ref).max() < 1e-10
    for o in (A, b, A1, b1):
        o.destroy()


def test_rejects_bad_tensor_and_side():
    g = create_cartesian_grid([[0, 1], [0, 1]], (2, 2))
    K = np.tile(np.eye(2), (4, 1, 1))
    K[3] = [[1.0, 3.0], [3.0, 1.0]]
    with pytest.raises(ValueError, match="cell 3 is not positive definite"):
        assemble_mpfa(g, K, {"xmin": 0.0}, None, None, comm)
    with pytest.raises(ValueError, match="'front'"):
        assemble_mpfa(g, 1.0, {"front": 0.0}, None, None, comm)
