r"""SPH smoothing kernels, Eqs. (2.55)-(2.57) of [Thesis]_, plus Wendland C2.

Every kernel has the form of Eq. (2.55), :math:`W(r, h) = \Xi_D h^{-D} w(z)`, ``z = r / h``, with
compact support ``z < support`` (2 for the cubic spline and Wendland C2, 3 for the quintic spline).

Notes
-----
The normalisation constants are the ones that make :math:`\int W = 1` (checked by the tests). One
constant printed in the thesis differs: the 1D cubic factor is 2/3 (the thesis prints 3/2).

References
----------
.. [Thesis] A. Lukyanov, Meshless numerical methods applied to multiphysics and multiscale
   problems, PhD thesis, TU Delft, 2019.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numba
import numpy as np
import numpy.typing as npt

__all__ = ["Kernel", "get_kernel", "KERNELS", "kernel_w", "kernel_dw", "kernel_dw_over_z"]

CUBIC, QUINTIC, WENDLAND_C2 = 0, 1, 2

_SIGMA = {
    CUBIC: (2.0 / 3.0, 10.0 / (7.0 * math.pi), 1.0 / math.pi),  # Eq. (2.56)
    QUINTIC: (1.0 / 120.0, 7.0 / (478.0 * math.pi), 1.0 / (120.0 * math.pi)),  # Eq. (2.57)
    # Wendland C2 with support 2h: 1D uses the C2 function for D = 1, 2D/3D the usual psi_{3,1}.
    WENDLAND_C2: (5.0 / 8.0, 7.0 / (4.0 * math.pi), 21.0 / (16.0 * math.pi)),
}
_SUPPORT = {CUBIC: 2.0, QUINTIC: 3.0, WENDLAND_C2: 2.0}


@numba.njit(cache=True, inline="always")
def kernel_w(kid: int, dim: int, z: float) -> float:
    """Dimensionless kernel shape ``w(z)`` (without ``Xi / h^D``)."""
    if kid == CUBIC:  # Eq. (2.56)
        if z < 1.0:
            return 1.0 - 1.5 * z * z + 0.75 * z * z * z
        if z < 2.0:
            t = 2.0 - z
            return 0.25 * t * t * t
        return 0.0
    if kid == QUINTIC:  # Eq. (2.57)
        if z >= 3.0:
            return 0.0
        t3 = 3.0 - z
        v = t3 ** 5
        if z < 2.0:
            v -= 6.0 * (2.0 - z) ** 5
        if z < 1.0:
            v += 15.0 * (1.0 - z) ** 5
        return v
    # Wendland C2, support 2
    if z >= 2.0:
        return 0.0
    q = 1.0 - 0.5 * z
    if dim == 1:
        return q * q * q * (1.5 * z + 1.0)
    return q * q * q * q * (2.0 * z + 1.0)


@numba.njit(cache=True, inline="always")
def kernel_dw(kid: int, dim: int, z: float) -> float:
    """Derivative ``dw/dz`` of the dimensionless shape; ``<= 0`` on the support."""
    if kid == CUBIC:
        if z < 1.0:
            return -3.0 * z + 2.25 * z * z
        if z < 2.0:
            t = 2.0 - z
            return -0.75 * t * t
        return 0.0
    if kid == QUINTIC:
        if z >= 3.0:
            return 0.0
        v = -5.0 * (3.0 - z) ** 4
        if z < 2.0:
            v += 30.0 * (2.0 - z) ** 4
        if z < 1.0:
            v -= 75.0 * (1.0 - z) ** 4
        return v
    if z >= 2.0:
        return 0.0
    q = 1.0 - 0.5 * z
    if dim == 1:
        # d/dz [q^3 (1.5 z + 1)] = -1.5 q^2 (1.5 z + 1) + 1.5 q^3 = -2.25 z q^2 ... simplified
        return -1.5 * q * q * (1.5 * z + 1.0) + 1.5 * q * q * q
    # d/dz [q^4 (2z + 1)] = -2 q^3 (2z + 1) + 2 q^4 = -5 z q^3
    return -5.0 * z * q * q * q


@numba.njit(cache=True, inline="always")
def kernel_dw_over_z(kid: int, dim: int, z: float) -> float:
    """``(dw/dz) / z`` for ``z > 0``, without the division where the shape allows it (the radial
    factor ``-W'(r)/r`` of the standard gradient (2.31))."""
    if kid == CUBIC:
        if z < 1.0:
            return -3.0 + 2.25 * z
        if z < 2.0:
            t = 2.0 - z
            return -0.75 * t * t / z
        return 0.0
    if kid == WENDLAND_C2 and dim > 1:
        if z >= 2.0:
            return 0.0
        q = 1.0 - 0.5 * z
        return -5.0 * q * q * q
    return kernel_dw(kid, dim, z) / z


@numba.njit(cache=True, parallel=False)
def _eval_w(kid: int, dim: int, z: np.ndarray) -> np.ndarray:
    out = np.empty_like(z)
    for i in range(z.size):
        out[i] = kernel_w(kid, dim, z[i])
    return out


@numba.njit(cache=True, parallel=False)
def _eval_dw(kid: int, dim: int, z: np.ndarray) -> np.ndarray:
    out = np.empty_like(z)
    for i in range(z.size):
        out[i] = kernel_dw(kid, dim, z[i])
    return out


@dataclass(frozen=True)
class Kernel:
    """A radially symmetric, compactly supported SPH kernel (Eq. (2.55)).

    Attributes
    ----------
    name : str
        ``"cubic"``, ``"quintic"`` or ``"wendland-c2"``.
    kid : int
        Integer id used inside the JIT-compiled assembly loops.
    support : float
        Support radius in units of ``h``: ``W = 0`` for ``r >= support * h``.

    Examples
    --------
    >>> k = get_kernel("cubic")
    >>> float(k.W(np.array([2.5]), h=1.0, dim=2)[0])
    0.0
    >>> round(float(k.W(np.array([0.0]), h=1.0, dim=1)[0]), 6)
    0.666667
    """

    name: str
    kid: int
    support: float

    def sigma(self, dim: int) -> float:
        """Normalisation factor ``Xi`` for dimension ``dim`` (1, 2 or 3)."""
        if dim not in (1, 2, 3):
            raise ValueError(f"kernel dimension must be 1, 2 or 3, got {dim}")
        return _SIGMA[self.kid][dim - 1]

    def W(self, r: npt.ArrayLike, h: npt.ArrayLike, dim: int) -> npt.NDArray[np.float64]:
        """Kernel values ``W(r, h)``; zero for ``r >= support * h``."""
        r = np.asarray(r, dtype=np.float64)
        h = np.broadcast_to(np.asarray(h, dtype=np.float64), r.shape)
        z = np.ascontiguousarray((r / h).ravel())
        return (self.sigma(dim) / h.ravel() ** dim * _eval_w(self.kid, dim, z)).reshape(r.shape)

    def dW(self, r: npt.ArrayLike, h: npt.ArrayLike, dim: int) -> npt.NDArray[np.float64]:
        """Radial derivative ``dW/dr`` (non-positive)."""
        r = np.asarray(r, dtype=np.float64)
        h = np.broadcast_to(np.asarray(h, dtype=np.float64), r.shape)
        z = np.ascontiguousarray((r / h).ravel())
        return (self.sigma(dim) / h.ravel() ** (dim + 1) * _eval_dw(self.kid, dim, z)).reshape(
            r.shape
        )

    def grad_W(self, dx: npt.ArrayLike, h: npt.ArrayLike) -> npt.NDArray[np.float64]:
        r"""Gradient :math:`\nabla_{\mathbf r} W(\mathbf r, h)` at separation vectors ``dx`` (n, D)."""
        dx = np.atleast_2d(np.asarray(dx, dtype=np.float64))
        dim = dx.shape[1]
        r = np.linalg.norm(dx, axis=1)
        dwr = self.dW(r, h, dim)
        with np.errstate(invalid="ignore", divide="ignore"):
            f = np.where(r > 0.0, dwr / np.where(r > 0, r, 1.0), 0.0)
        return f[:, None] * dx


KERNELS: dict[str, Kernel] = {
    "cubic": Kernel("cubic", CUBIC, _SUPPORT[CUBIC]),
    "quintic": Kernel("quintic", QUINTIC, _SUPPORT[QUINTIC]),
    "wendland-c2": Kernel("wendland-c2", WENDLAND_C2, _SUPPORT[WENDLAND_C2]),
}


def get_kernel(name: str | Kernel) -> Kernel:
    """Look a kernel up by name (``"cubic"``, ``"quintic"``, ``"wendland-c2"``)."""
    if isinstance(name, Kernel):
        return name
    try:
        return KERNELS[name]
    except KeyError:
        raise ValueError(
            f"unknown kernel {name!r}: choose one of {', '.join(sorted(KERNELS))}"
        ) from None
