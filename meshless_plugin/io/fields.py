"""Particle fields as VTU (meshio), readable by ParaView and pyvista."""

from __future__ import annotations

from typing import Any

import numpy as np

from .._parallel import raise_collectively
from .results import atomic_path

__all__ = ["write_particles_vtu"]


def write_particles_vtu(path: str, cloud: Any, fields: dict[str, np.ndarray]) -> None:
    """Write the owned particles of all ranks (gathered on rank 0) as VTU vertex cells.

    The file is written to a temporary name and renamed (no half-written file); a path that cannot be
    written raises ``ValueError`` naming it on every rank.
    """
    import meshio

    if not str(path).endswith(".vtu"):
        raise ValueError(f"[output] vtu = {str(path)!r}: the file name must end in .vtu")
    x = cloud.gather_owned(cloud.x, root=0)
    data = {k: cloud.gather_owned(np.asarray(v), root=0) for k, v in fields.items()}
    vol = cloud.gather_owned(cloud.volume, root=0)
    msg = None
    if cloud.comm.rank == 0:
        pts = np.zeros((len(x), 3))
        pts[:, : x.shape[1]] = x
        cells = [("vertex", np.arange(len(x)).reshape(-1, 1))]
        pdata = {k: np.asarray(v, float) for k, v in data.items()}
        pdata["volume"] = vol
        try:
            with atomic_path(path) as tmp:
                meshio.write(str(tmp), meshio.Mesh(pts, cells, point_data=pdata), file_format="vtu")
        except OSError as err:
            msg = f"[output] vtu = {str(path)!r}: cannot write it ({err.strerror or err})"
    raise_collectively(cloud.comm, msg)
