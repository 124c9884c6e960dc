"""Meshless elliptic operators assembled into distributed PETSc matrices, and :class:`LinearProblem`,
the meshless analogue of ``dolfinx.fem.petsc.LinearProblem``."""

from .assembly import create_aij, create_vector
from .diagnostics import data_range_diagnostics, matrix_diagnostics
from .isotropic import ISOTROPIC_SCHEMES, IsotropicOperator, assemble_isotropic, check_mobility
from .mmpfa import (
    TENSOR_SCHEMES,
    TensorOperator,
    as_tensor_field,
    assemble_mmpfa,
    check_tensor_field,
)
from .problem import DEFAULT_PETSC_OPTIONS, LinearProblem, SolverInfo, solve_linear_system

__all__ = [
    "DEFAULT_PETSC_OPTIONS",
    "ISOTROPIC_SCHEMES",
    "IsotropicOperator",
    "LinearProblem",
    "SolverInfo",
    "TENSOR_SCHEMES",
    "TensorOperator",
    "as_tensor_field",
    "assemble_isotropic",
    "assemble_mmpfa",
    "check_mobility",
    "check_tensor_field",
    "create_aij",
    "create_vector",
    "data_range_diagnostics",
    "matrix_diagnostics",
    "solve_linear_system",
]
