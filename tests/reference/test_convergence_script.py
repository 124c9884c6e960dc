"""Smallest case of comparisons/reference/convergence.py (the study script runs end to end)."""

import json
import runpy
import sys
from pathlib import Path

import pytest
from mpi4py import MPI

SCRIPT = Path(__file__).resolve().parents[2] / "comparisons" / "reference" / "convergence.py"


@pytest.mark.serial_only  # the script itself is run under MPI by hand; keeps the MPI suite short
def test_convergence_script_smallest(tmp_path_factory, monkeypatch):
    out = Path(MPI.COMM_WORLD.bcast(str(tmp_path_factory.mktemp("conv")) if MPI.COMM_WORLD.rank == 0 else None))
    monkeypatch.setattr(sys, "argv", [str(SCRIPT), "--levels", "4", "8", "--levels3d", "2", "4", "--out", str(out)])
    runpy.run_path(str(SCRIPT), run_name="__main__")
    MPI.COMM_WORLD.Barrier()
    data = json.loads((out / "convergence.json").read_text())
    rates = {c["case"]: c["rate"] for c in data["cases"]}
    assert rates["MPFA-O cartesian"] > 1.7 and rates["FEM P2 triangles"] > 2.6
    assert rates["TPFA cartesian"] < 0.5  # inconsistent for the full tensor
    assert {r["method"] for r in data["spe10"]} == {"layer 85 tpfa", "layer 85 mpfa"}
