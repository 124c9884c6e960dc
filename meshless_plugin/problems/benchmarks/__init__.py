"""Benchmark pressure problems of section 5.4 of [Thesis]_ for the preconditioners of :mod:`meshless_plugin.pc`.

The islands (5.4.1), fractured (5.4.2) and SPE10 problems on Cartesian grids, as TPFA, FEM (dolfinx
Q1/P1) or meshless (M-SPH) systems, each returned as a :class:`Problem`: a PETSc matrix and right-hand
side with the coordinates, permeability and structure labels of the owned unknowns, the data a PC
may be given.

Modules
-------
================ ==================================================================================
problem          :class:`Problem`, :func:`cell_centres`, the boundary data of section 5.4.1
cartesian        the generators (islands, fractures, SPE10, IMPES mobility sequences)
discretisations  :func:`problem_operator`: one box problem as TPFA, FEM or M-SPH
judge            :func:`solve_judged`: iterations to the residual tolerance and to an error of 1e-6
                 against a direct (MUMPS) solve
================ ==================================================================================

References
----------
.. [Thesis] A. Lukyanov, Meshless numerical methods applied to multiphysics and multiscale
   problems, PhD thesis, TU Delft, 2019.
"""

from .cartesian import (
    FRACTURE_CONFIGS,
    THESIS_FRACTURES,
    create_fractured_problem,
    create_islands_problem,
    create_spe10_problem,
    fracture_groups,
    impes_mobility_sequence,
    island_labels,
    spe10_kx,
)
from .discretisations import (
    DISCRETISATIONS,
    FEM_CELLS,
    cell_centre_values,
    check_discretisation,
    matrix_asymmetry,
    node_data,
    problem_operator,
)
from .judge import ERROR_TARGET, JudgedSolve, direct_solution, relative_error, solve_judged
from .problem import BAR, DAY, SIDES, Problem, cell_centres, section_54_bc

__all__ = [
    "BAR",
    "DAY",
    "DISCRETISATIONS",
    "ERROR_TARGET",
    "FEM_CELLS",
    "FRACTURE_CONFIGS",
    "JudgedSolve",
    "SIDES",
    "THESIS_FRACTURES",
    "Problem",
    "cell_centre_values",
    "cell_centres",
    "check_discretisation",
    "create_fractured_problem",
    "create_islands_problem",
    "create_spe10_problem",
    "direct_solution",
    "fracture_groups",
    "impes_mobility_sequence",
    "island_labels",
    "matrix_asymmetry",
    "node_data",
    "problem_operator",
    "relative_error",
    "section_54_bc",
    "solve_judged",
    "spe10_kx",
]
