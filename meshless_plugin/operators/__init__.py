"""Meshless elliptic operators assembled into distributed PETSc matrices."""

from .assembly import create_aij, create_vector, vector_to_owned
from .isotropic import ISOTROPIC_SCHEMES, IsotropicOperator, assemble_isotropic, check_mobility

__all__ = [
    "ISOTROPIC_SCHEMES",
    "IsotropicOperator",
    "assemble_isotropic",
    "check_mobility",
    "create_aij",
    "create_vector",
    "vector_to_owned",
]
