"""Deflation spaces (5.24), (5.39)-(5.40), the rank test, the coarse-level steps."""

import numpy as np
import pytest
from mpi4py import MPI

from meshless_plugin._parallel import gather_dense, local_csr
from meshless_plugin.pc import (
    build_prolongation,
    check_full_rank,
    galerkin_coarse_operator,
    independent_columns,
    lattice_coarse_points,
    levelset_vectors,
    meshless_vectors,
    mixed_vectors,
    partition_points,
    physics_vectors,
    restriction_smoothed_basis,
    subdomain_levelset_vectors,
    subdomain_vectors,
)
from meshless_plugin.problems.benchmarks import create_islands_problem

comm = MPI.COMM_WORLD


@pytest.fixture(scope="module")
def islands():
    pr = create_islands_problem(32, 1e6, n_per_side=4, radius=0.3)
    yield pr
    pr.destroy()


def colsums(Z):
    return comm.allreduce(np.asarray(local_csr(Z).sum(axis=0)).ravel(), op=MPI.SUM)


def test_subdomain_vectors_partition_of_unity(islands):
    parts = partition_points(islands.coordinates, 16, comm)
    Z = subdomain_vectors(parts, comm)
    assert Z.getSize() == (1024, 16)
    assert np.allclose(local_csr(Z).sum(axis=1), 1.0)
    assert np.allclose(colsums(Z), 64.0)
    Z.destroy()


def test_physics_and_levelset_vectors(islands):
    Z1 = physics_vectors(islands.labels, comm)
    assert Z1.getSize()[1] == 16
    Zl = levelset_vectors(islands.K, comm, n_levels=2)
    assert Zl.getSize()[1] == 2
    parts = partition_points(islands.coordinates, 4, comm)
    Zsl = subdomain_levelset_vectors(parts, islands.K, comm)
    assert Zsl.getSize()[1] == 8
    # the high-permeability level set is the sum of the island vectors
    Zm = mixed_vectors([Z1, Zl])
    assert Zm.getSize()[1] == 17  # sum of islands == high level set: one column dropped
    for Z in (Z1, Zl, Zsl, Zm):
        Z.destroy()


def test_rank_deficient_space_is_reported(islands):
    Z1 = physics_vectors(islands.labels, comm, complement=True)
    parts = partition_points(islands.coordinates, 1, comm)
    Zc = subdomain_vectors(parts, comm)  # the constant vector = sum of the columns of Z1
    Zall = mixed_vectors([Z1, Zc])
    assert Zall.getSize()[1] == Z1.getSize()[1]
    import scipy.sparse as sp

    from meshless_plugin._parallel import mat_from_local_csr

    bad = mat_from_local_csr(sp.hstack([local_csr(Z1), local_csr(Zc)], format="csr"), 18, comm)
    assert independent_columns(bad).size == 17
    with pytest.raises(ValueError, match="rank deficient"):
        check_full_rank(bad)
    for Z in (Z1, Zc, Zall, bad):
        Z.destroy()


@pytest.mark.parametrize("option", ["I", "IV", "V"])
def test_meshless_vectors(islands, option):
    Y = lattice_coarse_points(islands.coordinates, 16, comm)
    P = build_prolongation(islands.coordinates, Y, comm)
    Z = meshless_vectors(P, option, A=islands.A, n_vectors=8 if option != "I" else None)
    assert Z.getSize() == (1024, 16 if option == "I" else 8)
    check_full_rank(Z)
    P.destroy()
    Z.destroy()


def test_galerkin_and_reuse(islands):
    Y = lattice_coarse_points(islands.coordinates, 16, comm)
    P = build_prolongation(islands.coordinates, Y, comm)
    E = galerkin_coarse_operator(islands.A, P)
    E1 = gather_dense(E)
    assert np.allclose(E1, E1.T, rtol=1e-10, atol=1e-12 * np.abs(E1).max())
    A2 = islands.A.copy()
    A2.scale(2.0)
    galerkin_coarse_operator(A2, P, E=E)
    assert np.allclose(gather_dense(E), 2 * E1)
    for o in (P, E, A2):
        o.destroy()


def test_restriction_smoothed_basis_keeps_partition_of_unity(islands):
    Y = lattice_coarse_points(islands.coordinates, 16, comm)
    P0 = build_prolongation(islands.coordinates, Y, comm, order=0, h_factor=0.6)
    P = restriction_smoothed_basis(islands.A, P0, iterations=5)
    Pl = local_csr(P)
    assert np.allclose(Pl.sum(axis=1), 1.0)
    assert Pl.nnz <= local_csr(P0).nnz
    # the energy of the basis decreases
    E0, E1 = galerkin_coarse_operator(islands.A, P0), galerkin_coarse_operator(islands.A, P)
    assert gather_dense(E1).trace() < gather_dense(E0).trace()
    for o in (P0, P, E0, E1):
        o.destroy()
