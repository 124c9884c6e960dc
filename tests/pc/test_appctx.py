"""Data attached to a PC (set_appctx / set_coordinates) live on that PETSc object and nowhere else.

PETSc reuses the memory of a destroyed PC for the next one, so a table keyed by the PC's handle hands
a fresh PC the coordinates of a dead one; these tests fail on such a table.
"""

import numpy as np
import pytest
from mpi4py import MPI
from petsc4py import PETSc

from meshless_plugin.pc import get_appctx, get_coordinates, set_appctx, set_coordinates
from meshless_plugin.problems.benchmarks import create_islands_problem

comm = MPI.COMM_WORLD


def test_200_fresh_pcs_see_only_their_own_data():
    stale, wrong, handles = 0, 0, set()
    for i in range(200):
        pc = PETSc.PC().create(comm)
        handles.add(pc.handle)
        if get_coordinates(pc) is not None or get_appctx(pc, "labels") is not None:
            stale += 1
        set_coordinates(pc, np.full((3, 2), float(i)))
        set_appctx(pc, labels=np.full(3, i))
        ksp = PETSc.KSP().create(comm)  # another petsc4py wrapper of the same PC sees the same data
        ksp.setPC(pc)
        X, lab = get_coordinates(ksp.getPC()), get_appctx(ksp.getPC(), "labels")
        if not (X.shape == (3, 2) and np.all(X == i) and np.all(lab == i)):
            wrong += 1
        ksp.destroy()
        pc.destroy()
    assert (stale, wrong) == (0, 0)
    # the test means something only if PETSc did hand out a freed address again
    assert len(handles) < 200


def test_fresh_pc_without_data_sees_none():
    pc = PETSc.PC().create(comm)
    assert get_coordinates(pc) is None
    assert get_appctx(pc, "Z", "absent") == "absent"
    pc.destroy()


def test_set_appctx_adds_keys():
    pc = PETSc.PC().create(comm)
    set_coordinates(pc, [[0.0, 1.0]])
    set_appctx(pc, labels=np.array([4]))
    set_appctx(pc, labels=np.array([5]))
    assert get_coordinates(pc).tolist() == [[0.0, 1.0]] and get_appctx(pc, "labels").tolist() == [5]
    pc.destroy()


def _ksp(pr, coordinates=None):
    ksp = PETSc.KSP().create(comm)
    ksp.setOperators(pr.A)
    ksp.setType("cg")
    pc = ksp.getPC()
    pc.setType("python")
    pc.setPythonType("meshless_plugin.pc.MultiscalePC")
    if coordinates is not None:
        set_coordinates(pc, coordinates)
    return ksp


def test_second_solver_without_coordinates_refuses():
    """A PC set up after another was destroyed does not silently take the dead one's coordinates."""
    with create_islands_problem(12, 1e2, comm) as pr:
        ksp = _ksp(pr, pr.coordinates)
        ksp.setUp()
        ksp.destroy()
        for _ in range(5):
            ksp = _ksp(pr)
            pc = ksp.getPC()
            with pytest.raises(ValueError, match="needs the fine-point coordinates"):
                pc.getPythonContext().setUp(pc)  # what KSPSetUp calls, without PETSc's error wrapping
            with pytest.raises(PETSc.Error):
                ksp.setUp()
            ksp.destroy()
