"""Smallest case of comparisons/isotropic/stability.py."""

import numpy as np
import pytest


def test_stability_quick(tmp_path, comparison):
    st = comparison("isotropic/stability")
    assert st.main(["--quick", "--out", str(tmp_path)]) == 0
    for name in ("stability_monotonicity.csv", "stability_contrast.csv", "stability_vonneumann.csv",
                 "stability.json"):
        assert (tmp_path / name).exists()


@pytest.mark.parametrize("scheme", ["schwaiger", "m-sph", "m-sph-harmonic"])
def test_contrast_one_is_exact_for_linear_solution(scheme, comparison):
    st = comparison("isotropic/stability")
    r = st.contrast_case(8, 1.2, 0.0, 0, scheme, 1.0, want_cond=False)
    assert r["error_max"] < 1e-10
    assert r["dmp_violations"] == 0


def test_harmonic_mean_beats_arithmetic_at_high_contrast(comparison):
    st = comparison("isotropic/stability")
    a = st.contrast_case(8, 1.2, 0.0, 0, "m-sph", 1e6, want_cond=False)
    h = st.contrast_case(8, 1.2, 0.0, 0, "m-sph-harmonic", 1e6, want_cond=False)
    assert h["error_l2"] < 0.2 * a["error_l2"]


def test_von_neumann_uniform_interior_is_stable(comparison):
    st = comparison("isotropic/stability")
    r = st.von_neumann(10, 1.2, 0.0, 0, "m-sph", 5)
    assert r["summary"]["max_abs_interior"] <= 1.0 + 1e-10
    assert np.isfinite(r["lam"]).all()
