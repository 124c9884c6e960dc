"""Corrected gradients (2.36)-(2.38) and the tensors of chapter 4."""

import numpy as np
import pytest

from meshless_plugin.cloud import create_box_cloud, find_neighbours
from meshless_plugin.kernels import GRADIENTS, KERNELS, compute_sph_terms, corrected_gradient_of


@pytest.mark.parametrize("gradient", list(GRADIENTS))
@pytest.mark.parametrize("kernel", sorted(KERNELS))
@pytest.mark.parametrize("dim", [2, 3])
def test_corrected_gradient_reproduces_linear_fields(comm, gradient, kernel, dim):
    n = [9] * dim if dim == 3 else [17, 13]
    box = [[0.0, 1.0]] * dim
    support = KERNELS[kernel].support
    c = create_box_cloud(box, n, smoothing_factor=1.3, perturbation=0.3, seed=4, kernel_support=support, comm=comm)
    nb = find_neighbours(c, support)
    t = compute_sph_terms(c, nb, kernel, gradient)
    a = np.array([3.0, -2.0, 0.5][:dim])
    u = 1.0 + c.x @ a
    grad = corrected_gradient_of(u, c, nb, t)
    assert np.abs(grad - a).max() < 1e-12
    # Eq. (2.38): sum_J V_J dx^g gs_a = delta
    rows = np.repeat(np.arange(c.n_owned), np.diff(nb.indptr))
    M = np.zeros((c.n_owned, dim, dim))
    np.add.at(M, rows, c.volume[nb.indices][:, None, None] * t.dx[:, :, None] * t.gs[:, None, :])
    assert np.abs(M - np.eye(dim)).max() < 1e-12


def test_tensors_on_a_symmetric_stencil(comm):
    """Interior particles of a lattice: N = N~ = 0, Gamma = Gamma* = c I (Eqs. (4.30)-(4.46))."""
    c = create_box_cloud([[0, 1], [0, 1]], [21, 21], smoothing_factor=1.2, comm=comm)
    nb = find_neighbours(c, 2.0)
    t = compute_sph_terms(c, nb)
    x = c.x[: c.n_owned]
    inner = np.all((x > 0.2) & (x < 0.8), axis=1)
    assert inner.any()
    assert np.abs(t.N[inner]).max() < 1e-10 and np.abs(t.Nt[inner]).max() < 1e-10
    G = t.Gamma[inner]
    np.testing.assert_allclose(G[:, 0, 1], 0.0, atol=1e-12)
    np.testing.assert_allclose(G[:, 0, 0], G[:, 1, 1], rtol=1e-12)
    np.testing.assert_allclose(t.Gamma_star[inner], G, atol=1e-12)
    # Proposition 4.3: Gamma = C^-1 for the radial gradient (2.31)
    Cinv = np.linalg.inv(t.C)
    np.testing.assert_allclose(Cinv, t.Gamma, rtol=1e-10, atol=1e-12)
    # boundary particles see a non-zero N pointing inside
    bnd = c.boundary_mask()[: c.n_owned]
    if bnd.any():
        assert np.all(np.einsum("ij,ij->i", t.N[bnd], c.normal[: c.n_owned][bnd]) < 0)
