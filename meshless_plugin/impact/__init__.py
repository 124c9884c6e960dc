"""Explicit total-Lagrangian SPH for high-velocity impact in solids (chapter 3 of [Thesis]_).

No dolfinx: particles, reference pair lists, numba passes, a leapfrog integrator and TOML scenes.

References
----------
.. [Thesis] A. Lukyanov, Meshless numerical methods applied to multiphysics and multiscale
   problems, PhD thesis, TU Delft, 2019.
"""

from .bodies import Body, create_box_body, create_gmsh_body
from .integrator import EnergyBalance, LeapfrogIntegrator, NonFiniteStateError
from .materials import MATERIALS, Material, get_material
from .pairs import ReferencePairs, build_reference_pairs
from .scheme import TLSPHScheme
from .state import ParticleState

__all__ = [
    "Body",
    "EnergyBalance",
    "LeapfrogIntegrator",
    "MATERIALS",
    "Material",
    "NonFiniteStateError",
    "ParticleState",
    "ReferencePairs",
    "TLSPHScheme",
    "build_reference_pairs",
    "create_box_body",
    "create_gmsh_body",
    "get_material",
]
