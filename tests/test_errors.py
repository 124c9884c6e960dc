"""problems/errors.py, the one error module: control volumes, masks, named norms, and every method's
error on an exact solution that crosses zero inside the domain (finite, no silent norm switch)."""

import copy

import numpy as np
import pytest
from mpi4py import MPI

from meshless_plugin.cloud import create_box_cloud
from meshless_plugin.problems import parse_scene, run_scene
from meshless_plugin.problems.errors import (
    error_record,
    lumped_mass,
    max_relative,
    pointwise_relative_l2,
    relative_l2,
    rms,
    weighted_norm,
)


def test_norms_use_the_control_volumes_and_masks():
    comm = MPI.COMM_WORLD
    c = create_box_cloud([[0, 2], [0, 1]], [21, 11], perturbation=0.2, seed=1, comm=comm)
    n = c.n_owned
    x, V = c.x[:n], c.volume[:n]
    total = comm.allreduce(float(V.sum()))
    assert weighted_norm(comm, np.ones(n), V) ** 2 == pytest.approx(total)  # the particle volumes weigh
    u = 1 + x[:, 0]
    uh = u * (1 + 0.01 * np.sin(7 * x[:, 1]))
    inner = ~c.boundary_mask()[:n]
    # the relative norm is the ratio of two weighted norms; a mask removes points from both
    assert relative_l2(comm, uh, u, V) == pytest.approx(weighted_norm(comm, uh - u, V) / weighted_norm(comm, u, V))
    assert relative_l2(comm, uh, u, V, inner) != relative_l2(comm, uh, u, V)
    # (4.81) is the RMS of the pointwise relative error, max_relative its maximum
    rel = (u - uh) / u
    assert pointwise_relative_l2(comm, uh, u, V) == pytest.approx(rms(comm, rel, V))
    assert max_relative(comm, uh, u) == pytest.approx(comm.allreduce(np.abs(rel).max(), op=MPI.MAX))
    rec = error_record(comm, uh, u, V, inner, measured_at="non-Dirichlet")
    assert set(rec) == {"l2_rel", "l2_rel_4_81", "l2", "max_abs", "measured_at"}
    with pytest.raises(ValueError, match="zero at every error point"):
        relative_l2(comm, uh, 0 * u, V)


def test_4_81_is_none_where_u_comes_near_zero():
    comm = MPI.COMM_WORLD
    u = np.array([1e-3, 1.0, 2.0])
    assert pointwise_relative_l2(comm, 1.1 * u, u, np.ones(3)) is None  # 1e-3 / 2 < ZERO_TOL
    assert max_relative(comm, 1.1 * u, u) is None
    keep = np.array([False, True, True])  # leaving the point out is the caller's explicit choice
    assert pointwise_relative_l2(comm, 1.1 * u, u, np.ones(3), keep) == pytest.approx(0.1)


def test_lumped_mass_integrates_the_space():
    dolfinx = pytest.importorskip("dolfinx")
    mesh = dolfinx.mesh.create_unit_square(MPI.COMM_WORLD, 6, 5, cell_type=dolfinx.mesh.CellType.quadrilateral)
    for deg in (1, 2):
        V = dolfinx.fem.functionspace(mesh, ("Lagrange", deg))
        w = lumped_mass(V)
        assert len(w) == V.dofmap.index_map.size_local and (w > 0).all()
        assert MPI.COMM_WORLD.allreduce(float(w.sum())) == pytest.approx(1.0)


ZERO_CROSSING = {"name": "zero", "domain": {"box": [[0, 2], [-1, 0.5]]}, "particles": {"n": [41, 31]},
                 "exact": {"solution": "np.exp(x) * np.sin(y)"}, "method": {"scheme": "m-sph"},
                 "solver": {"ksp_type": "preonly", "pc_type": "lu", "pc_factor_mat_solver_type": "mumps"}}


def _zero_crossing_errors(n):
    errs = {}
    for scheme in ("m-sph", "mmpfa", "tpfa", "mpfa-o", "fem-p1", "fem-q1"):
        raw = copy.deepcopy(ZERO_CROSSING)
        raw["particles"]["n"] = n
        raw["method"]["scheme"] = scheme
        errs[scheme] = run_scene(parse_scene(raw), MPI.COMM_WORLD).record["error"]
    return errs


def test_every_method_has_a_finite_error_where_u_crosses_zero():
    """u = exp(x) sin(y) vanishes on y = 0, a lattice line and a row of FEM dofs (issue 11): the primary
    error is finite and small for every method, (4.81) is not reported, every method is second order,
    and at equal h the methods agree as far as they are the same kind of scheme.

    Measured at h = 0.05 (41 x 31 nodes, 40 x 30 cells): fem-p1 2.60e-5, fem-q1 2.60e-5, mmpfa 3.59e-5,
    m-sph 9.49e-5, TPFA = MPFA-O 2.17e-4; at h/2 each about 4 times smaller. The spread of 8.3 is real:
    TPFA on this grid is the 5-point stencil, fem-p1 on right triangles too (same interior stencil,
    tests/test_fair_comparison.py), so the difference is TPFA's Dirichlet closure half a cell from the
    boundary, whose error spreads into the interior (measured 2h or more away from the boundary TPFA's
    error is still 1.91e-4 against fem-p1's 3.34e-5). The cell-centre evaluation is right: MPFA-O, a
    different assembler, gives the same numbers to 1e-8."""
    coarse, fine = _zero_crossing_errors([21, 16]), _zero_crossing_errors([41, 31])
    for scheme, e in fine.items():
        assert np.isfinite(e["l2_rel"]) and 0 < e["l2_rel"] < 1e-2, (scheme, e)
        assert e["l2_rel_4_81"] is None, (scheme, e)
        assert 3.3 < coarse[scheme]["l2_rel"] / e["l2_rel"] < 4.8, (scheme, coarse[scheme], e)  # order 2
        if scheme.startswith("fem"):  # and its natural continuous norm: the nodal values are closer to u
            assert 1 < e["l2_rel_fem"] / e["l2_rel"] < 30, e  # than the P1/Q1 interpolant (measured 20, 5.2)
    err = {k: v["l2_rel"] for k, v in fine.items()}
    # the consistent second-order nodal schemes agree within a factor of 3 (measured 1.4)
    nodal = [err[k] for k in ("mmpfa", "fem-p1", "fem-q1")]
    assert max(nodal) / min(nodal) < 3.0, err
    assert err["m-sph"] / err["fem-p1"] < 4.0, err  # M-SPH (4.44): measured 3.65, not within 3
    assert err["tpfa"] == pytest.approx(err["mpfa-o"], rel=1e-8)  # K = I on squares: one matrix
    assert 5.0 < err["tpfa"] / err["fem-p1"] < 12.0, err  # the half-cell Dirichlet closure (measured 8.3)
