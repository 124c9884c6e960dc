"""Shared test set-up, as dolfinx's python/test/conftest.py: the same suite runs serially and under
``mpirun -n 2`` (``-n 3`` for tests marked ``mpi3``); serial-only tests are skipped in parallel.

Collective clean-up. Destructors of dolfinx and PETSc objects may be collective, so after every test
(once all its fixtures are finalised) every rank runs the cycle collector at the same point, then
waits at a barrier. At the end of each test file the garbage PETSc keeps for objects on
``COMM_WORLD`` (destroyed collectively, petsc4py >= 3.18) is freed with ``PETSc.garbage_cleanup``.

What that costs is the collector's walk over every live object: with dolfinx, numba, sympy and
scipy loaded that is ~0.1-0.2 s a call, which made half of the suite's time. The objects alive
after collection (modules, classes, the test functions) and after each file (session fixtures,
caches) are not garbage and stay alive, so they are moved to the collector's permanent generation
with ``gc.freeze()``: the per-test collection then walks only what later tests made, and still
finds every cycle a test leaves behind.
"""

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


def pytest_collection_finish(session):
    gc.collect()
    gc.freeze()


@pytest.hookimpl(hookwrapper=True)
def pytest_runtest_teardown(item, nextitem):
    yield  # the test's fixtures (and those of its file, at the end of a file) are finalised here
    gc.collect()
    if nextitem is None or nextitem.path != item.path:
        from petsc4py import PETSc

        PETSc.garbage_cleanup(MPI.COMM_WORLD)
        gc.freeze()
    MPI.COMM_WORLD.Barrier()


@pytest.fixture
def comm():
    return MPI.COMM_WORLD
