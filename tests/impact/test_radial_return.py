"""Radial return (3.42)-(3.49) against the analytic multiplier of Table 3.6."""

import math

import numpy as np
import pytest

from meshless_plugin.impact.strength import radial_return, return_to_yield

# Table 3.6 (materials I-III of Tables 3.3-3.5): mu [GPa], k* [MPa], k [MPa], d lambda.
# The printed d lambda equals 100 (k*/k - 1) / (4 mu[GPa]), i.e. it is in units of 1e-2 / GPa.
TABLE_3_6 = [(10.0, 351.738, 350.0, 1.2414e-2), (20.0, 567.798, 350.0, 77.7849e-2),
             (25.0, 605.907, 350.0, 73.1163e-2)]


def _deviator(rng, norm):
    a = rng.normal(size=(3, 3))
    a = 0.5 * (a + a.T)
    a -= np.trace(a) / 3 * np.eye(3)
    return a * norm / np.linalg.norm(a)


@pytest.mark.parametrize("mu, kstar, k, table", TABLE_3_6)
def test_multiplier_matches_table_3_6(mu, kstar, k, table):
    rng = np.random.default_rng(3)
    S_trial = _deviator(rng, kstar * 1e6)
    Y0 = k * 1e6 / math.sqrt(2.0 / 3.0)
    S, dlam, deps = radial_return(S_trial, mu * 1e9, Y0)
    # d lambda [1/Pa] -> table units (1e-2 / GPa)
    assert dlam * 1e9 * 100 == pytest.approx(table, rel=1e-4)
    assert np.linalg.norm(S) == pytest.approx(k * 1e6, rel=1e-12)  # Eq. (3.45)
    assert np.allclose(S / np.linalg.norm(S), S_trial / np.linalg.norm(S_trial))
    # the plastic strain increment closes the elastic predictor: |S*| - |S| = 2 mu |de_p|
    assert (kstar - k) * 1e6 == pytest.approx(2 * mu * 1e9 * math.sqrt(1.5) * deps, rel=1e-10)


def test_elastic_trial_is_left_alone():
    rng = np.random.default_rng(0)
    S_trial = _deviator(rng, 100e6)
    S, dlam, deps = radial_return(S_trial, 10e9, 300e6)
    assert dlam == 0.0 and deps == 0.0
    assert np.array_equal(S, S_trial)


def test_linear_hardening_is_consistent():
    """With Y = Y0 + Ep eps_p the returned stress sits on the hardened surface."""
    rng = np.random.default_rng(1)
    mu, Y0, Ep = 28.6e9, 260e6, 700e6
    S_trial = _deviator(rng, 600e6)
    S, _, deps = radial_return(S_trial, mu, Y0, Ep)
    assert np.linalg.norm(S) == pytest.approx(math.sqrt(2 / 3) * (Y0 + Ep * deps), rel=1e-12)
    assert np.linalg.norm(S_trial) - np.linalg.norm(S) == pytest.approx(
        2 * mu * math.sqrt(1.5) * deps, rel=1e-10)


def test_second_order_multiplier_uses_half_step():
    """Eq. (3.48): lam_dot^{n+1} = (|S*|/k - 1) / (4 mu dt / 2), twice the first-order rate."""
    rng = np.random.default_rng(2)
    S1 = _deviator(rng, 500e6)
    S2 = S1.copy()
    _, lam1 = return_to_yield(S1, 20e9, 350e6 / math.sqrt(2 / 3), 0.0, 0.0, 1e-9, 1)
    _, lam2 = return_to_yield(S2, 20e9, 350e6 / math.sqrt(2 / 3), 0.0, 0.0, 1e-9, 2)
    assert lam2 == pytest.approx(2 * lam1, rel=1e-12)
    assert np.allclose(S1, S2)
