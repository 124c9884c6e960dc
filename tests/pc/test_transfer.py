"""Meshless transfer operators, Eqs. (5.32)-(5.38)."""

import numpy as np
import pytest
from mpi4py import MPI
from petsc4py import PETSc

from meshless_plugin.cloud import ownership_range
from meshless_plugin.pc import (
    build_prolongation,
    build_restriction,
    kmeans_coarse_points,
    lattice_coarse_points,
    partition_points,
    subdomain_coarse_points,
    transfer_pair,
)
from meshless_plugin.problems.benchmarks import cell_centres

comm = MPI.COMM_WORLD


def fine_points(n=24, dim=2):
    N = n**dim
    r0, r1 = ownership_range(N, comm)
    return cell_centres((n,) * dim, (1.0,) * dim, np.arange(r0, r1))


def apply(M, f_coarse_all, Y_or_None=None):
    x = M.createVecRight()
    c0, c1 = x.getOwnershipRange()
    x.setArray(f_coarse_all[c0:c1])
    y = M.createVecLeft()
    M.mult(x, y)
    out = y.getArray().copy()
    x.destroy()
    y.destroy()
    return out


@pytest.mark.parametrize("dim", [2, 3])
def test_first_order_prolongation_reproduces_linear(dim):
    """Eq. (5.33): exact for a linear pressure at both scales."""
    X = fine_points(12 if dim == 3 else 24, dim)
    Y = lattice_coarse_points(X, 4**dim, comm)
    P = build_prolongation(X, Y, comm, order=1)
    g = np.arange(1, dim + 1.0)
    pf = apply(P, Y @ g + 0.5)
    assert np.allclose(pf, X @ g + 0.5, atol=1e-10)
    P.destroy()


def test_zeroth_order_normalised_reproduces_constants_only():
    X = fine_points()
    Y = kmeans_coarse_points(X, 16, comm)
    P = build_prolongation(X, Y, comm, order=0)
    assert np.allclose(apply(P, np.ones(len(Y))), 1.0)
    err = comm.allreduce(np.abs(apply(P, Y[:, 0]) - X[:, 0]).max(), op=MPI.MAX)
    assert err > 1e-3  # Eq. (5.32) is not first-order consistent near the boundary
    P.destroy()


def test_restriction_normalised_average():
    X = fine_points()
    Y = lattice_coarse_points(X, (4, 4), comm)
    R = build_restriction(X, Y, comm, h=0.1)
    assert R.getSize() == (16, 576)
    x = R.createVecRight()
    x.set(1.0)
    y = R.createVecLeft()
    R.mult(x, y)
    assert np.allclose(y.getArray(), 1.0)
    for o in (R, x, y):
        o.destroy()


@pytest.mark.parametrize("dim", [2, 3])
def test_first_order_restriction_reproduces_linear(dim):
    """Eqs. (5.36)-(5.37): the first-order restriction is exact for a linear fine pressure, also at
    coarse points near the boundary, where the zeroth-order average (5.35) is not."""
    n = 10 if dim == 3 else 24
    X = fine_points(n, dim)
    Y = lattice_coarse_points(X, 3**dim, comm)
    Y[0] = 0.02  # a coarse point close to the corner: one-sided fine support
    g = np.arange(1, dim + 1.0)
    h = 2.1 / n
    errs = {}
    for order in (0, 1):
        R = build_restriction(X, Y, comm, h=h, order=order)
        x = R.createVecRight()
        x.setArray(X @ g + 0.5)
        y = R.createVecLeft()
        R.mult(x, y)
        c0, c1 = y.getOwnershipRange()
        errs[order] = comm.allreduce(float(np.abs(y.getArray() - (Y[c0:c1] @ g + 0.5)).max(initial=0.0)),
                                     op=MPI.MAX)
        for o in (R, x, y):
            o.destroy()
    assert errs[1] < 1e-10
    assert errs[0] > 1e-3


def test_prolongation_fails_collectively_when_h_too_small():
    X = fine_points()
    Y = lattice_coarse_points(X, (2, 2), comm)
    with pytest.raises(ValueError, match="outside every coarse"):
        build_prolongation(X, Y, comm, h=0.01)


@pytest.mark.parametrize("option", ["I", "II", "III", "IV", "V", "VI", "VII"])
def test_transfer_options(option):
    """Options (I)-(VII) of Eq. (5.38); ``W~R W^P = I`` (IV), ``W^R W~P = I`` (V)."""
    X = fine_points()
    Y = lattice_coarse_points(X, (4, 4), comm)
    Wp = build_prolongation(X, Y, comm, order=0)
    Wr = build_restriction(X, Y, comm, h=0.08)
    P, R = transfer_pair(Wp, Wr, option)
    assert P.getSize() == (576, 16) and R.getSize() == (16, 576)
    if option in ("IV", "V"):
        RP = R.matMult(P)
        Id = RP.duplicate()
        Id.zeroEntries()
        Id.shift(1.0)
        RP.axpy(-1.0, Id, structure=PETSc.Mat.Structure.DIFFERENT_NONZERO_PATTERN)
        assert RP.norm(PETSc.NormType.INFINITY) < 1e-8
        RP.destroy()
        Id.destroy()
    for o in (Wp, Wr, P, R):
        o.destroy()


def test_coarse_point_generators():
    X = fine_points()
    Yl = lattice_coarse_points(X, 16, comm)
    assert Yl.shape == (16, 2)
    Yk = kmeans_coarse_points(X, 16, comm)
    assert Yk.shape == (16, 2) and np.all((Yk > 0) & (Yk < 1))
    parts = partition_points(X, 9, comm, method="kmeans")
    Ys = subdomain_coarse_points(X, parts, comm=comm)
    assert Ys.shape[0] == comm.allreduce(int(parts.max()) + 1 if parts.size else 0, op=MPI.MAX)
    # identical on every rank
    assert np.allclose(comm.bcast(Yk), Yk)
