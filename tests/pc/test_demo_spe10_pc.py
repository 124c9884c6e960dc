"""Runs demos/demo_spe10_pc.py (hypre vs MsMBM on SPE10 layer 85, dolfinx P1)."""

import os
import runpy
from pathlib import Path

DEMO = Path(__file__).resolve().parents[2] / "demos" / "demo_spe10_pc.py"


def test_demo_spe10_pc(tmp_path, capsys):
    from mpi4py import MPI

    cwd = os.getcwd()
    d = MPI.COMM_WORLD.bcast(str(tmp_path))
    os.chdir(d)
    try:
        ns = runpy.run_path(str(DEMO), run_name="__main__")
    finally:
        os.chdir(cwd)
    assert ns["diff"] < 1e-4
