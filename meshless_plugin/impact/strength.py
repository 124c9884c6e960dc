r"""Von Mises strength with the Jaumann rate (3.33) and radial return, Eqs. (3.39)-(3.49) of
[Thesis]_.

First order (Eqs. (3.42)-(3.45)): the trial deviator ``S* = S^ + 2 mu de dt`` with the Jaumann
rotated ``S^ = S + (S W^T + W S^T) dt`` is scaled back to the yield surface ``|S| = k``,
``k = sqrt(2/3) Y``, with the multiplier

.. math:: d\lambda = \frac{1}{4\mu}\Big(\frac{\|S^*\|}{k} - 1\Big) H\Big(\frac{\|S^*\|}{k} - 1\Big)
   \quad (3.44),\qquad S^{n+1} = \frac{k\,S^*}{\|S^*\|}\quad (3.45).

Second order (Eqs. (3.46)-(3.49)): the trial deviator also carries half of the previous step's
plastic relaxation, ``S* = S^ + 2 mu de dt - 2 mu dt lam_dot^n S^n`` (3.47), and
``lam_dot^{n+1} = (|S*|/k - 1) / (2 mu dt)`` (3.48).

Linear hardening ``Y = Y0 + Ep eps_p`` (Table 3.7) is integrated consistently: the equivalent
plastic strain increment is ``(|S*| - k_n) / (sqrt(6) mu + sqrt(2/3) Ep)``.

References
----------
.. [Thesis] A. Lukyanov, Meshless numerical methods applied to multiphysics and multiscale
   problems, PhD thesis, TU Delft, 2019.
"""

from __future__ import annotations

import math

import numba
import numpy as np
import numpy.typing as npt

__all__ = ["radial_return_multiplier", "radial_return", "jaumann_rotate"]

SQRT23 = math.sqrt(2.0 / 3.0)
SQRT6 = math.sqrt(6.0)


@numba.njit(cache=True, inline="always")
def radial_return_multiplier(k_star: float, k: float, mu: float) -> float:
    """Plastic multiplier ``d lambda`` of Eq. (3.44) (also (3.68)); zero inside the yield surface.

    Examples
    --------
    >>> round(radial_return_multiplier(567.798, 350.0, 20.0) * 1e2, 3)  # Table 3.6, material II
    0.778
    """
    r = k_star / k - 1.0
    return r / (4.0 * mu) if r > 0.0 else 0.0


@numba.njit(cache=True, inline="always")
def jaumann_rotate(S: np.ndarray, Wsp: np.ndarray, dt: float, out: np.ndarray) -> None:
    """``out = S + (S W^T + W S^T) dt`` (the objective part of Eq. (3.33), cf. (3.40))."""
    for i in range(3):
        for j in range(3):
            acc = 0.0
            for k in range(3):
                acc += S[i, k] * Wsp[j, k] + S[j, k] * Wsp[i, k]
            out[i, j] = S[i, j] + acc * dt


@numba.njit(cache=True, inline="always")
def return_to_yield(Str: np.ndarray, mu: float, Y0: float, Ep: float, eps_p: float,
                    dt: float, order: int) -> tuple[float, float]:
    """Radial return of the trial deviator ``Str`` in place, Eqs. (3.43)-(3.45) / (3.48)-(3.49).

    Returns ``(d_eps_p, lam_dot)``: the equivalent plastic strain increment and the rate
    multiplier (``lam_dot = d lambda / dt`` for order 1, Eq. (3.48) for order 2).
    """
    nrm = 0.0
    for i in range(3):
        for j in range(3):
            nrm += Str[i, j] * Str[i, j]
    nrm = math.sqrt(nrm)
    k_n = SQRT23 * (Y0 + Ep * eps_p)
    if nrm <= k_n or nrm == 0.0:
        return 0.0, 0.0
    deps = (nrm - k_n) / (SQRT6 * mu + SQRT23 * Ep)
    k1 = SQRT23 * (Y0 + Ep * (eps_p + deps))
    scale = k1 / nrm  # Eq. (3.45) / (3.49)
    for i in range(3):
        for j in range(3):
            Str[i, j] *= scale
    if order == 2:
        lam_dot = (nrm / k1 - 1.0) / (2.0 * mu * dt)  # Eq. (3.48): 4 mu dt/2
    else:
        lam_dot = (nrm / k1 - 1.0) / (4.0 * mu * dt)  # Eq. (3.43)
    return deps, lam_dot


def radial_return(S_trial: npt.ArrayLike, mu: float, Y0: float, Ep: float = 0.0,
                  eps_p: float = 0.0) -> tuple[npt.NDArray[np.float64], float, float]:
    """Return a trial deviator ``(3, 3)`` to the von Mises surface (first order, Eq. (3.45)).

    Returns
    -------
    S : (3, 3) array
        Deviator on (or inside) the yield surface ``|S| = sqrt(2/3) Y``.
    d_lambda : float
        The multiplier of Eq. (3.44) (``lam_dot * dt``).
    d_eps_p : float
        Equivalent plastic strain increment.
    """
    S = np.array(S_trial, dtype=np.float64).reshape(3, 3).copy()
    deps, lam_dot = return_to_yield(S, float(mu), float(Y0), float(Ep), float(eps_p), 1.0, 1)
    return S, lam_dot * 1.0, deps
