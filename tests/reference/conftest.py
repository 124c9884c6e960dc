"""Fixtures and hooks for the reference-discretization tests (serial_only skipped under MPI)."""

import gc

import pytest
from mpi4py import MPI


def pytest_collection_modifyitems(config, items):
    if MPI.COMM_WORLD.size > 1:
        skip = pytest.mark.skip(reason="serial_only test skipped under MPI")
        for item in items:
            if "serial_only" in item.keywords and "reference" in str(item.fspath):
                item.add_marker(skip)


@pytest.fixture(autouse=True)
def _collect_and_barrier():
    yield
    gc.collect()
    MPI.COMM_WORLD.Barrier()
