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
from .mmpfa import TENSOR_SCHEMES, TensorOperator, as_tensor_field, assemble_mmpfa, check_tensor_field  # noqa: E402

__all__ += ["TENSOR_SCHEMES", "TensorOperator", "as_tensor_field", "assemble_mmpfa", "check_tensor_field"]
