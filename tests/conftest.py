"""Shared test set-up, as dolfinx's python/test/conftest.py: the same suite runs serially and under
``mpirun -n 2`` (``-n 3`` for tests marked ``mpi3``); serial-only tests are skipped in parallel."""

import gc
import os

import pytest
from mpi4py import MPI

os.environ.setdefault("MPLBACKEND", "Agg")


def pytest_collection_modifyitems(config, items):
    if MPI.COMM_WORLD.size > 1:
        skip = pytest.mark.skip(reason="serial only")
        for item in items:
            if "serial_only" in item.keywords:
                item.add_marker(skip)


@pytest.fixture(autouse=True)
def _collect_and_sync():
    yield
    gc.collect()
    MPI.COMM_WORLD.Barrier()


@pytest.fixture
def comm():
    return MPI.COMM_WORLD
