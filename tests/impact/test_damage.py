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
