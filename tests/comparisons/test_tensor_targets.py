"""comparisons/darcy/tensor_targets.py: the (4.86)/(4.87) targets of Figs. 4.8-4.9 (2D cases)."""

from mpi4py import MPI


def test_scheme_iii_reaches_the_thesis_errors_in_2d(comparison):
    mod = comparison("darcy/tensor_targets")
    rows = mod.run(("aniso_4_86_2d", "hetero_4_87_2d"), methods=("mmpfa", "mpfa-o"), comm=MPI.COMM_WORLD)
    assert len(rows) == 4 and all(r["converged"] for r in rows)
    for r in rows:
        if r["method"] == "mmpfa":
            assert r["l2_rel_4_81"] <= r["thesis_new_scheme"], r
    assert "| (4.86) 2D (Fig. 4.8) | mmpfa |" in mod.table(rows)
