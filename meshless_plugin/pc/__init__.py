"""Meshless deflation and multiscale preconditioners as petsc4py Python PCs (chapter 5 of [Thesis]_).

Use them from the options database::

    -pc_type python -pc_python_type meshless_plugin.pc.MultiscalePC   (or DeflationPC, ADMMSPC, CPRPC,
                                                                       MeshlessMGPC)

``DeflationPC`` needs no data (its default space is one vector per cluster of strong couplings of the
matrix, BoomerAMG inside); the others need the coordinates.

and attach the fine-point coordinates with :func:`set_coordinates`, or directly with
``pc.setPythonContext(MultiscalePC(coordinates=X))``. The coarse-space steps (coarse points,
prolongation, restriction, deflation spaces, Galerkin operator, MsRSB smoothing) are public
functions of :mod:`.transfer`, :mod:`.spaces` and :mod:`.coarse`.

The PCs see a matrix, coordinates and optional labels or coefficients only; the benchmark problems
of section 5.4 that feed them (islands, fractures, SPE10 as TPFA, FEM or M-SPH systems) are in
:mod:`meshless_plugin.problems.benchmarks`.
"""

from .base import (
    PCBase,
    coordinates_from_function_space,
    get_appctx,
    get_coordinates,
    python_pc_error,
    python_pc_errors,
    set_appctx,
    set_coordinates,
)
from .clusters import strong_clusters
from .coarse import create_coarse_solver, galerkin_coarse_operator, restriction_smoothed_basis
from .cpr import CPRPC, quasi_impes_pressure_matrix
from .deflation import DeflationPC, build_deflation_space
from .multilevel import MeshlessMGPC
from .multiscale import ADMMSPC, MultiscalePC
from .partition import partition_graph
from .spaces import (
    check_full_rank,
    independent_columns,
    levelset_vectors,
    meshless_vectors,
    mixed_vectors,
    physics_vectors,
    subdomain_levelset_vectors,
    subdomain_vectors,
)
from .transfer import (
    build_prolongation,
    build_restriction,
    kmeans_coarse_points,
    lattice_coarse_points,
    normalised_transfer,
    partition_points,
    subdomain_coarse_points,
    transfer_pair,
)

__all__ = [
    "ADMMSPC",
    "CPRPC",
    "DeflationPC",
    "MeshlessMGPC",
    "MultiscalePC",
    "PCBase",
    "build_deflation_space",
    "build_prolongation",
    "build_restriction",
    "check_full_rank",
    "coordinates_from_function_space",
    "create_coarse_solver",
    "galerkin_coarse_operator",
    "get_appctx",
    "get_coordinates",
    "independent_columns",
    "kmeans_coarse_points",
    "lattice_coarse_points",
    "levelset_vectors",
    "meshless_vectors",
    "mixed_vectors",
    "normalised_transfer",
    "partition_graph",
    "partition_points",
    "physics_vectors",
    "python_pc_error",
    "python_pc_errors",
    "quasi_impes_pressure_matrix",
    "restriction_smoothed_basis",
    "set_appctx",
    "set_coordinates",
    "strong_clusters",
    "subdomain_coarse_points",
    "subdomain_levelset_vectors",
    "subdomain_vectors",
    "transfer_pair",
]
