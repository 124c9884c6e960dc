"""Cartesian/distorted grids: geometry identities and the dolfinx conversion."""

import numpy as np
import pytest
from mpi4py import MPI

from meshless_plugin.reference.grids import (
    SIDE_NAMES,
    create_cartesian_grid,
    create_distorted_grid,
    grid_to_dolfinx,
)

GRIDS = [
    lambda: create_cartesian_grid([[0, 1], [0, 2]], (3, 4)),
    lambda: create_distorted_grid([[0, 1], [0, 1]], (5, 4), 0.3, seed=7),
    lambda: create_distorted_grid([[0, 1], [0, 1]], (6, 6), 0.12, kind="smooth"),
    lambda: create_cartesian_grid([[0, 1], [0, 1], [0, 2]], (2, 3, 4)),
    lambda: create_distorted_grid([[0, 1], [0, 1], [0, 1]], (3, 3, 3), 0.25, seed=1),
]


@pytest.mark.parametrize("make", GRIDS)
def test_geometry_identities(make):
    g = make()
    box_volume = np.prod(g.box[:, 1] - g.box[:, 0])
    assert g.volumes.sum() == pytest.approx(box_volume, rel=1e-13)
    # closed cells: outward area vectors sum to zero
    s = np.zeros((g.num_cells, g.dim))
    np.add.at(s, g.face_cells[:, 0], g.face_area_vectors)
    inner = g.face_cells[:, 1] >= 0
    np.add.at(s, g.face_cells[inner, 1], -g.face_area_vectors[inner])
    assert np.abs(s).max() < 1e-13
    # boundary faces: side labels, outward normals, total area per side
    for k, side in enumerate(SIDE_NAMES[: 2 * g.dim]):
        f = g.side_faces(side)
        a = k // 2
        assert np.allclose(g.face_normals[f, a], 1.0 if k % 2 else -1.0)
        other = np.prod(np.delete(g.box[:, 1] - g.box[:, 0], a))
        assert g.face_areas[f].sum() == pytest.approx(other)
    assert np.all((g.face_sides >= 0) == (g.face_cells[:, 1] < 0))
    # divergence theorem: sum_f x_f . S_f = dim * volume of the cell (exact for planar faces)
    if g.dim == 2:
        div = np.zeros(g.num_cells)
        np.add.at(div, g.face_cells[:, 0], np.einsum("fi,fi->f", g.face_centres, g.face_area_vectors))
        flux = np.einsum("fi,fi->f", g.face_centres[inner], g.face_area_vectors[inner])
        np.add.at(div, g.face_cells[inner, 1], -flux)
        assert np.allclose(div, 2 * g.volumes)


def test_x_slowest_numbering():
    g = create_cartesian_grid([[0, 3], [0, 2], [0, 1]], (3, 2, 1))
    i, j, k = 2, 1, 0
    assert np.allclose(g.cell_centres[i * 2 * 1 + j * 1 + k], [2.5, 1.5, 0.5])


def test_inverted_cell_is_rejected():
    with pytest.raises(ValueError, match="0, 0.5"):
        create_distorted_grid([[0, 1], [0, 1]], (3, 3), 0.6)
    with pytest.raises(ValueError, match="unknown distortion kind"):
        create_distorted_grid([[0, 1], [0, 1]], (3, 3), 0.1, kind="wavy")


@pytest.mark.parametrize("make", [GRIDS[1], GRIDS[4]])
def test_dolfinx_mesh_has_the_same_cells(make):
    import dolfinx.mesh

    g = make()
    mesh = grid_to_dolfinx(g, MPI.COMM_WORLD)
    tdim = mesh.topology.dim
    nown = mesh.topology.index_map(tdim).size_local
    assert mesh.comm.allreduce(nown) == g.num_cells
    orig = np.asarray(mesh.topology.original_cell_index)[:nown]
    mid = dolfinx.mesh.compute_midpoints(mesh, tdim, np.arange(nown, dtype=np.int32))[:, : g.dim]
    vertex_mean = g.node_coordinates[g.cell_nodes[orig]].mean(axis=1)
    assert np.allclose(mid, vertex_mean, atol=1e-14)
