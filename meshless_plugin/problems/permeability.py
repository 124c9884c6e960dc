"""Permeability of a scene at the particles: numbers, expressions, tensors, cell arrays, SPE10.

``[physics] permeability`` may be

* a number or a numpy expression in ``x, y, z`` (a scalar field);
* a list: ``[k1, k2(, k3)]`` (a diagonal tensor) or ``[[k11, k12], [k21, k22]]`` (a full tensor), whose
  entries are numbers or expressions;
* ``"FILE.npy"`` (relative to the scene file): cell-wise values of shape ``(n_cells,)``,
  ``(n_cells, d)``, ``(n_cells, d, d)`` or grid-shaped ``(nx, ny(, nz))(, d(, d))``, x slowest;
* ``"spe10:KK"``: SPE10 layer KK (60 x 220 cells, 2D, kx and ky), or
  ``"spe10:box:i0:i1:j0:j1:k0:k1"`` (1-based, inclusive; 2D when ``k0 == k1``, else 3D with kz),
  read from ``$MESHLESS_SPE10_PATH`` or the project's shipped subset (layer 85 and the 60^3 box).
  Values in milliDarcy.

Cell-wise data needs ``[particles] layout = "cells"`` with ``n`` equal to the number of cells: each
particle takes the value of its cell (boundary-face particles that of the adjacent cell).
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np
import numpy.typing as npt

from .exact import expression_function
from .scene import Scene, SceneError

__all__ = ["permeability_at_particles", "is_cellwise", "cell_array", "tensor_4_87"]


def tensor_4_87(x: npt.ArrayLike) -> npt.NDArray[np.float64]:
    """The heterogeneous full tensor (4.87) at the points ``x`` ``(n, dim)``, as ``(n, dim, dim)``
    (in 2D its upper-left block, with z = 0).

    >>> tensor_4_87([[0.0, 0.0]])[0]
    array([[14.,  2.],
           [ 2.,  2.]])
    """
    x = np.atleast_2d(np.asarray(x, dtype=np.float64))
    dim = x.shape[1]
    X, Y = x[:, 0], x[:, 1]
    Z = x[:, 2] if dim == 3 else np.zeros_like(X)
    K = np.empty((len(x), 3, 3))
    K[:, 0, 0] = 10 + (X + 2) ** 2 + Y**2
    K[:, 0, 1] = K[:, 1, 0] = 2 + 2 * np.sin(X * Y)
    K[:, 0, 2] = K[:, 2, 0] = 1 + np.cos(X * Z)
    K[:, 1, 1] = 2.0
    K[:, 1, 2] = K[:, 2, 1] = 1 + np.sin(Y * Z)
    K[:, 2, 2] = 20 + (Z + 2) ** 2 + Y**2
    return np.ascontiguousarray(K[:, :dim, :dim])


def is_cellwise(spec: Any) -> bool:
    return isinstance(spec, str) and (spec.startswith("spe10:") or spec.endswith(".npy"))


def cell_array(spec: str, scene: Scene) -> npt.NDArray[np.float64]:
    """Cell-wise permeability of a ``.npy`` or ``spe10:`` spec, flattened to (n_cells, ...)."""
    dim = scene.dim
    key = "[physics] permeability"
    if spec.startswith("spe10:"):
        from ..io.spe10 import load_spe10_box, load_spe10_layer

        parts = spec.split(":")
        try:
            if len(parts) == 2:
                arr = load_spe10_layer(int(parts[1]))[:, :, :2]  # (60, 220, 2)
            elif len(parts) == 8 and parts[1] == "box":
                i0, i1, j0, j1, k0, k1 = (int(p) for p in parts[2:])
                box = load_spe10_box(i0, i1, j0, j1, k0, k1)
                arr = box[:, :, 0, :2] if k0 == k1 else box
            else:
                raise ValueError("expected 'spe10:KK' or 'spe10:box:i0:i1:j0:j1:k0:k1'")
        except (ValueError, OSError) as err:
            raise SceneError(f"{key} = {spec!r}: {err}") from None
        grid_shape = arr.shape[:-1]
    else:
        base = Path(scene.path).parent if scene.path else Path.cwd()
        p = (base / spec) if not Path(spec).is_absolute() else Path(spec)
        try:
            arr = np.load(p)
        except (OSError, ValueError) as err:
            raise SceneError(f"{key} = {spec!r}: cannot read {p}: {err}") from None
        cells = tuple(scene.particles["n"])
        grid_shape = cells if arr.shape[:dim] == cells else (arr.shape[0],)
    cells = tuple(scene.particles["n"])
    if scene.particles["layout"] != "cells":
        raise SceneError(f"{key} = {spec!r} is cell-wise: it needs [particles] layout = 'cells'")
    if int(np.prod(grid_shape)) != int(np.prod(cells)) or (len(grid_shape) == dim and tuple(grid_shape) != cells):
        raise SceneError(f"{key} = {spec!r} has {tuple(grid_shape)} cells but [particles] n = {list(cells)}")
    flat = np.asarray(arr, dtype=np.float64).reshape((int(np.prod(cells)),) + arr.shape[len(grid_shape):])
    if len(grid_shape) != dim and spec.startswith("spe10:"):
        raise SceneError(f"{key} = {spec!r} is {len(grid_shape)}D but [domain] box is {dim}D")
    if flat.ndim == 2 and flat.shape[1] == 2 and dim == 3:
        raise SceneError(f"{key} = {spec!r} gives 2 components for a 3D box")
    return flat


def permeability_at_particles(scene: Scene, cloud: Any) -> npt.NDArray[np.float64]:
    """Scalar ``(n_local,)`` or tensor ``(n_local, d, d)`` permeability at all local particles.

    Mirrored ghost cells (``[particles] boundary_layer = "mirror"``) take the permeability of the cell
    they mirror, reflected: ``R K R`` with ``R = diag(+-1)`` flipping the crossed axes (only
    off-diagonal entries change sign).
    """
    K = _permeability_at_particles(scene, cloud)
    flip = cloud.fields.get("mirror_flip")
    if flip is not None and K.ndim == 3 and np.any(flip):
        R = np.ones((len(flip), cloud.dim))
        for a in range(cloud.dim):
            R[(np.asarray(flip) >> a) & 1 == 1, a] = -1.0
        K = K * R[:, :, None] * R[:, None, :]
    return K


def _permeability_at_particles(scene: Scene, cloud: Any) -> npt.NDArray[np.float64]:
    spec = scene.physics["permeability"]
    dim = cloud.dim
    key = "[physics] permeability"
    # mirrored ghosts are evaluated at the centre of the cell they mirror (cells: their own centre)
    xs = cloud.fields["mirror_x"] if "mirror_x" in cloud.fields else cloud.x
    if isinstance(spec, list):
        rows = spec if all(isinstance(r, list) for r in spec) else None
        K = np.zeros((cloud.n_local, dim, dim))
        try:
            if rows is None:
                if len(spec) != dim:
                    raise SceneError(f"{key}: a diagonal tensor needs {dim} entries, got {len(spec)}")
                for a in range(dim):
                    K[:, a, a] = expression_function(spec[a], f"{key}[{a}]", dim)(xs)
            else:
                if len(rows) != dim or any(len(r) != dim for r in rows):
                    raise SceneError(f"{key}: a full tensor needs {dim} x {dim} entries")
                for a in range(dim):
                    for b in range(dim):
                        K[:, a, b] = expression_function(rows[a][b], f"{key}[{a}][{b}]", dim)(xs)
        except ValueError as err:
            raise SceneError(str(err)) from None
        return K
    if is_cellwise(spec):
        flat = cell_array(spec, scene)
        vals = flat[cloud.fields["cell"]]
        if vals.ndim == 1:
            return vals
        if vals.ndim == 2:
            return np.einsum("ni,ij->nij", vals[:, :dim], np.eye(dim))
        return vals
    try:
        return expression_function(spec, key, dim)(xs)
    except ValueError as err:
        raise SceneError(str(err)) from None
