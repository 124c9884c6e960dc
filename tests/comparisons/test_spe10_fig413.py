"""Smallest case of comparisons/darcy/spe10_fig413.py (SPE10 against TPFA, faces against mirror)."""

import json
from pathlib import Path

from mpi4py import MPI


def test_spe10_fig413_smallest_case(tmp_path_factory, comparison):
    comm = MPI.COMM_WORLD
    out = Path(comm.bcast(str(tmp_path_factory.mktemp("fig413")) if comm.rank == 0 else None))
    assert comparison("darcy/spe10_fig413").main(["--box", "5", "--layer-cells", "8", "--out", str(out)]) == 0
    comm.Barrier()
    rows = json.loads((out / "spe10_fig413.json").read_text())
    assert {r["case"] for r in rows} == {"spe10_layer85_8x8", "spe10_box5"}
    for r in rows:
        two_point = not r["method"].startswith("schwaiger")
        if r["layout"] == "mirror":
            assert r["unknowns"] == r["tpfa_unknowns"]
            if two_point:
                assert r["max_rel"] < 1e-7, r
        elif two_point:
            assert r["unknowns"] > r["tpfa_unknowns"] and r["max_rel"] > 1e-4, r
