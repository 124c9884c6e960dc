"""Smallest case of comparisons/pc/thesis_tables.py (Tables 5.2-5.9, ``--quick``)."""

import json

from mpi4py import MPI


def test_thesis_tables_quick(tmp_path, comparison):
    tables = comparison("pc/thesis_tables")
    comm = MPI.COMM_WORLD
    out = comm.bcast(str(tmp_path / "out"), root=0)  # one directory (rank 0 writes)
    # all tables serially (~5 s); on more ranks the two with the trends checked below
    which = list(tables.ALL_TABLES) if comm.size == 1 else ["5.5", "5.6"]
    assert tables.main(["--quick", "--tables", *which, "--out", out]) == 0
    comm.Barrier()
    rows = json.load(open(f"{out}/thesis_tables.json"))
    assert {r["table"] for r in rows} == set(which)
    # every entry converged (a negative number is a failure to converge, None a PETSc error)
    runs = [r for r in rows if not r["space"].startswith("GMRES")]
    assert all(isinstance(r["ours"], int) and r["ours"] > 0 for r in runs), \
        [r for r in runs if not (isinstance(r["ours"], int) and r["ours"] > 0)]

    def its(table, space, column, **kw):
        (r,) = [r for r in rows if r["table"] == table and r["space"] == space and r["column"] == column
                and all(r.get(k) == v for k, v in kw.items())]
        return r["ours"]

    # Table 5.6 trend: grid + fracture deflation improves with more grid subdomains (thesis 62 -> 43)
    assert its("5.6", "Zdb", "57f100g") < 0.6 * its("5.6", "Zdb", "30f16g")
    # the fracture groups: 30 fractures; the pieces of the 10 x 10 partition are more
    assert {r["f"] for r in rows if r["column"] == "30f16g"} == {30}
    assert min(r["f"] for r in rows if r["column"] == "57f100g") > 30
    # D-ADMMS (5.44) as printed: with d >= N_C, R Z has rank N_C and the result is Z-independent
    coarse = {its("5.5", z, 16, level="coarse") for z in ("Z1", "Zdb", "[Z1 Zdb]")}
    assert max(coarse) - min(coarse) <= 1, coarse
    # the fine-level reading does depend on Z: [Z1 Zdb] beats Zdb alone
    assert its("5.5", "[Z1 Zdb]", 16, level="fine") < 0.5 * its("5.5", "Zdb", 16, level="fine")


def test_admms_fine_level_operator():
    """``deflation_level=fine``: M^{-1} = P A_C^{-1} P^T + Z (Z^T A Z)^{-1} Z^T without smoothing."""
    import numpy as np
    from petsc4py import PETSc

    from meshless_plugin._parallel import gather_dense
    from meshless_plugin.pc import (
        ADMMSPC,
        build_prolongation,
        lattice_coarse_points,
        physics_vectors,
    )
    from meshless_plugin.problems.benchmarks import create_islands_problem

    comm = MPI.COMM_WORLD
    with create_islands_problem(16, 1e4, comm, n_per_side=2) as pr:
        Y = lattice_coarse_points(pr.coordinates, 9, comm)
        P = build_prolongation(pr.coordinates, Y, comm)
        Z = physics_vectors(pr.labels, comm)
        pc = PETSc.PC().create(comm=comm)
        pc.setOperators(pr.A)
        pc.setType("python")
        pc.setPythonContext(ADMMSPC(Z=Z, P=P, variant="decoupled", deflation_level="fine"))
        o = PETSc.Options()
        o["admms_pre_smooth"] = 0
        o["admms_post_smooth"] = 0
        pc.setFromOptions()
        pc.setUp()
        x, y = pr.A.createVecs()
        r0, r1 = x.getOwnershipRange()
        x.setArray(np.sin(np.arange(r0, r1) + 1.0))
        pc.apply(x, y)
        A, Pd, Zd = gather_dense(pr.A), gather_dense(P), gather_dense(Z)
        xs = np.sin(np.arange(A.shape[0]) + 1.0)
        ref = Pd @ np.linalg.solve(Pd.T @ A @ Pd, Pd.T @ xs) + Zd @ np.linalg.solve(Zd.T @ A @ Zd, Zd.T @ xs)
        assert np.allclose(y.getArray(), ref[r0:r1], rtol=1e-8, atol=1e-10 * np.abs(ref).max())
        for k in ("admms_pre_smooth", "admms_post_smooth"):
            o.delValue(k)
        for obj in (pc, P, Z, x, y):
            obj.destroy()


def test_thesis_fractured_model_and_groups(comparison):
    """The thesis-like model: 10277 unknowns (section 5.4.2); pieces of the 10 x 10 partition (Fig. 5.6)."""
    import numpy as np

    from meshless_plugin.problems.benchmarks import (
        THESIS_FRACTURES,
        create_fractured_problem,
        fracture_groups,
    )

    tables = comparison("pc/thesis_tables")
    comm = MPI.COMM_WORLD
    with create_fractured_problem(100, 1e6, comm, **THESIS_FRACTURES) as pr:
        assert pr.A.getSize() == (10277, 10277) and pr.extra["n_fracture_cells"] == 277
        parts = tables.grid_parts(pr, 100)
        frac = pr.labels >= 0
        pieces = fracture_groups(pr, parts)
        merged = fracture_groups(pr, parts, 16)
        assert np.all((pieces >= 0) == frac) and np.all((merged >= 0) == frac)
        # gathered (fracture, part, piece, merged group) of every fracture cell
        mine = np.stack([pr.labels[frac], parts[frac], pieces[frac], merged[frac]], 1)
        rec = np.concatenate(comm.allgather(mine))
        keys = {(a, b) for a, b in rec[:, :2].tolist()}
        assert len(set(rec[:, 2].tolist())) == len(keys) == 56  # one piece per (fracture, subdomain)
        assert len({(a, b, c) for a, b, c in rec[:, :3].tolist()}) == 56
        assert len(set(rec[:, 3].tolist())) == 16
        assert len({(c, d) for c, d in rec[:, 2:].tolist()}) == 56  # every piece in one merged group
