"""METIS graph partitions (:func:`meshless_plugin.pc.partition_graph`) for the subdomain vectors (5.24)."""

import sys

import numpy as np
import pytest
import scipy.sparse as sp
from mpi4py import MPI
from petsc4py import PETSc
from scipy.sparse.csgraph import connected_components

from meshless_plugin._parallel import local_csr
from meshless_plugin.pc import build_deflation_space, partition_graph, set_appctx
from meshless_plugin.problems.benchmarks import create_islands_problem
from meshless_plugin.reference.tpfa import assemble_cartesian_tpfa

comm = MPI.COMM_WORLD
NEEDS_METIS = "pymetis is not installed (optional; `pip install pymetis` or ./setup.sh)"


def _metis():
    return pytest.importorskip("pymetis", reason=NEEDS_METIS)


def _grid(n=40, comm_=comm):
    rng = np.random.default_rng(3)
    K = 10.0 ** rng.uniform(-1, 1, n * n)  # mildly heterogeneous: the pattern is what matters
    A, b = assemble_cartesian_tpfa((n, n), (1.0, 1.0), K, comm_, dirichlet={"xmin": 1.0})
    b.destroy()
    return A


def _gathered(A, lab):
    """Global symmetric pattern (on every rank) and global labels."""
    G = sp.vstack(comm.allgather(local_csr(A))).tocsr() if comm.size > 1 else local_csr(A)
    return (abs(G) + abs(G).T).tocsr(), np.concatenate(comm.allgather(lab))


def _islands_cut(pr, lab):
    lab = np.concatenate(comm.allgather(lab))
    il = np.concatenate(comm.allgather(pr.labels))
    return int(sum(np.unique(lab[il == k]).size > 1 for k in range(il.max() + 1)))


@pytest.fixture(scope="module")
def grid():
    A = _grid()
    yield A
    A.destroy()


@pytest.fixture(scope="module")
def islands():
    pr = create_islands_problem(48, 1e6)
    yield pr
    pr.destroy()


@pytest.mark.parametrize("n_parts", [2, 7, 16])
def test_labels_cover_rows_balanced_connected(grid, n_parts):
    """One label per owned row, exactly ``n_parts`` parts, balanced within 10 %, each part connected."""
    _metis()
    lab = partition_graph(grid, n_parts)
    r0, r1 = grid.getOwnershipRange()
    assert lab.shape == (r1 - r0,) and lab.dtype == np.int64
    G, glab = _gathered(grid, lab)
    counts = np.bincount(glab)
    assert glab.min() == 0 and counts.size == n_parts and counts.min() > 0
    assert counts.max() <= 1.10 * glab.size / n_parts, counts
    for p in range(n_parts):
        idx = np.flatnonzero(glab == p)
        ncomp = connected_components(G[idx][:, idx], directed=False)[0]
        assert ncomp == 1, f"part {p} has {ncomp} components"


def test_parallel_equals_serial(grid):
    """The distributed matrix gives the labels of the same matrix as a SeqAIJ on one rank (same seed)."""
    _metis()
    lab = np.concatenate(comm.allgather(partition_graph(grid, 12, seed=5)))
    A_self = _grid(comm_=MPI.COMM_SELF)
    assert A_self.getType() == "seqaij"
    ref = partition_graph(A_self, 12, seed=5)
    A_self.destroy()
    np.testing.assert_array_equal(lab, ref)
    # and the partition is a valid one on its own: all rows, 12 non-empty parts
    assert np.bincount(lab).size == 12 and np.bincount(lab).min() > 0


def test_trivial_and_compressed(grid):
    """``n_parts = 1`` is one part; ``n_parts = N`` labels every row with consecutive labels."""
    _metis()
    assert not partition_graph(grid, 1).any()
    small = _grid(4)  # 16 rows
    glab = np.concatenate(comm.allgather(partition_graph(small, 16)))
    small.destroy()
    assert glab.size == 16
    assert np.array_equal(np.unique(glab), np.arange(glab.max() + 1))  # no gaps (empty parts dropped)


def test_coefficient_weights_keep_islands(islands):
    """Coefficient-weighted edges keep the high-permeability islands inside one part."""
    _metis()
    cut = {w: [_islands_cut(islands, partition_graph(islands.A, nd, weights=w)) for nd in (16, 64)]
           for w in ("none", "coefficient")}
    # measured (serial and 2 ranks): none [20, 44], coefficient [1, 0] of 64 islands
    assert cut["coefficient"][1] == 0, cut
    assert all(c <= 2 for c in cut["coefficient"]), cut
    assert all(cw < cn for cw, cn in zip(cut["coefficient"], cut["none"])), cut


def _deflation_its(pr, extra):
    prefix = "tpart_"
    opts = PETSc.Options()
    full = {"pc_type": "python", "pc_python_type": "meshless_plugin.pc.DeflationPC",
            "deflation_space": "subdomain", "deflation_pc_type": "sor", **extra}
    for k, v in full.items():
        opts[prefix + k] = v
    ksp = PETSc.KSP().create(comm=pr.A.getComm())
    ksp.setOptionsPrefix(prefix)
    ksp.setOperators(pr.A)
    ksp.setType("cg")
    ksp.setNormType(PETSc.KSP.NormType.UNPRECONDITIONED)
    ksp.setTolerances(rtol=1e-8, max_it=1000)
    set_appctx(ksp.getPC(), coordinates=pr.coordinates)
    ksp.setFromOptions()
    x = pr.b.duplicate()
    try:
        ksp.solve(pr.b, x)
        its, reason = ksp.getIterationNumber(), ksp.getConvergedReason()
        r = pr.b.duplicate()
        pr.A.mult(x, r)
        r.aypx(-1.0, pr.b)
        rel = r.norm() / pr.b.norm()
        r.destroy()
    finally:
        for k in full:
            opts.delValue(prefix + k)
        ksp.destroy()
        x.destroy()
    return its, reason, rel


@pytest.mark.parametrize("n_parts", [16, 64])
def test_deflation_pc_metis_converges(islands, n_parts):
    """``-deflation_space subdomain -deflation_partition metis`` (CG, BNN, SOR) on the 48 x 48 islands.

    The lattice boxes are aligned with the 8 x 8 islands here (the best case for a geometric
    partition); METIS only sees the matrix. With the default coefficient weights the 64 METIS parts
    keep every island whole and match the lattice; unweighted METIS cuts islands and is far slower.
    """
    _metis()
    res = {name: _deflation_its(islands, {"deflation_n_parts": n_parts, **extra}) for name, extra in {
        "lattice": {"deflation_partition": "lattice"},
        "metis": {"deflation_partition": "metis"},  # default weights: coefficient
        "metis-none": {"deflation_partition": "metis", "deflation_partition_weights": "none"},
    }.items()}
    if comm.rank == 0:
        print(f"\n{n_parts} parts, CG iterations:", {k: v[0] for k, v in res.items()})
    for name, (its, reason, rel) in res.items():
        assert reason > 0 and rel <= 1e-6, (name, its, reason, rel)
    # measured serially: 16 parts lattice 52, metis 305, metis-none 305; 64 parts 19, 19, 417
    # (2 ranks, block SOR: 65, 348, 383; 22, 22, 486)
    if n_parts == 64:
        assert res["metis"][0] <= 1.5 * res["lattice"][0] + 5, res
        assert res["metis-none"][0] >= 3 * res["metis"][0], res
    else:
        assert res["metis"][0] <= 600, res


def test_admms_partition_option(islands):
    """``-admms_partition metis`` builds the ADMMS fine space from a METIS partition."""
    _metis()
    prefix = "tadm_"
    opts = PETSc.Options()
    full = {"pc_type": "python", "pc_python_type": "meshless_plugin.pc.ADMMSPC",
            "admms_space": "subdomain", "admms_n_parts": 16, "admms_partition": "metis"}
    for k, v in full.items():
        opts[prefix + k] = v
    ksp = PETSc.KSP().create(comm=islands.A.getComm())
    ksp.setOptionsPrefix(prefix)
    ksp.setOperators(islands.A)
    ksp.setType("cg")
    ksp.setTolerances(rtol=1e-8, max_it=400)
    set_appctx(ksp.getPC(), coordinates=islands.coordinates)
    ksp.setFromOptions()
    x = islands.b.duplicate()
    try:
        ksp.solve(islands.b, x)
        its, reason = ksp.getIterationNumber(), ksp.getConvergedReason()
        ctx = ksp.getPC().getPythonContext()
        d = ctx._Zf.getSize()[1]
    finally:
        for k in full:
            opts.delValue(prefix + k)
        ksp.destroy()
        x.destroy()
    assert reason > 0, (its, reason)
    assert d == 16


def test_build_deflation_space_metis_needs_no_coordinates(islands):
    """The METIS subdomain space is built from the matrix alone: 16 disjoint indicator columns (5.24)."""
    _metis()
    Z = build_deflation_space("subdomain", islands.A, n_parts=16, partition="metis")
    Zl = local_csr(Z)
    assert Z.getSize()[1] == 16
    assert np.allclose(Zl.sum(axis=1), 1.0)  # every row in exactly one subdomain
    assert comm.allreduce(Zl.nnz) == islands.A.getSize()[0]
    Z.destroy()


@pytest.mark.parametrize("n_parts", [0, -3, 1601])
def test_bad_n_parts(grid, n_parts):
    _metis()
    with pytest.raises(ValueError, match="n_parts"):
        partition_graph(grid, n_parts)


def test_bad_weights_and_matrix(grid):
    _metis()
    with pytest.raises(ValueError, match="weights"):
        partition_graph(grid, 4, weights="strong")  # type: ignore[arg-type]
    D = PETSc.Mat().createDense(((PETSc.DECIDE, 8), (PETSc.DECIDE, 8)), comm=comm)
    D.assemble()
    with pytest.raises(ValueError, match="AIJ"):
        partition_graph(D, 2)
    D.destroy()


def test_unknown_partition_option(islands):
    """An unknown ``partition`` names the key and the allowed values (before any METIS import)."""
    with pytest.raises(ValueError, match=r"'partition'.*lattice.*kmeans.*metis"):
        build_deflation_space("subdomain", islands.A, coordinates=islands.coordinates, partition="scotch")
    with pytest.raises(ValueError, match=r"'partition_weights'.*none.*coefficient"):
        build_deflation_space("subdomain", islands.A, coordinates=islands.coordinates, partition="metis",
                              partition_weights="heavy")


def test_missing_pymetis_message(grid, monkeypatch):
    """Without pymetis: an ImportError on every rank that says how to install it."""
    monkeypatch.setitem(sys.modules, "pymetis", None)  # makes `import pymetis` raise ImportError
    with pytest.raises(ImportError, match=r"pip install pymetis.*setup\.sh"):
        partition_graph(grid, 4)
    with pytest.raises(ImportError, match="pip install pymetis"):
        build_deflation_space("subdomain", grid, n_parts=4, partition="metis")


_AFTER_DOLFINX = """
import numpy as np
from mpi4py import MPI
import dolfinx  # puts the system libmetis.so.5 (32-bit idx_t) into the global symbol scope
{extra}
from meshless_plugin.pc import partition_graph
from meshless_plugin.reference.tpfa import assemble_cartesian_tpfa
A, _ = assemble_cartesian_tpfa((12, 12), (1.0, 1.0), np.ones(144), MPI.COMM_SELF)
try:
    print("counts", np.bincount(partition_graph(A, 4)).tolist())
except ImportError as e:
    print("ImportError", e)
"""


@pytest.mark.serial_only
@pytest.mark.parametrize("extra", ["", "import pymetis._internal"])
def test_metis_after_dolfinx(extra):
    """pymetis keeps its own METIS when dolfinx was imported first; a mis-bound one is reported."""
    _metis()
    pytest.importorskip("dolfinx")
    import subprocess

    out = subprocess.run([sys.executable, "-c", _AFTER_DOLFINX.format(extra=extra)], capture_output=True,
                         text=True, timeout=120)
    assert out.returncode == 0, out.stderr[-2000:]
    ok = "counts [36, 36, 36, 36]" in out.stdout
    if extra:  # imported without RTLD_DEEPBIND after dolfinx: bound to the system METIS on Debian 13
        ok = ok or "ImportError pymetis is installed but its METIS calls fail (" in out.stdout
    assert ok, out.stdout
