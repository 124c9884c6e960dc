"""Reference discretizations for the comparisons of chapter 4 of [Thesis]_: TPFA, MPFA-O, FEM (dolfinx).

All take explicit arguments (grid or mesh, K, boundary data, source, communicator) and return PETSc
objects or plain arrays; see ``docs/reports/reference.md`` for the sign conventions.

References
----------
.. [Thesis] A. Lukyanov, Meshless numerical methods applied to multiphysics and multiscale
   problems, PhD thesis, TU Delft, 2019.
"""

from .fem import FEMResult, create_dg0_tensor, l2_error, solve_fem, solve_mixed_rt
from .geometry import geometry_path, load_gmsh_mesh, tensor_from_cell_tags
from .grids import (
    SIDE_NAMES,
    CartesianGrid,
    create_cartesian_grid,
    create_distorted_grid,
    grid_to_dolfinx,
)
from .mpfa import assemble_mpfa
from .solve import solve_system
from .tensors import as_cell_tensors, check_spd
from .tpfa import (
    assemble_cartesian_tpfa,
    assemble_tpfa,
    half_transmissibilities,
    harmonic_transmissibility,
)

__all__ = [
    "CartesianGrid",
    "FEMResult",
    "SIDE_NAMES",
    "as_cell_tensors",
    "assemble_cartesian_tpfa",
    "assemble_mpfa",
    "assemble_tpfa",
    "check_spd",
    "create_cartesian_grid",
    "create_dg0_tensor",
    "create_distorted_grid",
    "geometry_path",
    "grid_to_dolfinx",
    "half_transmissibilities",
    "harmonic_transmissibility",
    "l2_error",
    "load_gmsh_mesh",
    "solve_fem",
    "solve_mixed_rt",
    "solve_system",
    "tensor_from_cell_tags",
]
