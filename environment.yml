# conda-forge environment for meshless_plugin (alternative to setup.sh's Debian 13 packages)
#   conda env create -f environment.yml && conda activate meshless-plugin
#   pip install --no-build-isolation --no-deps -e .
#   python -m pytest tests && mpirun -n 2 python -m pytest -m "not serial_only" tests
name: meshless-plugin
channels:
  - conda-forge
dependencies:
  - python>=3.11
  - fenics-dolfinx>=0.9,<0.10
  - petsc4py>=3.22
  - petsc>=3.22=*real*
  - mpi4py
  - openmpi
  - numpy
  - scipy
  - numba
  - sympy
  - gmsh
  - python-gmsh
  - meshio
  - pyvista
  - matplotlib
  - tqdm
  - pytest
  - hypothesis
  - psutil
  - pymetis  # optional: METIS subdomains (-deflation_partition metis)
  - pip
  - setuptools
