r"""Two-parameter damage (3.34), adiabatic heating (3.23) and the entropy macrofracture criterion
(3.38) of [Thesis]_.

Volumetric damage (micro-void concentration) ``omega`` and shear damage ``alpha`` evolve as

.. math::

    \dot\omega = B\Big(\frac{\sigma}{1-\omega} - \sigma_*\Big)^\beta H(\cdot)
      + \omega\frac{\sigma - \sigma^+}{4\eta} H(\sigma - \sigma^+)
      + \omega\frac{\sigma - \sigma^-}{4\eta} H(\sigma^- - \sigma),\qquad
    \sigma^\pm = \mp\tfrac23 Y \ln\omega,

    \dot\alpha = C\,\dot\varepsilon^p_u\, H(\varepsilon^p_u - \varepsilon^p_{u*}),\qquad
    \eta = \eta_0(1-\omega)(1-\alpha),\quad Y = Y_0(1-\omega)(1-\alpha),

with the mean stress ``sigma = -p`` (tension positive). Damaged moduli: the stored deviator and
pressure are the effective (undamaged) ones, ``S' = S / ((1-omega)(1-alpha))`` (Eq. (3.32)); the
stress that enters the momentum equation is ``(1-omega)(1-alpha) S'`` and, in tension,
``(1-omega)(1-alpha) p'``.

Heating, Eq. (3.23) in the adiabatic limit (``div q = 0``) without the thermo-elastic term:
``rho c_v dT/dt = d_M + d_F``, ``d_M = S : eps_p_dot``, ``d_F = Lambda_omega omega_dot^2 +
Lambda_alpha alpha_dot^2``. With the scheme option ``av_heating`` the artificial-viscosity work
(2.58)-(2.61) per unit mass is added to ``c_v dT/dt`` as well (shock heating; in
:func:`~meshless_plugin.impact.terms.stress_update`). Macrofracture, Eq. (3.38):
``D = int (d_M + d_F) / rho dt >= D_*``, without the viscous work.

References
----------
.. [Thesis] A. Lukyanov, Meshless numerical methods applied to multiphysics and multiscale
   problems, PhD thesis, TU Delft, 2019.
"""

from __future__ import annotations

import math

import numba

__all__ = ["volumetric_damage_rate", "shear_damage_rate", "OMEGA_MAX"]

#: damage is capped below one so that the damaged moduli stay positive
OMEGA_MAX = 0.99


@numba.njit(cache=True, inline="always")
def volumetric_damage_rate(omega: float, sigma: float, Y: float, eta: float, B: float,
                           beta: float, sigma_star: float) -> float:
    """``d omega / dt`` of Eq. (3.34) (nucleation plus void growth / collapse)."""
    rate = 0.0
    drive = sigma / (1.0 - omega) - sigma_star
    if drive > 0.0:
        rate += B * drive**beta  # nucleation
    lw = math.log(omega if omega > 1e-12 else 1e-12)
    s_plus = -2.0 / 3.0 * Y * lw
    s_minus = -s_plus
    if sigma > s_plus:
        rate += omega * (sigma - s_plus) / (4.0 * eta)  # growth
    elif sigma < s_minus:
        rate += omega * (sigma - s_minus) / (4.0 * eta)  # collapse
    return rate


@numba.njit(cache=True, inline="always")
def shear_damage_rate(eps_u: float, eps_u_rate: float, C: float, eps_u_star: float) -> float:
    """``d alpha / dt = C eps_u_dot H(eps_u - eps_u*)`` of Eq. (3.34)."""
    return C * eps_u_rate if eps_u > eps_u_star else 0.0
