"""Particle fields as VTU (meshio), readable by ParaView and pyvista."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

__all__ = ["write_particles_vtu"]


def write_particles_vtu(path: str, cloud: Any, fields: dict[str, np.ndarray]) -> None:
    """Write the owned particles of all ranks (gathered on rank 0) as VTU vertex cells."""
    import meshio

    x = cloud.gather_owned(cloud.x, root=0)
    data = {k: cloud.gather_owned(np.asarray(v), root=0) for k, v in fields.items()}
    vol = cloud.gather_owned(cloud.volume, root=0)
    if cloud.comm.rank != 0:
        return
    pts = np.zeros((len(x), 3))
    pts[:, : x.shape[1]] = x
    cells = [("vertex", np.arange(len(x)).reshape(-1, 1))]
    pdata = {k: np.asarray(v, float) for k, v in data.items()}
    pdata["volume"] = vol
    Path(path).parent.mkdir(parents=True, exist_ok=True)
    meshio.write(path, meshio.Mesh(pts, cells, point_data=pdata))
