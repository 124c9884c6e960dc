"""Damage (3.34), heating (3.23) and the macrofracture criterion (3.38)."""

import math

import pytest
from mpi4py import MPI

from meshless_plugin.impact import TLSPHScheme, create_box_body, get_material
from meshless_plugin.impact.damage import shear_damage_rate, volumetric_damage_rate
from meshless_plugin.impact.scene import run_impact_scene

TI = get_material("Ti")


def test_nucleation_needs_tension_above_sigma_star():
    args = (1e9, TI.eta0, TI.B, TI.beta, TI.sigma_star)
    assert volumetric_damage_rate(1e-4, 3.9e9, *args) < volumetric_damage_rate(1e-4, 4.1e9, *args)
    # below sigma* only the growth term acts, which is tiny for a small void concentration
    slow = volumetric_damage_rate(1e-4, 3.0e9, *args)
    fast = volumetric_damage_rate(1e-4, 5.0e9, *args)
    assert fast > 1e3 * max(slow, 1e-30) or slow == 0.0
    # sigma+ = -(2/3) Y ln(omega) = 6.1 GPa > 5 GPa: nucleation only
    assert -2 / 3 * 1e9 * math.log(1e-4) > 5.0e9
    assert fast == pytest.approx(TI.B * (5.0e9 / (1 - 1e-4) - 4.0e9), rel=1e-12)
    # above sigma+ the void growth term adds omega (sigma - sigma+) / (4 eta)
    grow = volumetric_damage_rate(1e-4, 7.0e9, *args)
    assert grow == pytest.approx(TI.B * (7.0e9 / (1 - 1e-4) - 4.0e9)
                                 + 1e-4 * (7.0e9 + 2 / 3 * 1e9 * math.log(1e-4)) / (4 * TI.eta0),
                                 rel=1e-12)
    # compression closes voids (negative rate)
    assert volumetric_damage_rate(0.1, -5e9, *args) < 0


def test_shear_damage_threshold():
    assert shear_damage_rate(0.3, 1e5, TI.C_alpha, TI.eps_u_star) == 0.0
    assert shear_damage_rate(0.4, 1e5, TI.C_alpha, TI.eps_u_star) == pytest.approx(0.8e5)


def test_disabled_physics_allocates_nothing():
    b = create_box_body("b", TI, [0, 0], [1e-3, 1e-3], 1e-4)
    st = TLSPHScheme().setup([b], 2)
    assert st.omega.size == st.alpha.size == st.T.size == st.D.size == st.failed.size == 0
    st = TLSPHScheme(damage=True, heating=True, fracture=True).setup([b], 2)
    assert st.omega.size == st.T.size == st.failed.size == st.n


def test_spall_separates_the_target(tmp_path):
    """Section 3.4.1 in miniature: an aluminium flyer at 660 m/s onto titanium; the release
    waves meet inside the target, damage and the dissipation integral grow there and the
    entropy criterion D >= D* cuts the bonds (a new free surface)."""
    W = 0.2e-3
    scene = {
        "task": "impact", "name": "spall_mini", "dim": 2, "t_end": 1.1e-6,
        "scheme": {"h_factor": 1.2, "damage": True, "heating": True, "fracture": True},
        "bodies": [
            {"name": "flyer", "material": "Al2024-T4", "lo": [-1e-3, 0.0], "hi": [0.0, W],
             "particles_across": 3, "velocity": [660.0, 0.0]},
            {"name": "target", "material": "Ti", "lo": [0.0, 0.0], "hi": [3e-3, W],
             "particles_across": 3},
        ],
        "symmetry": {"planes": [[1, 0.0], [1, W]]},
        "probes": {"back_surface": {"body": "target", "axis": 0}},
        "output": {"progress": False, "png": False, "dir": str(tmp_path)},
    }
    res = run_impact_scene(scene, None, comm=MPI.COMM_SELF)
    assert res["status"] == "ok"
    fm = res["field_maxima"]
    # fracture inside the target, away from the impact plane and the back surface
    assert res["failed_particles"] > 0
    assert 0.3e-3 < fm["failed"]["X_min"][0] and fm["failed"]["X_max"][0] < 2.9e-3
    assert fm["omega"]["max"] > 0.5 and fm["T"]["max"] > TI.T0 + 10.0
    assert fm["D"]["max"] >= TI.D_star


def _av_heating_impact(av_heating, n_steps=150):
    """Aluminium onto titanium at 660 m/s, 2D uniaxial strain, heating only; returns the state
    history, the temperature and the viscous work per unit mass accumulated from the stresses."""
    import numpy as np

    from meshless_plugin.impact import LeapfrogIntegrator

    W, dx = 0.2e-3, 0.2e-3 / 3
    bodies = [create_box_body("flyer", get_material("Al2024-T4"), [-1e-3, 0.0], [0.0, W], dx,
                              [660.0, 0.0]),
              create_box_body("target", TI, [0.0, 0.0], [2e-3, W], dx)]
    sc = TLSPHScheme(h_factor=1.2, heating=True, av_heating=av_heating)
    st = sc.setup(bodies, 2, [(1, 0.0), (1, W)])
    it = LeapfrogIntegrator(sc)
    w_av = np.zeros(st.n)
    hist = []
    for _ in range(n_steps):
        rho_old, t_old = st.rho.copy(), st.t
        it.step()
        dt = st.t - t_old
        rho_mid = 0.5 * (rho_old + st.rho)
        trD = -(st.rho - rho_old) / (dt * rho_mid)  # d ln J / dt from rho = rho0 / J
        q = -np.trace(st.sigma, axis1=1, axis2=2) / 3.0 - st.p  # bulk viscosity (2.59)
        w_av += dt * (-q * trD) / rho_mid
        hist.append(np.concatenate([st.v[:, 0], st.sigma[:, 0, 0], st.e]))
    return st, np.array(hist), w_av


def test_av_heating_adds_viscous_work_to_temperature_only():
    """``av_heating``: the temperature also receives the artificial-viscosity work (2.58)-(2.61)
    over c_v -- strongest just behind the impact plane -- while velocities, stresses, energy
    and the dissipation integral D of (3.38) are bit-identical (T does not enter the stress)."""
    import numpy as np

    off, h_off, _ = _av_heating_impact(False)
    on, h_on, w_av = _av_heating_impact(True)
    assert np.array_equal(h_off, h_on)
    assert np.array_equal(off.D, on.D) and np.array_equal(off.d_rate, on.d_rate)
    cv = np.where(on.mat == on.mat[on.body == 1][0], TI.cv, get_material("Al2024-T4").cv)
    dT = on.T - off.T
    near = np.flatnonzero((on.body == 1) & (on.X[:, 0] < 0.2e-3))  # first target layers
    assert np.all(dT[near] > 5.0)  # shock heating of several kelvin at 660 m/s
    np.testing.assert_allclose(dT[near], w_av[near] / cv[near], rtol=0.02)
    # the extra heating peaks at the impact plane (Fig. 3.9): the start-up of the shock there
    # dissipates far more than the steady front further into the target
    tg = on.body == 1
    assert on.X[np.argmax(np.where(tg, dT, -1.0)), 0] < 0.1e-3
    mid = tg & (np.abs(on.X[:, 0] - 1.0e-3) < 0.2e-3)
    assert dT[near].min() > 1.5 * dT[mid].max()
    # with heating off the option costs nothing and allocates nothing
    st = TLSPHScheme(av_heating=True).setup(
        [create_box_body("b", TI, [0, 0], [1e-3, 1e-3], 1e-4)], 2)
    assert st.T.size == 0
    with pytest.raises(ValueError, match="av_heating"):
        TLSPHScheme(av_heating="yes")
