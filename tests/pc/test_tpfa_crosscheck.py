"""Our Cartesian TPFA generator against the reference TPFA of meshless_plugin.reference."""

import numpy as np
import pytest
from petsc4py import PETSc

from meshless_plugin.problems.benchmarks import island_labels
from meshless_plugin.reference.tpfa import assemble_cartesian_tpfa

tpfa = pytest.importorskip("meshless_plugin.reference.tpfa")
grids = pytest.importorskip("meshless_plugin.reference.grids")


def test_matches_reference_tpfa():
    shape, lengths = (12, 10), (10.0, 5.0)
    lab = island_labels(shape, lengths, n_per_side=2, radius=0.35)
    K = np.where(lab >= 0, 1e4, 1.0)
    A, b = assemble_cartesian_tpfa(shape, lengths, K, viscosity=1.0, dirichlet={"xmax": 2.0, "xmin": 1.0})
    grid = grids.create_cartesian_grid([[0.0, lengths[0]], [0.0, lengths[1]]], shape)
    Ar, br = tpfa.assemble_tpfa(grid, K, dirichlet={"xmax": 2.0, "xmin": 1.0})
    D = A.copy()
    D.axpy(-1.0, Ar, structure=PETSc.Mat.Structure.DIFFERENT_NONZERO_PATTERN)
    assert D.norm(PETSc.NormType.INFINITY) <= 1e-10 * A.norm(PETSc.NormType.INFINITY)
    db = b.copy()
    db.axpy(-1.0, br)
    assert db.norm() <= 1e-10 * b.norm()
    for o in (A, b, Ar, br, D, db):
        o.destroy()
