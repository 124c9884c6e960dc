"""The vectorised Cartesian TPFA against the face-by-face reference TPFA: the same scheme, Eqs. (4.4)-(4.5)."""

import numpy as np
import pytest
from petsc4py import PETSc

from meshless_plugin.problems.benchmarks import island_labels
from meshless_plugin.reference.grids import create_cartesian_grid
from meshless_plugin.reference.tpfa import assemble_cartesian_tpfa, assemble_tpfa


def _same(A, b, Ar, br):
    D = A.copy()
    D.axpy(-1.0, Ar, structure=PETSc.Mat.Structure.DIFFERENT_NONZERO_PATTERN)
    assert D.norm(PETSc.NormType.INFINITY) <= 1e-10 * A.norm(PETSc.NormType.INFINITY)
    db = b.copy()
    db.axpy(-1.0, br)
    assert db.norm() <= 1e-10 * b.norm()
    for o in (A, b, Ar, br, D, db):
        o.destroy()


def test_matches_reference_tpfa():
    shape, lengths = (12, 10), (10.0, 5.0)
    lab = island_labels(shape, lengths, n_per_side=2, radius=0.35)
    K = np.where(lab >= 0, 1e4, 1.0)
    A, b = assemble_cartesian_tpfa(shape, lengths, K, viscosity=1.0, dirichlet={"xmax": 2.0, "xmin": 1.0})
    grid = create_cartesian_grid([[0.0, lengths[0]], [0.0, lengths[1]]], shape)
    Ar, br = assemble_tpfa(grid, K, dirichlet={"xmax": 2.0, "xmin": 1.0})
    _same(A, b, Ar, br)


@pytest.mark.parametrize("mu", [1.0, 1.0e-3])
def test_matches_reference_tpfa_3d_neumann_source(mu):
    """3D, random K, Dirichlet + Neumann + a source: the cell-array form's total inflow per side and
    source per cell are the reference's flux density times the side area and ``f |V|``."""
    shape, lengths = (5, 4, 3), (2.0, 1.0, 0.5)
    K = np.exp(np.random.default_rng(1).normal(size=int(np.prod(shape))))
    q, f = 0.7, 0.3
    vol = float(np.prod(np.asarray(lengths) / np.asarray(shape)))
    A, b = assemble_cartesian_tpfa(shape, lengths, K, viscosity=mu, dirichlet={"zmax": 2.0},
                                   neumann={"ymin": q * lengths[0] * lengths[2]},
                                   source=np.full(K.size, f * vol))
    grid = create_cartesian_grid([[0.0, L] for L in lengths], shape)
    Ar, br = assemble_tpfa(grid, K / mu, dirichlet={"zmax": 2.0}, neumann={"ymin": q}, source=f)
    _same(A, b, Ar, br)
