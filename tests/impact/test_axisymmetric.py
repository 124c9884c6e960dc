"""2D axisymmetry (``TLSPHScheme(axisymmetric=True)``, ``x_0 = z``, ``x_1 = r``): exact hoop
stretch and no spurious forces under homogeneous motions, the uniaxial-strain state of a wide
plate impact on the axis, energy conservation, and the scene key."""

import copy
import os

import numpy as np
import pytest
from mpi4py import MPI

from meshless_plugin.impact import LeapfrogIntegrator, TLSPHScheme, create_box_body, get_material
from meshless_plugin.impact.scene import SCENE_DIR, load_scene, run_impact_scene, validate_scene

ELASTIC_AL = get_material("Al2024-T4", Y0=1e30)


def _plates(v0, axisym, L_fl=1e-3, L_tg=2e-3, R=4e-3, dx=1e-4, **opts):
    """Flyer ``z in [-L_fl, 0]`` at ``v0`` onto a target ``z in [0, L_tg]``, both ``r in [0, R]``;
    the axis ``r = 0`` is a mirror plane (added by the scheme in axisymmetry)."""
    bodies = [create_box_body("flyer", ELASTIC_AL, [-L_fl, 0.0], [0.0, R], dx, [v0, 0.0]),
              create_box_body("target", ELASTIC_AL, [0.0, 0.0], [L_tg, R], dx)]
    sc = TLSPHScheme(axisymmetric=axisym, **opts)
    sc.setup(bodies, 2, [] if axisym else [(1, 0.0)])
    return sc


def test_setup_rejects_bad_axisymmetry():
    with pytest.raises(ValueError, match="axisymmetric must be true or false"):
        TLSPHScheme(axisymmetric="yes")
    body = create_box_body("b", ELASTIC_AL, [0.0, -1e-3], [1e-3, 1e-3], 1e-4)
    with pytest.raises(ValueError, match="r = x_1 > 0"):
        TLSPHScheme(axisymmetric=True).setup([body], 2)
    with pytest.raises(ValueError, match="specialised"):
        TLSPHScheme(axisymmetric=True, specialised=False).setup([body], 2)


def test_axisymmetry_off_allocates_nothing():
    sc = _plates(10.0, False, R=1e-3)
    assert sc.r_axis.size == 0
    assert np.allclose(sc.state.m, sc.state.rho0 * sc.state.V0)


@pytest.mark.parametrize("a, b", [(0.0, 1e-3), (-2e-3, 1e-3), (1e-3, -5e-4)])
def test_homogeneous_radial_expansion_exact_and_force_free(a, b):
    """``u = (a z, b r)`` (uniform radial expansion with axial stretch): ``F = diag(1+a, 1+b,
    1+b)`` exactly at every particle, including the hoop stretch ``F_thth = r/R = 1+b`` next
    to the axis. The stress is uniform with ``P_rr = P_thth``: the in-plane force of the ring
    volumes and the hoop term cancel to round-off at every interior particle, the two rows
    next to the axis included (no spurious forces, no radial motion on the axis)."""
    sc = _plates(0.0, True, L_fl=1.5e-3, L_tg=1.5e-3, R=2e-3)
    st = sc.state
    dt = 1e-9
    st.u[:, 0] = a * st.X[:, 0]
    st.u[:, 1] = b * st.X[:, 1]
    st.v[:] = st.u / dt  # the rate form sees the deviator too
    sc.compute_stress(dt)
    Fex = np.diag([1.0 + a, 1.0 + b, 1.0 + b])
    assert np.abs(st.F - Fex).max() < 1e-13
    assert np.allclose(st.rho, st.rho0 / np.linalg.det(Fex), rtol=1e-12)
    assert np.allclose(st.P[:, 1, 1], st.P[:, 2, 2], rtol=1e-12, atol=0.0)
    sc.contact.enabled = False  # the two bodies are one plate here
    sc.compute_forces(1)
    h = st.h[0]
    X = st.X
    # interior: more than two kernel supports (4h) from the free surfaces z = -1.5, 0, 1.5 mm
    # (the bodies are not bonded) and r = 2 mm; the axis is not a free surface
    d = 4.2 * h
    inner = (np.abs(X[:, 0]) > d) & (np.abs(X[:, 0]) < 1.5e-3 - d) & (X[:, 1] < 2e-3 - d)
    hoop = np.abs(st.P[:, 2, 2]) / (st.rho0 * X[:, 1])  # the hoop term alone
    near = inner & (X[:, 1] < 2.0 * h)  # within the reach of the axis images
    assert inner.sum() > 50 and near.sum() > 10
    assert np.abs(st.a[inner, :2]).max() < 1e-9 * hoop[inner].min()
    # without the partner terms of the image pairs the axis rows keep a residual (0.45 and
    # 0.16 of the hoop term): the test fails when they are left out
    sc._ax_I = sc._ax_I[:0]
    sc.compute_forces(2)
    assert np.abs(st.a[near, 1]).max() > 0.3 * hoop[near].min()


def test_rigid_translation_along_axis_is_force_free():
    sc = _plates(0.0, True, R=1e-3)
    st = sc.state
    st.u[:, 0] = 3e-5
    st.v[:, 0] = 40.0
    sc.compute_stress(1e-9)
    sc.contact.enabled = False
    sc.compute_forces(1)
    assert np.abs(st.F - np.eye(3)).max() < 1e-14
    assert np.abs(st.a).max() < 1e-6  # m/s^2 (it is 0 to round-off)


def _gauge_history(sc, t_end, z_g, r_max):
    st = sc.state
    it = LeapfrogIntegrator(sc)
    sel = (np.abs(st.X[:, 0] - z_g) < 0.6 * 1e-4) & (st.X[:, 1] < r_max)
    t, s, vz, vr = [], [], [], []
    while st.t < t_end:
        it.step()
        t.append(st.t)
        s.append(-st.sigma[sel, 0, 0].mean())
        vz.append(st.v[sel, 0].mean())
        vr.append(np.abs(st.v[sel, 1]).max())
    return np.array(t), np.array(s), np.array(vz), np.array(vr)


def test_wide_plate_impact_matches_uniaxial_strain():
    """Symmetric elastic impact of wide plates (radius 5 mm, flyer 1.5 mm, target 4 mm): at a
    gauge 1 mm into the target, from the axis out to 1.5 mm, the stress plateau is the
    impedance-matching ``rho c_L v0 / 2`` and the particle velocity ``v0 / 2`` within 3 %, as
    in plane strain (within 1 %), and the radial velocity stays small (uniaxial strain) until
    the releases from the edge and the flyer arrive."""
    v0 = 20.0
    c = ELASTIC_AL.c_L
    z_g = 1.05e-3
    t0, t1 = 1.8e-3 / c, 3.4e-3 / c  # after the front; before the edge and flyer releases
    res = {}
    for axisym in (True, False):
        sc = _plates(v0, axisym, L_fl=1.5e-3, L_tg=4e-3, R=5e-3)
        t, s, vz, vr = _gauge_history(sc, t1, z_g, 1.5e-3)
        w = (t > t0) & (t <= t1)
        res[axisym] = (s[w].mean(), vz[w].mean(), vr[w].max())
    sig_ref = ELASTIC_AL.rho0 * c * v0 / 2.0
    for axisym, (s, vz, vr) in res.items():
        assert s == pytest.approx(sig_ref, rel=0.03), axisym
        assert vz == pytest.approx(v0 / 2.0, rel=0.03), axisym
        assert vr < 0.03 * v0, axisym
    assert res[True][0] == pytest.approx(res[False][0], rel=0.01)
    assert res[True][1] == pytest.approx(res[False][1], rel=0.01)


@pytest.mark.parametrize("opts", [{}, {"return_order": 2, "hourglass": 0.2}])
def test_total_energy_conserved_axisymmetric(opts):
    """Kinetic + internal + contact energy per radian is conserved to 0.5 % over an elastic
    impact and rebound of two discs (radius 2 mm = 20 spacings; finite, so the edges release
    radially); axial momentum to 1e-3 (the partner terms of the axis images are not pairwise
    antisymmetric); the particles next to the axis do not cross it."""
    sc = _plates(100.0, True, L_fl=0.5e-3, L_tg=1e-3, R=2e-3, **opts)
    st = sc.state
    it = LeapfrogIntegrator(sc)
    P0 = np.sum(st.m * st.v[:, 0])
    drift = it.run_until(0.6e-6)
    assert drift < 5e-3  # measured 0.30 %
    assert abs(np.sum(st.m * st.v[:, 0]) - P0) < 1e-3 * abs(P0)  # measured 1.9e-4
    assert (st.x[:, 1] > 0.0).all()
    assert np.sum(st.m[st.body == 1] * st.v[st.body == 1, 0]) > 0.3 * P0
    assert np.abs(st.v[:, 1]).max() > 0.5  # the disc edges do move radially


def test_scene_key_validated():
    base = {"task": "impact", "dim": 3, "t_end": 1e-6, "scheme": {"axisymmetric": True},
            "bodies": [{"material": "Cu-3.4.3", "lo": [0, 0, 0], "hi": [1e-3, 1e-3, 1e-3],
                        "spacing": 1e-4}]}
    assert "needs dim = 2" in validate_scene(base)
    base["dim"] = 2
    base["bodies"][0].update(lo=[0.0, -1e-3], hi=[1e-3, 1e-3])
    assert "r = lo[1] >= 0" in validate_scene(base)
    base["bodies"][0]["lo"] = [0.0, 0.0]
    assert validate_scene(base) is None
    base["symmetry"] = {"planes": [[1, 1e-3]]}
    assert "only plane normal to r" in validate_scene(base)
    base["symmetry"] = {"planes": [[1, 0.0], [0, 0.0]]}
    assert validate_scene(base) is None
    base["scheme"]["axisymmetric"] = 1
    assert "axisymmetric must be true or false" in validate_scene(base)


def test_shipped_axisymmetric_scene_runs_and_restarts(tmp_path):
    """The copper-plates scene runs a few steps through the runner (coarsened lattice), and a
    restart from a checkpoint reproduces the uninterrupted probe histories bit for bit."""
    sc = load_scene(os.path.join(SCENE_DIR, "copper_plates_100_axisym.toml"))
    assert sc["scheme"]["axisymmetric"] is True
    sc["max_steps"] = 40
    for b in sc["bodies"]:
        b["spacing"] = 1.0e-3
    sc["output"] = {"progress": False, "png": False, "dir": str(tmp_path / "a"),
                    "checkpoint_every": 20}
    full = run_impact_scene(copy.deepcopy(sc), None, comm=MPI.COMM_SELF)
    assert full["status"] == "ok" and full["steps"] == 40
    assert full["scheme"]["axisymmetric"] is True
    rs = copy.deepcopy(sc)
    rs["output"] = {"progress": False, "png": False, "dir": str(tmp_path / "b"),
                    "restart": full["files"]["checkpoints"][0]}
    again = run_impact_scene(rs, None, comm=MPI.COMM_SELF)
    for key in ("t", "back_surface_velocity", "gauge_centre_stress", "energy_total"):
        assert np.array_equal(np.array(again["probes"][key]), np.array(full["probes"][key])), key
