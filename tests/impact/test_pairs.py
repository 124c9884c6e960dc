"""Reference pairs, symmetry images and corrected gradients (2.36)-(2.38)."""

import numpy as np
import pytest

from meshless_plugin.impact.pairs import build_reference_pairs


def _cloud(dim, n, rng, perturb):
    g = np.stack(np.meshgrid(*[np.arange(n) + 0.5] * dim, indexing="ij"), -1).reshape(-1, dim)
    g = g + perturb * rng.uniform(-1, 1, g.shape) * (g > 1) * (g < n - 1)
    X = np.zeros((g.shape[0], 3))
    X[:, :dim] = g / n
    return X, np.full(g.shape[0], 1.0 / n**dim), np.full(g.shape[0], 1.3 / n)


@pytest.mark.parametrize("dim", [2, 3])
@pytest.mark.parametrize("planes", [(), ((0, 0.0), (1, 0.0))])
def test_corrected_gradient_consistency(dim, planes):
    """sum_J V_J (X_J - X_I) (x) C_I g_IJ = I (Eq. (2.38)), also next to symmetry planes."""
    rng = np.random.default_rng(5)
    X, V, h = _cloud(dim, 6, rng, 0.2)
    p = build_reference_pairs(X, V, h, np.zeros(len(V), int), dim, "cubic", planes)
    owner = np.repeat(np.arange(len(V)), np.diff(p.indptr))
    M = np.zeros((len(V), 3, 3))
    np.add.at(M, owner, V[p.nbr][:, None, None] * p.dX[:, :, None] * p.gsa[:, None, :])
    assert np.allclose(M[:, :dim, :dim], np.eye(dim), atol=1e-10)


def test_images_only_near_planes_and_bodies_separate():
    rng = np.random.default_rng(0)
    X, V, h = _cloud(2, 8, rng, 0.0)
    body = (X[:, 0] > 0.5).astype(int)
    p = build_reference_pairs(X, V, h, body, 2, "cubic", [(1, 0.0)])
    owner = np.repeat(np.arange(len(V)), np.diff(p.indptr))
    assert np.all(body[owner] == body[p.nbr])
    mirrored = p.code != 0
    assert mirrored.any()
    # images across y = 0 have y' = -y, only for particles within the support of the plane
    assert np.all(p.dX[mirrored, 1] + X[owner[mirrored], 1] < 0)
    assert np.all(X[p.nbr[mirrored], 1] < 2 * 1.3 / 8 + 1e-12)


def test_gmsh_body_particles_at_cell_centroids(tmp_path):
    """Section 2.2: particles at the centroids of a gmsh mesh, volumes = cell areas."""
    pytest.importorskip("gmsh")
    from meshless_plugin.impact import create_gmsh_body, get_material

    geo = tmp_path / "plate.geo"
    geo.write_text(
        "Point(1) = {0, 0, 0}; Point(2) = {2e-3, 0, 0}; Point(3) = {2e-3, 1e-3, 0};"
        " Point(4) = {0, 1e-3, 0};\nLine(1) = {1, 2}; Line(2) = {2, 3}; Line(3) = {3, 4};"
        " Line(4) = {4, 1};\nCurve Loop(1) = {1, 2, 3, 4}; Plane Surface(1) = {1};\n")
    b = create_gmsh_body("plate", get_material("Cu-OFHC"), str(geo), 2e-4, 2, [10.0, 0.0])
    assert b.n > 50
    assert b.V.sum() == pytest.approx(2e-6, rel=1e-10)
    assert np.all((b.X >= 0) & (b.X <= [2e-3, 1e-3]))
    assert b.velocity.tolist() == [10.0, 0.0]
