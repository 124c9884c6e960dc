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


def test_every_method_has_a_finite_error_where_u_crosses_zero():
    """u = exp(x) sin(y) vanishes on y = 0, a lattice line and a row of FEM dofs (issue 11): the primary
    error is finite and small for every method, (4.81) is not reported, and like methods agree."""
    errs = {}
    for scheme in ("m-sph", "mmpfa", "tpfa", "mpfa-o", "fem-p1"):
        raw = copy.deepcopy(ZERO_CROSSING)
        raw["method"]["scheme"] = scheme
        if scheme in ("tpfa", "mpfa-o") or scheme.startswith("fem"):
            raw["solver"] = {}
        e = run_scene(parse_scene(raw), MPI.COMM_WORLD).record["error"]
        assert np.isfinite(e["l2_rel"]) and 0 < e["l2_rel"] < 1e-2, (scheme, e)
        if scheme.startswith("fem"):  # and its natural continuous norm (Q1 is superconvergent at the
            assert 1 < e["l2_rel_fem"] / e["l2_rel"] < 10, e  # nodes: measured 5.2 times the nodal norm)
        assert e["l2_rel_4_81"] is None, (scheme, e)
        errs[scheme] = e["l2_rel"]
    # all second order, at about equal h: nodal methods within a factor of 4 of each other, the
    # cell-centred ones (40 x 30 cells) within 10 of every method (measured: 3.7 and 8.3)
    nodal = [errs[k] for k in ("m-sph", "mmpfa", "fem-p1")]
    assert max(nodal) / min(nodal) < 4.0, errs
    assert max(errs.values()) / min(errs.values()) < 10.0, errs
