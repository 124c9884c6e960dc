r"""Mirrored ghost cells (``[particles] boundary_layer = "mirror"``): closure and elimination.

The cell layout with ``boundary_layer = "mirror"`` puts ghost cells beyond the faces of the box
(:func:`~meshless_plugin.cloud.create_cell_cloud`). Their values are not unknowns: a ghost ``G``
beyond the faces of the axes ``a1 < a2 < ...`` mirrors the cell ``M`` and its value is the
composition, in axis order, of one reflection per crossed face (``P`` beyond the face at distance
``d``, ``P'`` its mirror image, ``f`` the foot point on the face):

* Dirichlet face with value ``g``: ``u(P) = 2 g(f) - u(P')`` (antisymmetric about ``g``: exact for
  fields linear in the normal direction);
* Neumann face with outward flux ``q = n . K grad u``: ``u(P) = u(P') + 2 d q(f) / K_aa``
  (symmetric; ``q = 0`` gives the no-flow mirror).

So ``u_G = s_G u_M + c_G`` with ``s_G = +-1``, and the system over cells and ghosts is reduced to the
cells, ``A_c = R A P``, ``b_c = R (b - A c)``, with the prolongation ``P = [I; S]`` (particles x cells)
and ``R`` the selection of the cell rows. With ``f = 0.5005`` on the cell-centre lattice (one
neighbour per side at one cell width) the ghost is at the interior distance and the row of a cell
next to a face has the interior geometry (symmetric stencil, ``N~ = 0``, the interior
normalisation); with the mirrored mobility the pair mean is ``m_I``, and the ghost's flux
``T (u_G - u_I) = 2 T (g - u_I)`` is TPFA's half-cell boundary transmissibility.
"""

from __future__ import annotations

from typing import Any, Callable, Sequence

import numpy as np
import numpy.typing as npt
from petsc4py import PETSc

from ..cloud import PointCloud
from ..operators.assembly import create_aij

__all__ = ["mirror_closure", "MirrorReduction", "reduce_mirror_ghosts"]

SIDE_NAMES = (("xmin", "xmax"), ("ymin", "ymax"), ("zmin", "zmax"))


def mirror_closure(
    cloud: PointCloud,
    box: Sequence[Sequence[float]],
    dirichlet_sides: Sequence[str],
    dirichlet_value: Callable[[npt.NDArray[np.float64]], npt.NDArray[np.float64]] | None,
    neumann_flux: Callable[[npt.NDArray[np.float64], npt.NDArray[np.float64]], npt.NDArray[np.float64]] | None,
    K_normal: npt.NDArray[np.float64],
) -> tuple[npt.NDArray[np.int64], npt.NDArray[np.float64], npt.NDArray[np.float64]]:
    """``(M, s, c)`` of the owned particles: ``u_I = s_I u_{M_I} + c_I`` (cells: ``M = I, s = 1, c = 0``).

    Parameters
    ----------
    cloud : a cell cloud with ``boundary_layer = "mirror"``
    box : the box of the grid
    dirichlet_sides : sides with a Dirichlet value; all other sides are Neumann
    dirichlet_value : ``g(points)``, needed if a ghost lies beyond a Dirichlet side
    neumann_flux : ``q(points, outward normals)``; ``None`` means no flow
    K_normal : ``(n_owned, dim)`` diagonal of the permeability of the owned particles (the mirrored
        one at ghosts), for the Neumann reflections

    Notes
    -----
    Every side that is not Dirichlet is treated as Neumann (as the face layout's interior rows
    there would be one-sided; a side listed nowhere gets no flow unless ``neumann_flux`` says so).
    """
    n, dim = cloud.n_owned, cloud.dim
    b = np.asarray(box, float)
    M = np.asarray(cloud.fields["cell"][:n], np.int64).copy()
    is_cell = np.asarray(cloud.fields["is_cell"][:n], bool)
    M[is_cell] = cloud.global_index[:n][is_cell]
    s = np.ones(n)
    c = np.zeros(n)
    P = cloud.x[:n].copy()
    for a in range(dim):
        for hi in (0, 1):
            face = b[a, hi]
            beyond = (P[:, a] > face) if hi else (P[:, a] < face)
            beyond &= ~is_cell
            if not beyond.any():
                continue
            d = np.abs(P[beyond, a] - face)
            foot = P[beyond].copy()
            foot[:, a] = face
            if SIDE_NAMES[a][hi] in dirichlet_sides:
                if dirichlet_value is None:
                    raise ValueError(f"side {SIDE_NAMES[a][hi]} is Dirichlet but no Dirichlet value was given")
                c[beyond] += s[beyond] * 2.0 * dirichlet_value(foot)
                s[beyond] *= -1.0
            elif neumann_flux is not None:
                nrm = np.zeros_like(foot)
                nrm[:, a] = 1.0 if hi else -1.0
                c[beyond] += s[beyond] * 2.0 * d * neumann_flux(foot, nrm) / K_normal[beyond, a]
            P[beyond, a] = 2.0 * face - P[beyond, a]
    return M, s, c


class MirrorReduction:
    """The elimination of the mirrored ghosts: ``A_c = R A P``, ``b_c = R (b - A c)``, ``u = P u_c + c``.

    Attributes ``A`` (the reduced matrix), ``n_owned``/``n_global`` (cells), ``P``, ``R`` and the
    constant vector ``c``; :meth:`rhs` reduces a right-hand side, :meth:`expand` lifts a solution.
    PETSc objects are destroyed by :meth:`destroy`.
    """

    def __init__(self, A: PETSc.Mat, cloud: PointCloud, M: npt.NDArray[np.int64], s: npt.NDArray[np.float64],
                 c: npt.NDArray[np.float64]) -> None:
        comm = cloud.comm
        n, N = cloud.n_owned, cloud.n_global
        is_cell = np.asarray(cloud.fields["is_cell"][:n], bool)
        n_c = int(is_cell.sum())
        if not np.all(is_cell[:n_c]) or np.any(is_cell[n_c:]):
            raise ValueError("the cells must come first in the numbering of every rank")
        self.n_owned = n_c
        self.n_global = int(comm.allreduce(n_c))
        self.P = create_aij(comm, n, N, np.arange(n + 1, dtype=np.int64), M.astype(np.int64), s.astype(float).copy(),
                            col_sizes=(n_c, self.n_global))
        self.R = create_aij(comm, n_c, self.n_global, np.arange(n_c + 1, dtype=np.int64),
                            cloud.global_index[:n_c].astype(np.int64).copy(), np.ones(n_c), col_sizes=(n, N))
        self.A = self.R.matMatMult(A, self.P)
        self.c = A.createVecRight()
        self.c.setArray(c)
        self._Ac = A.createVecLeft()
        A.mult(self.c, self._Ac)

    def rhs(self, b: PETSc.Vec) -> PETSc.Vec:
        """``R (b - A c)``, a new vector."""
        t = b.duplicate()
        b.copy(t)
        t.axpy(-1.0, self._Ac)
        out = self.R.createVecLeft()
        self.R.mult(t, out)
        t.destroy()
        return out

    def expand(self, u_c: PETSc.Vec) -> npt.NDArray[np.float64]:
        """Owned particle values ``P u_c + c``."""
        u = self.P.createVecLeft()
        self.P.mult(u_c, u)
        u.axpy(1.0, self.c)
        out = np.array(u.getArray(readonly=True), copy=True)
        u.destroy()
        return out

    def destroy(self) -> None:
        for name in ("A", "P", "R", "c", "_Ac"):
            obj = getattr(self, name, None)
            if obj is not None:
                obj.destroy()
                setattr(self, name, None)


def reduce_mirror_ghosts(A: PETSc.Mat, cloud: PointCloud, closure: tuple[Any, Any, Any]) -> MirrorReduction:
    """:class:`MirrorReduction` of ``A`` with the closure ``(M, s, c)`` of :func:`mirror_closure`."""
    return MirrorReduction(A, cloud, *closure)
