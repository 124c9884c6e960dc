"""Reader for the SPE10 model 2 permeability field (section 4.5 of [Thesis]_).

The field has 60 x 220 x 85 cells of 20 ft x 10 ft x 2 ft (i along x, j along y, k downwards). The data
directory holds ``layers/layer_KK.csv.gz`` (KK = 01..85), each a gzip-compressed CSV of 13200 rows
``kx, ky, kz`` in milliDarcy, row ``r = i + 60 * j`` (i fastest).

Where the data comes from, in this order:

1. the ``path`` argument (a directory holding ``layers/`` or the ``layer_KK.csv.gz`` files directly);
2. the environment variable ``MESHLESS_SPE10_PATH`` (same meaning);
3. the subset shipped with the package (``meshless_plugin/data/spe10``): layer 85 and the box
   I = 1..60, J = 1..60, K = 1..60 of section 4.5.

Indices follow the SPE convention: **1-based and inclusive** (``load_spe10_box(1, 60, 1, 60, 1, 60)`` is
the 60 x 60 x 60 box of section 4.5, ``load_spe10_layer(85)`` the bottom layer).

References
----------
.. [Thesis] A. Lukyanov, Meshless numerical methods applied to multiphysics and multiscale
   problems, PhD thesis, TU Delft, 2019.
"""

from __future__ import annotations

import os
from importlib import resources
from pathlib import Path

import numpy as np
import numpy.typing as npt

__all__ = [
    "SPE10_SHAPE",
    "SPE10_CELL_SIZE_FT",
    "SPE10_CELL_SIZE_M",
    "MILLIDARCY",
    "load_spe10_layer",
    "load_spe10_box",
    "spe10_data_path",
]

SPE10_SHAPE = (60, 220, 85)
"""Number of cells (nx, ny, nz) of SPE10 model 2."""
SPE10_CELL_SIZE_FT = (20.0, 10.0, 2.0)
"""Cell size in feet."""
SPE10_CELL_SIZE_M = (6.096, 3.048, 0.6096)
"""Cell size in metres."""
MILLIDARCY = 9.869233e-16
"""One milliDarcy in m^2."""

_ENV = "MESHLESS_SPE10_PATH"
_BOX_FILE = "box_I1-60_J1-60_K1-60.npz"
_BOX = ((1, 60), (1, 60), (1, 60))


def _shipped_dir() -> Path:
    return Path(str(resources.files("meshless_plugin") / "data" / "spe10"))


def spe10_data_path(path: str | os.PathLike[str] | None = None) -> tuple[Path, bool]:
    """Directory the data is read from and whether it is the shipped subset.

    Examples
    --------
    >>> p, shipped = spe10_data_path(_shipped_dir())
    >>> p.name
    'spe10'
    """
    if path is None:
        path = os.environ.get(_ENV) or None
    if path is None:
        return _shipped_dir(), True
    p = Path(path)
    return p, p.resolve() == _shipped_dir().resolve()


def _layer_file(root: Path, k: int) -> Path | None:
    for cand in (root / "layers" / f"layer_{k:02d}.csv.gz", root / f"layer_{k:02d}.csv.gz"):
        if cand.is_file():
            return cand
    return None


def _check_layer(k: int) -> int:
    if isinstance(k, bool) or int(k) != k or not (1 <= int(k) <= SPE10_SHAPE[2]):
        raise ValueError(f"SPE10 layer must be an integer in 1..{SPE10_SHAPE[2]} (1-based), got {k!r}")
    return int(k)


def _read_csv_layer(file: Path) -> npt.NDArray[np.float64]:
    data = np.loadtxt(file, delimiter=",", dtype=np.float64)
    nx, ny = SPE10_SHAPE[0], SPE10_SHAPE[1]
    if data.shape != (nx * ny, 3):
        raise ValueError(f"SPE10 layer file {file} has shape {data.shape}, expected ({nx * ny}, 3)")
    # row r = i + 60 * j (i fastest) -> array [i, j, :]
    return np.ascontiguousarray(data.reshape(ny, nx, 3).transpose(1, 0, 2))


def _shipped_box() -> npt.NDArray[np.float64]:
    # kx == ky holds everywhere in SPE10 model 2, so the shipped box stores kx and kz only.
    with np.load(_shipped_dir() / _BOX_FILE) as f:
        kx = np.asarray(f["kx"], dtype=np.float64)
        kz = np.asarray(f["kz"], dtype=np.float64)
    return np.stack([kx, kx, kz], axis=-1)


def load_spe10_layer(k: int, path: str | os.PathLike[str] | None = None) -> npt.NDArray[np.float64]:
    """Permeability of one SPE10 layer.

    Parameters
    ----------
    k : int
        Layer, 1-based (1 = top, 85 = bottom channelised layer).
    path : path-like, optional
        Data directory; default ``$MESHLESS_SPE10_PATH``, else the shipped subset.

    Returns
    -------
    (60, 220, 3) array
        ``[i, j] = (kx, ky, kz)`` in milliDarcy for 0-based cell indices ``i, j``.

    Raises
    ------
    ValueError
        If ``k`` is out of range.
    FileNotFoundError
        If the layer is not in the data directory (the message names both).

    Examples
    --------
    >>> K = load_spe10_layer(85)
    >>> K.shape
    (60, 220, 3)
    """
    k = _check_layer(k)
    root, shipped = spe10_data_path(path)
    file = _layer_file(root, k)
    if file is not None:
        return _read_csv_layer(file)
    hint = (
        f"the shipped subset only has layer 85 (and layers 1-60 for i, j <= 60); set {_ENV} or pass "
        "path= to the full data set"
        if shipped
        else f"expected {root}/layers/layer_{k:02d}.csv.gz"
    )
    raise FileNotFoundError(f"SPE10 layer {k} not found under {root}: {hint}")


def load_spe10_box(
    i0: int, i1: int, j0: int, j1: int, k0: int, k1: int, path: str | os.PathLike[str] | None = None
) -> npt.NDArray[np.float64]:
    """Permeability of the SPE10 box ``I = i0..i1, J = j0..j1, K = k0..k1`` (1-based, inclusive).

    Parameters
    ----------
    i0, i1 : int
        First and last cell in x, within 1..60.
    j0, j1 : int
        First and last cell in y, within 1..220.
    k0, k1 : int
        First and last layer, within 1..85.
    path : path-like, optional
        Data directory; default ``$MESHLESS_SPE10_PATH``, else the shipped subset (layer 85 and
        the box 1..60 x 1..60 x 1..60 of section 4.5 of [Thesis]_).

    Returns
    -------
    (ni, nj, nk, 3) array
        ``[i - i0, j - j0, k - k0] = (kx, ky, kz)`` in milliDarcy, float64, exact file values.

    Examples
    --------
    >>> load_spe10_box(1, 60, 1, 60, 1, 60).shape
    (60, 60, 60, 3)
    >>> load_spe10_box(1, 2, 1, 3, 85, 85).shape
    (2, 3, 1, 3)
    """
    bounds = ((i0, i1), (j0, j1), (k0, k1))
    for name, (lo, hi), n in zip("IJK", bounds, SPE10_SHAPE):
        if any(isinstance(v, bool) or int(v) != v for v in (lo, hi)) or not (1 <= lo <= hi <= n):
            raise ValueError(
                f"SPE10 box {name} = {lo}..{hi} is invalid: need 1 <= {name.lower()}0 <= "
                f"{name.lower()}1 <= {n} (1-based, inclusive)"
            )
    (i0, i1), (j0, j1), (k0, k1) = ((int(a), int(b)) for a, b in bounds)
    root, shipped = spe10_data_path(path)
    wanted = ((i0, i1), (j0, j1), (k0, k1))
    inside_box = all(lo >= blo and hi <= bhi for (lo, hi), (blo, bhi) in zip(wanted, _BOX))
    if shipped and inside_box and (root / _BOX_FILE).is_file():
        return _shipped_box()[i0 - 1 : i1, j0 - 1 : j1, k0 - 1 : k1].copy()
    out = np.empty((i1 - i0 + 1, j1 - j0 + 1, k1 - k0 + 1, 3))
    for k in range(k0, k1 + 1):
        out[:, :, k - k0] = load_spe10_layer(k, root)[i0 - 1 : i1, j0 - 1 : j1]
    return out
