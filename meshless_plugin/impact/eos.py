r"""Mie-Gruneisen equation of state, Eqs. (3.28)-(3.29) of [Thesis]_.

.. math::

    p = \frac{\rho_0 c^2 \mu [1 + (1 - \Gamma_0/2)\mu - (a/2)\mu^2]}
             {[1 - (S_1 - 1)\mu - S_2 \mu^2/(\mu+1) - S_3 \mu^3/(\mu+1)^2]^2}
        + (\gamma_0 + a\mu) E,\quad \mu > 0;\qquad
    p = \rho_0 c^2 \mu + (\gamma_0 + a\mu) E,\quad \mu \le 0,

with :math:`\mu = \rho/\rho_0 - 1`, :math:`(1+\mu)\Gamma = \gamma_0 + a\mu` (Eq. (3.29)) and
:math:`E = \rho_0 e` the internal energy per reference volume. The pressure is affine in ``E``,
``p = A(mu) + B(mu) E``, which the energy update uses to solve for the new energy explicitly.

References
----------
.. [Thesis] A. Lukyanov, Meshless numerical methods applied to multiphysics and multiscale
   problems, PhD thesis, TU Delft, 2019.
"""

from __future__ import annotations

import numba
import numpy as np
import numpy.typing as npt

__all__ = ["mg_coefficients", "mie_gruneisen_pressure", "mg_bulk_modulus"]


@numba.njit(cache=True, inline="always")
def mg_coefficients(rho0: float, c0: float, S1: float, S2: float, S3: float, gamma0: float,
                    a: float, mu: float) -> tuple[float, float]:
    """``(A, B)`` with ``p = A + B E``, Eq. (3.28); ``E = rho0 e``."""
    k0 = rho0 * c0 * c0
    if mu > 0.0:
        num = k0 * mu * (1.0 + (1.0 - 0.5 * gamma0) * mu - 0.5 * a * mu * mu)
        den = 1.0 - (S1 - 1.0) * mu - S2 * mu * mu / (mu + 1.0) \
            - S3 * mu * mu * mu / ((mu + 1.0) * (mu + 1.0))
        A = num / (den * den)
    else:
        A = k0 * mu
    return A, gamma0 + a * mu  # Eq. (3.29): (1 + mu) Gamma = gamma0 + a mu


@numba.njit(cache=True, inline="always")
def mg_bulk_modulus(rho0: float, c0: float, S1: float, S2: float, S3: float, gamma0: float,
                    a: float, mu: float, E: float) -> float:
    """``K_C = rho dp/drho = (1 + mu) dp/dmu`` of Eq. (3.29), by a central difference."""
    d = 1e-6
    A1, B1 = mg_coefficients(rho0, c0, S1, S2, S3, gamma0, a, mu + d)
    A0, B0 = mg_coefficients(rho0, c0, S1, S2, S3, gamma0, a, mu - d)
    K = (1.0 + mu) * ((A1 + B1 * E) - (A0 + B0 * E)) / (2.0 * d)
    k0 = rho0 * c0 * c0
    return K if K > 0.1 * k0 else 0.1 * k0


def mie_gruneisen_pressure(material, rho: npt.ArrayLike, e: npt.ArrayLike) -> npt.NDArray[np.float64]:
    """Vectorised Eq. (3.28) for a :class:`~meshless_plugin.impact.materials.Material`.

    Parameters
    ----------
    material : Material
        The card.
    rho : array
        Current density [kg/m^3].
    e : array
        Specific internal energy [J/kg].

    Examples
    --------
    >>> from meshless_plugin.impact.materials import get_material
    >>> cu = get_material("Cu-OFHC")
    >>> float(mie_gruneisen_pressure(cu, cu.rho0, 0.0)[0])
    0.0
    """
    rho = np.atleast_1d(np.asarray(rho, dtype=np.float64))
    e = np.broadcast_to(np.asarray(e, dtype=np.float64), rho.shape)
    out = np.empty(rho.shape)
    m = material
    for i in range(rho.size):
        mu = rho.flat[i] / m.rho0 - 1.0
        A, B = mg_coefficients(m.rho0, m.c0, m.S1, m.S2, m.S3, m.gamma0, m.a, mu)
        out.flat[i] = A + B * m.rho0 * e.flat[i]
    return out
