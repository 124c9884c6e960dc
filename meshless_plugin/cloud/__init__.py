"""Distributed point clouds with one ghost layer, and their neighbour lists."""

from .layouts import create_box_cloud, create_cell_cloud, create_cloud_from_points, ownership_range
from .neighbours import Neighbours, find_neighbours
from .pointcloud import SIDE_NAMES, PointCloud, side_bit


def __getattr__(name):  # dolfinx is imported only when these are used
    if name in ("create_cloud_from_function_space", "create_cloud_from_mesh", "to_function"):
        from . import dolfinx_io

        return getattr(dolfinx_io, name)
    raise AttributeError(name)

__all__ = [
    "Neighbours",
    "PointCloud",
    "SIDE_NAMES",
    "create_box_cloud",
    "create_cell_cloud",
    "create_cloud_from_points",
    "find_neighbours",
    "ownership_range",
    "side_bit",
]
