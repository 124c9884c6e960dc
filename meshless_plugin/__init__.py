"""meshless_plugin: meshless (SPH) Darcy discretizations and preconditioners for FEniCSx/PETSc.

Subpackages
-----------
cloud      distributed point clouds with ghost layers (box grids, perturbed grids, dolfinx meshes)
kernels    SPH kernels, kernel gradients (2.31)-(2.34), corrected gradients and tensors N, Gamma
operators  meshless elliptic operators assembled into PETSc matrices (Brookshaw, Schwaiger, M-SPH, MMPFA)
           and LinearProblem, the meshless analogue of dolfinx.fem.petsc.LinearProblem
reference  reference discretizations (TPFA, MPFA-O, FEM through dolfinx)
problems   scenes (TOML), exact solutions, the scene runner, the one error module, the comparison
pc         petsc4py Python preconditioners (deflation, multiscale)
impact     explicit SPH for high-velocity impact in solids
io         atomic JSON/CSV results, the scene loader, plots, VTU, SPE10 data
cli        python -m meshless_plugin (run, compare, scenes)
"""

__version__ = "0.1.0"

__all__ = ["__version__"]
