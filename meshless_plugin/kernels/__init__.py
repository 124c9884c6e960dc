"""SPH kernels (2.55)-(2.57) and Wendland C2, kernel gradients (2.31)-(2.34), corrected gradients
(2.36)-(2.38) and the tensors N, N~, Gamma, Gamma* of chapter 4."""

from .gradients import GRADIENTS, SPHTerms, compute_sph_terms, corrected_gradient_of, gradient_id
from .splines import KERNELS, Kernel, get_kernel

__all__ = [
    "GRADIENTS",
    "KERNELS",
    "Kernel",
    "SPHTerms",
    "compute_sph_terms",
    "corrected_gradient_of",
    "get_kernel",
    "gradient_id",
]
