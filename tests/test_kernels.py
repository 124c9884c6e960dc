"""Kernels (2.55)-(2.57) and Wendland C2: unit integral, odd gradient, derivative consistency."""

import numpy as np
import pytest

from meshless_plugin.kernels import KERNELS, get_kernel

kernels = pytest.mark.parametrize("name", sorted(KERNELS))


def _integral(k, dim, h=0.7, m=400):
    R = k.support * h
    if dim == 1:
        r = np.linspace(0, R, 20 * m + 1)
        return 2 * np.trapezoid(k.W(r, h, 1), r)
    r = np.linspace(0, R, 20 * m + 1)
    shell = 2 * np.pi * r if dim == 2 else 4 * np.pi * r**2
    return np.trapezoid(k.W(r, h, dim) * shell, r)


@kernels
@pytest.mark.parametrize("dim", [1, 2, 3])
def test_kernel_integrates_to_one(name, dim):
    assert _integral(get_kernel(name), dim) == pytest.approx(1.0, abs=2e-6)


@kernels
@pytest.mark.parametrize("dim", [1, 2, 3])
def test_kernel_gradient_is_odd_and_matches_derivative(name, dim):
    k = get_kernel(name)
    rng = np.random.default_rng(1)
    dx = rng.uniform(-1.5, 1.5, size=(200, dim))
    g = k.grad_W(dx, 0.9)
    np.testing.assert_allclose(k.grad_W(-dx, 0.9), -g, atol=1e-15)
    r = np.linspace(0.05, k.support * 0.9 - 0.05, 50)
    eps = 1e-6
    fd = (k.W(r + eps, 0.9, dim) - k.W(r - eps, 0.9, dim)) / (2 * eps)
    np.testing.assert_allclose(k.dW(r, 0.9, dim), fd, rtol=1e-6, atol=1e-8)
    assert np.all(k.dW(r, 0.9, dim) <= 0.0)
    assert float(k.W(np.array([k.support * 0.9]), 0.9, dim)[0]) == 0.0


def test_unknown_kernel_is_named():
    with pytest.raises(ValueError, match="unknown kernel 'gauss'"):
        get_kernel("gauss")
