"""The tiny 2D plate impact (Al 2024 onto Cu, three particles across) that the impact tests mutate."""

from __future__ import annotations

import copy
from typing import Any


def tiny_scene(output_table: dict[str, Any] | None = None, **kw: Any) -> dict[str, Any]:
    """The scene as a dict (``output_table`` is its ``[output]`` table, ``kw`` its top-level keys)."""
    sc = {
        "task": "impact", "name": "tiny", "dim": 2, "t_end": 0.3e-6,
        "scheme": {"h_factor": 1.2},
        "bodies": [
            {"name": "flyer", "material": "Al2024-T4", "lo": [-0.6e-3, 0.0], "hi": [0.0, 0.2e-3],
             "particles_across": 3, "velocity": [300.0, 0.0]},
            {"name": "target", "material": "Cu-OFHC", "lo": [0.0, 0.0], "hi": [1.2e-3, 0.2e-3],
             "particles_across": 3},
        ],
        "symmetry": {"planes": [[1, 0.0], [1, 0.2e-3]]},
        "probes": {"back_surface": {"body": "target", "axis": 0},
                   "gauges": [{"name": "mid", "body": "target", "point": [0.6e-3, 0.1e-3]}]},
        "output": copy.deepcopy(output_table) if output_table is not None else {"progress": False, "png": False},
    }
    sc.update(kw)
    return sc
