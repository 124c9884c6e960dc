"""Neighbour lists: the cell list and the KD-tree agree; ghosts cover the support on every rank."""

import numpy as np
import pytest

from meshless_plugin.cloud import create_box_cloud, create_cloud_from_points, find_neighbours


@pytest.mark.parametrize("dim,pert,f", [(2, 0.0, 1.2), (2, 0.3, 0.8), (3, 0.2, 1.3), (1, 0.1, 2.0)])
def test_cell_list_equals_kdtree(comm, dim, pert, f):
    n = {1: [40], 2: [23, 19], 3: [9, 8, 7]}[dim]
    c = create_box_cloud([[0, 1]] * dim, n, smoothing_factor=f, perturbation=pert, seed=3, comm=comm)
    a = find_neighbours(c, 2.0, method="cells")
    b = find_neighbours(c, 2.0, method="kdtree")
    np.testing.assert_array_equal(a.indptr, b.indptr)
    np.testing.assert_array_equal(a.indices, b.indices)


def test_variable_smoothing_length_uses_the_symmetrised_support(comm):
    """J is a neighbour of I iff |r_J - r_I| < 2 (h_I + h_J) / 2 (Eq. (2.39)), for each method."""
    rng = np.random.default_rng(1)
    x = rng.uniform(0, 1, size=(200, 2)) if comm.rank == 0 else np.zeros((0, 2))
    h = rng.uniform(0.06, 0.12, size=len(x))
    c = create_cloud_from_points(x, volume=1 / 200, spacing=h / 1.2, smoothing_factor=1.2, comm=comm)
    for method in ("cells", "kdtree"):
        nb = find_neighbours(c, 2.0, method=method)
        X = c.x
        for I in range(c.n_owned):
            d = np.linalg.norm(X - X[I], axis=1)
            expect = np.flatnonzero((d < (c.h + c.h[I])) & (np.arange(c.n_local) != I))
            got = np.sort(nb.indices[nb.indptr[I]:nb.indptr[I + 1]])
            np.testing.assert_array_equal(got, np.sort(expect))
