"""Every demo runs, serially and under MPI (as dolfinx's python/demo/test.py), in a scratch folder."""

import os
import runpy
import tempfile
from pathlib import Path

import pytest
from mpi4py import MPI

DEMOS = sorted((Path(__file__).resolve().parent.parent / "demos").glob("demo_*.py"))


@pytest.mark.parametrize("demo", DEMOS, ids=[d.stem for d in DEMOS])
def test_demo_runs(demo):
    comm = MPI.COMM_WORLD
    tmp = comm.bcast(tempfile.mkdtemp(prefix="demo_") if comm.rank == 0 else None)
    cwd = os.getcwd()
    try:
        os.chdir(tmp)
        runpy.run_path(str(demo), run_name="__main__")
    finally:
        os.chdir(cwd)
        comm.Barrier()
