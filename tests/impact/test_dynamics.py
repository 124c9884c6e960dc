"""Elastic wave speed, energy and momentum conservation, linear consistency of F (2.45)."""

import numpy as np
import pytest

from meshless_plugin.impact import LeapfrogIntegrator, TLSPHScheme, create_box_body, get_material

ELASTIC_AL = get_material("Al2024-T4", Y0=1e30)


def _bar(dim, v0, across=3, L_fl=2e-3, L_tg=6e-3, W=0.3e-3, **opts):
    dx = W / across
    lo_f, hi_f = [-L_fl] + [0.0] * (dim - 1), [0.0] + [W] * (dim - 1)
    lo_t, hi_t = [0.0] * dim, [L_tg] + [W] * (dim - 1)
    bodies = [create_box_body("flyer", ELASTIC_AL, lo_f, hi_f, dx, [v0] + [0.0] * (dim - 1)),
              create_box_body("target", ELASTIC_AL, lo_t, hi_t, dx)]
    planes = [(a, c) for a in range(1, dim) for c in (0.0, W)]
    sc = TLSPHScheme(**opts)
    sc.setup(bodies, dim, planes)
    return sc, dx


def test_elastic_wave_arrives_at_c_L():
    """The stress front reaches a gauge 4 mm into the target at t = 4 mm / c_L (within 3 %),
    with the amplitude rho c_L v0 / 2 of a symmetric impact (within 3 %, time average)."""
    v0 = 20.0
    sc, dx = _bar(2, v0, L_fl=3e-3)
    st = sc.state
    it = LeapfrogIntegrator(sc)
    xg = 4e-3
    gauge = np.flatnonzero((st.body == 1) & (np.abs(st.X[:, 0] - xg) < 0.5 * dx + 1e-12))
    ts, sg = [], []
    while st.t < 1.7 * xg / ELASTIC_AL.c_L:  # releases: from the target back at 2.0, flyer 2.5
        it.step()
        ts.append(st.t)
        # elastic stress p - S_xx (without the artificial viscosity, which leads the front)
        sg.append((st.p[gauge] - st.S[gauge, 0, 0]).mean())
    ts, sg = np.array(ts), np.array(sg)
    amp = ELASTIC_AL.rho0 * ELASTIC_AL.c_L * v0 / 2
    t_arr = ts[np.argmax(sg >= 0.5 * amp)]
    # the contact plane is at x = 0: the wave starts there at t = 0
    assert t_arr == pytest.approx(xg / ELASTIC_AL.c_L, rel=0.03)
    plateau = np.mean(sg[ts > t_arr + 0.15 * xg / ELASTIC_AL.c_L])  # mean over the ringing
    assert plateau == pytest.approx(amp, rel=0.03)


@pytest.mark.parametrize("opts", [{}, {"return_order": 2, "hourglass": 0.2}])
def test_total_energy_conserved_over_elastic_impact(opts):
    """Kinetic + internal + contact energy is conserved to 0.5 % (Eqs. (2.53)-(2.54)) over an
    elastic impact and rebound; linear momentum exactly (antisymmetric pair forces)."""
    sc, dx = _bar(3, 100.0, across=3, L_fl=1e-3, L_tg=2e-3, **opts)
    st = sc.state
    it = LeapfrogIntegrator(sc)
    P0 = np.sum(st.m * st.v[:, 0])
    drift = it.run_until(1.2e-6)
    assert drift < 5e-3
    assert abs(np.sum(st.m * st.v[:, 0]) - P0) < 1e-9 * abs(P0)
    assert np.allclose(st.v[:, 1:], 0.0, atol=1e-6)  # uniaxial strain: no lateral motion
    # the flyer has hit and given momentum to the target
    assert np.sum(st.m[st.body == 1] * st.v[st.body == 1, 0]) > 0.3 * P0


def test_deformation_gradient_exact_for_linear_field():
    """F (2.45) with corrected gradients reproduces a homogeneous deformation exactly."""
    rng = np.random.default_rng(7)
    b = create_box_body("b", ELASTIC_AL, [0, 0, 0], [1e-3, 1e-3, 1e-3], 1e-4, perturbation=0.2,
                        seed=1)
    sc = TLSPHScheme()
    st = sc.setup([b], 3)
    A = 1e-3 * rng.normal(size=(3, 3))
    st.u[:] = st.X @ A.T
    st.v[:] = 0.0
    sc.compute_stress(1e-12)
    assert np.allclose(st.F, np.eye(3) + A, atol=1e-12)
    assert np.allclose(st.rho, st.rho0 / np.linalg.det(np.eye(3) + A), rtol=1e-12)
