r"""The :class:`Problem` record of the benchmark pressure systems and the Cartesian-grid helpers they share.

A :class:`Problem` holds a distributed system ``A p = b`` and what the preconditioners of chapter 5 of
[Thesis]_ may be given: the coordinates of the owned unknowns, their permeability and the integer labels
of the high-permeability structures (islands or fractures, ``-1`` elsewhere). Grid cells are numbered
lexicographically with ``x`` slowest, rows split by PETSc's contiguous split.

References
----------
.. [Thesis] A. Lukyanov, Meshless numerical methods applied to multiphysics and multiscale
   problems, PhD thesis, TU Delft, 2019.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np
import numpy.typing as npt
from petsc4py import PETSc

__all__ = ["BAR", "DAY", "SIDES", "Problem", "cell_centres", "section_54_bc"]

BAR = 1.0e5
"""One bar in Pa."""
DAY = 86400.0
"""One day in s."""
SIDES = ("xmin", "xmax", "ymin", "ymax", "zmin", "zmax")
"""Box side names, two per direction."""


@dataclass
class Problem:
    """A distributed pressure system ``A p = b`` with what the preconditioners need to know.

    Attributes
    ----------
    A : PETSc.Mat
        System matrix (MPIAIJ), rows split by ``ownership_range``.
    b : PETSc.Vec
        Right-hand side.
    coordinates : (nloc, dim) array
        Coordinates of the owned unknowns (cell centres; fracture-cell midpoints; FEM nodes).
    K : (nloc,) array
        Permeability of the owned unknowns (m^2).
    labels : (nloc,) int array
        Structure labels of the owned unknowns (island/fracture id, ``-1`` elsewhere).
    name : str
    shape : tuple
        Grid shape of the matrix cells.
    n_matrix_cells : int
        Global number of matrix (grid) cells; further unknowns are fracture cells.
    extra : dict
        Generator-specific data (``lengths``, ``contrast``, ``discretisation``, ...).
    """

    A: PETSc.Mat
    b: PETSc.Vec
    coordinates: npt.NDArray[np.float64]
    K: npt.NDArray[np.float64]
    labels: npt.NDArray[np.int64]
    name: str
    shape: tuple[int, ...]
    n_matrix_cells: int
    extra: dict[str, Any] = field(default_factory=dict)

    def destroy(self) -> None:
        """Destroy the PETSc objects (collective)."""
        self.A.destroy()
        self.b.destroy()

    def __enter__(self) -> Problem:
        return self

    def __exit__(self, *exc: object) -> None:
        self.destroy()

    def __repr__(self) -> str:
        n = self.A.getSize()[0]
        return f"Problem({self.name!r}, shape={self.shape}, N={n}, nnz={int(self.A.getInfo()['nz_used'])})"


def cell_centres(
    shape: Sequence[int], lengths: Sequence[float], rows: npt.NDArray[np.int64]
) -> npt.NDArray[np.float64]:
    """Centres of cells ``rows`` of a Cartesian grid on ``[0, lengths]`` numbered with ``x`` slowest.

    Examples
    --------
    >>> cell_centres((2, 2), (2.0, 2.0), np.arange(4)).tolist()
    [[0.5, 0.5], [0.5, 1.5], [1.5, 0.5], [1.5, 1.5]]
    """
    idx = np.unravel_index(np.asarray(rows), tuple(shape))
    h = np.asarray(lengths, float) / np.asarray(shape)
    return np.stack([(i + 0.5) * h[a] for a, i in enumerate(idx)], axis=1)


def section_54_bc() -> tuple[dict[str, float], dict[str, float]]:
    """``(dirichlet, neumann)`` of section 5.4.1: 50 bar on ``xmax``, 5000 m^3/day inflow through ``xmin``.

    Examples
    --------
    >>> section_54_bc()
    ({'xmax': 5000000.0}, {'xmin': 0.05787037037037037})
    """
    return {"xmax": 50.0 * BAR}, {"xmin": 5000.0 / DAY}
