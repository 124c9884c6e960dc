"""Test problems of section 5.4: sizes, symmetry, independence of the number of ranks."""

import os

import numpy as np
import pytest
from mpi4py import MPI
from petsc4py import PETSc

from meshless_plugin.io.spe10 import MILLIDARCY, load_spe10_layer
from meshless_plugin.problems.benchmarks import (
    create_fractured_problem,
    create_islands_problem,
    create_spe10_problem,
    impes_mobility_sequence,
)


def _norms(pr):
    x = pr.A.createVecRight()
    x.setArray(np.sin(pr.coordinates.sum(axis=1)))
    y = pr.A.createVecLeft()
    pr.A.mult(x, y)
    out = (pr.A.norm(PETSc.NormType.FROBENIUS), y.norm(), pr.b.norm())
    x.destroy()
    y.destroy()
    return out


def test_islands_matches_thesis_size():
    """100 x 100 grid: 10000 unknowns and 49600 non-zeros, as in section 5.4.1."""
    with create_islands_problem(100) as pr:
        assert pr.A.getSize() == (10000, 10000)
        assert int(pr.A.getInfo(PETSc.Mat.InfoType.GLOBAL_SUM)["nz_used"]) == 49600
        assert pr.A.isSymmetric(1e-10)
        n_islands = MPI.COMM_WORLD.allreduce(set(pr.labels[pr.labels >= 0].tolist()), op=MPI.BOR)
        assert len(n_islands) == 64


@pytest.mark.parametrize("make, ref", [
    (lambda: create_islands_problem(30, 1e4), (362266.67213752394, 50206.31382787313, 10705770179.316185)),
    (lambda: create_fractured_problem(40, 1e6), (903569.6734211661, 20896.92175753474, 9271563317.43745)),
])
def test_independent_of_ranks(make, ref):
    """The same matrix and right-hand side for any number of ranks (reference values: serial run)."""
    with make() as pr:
        assert np.allclose(_norms(pr), ref, rtol=1e-10)


def test_fractured_appends_fracture_cells():
    with create_fractured_problem(60, 1e6) as pr:
        N = pr.A.getSize()[0]
        nf = pr.extra["n_fracture_cells"]
        assert N == 3600 + nf and nf > 30
        assert pr.A.isSymmetric(1e-8)
        ids = MPI.COMM_WORLD.allreduce(set(pr.labels[pr.labels >= 0].tolist()), op=MPI.BOR)
        assert len(ids) == 30
        # row sums are >= 0 (M-matrix with Dirichlet on one side)
        one = pr.A.createVecRight()
        one.set(1.0)
        rs = pr.A.createVecLeft()
        pr.A.mult(one, rs)
        assert rs.min()[1] > -1e-12 * pr.A.norm()
        one.destroy()
        rs.destroy()


def test_spe10_layer85():
    with create_spe10_problem(85) as pr:
        assert pr.A.getSize() == (13200, 13200)
        kmin = MPI.COMM_WORLD.allreduce(pr.K.min(), op=MPI.MIN) / MILLIDARCY
        assert kmin == pytest.approx(2.27e-3, rel=0.01)


_FULL = os.environ.get("MESHLESS_SPE10_PATH")
needs_full = pytest.mark.skipif(
    not (_FULL and os.path.isfile(os.path.join(_FULL, "layers", "layer_84.csv.gz"))),
    reason="the full SPE10 field is not available: set MESHLESS_SPE10_PATH to a directory with layers/layer_KK.csv.gz",
)


@needs_full
def test_spe10_two_layers_from_full_field():
    """Layers 84-85 (3D, 60 x 220 x 2) from MESHLESS_SPE10_PATH; layer 85's K is the shipped layer's."""
    with create_spe10_problem([84, 85]) as pr:
        assert pr.A.getSize() == (26400, 26400) and pr.shape == (60, 220, 2)
        assert pr.A.isSymmetric(1e-10)
        r0, r1 = pr.A.getOwnershipRange()
        k85 = load_spe10_layer(85, path=_FULL)[:, :, 0]
        expected = np.stack([np.zeros_like(k85), k85], axis=2).ravel()[r0:r1] * MILLIDARCY
        top = np.arange(r0, r1) % 2 == 1  # x-slowest numbering: layer index fastest
        assert np.array_equal(pr.K[top], expected[top])


def test_spe10_missing_layers_refused(monkeypatch):
    """Without the full field, a layer that is not shipped is refused, naming the variable to set."""
    monkeypatch.delenv("MESHLESS_SPE10_PATH", raising=False)
    with pytest.raises(FileNotFoundError, match="MESHLESS_SPE10_PATH"):
        create_spe10_problem([84, 85])


def test_impes_sequence_bounds():
    x = np.linspace(0, 10, 11)[:, None]
    seq = impes_mobility_sequence(x, 20, length=10.0)
    assert len(seq) == 20
    assert all(np.all((m > 0.16) & (m <= 1.0 + 1e-12)) for m in seq)
    assert seq[-1][0] > seq[0][0]
