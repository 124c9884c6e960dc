"""Bodies made of particles: boxes on a lattice, or the cell centroids of a gmsh mesh (section 2.2
of [Thesis]_: particles at the centres of the cells, with the cell volumes as particle volumes).

References
----------
.. [Thesis] A. Lukyanov, Meshless numerical methods applied to multiphysics and multiscale
   problems, PhD thesis, TU Delft, 2019.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Sequence

import numpy as np
import numpy.typing as npt

from .materials import Material

__all__ = ["Body", "create_box_body", "create_gmsh_body"]


@dataclass
class Body:
    """Particles of one body.

    Attributes
    ----------
    name : str
    material : Material
    X : (n, dim) array
        Reference positions.
    V : (n,) array
        Reference volumes (areas per unit thickness in 2D).
    spacing : float
        Mean particle spacing ``V^(1/dim)``.
    velocity : (dim,) array
        Initial velocity.
    """

    name: str
    material: Material
    X: npt.NDArray[np.float64]
    V: npt.NDArray[np.float64]
    spacing: float
    velocity: npt.NDArray[np.float64]

    @property
    def n(self) -> int:
        return self.X.shape[0]

    def __repr__(self) -> str:
        return (f"Body({self.name!r}, {self.material.name}, n={self.n}, "
                f"spacing={self.spacing:.3g}, v={self.velocity.tolist()})")


def create_box_body(name: str, material: Material, lo: Sequence[float], hi: Sequence[float],
                    spacing: float, velocity: Sequence[float] | None = None,
                    perturbation: float = 0.0, seed: int = 0) -> Body:
    """A box ``[lo, hi]`` filled with particles at the centres of a lattice of cells.

    The cell counts are ``round((hi - lo) / spacing)`` per axis (at least 1). ``perturbation``
    moves the interior particles (not the outer layer) by a uniform random offset of up to that
    fraction of the spacing per axis (section 3.3.3 perturbs by 10 % of ``h``).

    Examples
    --------
    >>> from meshless_plugin.impact.materials import get_material
    >>> b = create_box_body("t", get_material("Cu-OFHC"), [0, 0], [1.0, 0.5], 0.1)
    >>> b.n, round(float(b.V.sum()), 12)
    (50, 0.5)
    """
    lo = np.asarray(lo, np.float64)
    hi = np.asarray(hi, np.float64)
    dim = lo.size
    if np.any(hi <= lo):
        raise ValueError(f"body {name!r}: box needs hi > lo, got lo={lo.tolist()}, hi={hi.tolist()}")
    counts = np.maximum(1, np.rint((hi - lo) / spacing).astype(int))
    d = (hi - lo) / counts
    axes = [lo[a] + d[a] * (np.arange(counts[a]) + 0.5) for a in range(dim)]
    grid = np.meshgrid(*axes, indexing="ij")
    X = np.stack([g.ravel() for g in grid], axis=1)
    idx = np.stack(np.meshgrid(*[np.arange(c) for c in counts], indexing="ij"), -1).reshape(-1, dim)
    V = np.full(X.shape[0], float(np.prod(d)))
    if perturbation > 0.0:
        rng = np.random.default_rng(seed)
        interior = np.all((idx > 0) & (idx < counts - 1), axis=1)
        off = rng.uniform(-perturbation, perturbation, size=X.shape) * d
        X[interior] += off[interior]
    vel = np.zeros(dim) if velocity is None else np.asarray(velocity, np.float64)[:dim]
    return Body(name, material, X, V, float(np.prod(d)) ** (1.0 / dim), vel)


def create_gmsh_body(name: str, material: Material, geometry: str, mesh_size: float, dim: int,
                     velocity: Sequence[float] | None = None) -> Body:
    """Particles at the cell centroids of a gmsh mesh of ``geometry`` (a ``.geo``/``.step`` file).

    Linear triangles (2D) or tetrahedra (3D); particle volumes are the cell measures.
    """
    try:
        import gmsh
    except ImportError as err:  # pragma: no cover
        raise ValueError(f"body {name!r}: gmsh geometries need the gmsh module") from err
    init = not gmsh.isInitialized()
    if init:
        gmsh.initialize()
    try:
        gmsh.option.setNumber("General.Terminal", 0)
        gmsh.clear()
        gmsh.open(geometry)
        gmsh.option.setNumber("Mesh.MeshSizeMax", mesh_size)
        gmsh.option.setNumber("Mesh.MeshSizeMin", 0.5 * mesh_size)
        gmsh.model.mesh.generate(dim)
        tags, coords, _ = gmsh.model.mesh.getNodes()
        pos = np.zeros(int(tags.max()) + 1, np.int64)
        pos[tags.astype(np.int64)] = np.arange(tags.size)
        xyz = coords.reshape(-1, 3)
        etype = 2 if dim == 2 else 4
        _, conn = gmsh.model.mesh.getElementsByType(etype)
    finally:
        if init:
            gmsh.finalize()
    cells = pos[conn.astype(np.int64)].reshape(-1, dim + 1)
    P = xyz[cells][:, :, :dim]
    X = P.mean(axis=1)
    E = P[:, 1:, :] - P[:, :1, :]
    V = np.abs(np.linalg.det(E)) / (2.0 if dim == 2 else 6.0)
    vel = np.zeros(dim) if velocity is None else np.asarray(velocity, np.float64)[:dim]
    return Body(name, material, X, V, float(np.mean(V)) ** (1.0 / dim), vel)
