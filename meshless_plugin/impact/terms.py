r"""The physics terms of total-Lagrangian SPH for solids, Eqs. (2.43)-(2.61) and (3.23)-(3.49) of
[Thesis]_: every formula of the step loop is written here, once.

Each term is a small inline JIT function with its equation. The passes of
:mod:`~meshless_plugin.impact.passes2d` and :mod:`~meshless_plugin.impact.passes3d` only loop over
the particles and the pair list and call these terms with the dimension as a constant, so that
numba compiles each of them into the loops with the out-of-plane components removed in 2D;
adding or changing a term is one edit here. (Numba's on-disk cache of a pass checks only the
pass's own file, so after editing this module remove ``meshless_plugin/impact/__pycache__``, or
touch ``passes2d.py`` and ``passes3d.py``, to have the passes compiled again.) The step loop
runs two parallel passes and no Python loop over particles:

================ ===============================================================================
``kinematics``   :func:`deformation_gradient` (2.45) and its rate, density from ``det F`` (2.44)
``constitutive`` :func:`stress_update`: Jaumann rate (3.33), radial return (3.42)-(3.49),
                 damage (3.34), Mie-Gruneisen (3.28), energy (2.52), heating (3.23),
                 entropy criterion (3.38), artificial viscosity (2.58)-(2.61), time step (2.62),
                 then :func:`corrected_stress` for the force pass
``forces``       :func:`pair_force`: stress force (2.50) and hourglass control (Ganzenmueller
                 2015) of one pair; :func:`contact_forces` (3.71)-(3.72)
================ ===============================================================================

Notes
-----
With ``g_IJ`` the corrected gradients of :mod:`~meshless_plugin.impact.pairs`, the rate of the
deformation gradient is ``dF_I/dt = sum_J V_J (v_J - v_I) (x) gsa_IJ`` and the internal power is
``sum_I V_I P_I : dF_I/dt``; the force that is exactly minus its derivative with respect to the
velocities is

.. math:: \mathbf f_I = \sum_J V_I V_J \big(\mathbf P_I \mathbf g^*_{IJ} - \mathbf P_J \mathbf g^*_{JI}\big),

the conservative form (2.50) for corrected gradients (it reduces to (2.50) when
``g*_JI = -g*_IJ``). Pair forces are antisymmetric (linear momentum) and the energy update
(2.52) takes the same power, so the total energy (2.53)-(2.54) is conserved up to the time error.

Hourglass (zero-energy mode) control follows G. C. Ganzenmueller, "An hourglass control algorithm
for Lagrangian Smooth Particle Hydrodynamics", CMAME 286 (2015) 87-106: the pair force penalises
the difference between the current separation and the one predicted by ``F``,

.. math:: \mathbf f^{hg}_I = -\frac{\alpha_{hg}}{2} \sum_J V_I V_J W_{IJ} \frac{E}{|X_{IJ}|^2}
          (\delta_{IJ} + \delta_{JI}) \frac{\mathbf x_{IJ}}{|\mathbf x_{IJ}|},\qquad
   \delta_{IJ} = (\mathbf F_I \mathbf X_{IJ} - \mathbf x_{IJ}) \cdot \frac{\mathbf x_{IJ}}{|\mathbf x_{IJ}|},

and its work is returned to the internal energy, half to each particle, so that it does not spoil
the energy balance.

References
----------
.. [Thesis] A. Lukyanov, Meshless numerical methods applied to multiphysics and multiscale
   problems, PhD thesis, TU Delft, 2019.
"""

from __future__ import annotations

import math

import numba
import numpy as np

from .damage import OMEGA_MAX, shear_damage_rate, volumetric_damage_rate
from .eos import mg_bulk_modulus, mg_coefficients
from .materials import PARAM_INDEX as _P
from .strength import jaumann_rotate, return_to_yield

__all__ = ["PRM", "pair_signs", "deformation_gradient", "stress_update", "corrected_stress",
           "matrix_of", "particle_fields", "pair_force", "contact_forces"]

# indices into the material table
_G, _C0, _S1, _S2, _S3 = _P["G"], _P["c0"], _P["S1"], _P["S2"], _P["S3"]
_GAM0, _A, _Y0, _EP, _CV = _P["gamma0"], _P["a"], _P["Y0"], _P["Ep"], _P["cv"]
_B, _BETA, _SSTAR, _ETA0 = _P["B"], _P["beta"], _P["sigma_star"], _P["eta0"]
_CAL, _EUS, _LW, _LA, _DSTAR = (_P["C_alpha"], _P["eps_u_star"], _P["Lambda_omega"],
                                _P["Lambda_alpha"], _P["D_star"])
_OM0 = _P["omega0"]

#: layout of the scheme parameter vector passed to the passes
PRM = {"alpha_q": 0, "beta_q": 1, "alpha_pi": 2, "hourglass": 3, "order": 4, "damage": 5,
       "heating": 6, "fracture": 7, "av_heating": 8}


@numba.njit(cache=True, inline="always")
def det3(A):
    return (A[0, 0] * (A[1, 1] * A[2, 2] - A[1, 2] * A[2, 1])
            - A[0, 1] * (A[1, 0] * A[2, 2] - A[1, 2] * A[2, 0])
            + A[0, 2] * (A[1, 0] * A[2, 1] - A[1, 1] * A[2, 0]))


@numba.njit(cache=True, inline="always")
def inv3(A, out):
    d = det3(A)
    if d == 0.0:
        d = 1e-300
    idet = 1.0 / d
    out[0, 0] = (A[1, 1] * A[2, 2] - A[1, 2] * A[2, 1]) * idet
    out[0, 1] = (A[0, 2] * A[2, 1] - A[0, 1] * A[2, 2]) * idet
    out[0, 2] = (A[0, 1] * A[1, 2] - A[0, 2] * A[1, 1]) * idet
    out[1, 0] = (A[1, 2] * A[2, 0] - A[1, 0] * A[2, 2]) * idet
    out[1, 1] = (A[0, 0] * A[2, 2] - A[0, 2] * A[2, 0]) * idet
    out[1, 2] = (A[0, 2] * A[1, 0] - A[0, 0] * A[1, 2]) * idet
    out[2, 0] = (A[1, 0] * A[2, 1] - A[1, 1] * A[2, 0]) * idet
    out[2, 1] = (A[0, 1] * A[2, 0] - A[0, 0] * A[2, 1]) * idet
    out[2, 2] = (A[0, 0] * A[1, 1] - A[0, 1] * A[1, 0]) * idet
    return d


@numba.njit(cache=True, inline="always")
def sign_of(code, a):
    """Component ``a`` of the mirror sign vector encoded in ``code`` (bit set = flipped)."""
    return 1.0 - 2.0 * ((code >> a) & 1)


@numba.njit(cache=True, inline="always")
def pair_signs(dim, code, k, mirrored):
    """Mirror signs ``diag(S) = (s_0, s_1, s_2)`` of pair ``k``: all 1 for a real partner.

    ``mirrored`` is False when the scene has no symmetry plane; the signs are then constants
    and the pair loops unswitch on it."""
    if mirrored:
        cd = code[k]
        return sign_of(cd, 0), sign_of(cd, 1), (sign_of(cd, 2) if dim == 3 else 1.0)
    return 1.0, 1.0, 1.0


@numba.njit(cache=True, inline="always")
def _row(dim, M, J, a, x0, x1, x2):
    """``(M_J x)_a``, the third column only in 3D."""
    r = M[J, a, 0] * x0 + M[J, a, 1] * x1
    if dim == 3:
        r += M[J, a, 2] * x2
    return r


@numba.njit(cache=True)
def matrix_of(dim, M, I):
    """``M_I`` as a row-major 9-tuple, loaded once (in 2D the entries out of the plane are 0).

    Not inlined by numba (its array analysis rejects tuples of this kind inside ``prange``);
    LLVM inlines it."""
    if dim == 3:
        return (M[I, 0, 0], M[I, 0, 1], M[I, 0, 2], M[I, 1, 0], M[I, 1, 1], M[I, 1, 2],
                M[I, 2, 0], M[I, 2, 1], M[I, 2, 2])
    return (M[I, 0, 0], M[I, 0, 1], 0.0, M[I, 1, 0], M[I, 1, 1], 0.0, 0.0, 0.0, 0.0)


@numba.njit(cache=True, inline="always")
def _trow(m, b, x0, x1, x2):
    """``(M x)_b`` with ``M`` a row-major 9-tuple."""
    return m[3 * b] * x0 + m[3 * b + 1] * x1 + m[3 * b + 2] * x2


@numba.njit(cache=True, inline="always", fastmath=True, error_model="numpy")
def deformation_gradient(dim, I, indptr, nbr, code, dX, vg, mirrored, C, u, v, r_axis, Fu, Fd):
    r"""``F_I = I + sum_J V_J (S u_J - u_I) (x) g*_IJ`` (Eq. (2.45)) and
    ``dF_I/dt = sum_J V_J (S v_J - v_I) (x) g*_IJ`` with ``g*_IJ = C_I g_IJ`` (2.36), into the
    3x3 arrays ``Fu`` and ``Fd``.

    ``vg[k] = V_J gfac`` (``V_J g_IJ = vg dX``, :class:`~meshless_plugin.impact.pairs.StepPairs`).
    The sums are taken with the raw gradient, in scalar accumulators, and multiplied by
    ``C_I^T`` once. ``dim`` is a constant of the calling pass: in 2D (plane strain) only the
    in-plane block is summed, ``C`` is block-diagonal and ``F_zz = 1``; in axisymmetry
    (``r_axis`` holds the reference radii ``R_I``, component 1 is ``r``) the hoop stretch is
    ``F_thth = r / R = 1 + u_r / R`` with rate ``v_r / R``. The thesis writes (2.45) with
    ``u_I - u_J`` for its gradient sign convention; with ``g_IJ = grad_{X_I} W(X_J - X_I)`` and
    the consistency (2.38) the sign above reproduces ``F`` exactly for linear displacement
    fields.
    """
    uI0 = u[I, 0]
    uI1 = u[I, 1]
    vI0 = v[I, 0]
    vI1 = v[I, 1]
    uI2 = u[I, 2] if dim == 3 else 0.0
    vI2 = v[I, 2] if dim == 3 else 0.0
    gu00 = gu01 = gu02 = gu10 = gu11 = gu12 = gu20 = gu21 = gu22 = 0.0
    gv00 = gv01 = gv02 = gv10 = gv11 = gv12 = gv20 = gv21 = gv22 = 0.0
    for k in range(indptr[I], indptr[I + 1]):
        J = nbr[k]
        w = vg[k]
        s0, s1, s2 = pair_signs(dim, code, k, mirrored)
        d0 = w * dX[k, 0]
        d1 = w * dX[k, 1]
        du0 = s0 * u[J, 0] - uI0
        du1 = s1 * u[J, 1] - uI1
        dv0 = s0 * v[J, 0] - vI0
        dv1 = s1 * v[J, 1] - vI1
        gu00 += du0 * d0
        gu01 += du0 * d1
        gu10 += du1 * d0
        gu11 += du1 * d1
        gv00 += dv0 * d0
        gv01 += dv0 * d1
        gv10 += dv1 * d0
        gv11 += dv1 * d1
        if dim == 3:
            d2 = w * dX[k, 2]
            du2 = s2 * u[J, 2] - uI2
            dv2 = s2 * v[J, 2] - vI2
            gu02 += du0 * d2
            gu12 += du1 * d2
            gu20 += du2 * d0
            gu21 += du2 * d1
            gu22 += du2 * d2
            gv02 += dv0 * d2
            gv12 += dv1 * d2
            gv20 += dv2 * d0
            gv21 += dv2 * d1
            gv22 += dv2 * d2
    # F = I + G C^T, with C_I loaded once (row-major)
    cI = matrix_of(dim, C, I)
    Fu[0, 0] = _trow(cI, 0, gu00, gu01, gu02) + 1.0
    Fu[0, 1] = _trow(cI, 1, gu00, gu01, gu02)
    Fu[1, 0] = _trow(cI, 0, gu10, gu11, gu12)
    Fu[1, 1] = _trow(cI, 1, gu10, gu11, gu12) + 1.0
    Fd[0, 0] = _trow(cI, 0, gv00, gv01, gv02)
    Fd[0, 1] = _trow(cI, 1, gv00, gv01, gv02)
    Fd[1, 0] = _trow(cI, 0, gv10, gv11, gv12)
    Fd[1, 1] = _trow(cI, 1, gv10, gv11, gv12)
    if dim == 3:
        Fu[0, 2] = _trow(cI, 2, gu00, gu01, gu02)
        Fu[1, 2] = _trow(cI, 2, gu10, gu11, gu12)
        Fu[2, 0] = _trow(cI, 0, gu20, gu21, gu22)
        Fu[2, 1] = _trow(cI, 1, gu20, gu21, gu22)
        Fu[2, 2] = _trow(cI, 2, gu20, gu21, gu22) + 1.0
        Fd[0, 2] = _trow(cI, 2, gv00, gv01, gv02)
        Fd[1, 2] = _trow(cI, 2, gv10, gv11, gv12)
        Fd[2, 0] = _trow(cI, 0, gv20, gv21, gv22)
        Fd[2, 1] = _trow(cI, 1, gv20, gv21, gv22)
        Fd[2, 2] = _trow(cI, 2, gv20, gv21, gv22)
    elif r_axis.size:  # hoop stretch F_thth = r / R and its rate v_r / R
        Fu[2, 2] = 1.0 + uI1 / r_axis[I]
        Fd[2, 2] = vI1 / r_axis[I]
    else:  # plane strain
        Fu[2, 2] = 1.0


@numba.njit(cache=True, inline="always", fastmath=True, error_model="numpy")
def stress_update(I, dt, mp, prm, F_old, F_new, Fd, S, p, e, rho, rho0, eps_p, lam_dot, omega,
                  alpha, Dent, failed, T, d_rate, h, c, q_hg, sigma_out, P_out, tmp):
    r"""Constitutive update of particle ``I`` over one step; returns the local time step (2.62).

    ``L = dF/dt F_mid^{-1}``, ``D = sym L``, ``W = skew L``; density ``rho = rho0 / det F``
    (Eq. (2.44)); trial deviator with the Jaumann rate (3.33) and radial return (3.42)-(3.49);
    damage (3.34) with damaged moduli; Mie-Gruneisen pressure (3.28) solved together with the
    energy equation (2.52) (trapezoidal stress power, exact in ``E`` because ``p`` is affine);
    artificial viscosity (2.58)-(2.61); heating (3.23), optionally (``prm[8]``, ``av_heating``)
    with the viscous work per unit mass ``pw_av / rho`` as well; macrofracture (3.38), from
    ``d_M + d_F`` only.
    """
    Fm = tmp[0]
    Fi = tmp[1]
    L = tmp[2]
    Sh = tmp[3]
    for a in range(3):
        for b in range(3):
            Fm[a, b] = 0.5 * (F_old[a, b] + F_new[a, b])
    inv3(Fm, Fi)
    for a in range(3):
        for b in range(3):
            acc = 0.0
            for k in range(3):
                acc += Fd[a, k] * Fi[k, b]
            L[a, b] = acc
    trD = L[0, 0] + L[1, 1] + L[2, 2]
    Jn = det3(F_new)
    r0 = rho0[I]
    rho_old = rho[I]
    rho_new = r0 / Jn  # Eq. (2.44)
    rho_mid = 0.5 * (rho_old + rho_new)
    G = mp[_G]
    # spin W = (L - L^T)/2 into tmp[4], deviatoric rate D' into tmp[5]
    Wsp = tmp[4]
    Dd = tmp[5]
    for a in range(3):
        for b in range(3):
            Wsp[a, b] = 0.5 * (L[a, b] - L[b, a])
            Dd[a, b] = 0.5 * (L[a, b] + L[b, a])
        Dd[a, a] -= trD / 3.0
    S_old = tmp[6]
    for a in range(3):
        for b in range(3):
            S_old[a, b] = S[I, a, b]
    jaumann_rotate(S_old, Wsp, dt, Sh)  # Eq. (3.33) / (3.40)
    order = int(prm[4])
    lam_prev = lam_dot[I] if order == 2 else 0.0
    for a in range(3):
        for b in range(3):
            Sh[a, b] += 2.0 * G * dt * Dd[a, b]
            if order == 2:
                Sh[a, b] -= 2.0 * G * dt * lam_prev * S_old[a, b]  # Eq. (3.47)
    damage = prm[5] != 0.0
    heating = prm[6] != 0.0
    fracture = prm[7] != 0.0
    fd = 1.0
    om = 0.0
    al = 0.0
    if damage:
        om = omega[I]
        al = alpha[I]
        fd = (1.0 - om) * (1.0 - al)
    deps, lam = return_to_yield(Sh, G, mp[_Y0], mp[_EP], eps_p[I], dt, order)
    if order == 2:
        lam_dot[I] = lam
    eps_p[I] += deps
    Y1 = mp[_Y0] + mp[_EP] * eps_p[I]
    dM = fd * Y1 * deps / dt  # S : eps_p_dot
    dF = 0.0
    if damage:
        sig_m = -p[I]
        om_dot = volumetric_damage_rate(om if om > mp[_OM0] else mp[_OM0],
                                        sig_m, mp[_Y0] * fd, mp[_ETA0] * fd, mp[_B],
                                        mp[_BETA], mp[_SSTAR])
        om_new = om + dt * om_dot
        if om_new < 0.0:
            om_new = 0.0
        if om_new > OMEGA_MAX:
            om_new = OMEGA_MAX
        om_dot = (om_new - om) / dt
        eu = math.sqrt(1.5) * eps_p[I]
        al_dot = shear_damage_rate(eu, math.sqrt(1.5) * deps / dt, mp[_CAL], mp[_EUS])
        al_new = al + dt * al_dot
        if al_new > OMEGA_MAX:
            al_new = OMEGA_MAX
        al_dot = (al_new - al) / dt
        omega[I] = om_new
        alpha[I] = al_new
        dF = mp[_LW] * om_dot * om_dot + mp[_LA] * al_dot * al_dot
        fd_new = (1.0 - om_new) * (1.0 - al_new)
    else:
        fd_new = 1.0
    # deviatoric and viscous power
    pw = 0.0
    for a in range(3):
        for b in range(3):
            pw += 0.5 * (fd * S_old[a, b] + fd_new * Sh[a, b]) * Dd[a, b]
    hI = h[I]
    cI = c[I]
    q = 0.0
    if trD < 0.0:  # Eq. (2.59)
        q = prm[0] * hI * rho_new * cI * (-trD) + prm[1] * hI * hI * rho_new * trD * trD
    cs = math.sqrt(G * fd_new / rho_new)
    api = 2.0 * prm[2] * cs * rho_new * hI  # Eq. (2.60)
    pw_av = -q * trD
    for a in range(3):
        for b in range(3):
            pw_av += api * Dd[a, b] * Dd[a, b]
    # Mie-Gruneisen pressure (3.28) with the energy equation (2.52), solved for e^{n+1}
    mu = rho_new / r0 - 1.0
    A, B = mg_coefficients(r0, mp[_C0], mp[_S1], mp[_S2], mp[_S3], mp[_GAM0], mp[_A], mu)
    e_old = e[I]
    p_old = p[I]
    p_tr = A + B * r0 * e_old
    phi = fd_new if p_tr < 0.0 else 1.0  # damaged material carries less tension
    rhs = e_old + dt / rho_mid * (pw + pw_av - 0.5 * (p_old + phi * A) * trD) + dt * q_hg[I]
    e_new = rhs / (1.0 + 0.5 * dt * phi * B * r0 * trD / rho_mid)
    p_new = phi * (A + B * r0 * e_new)
    failed_now = False
    if fracture:
        if failed[I] != 0.0:
            failed_now = True
    if heating:
        T[I] += dt * (dM + dF) / (rho_new * mp[_CV])  # Eq. (3.23), adiabatic
        if prm[8] != 0.0:  # shock heating: the viscous work (2.58)-(2.61) that enters e (2.52)
            T[I] += dt * pw_av / (rho_mid * mp[_CV])
    if d_rate.size:
        d_rate[I] = dM + dF
        Dent[I] += dt * (dM + dF) / rho_new  # Eq. (3.38), d_T = 0
        if fracture and Dent[I] >= mp[_DSTAR]:
            failed[I] = 1.0
            failed_now = True
    if failed_now:  # a new free surface: no shear, no tension
        for a in range(3):
            for b in range(3):
                Sh[a, b] = 0.0
        if p_new < 0.0:
            p_new = 0.0
    # commit
    for a in range(3):
        for b in range(3):
            S[I, a, b] = Sh[a, b]
    p[I] = p_new
    e[I] = e_new
    rho[I] = rho_new
    K = mg_bulk_modulus(r0, mp[_C0], mp[_S1], mp[_S2], mp[_S3], mp[_GAM0], mp[_A], mu,
                        r0 * e_new)
    cL = math.sqrt((K + 4.0 / 3.0 * G * fd_new) / rho_new)
    c[I] = cL
    # Cauchy stress with viscosity (2.61) and PK1 P = J sigma F^{-T}
    sg = tmp[7]
    for a in range(3):
        for b in range(3):
            sg[a, b] = fd_new * Sh[a, b] + api * Dd[a, b]
            sigma_out[I, a, b] = sg[a, b]
        sg[a, a] -= p_new + q
        sigma_out[I, a, a] = sg[a, a]
    inv3(F_new, Fi)
    for a in range(3):
        for b in range(3):
            acc = 0.0
            for k in range(3):
                acc += sg[a, k] * Fi[b, k]
            P_out[I, a, b] = Jn * acc
    div = -trD if trD < 0.0 else 0.0
    return hI / (cL + 0.6 * (prm[0] * cL + prm[1] * hI * div))  # Eq. (2.62)




@numba.njit(cache=True, inline="always", fastmath=True, error_model="numpy")
def corrected_stress(dim, I, P, C, B):
    """``B_I = P_I C_I`` for the force pass (2.50) (the in-plane block in 2D, where ``C`` is
    block-diagonal and the out-of-plane entries do not enter the forces)."""
    pI = matrix_of(dim, P, I)
    cI = matrix_of(dim, C, I)
    for a in range(dim):
        for b in range(dim):
            acc = 0.0
            for k in range(dim):
                acc += pI[3 * a + k] * cI[3 * k + b]
            B[I, a, b] = acc


@numba.njit(cache=True)
def particle_fields(dim, I, u, v, F, B):
    """What the pair force reads of particle ``I``, loaded once per particle: ``u_I``, ``v_I``
    (3-tuples) and ``F_I``, ``B_I = P_I C_I`` (9-tuples, row-major); in 2D the components out of
    the plane are 0.

    Not inlined by numba (its array analysis rejects the nested tuples inside ``prange``); LLVM
    inlines it."""
    return ((u[I, 0], u[I, 1], u[I, 2] if dim == 3 else 0.0),
            (v[I, 0], v[I, 1], v[I, 2] if dim == 3 else 0.0),
            matrix_of(dim, F, I), matrix_of(dim, B, I))


@numba.njit(cache=True, inline="always", fastmath=True, error_model="numpy")
def pair_force(dim, hourglass, X0, X1, X2, w, hgc, s0, s1, s2, uI, vI, FI, BI, J, u, v, F, B):
    r"""Force on ``I`` from the partner ``J`` (image ``J'``, mirror ``S = diag(s)``) and the
    hourglass heating of the pair; returns ``(f_0, f_1, f_2, q)``.

    Stress: the conservative form (2.50) for corrected gradients (see the module notes),

    ``f_IJ = V_I V_J (P_I g*_IJ - P_J' g*_J'I) = V_I V_J (B_I + S B_J S) g_IJ``

    with ``B = P C``, ``P_J' = S P_J S``, ``X = X_J' - X_I`` and ``w = V_I V_J gfac`` (so
    ``V_I V_J g_IJ = w X``). Hourglass (``hourglass`` true): the Ganzenmueller (2015) force of
    the module notes with the pair coefficient ``hgc = -alpha_hg V_I V_J (E_I + E_J) W_IJ /
    (4 |X|^2)`` (``StepPairs.half_hgc``), and its work ``q = -f^hg . (v_I - S v_J) / 2``, half
    of it to each particle. The pair force on ``J`` is ``-S f_IJ`` (antisymmetry).

    ``uI, vI, FI, BI`` are :func:`particle_fields`; ``dim`` is a constant of the calling pass
    (in 2D the third components are 0 and the arrays are not read there).
    """
    g0 = w * X0
    g1 = w * X1
    g2 = w * X2
    e0 = s0 * g0
    e1 = s1 * g1
    e2 = s2 * g2
    p0 = BI[0] * g0 + BI[1] * g1 + BI[2] * g2 + s0 * _row(dim, B, J, 0, e0, e1, e2)
    p1 = BI[3] * g0 + BI[4] * g1 + BI[5] * g2 + s1 * _row(dim, B, J, 1, e0, e1, e2)
    p2 = 0.0
    if dim == 3:
        p2 = BI[6] * g0 + BI[7] * g1 + BI[8] * g2 + s2 * _row(dim, B, J, 2, e0, e1, e2)
    q = 0.0
    if hourglass:
        dx0 = X0 + s0 * u[J, 0] - uI[0]
        dx1 = X1 + s1 * u[J, 1] - uI[1]
        dx2 = 0.0
        if dim == 3:
            dx2 = X2 + s2 * u[J, 2] - uI[2]
        r2 = dx0 * dx0 + dx1 * dx1 + dx2 * dx2
        E0 = s0 * X0
        E1 = s1 * X1
        E2 = s2 * X2
        # delta_IJ + delta_JI times |x_IJ|: (F_I X - x) . x + (S F_J S X - x) . x
        dd = ((FI[0] * X0 + FI[1] * X1 + FI[2] * X2 - dx0) * dx0
              + (FI[3] * X0 + FI[4] * X1 + FI[5] * X2 - dx1) * dx1
              + (s0 * _row(dim, F, J, 0, E0, E1, E2) - dx0) * dx0
              + (s1 * _row(dim, F, J, 1, E0, E1, E2) - dx1) * dx1)
        if dim == 3:
            dd += ((FI[6] * X0 + FI[7] * X1 + FI[8] * X2 - dx2) * dx2
                   + (s2 * _row(dim, F, J, 2, E0, E1, E2) - dx2) * dx2)
        sc = hgc * dd / r2
        h0 = sc * dx0
        h1 = sc * dx1
        h2 = sc * dx2
        p0 += h0
        p1 += h1
        p2 += h2
        q = -0.5 * (h0 * (vI[0] - s0 * v[J, 0]) + h1 * (vI[1] - s1 * v[J, 1]))
        if dim == 3:
            q -= 0.5 * h2 * (vI[2] - s2 * v[J, 2])
    return p0, p1, p2, q



@numba.njit(cache=True)
def contact_forces(dim, ca, cb, d0, kc, u, X, m, acc):
    r"""Frictionless penalty contact between bodies, (3.71)-(3.72): a central repulsion
    ``k (d0 - d)`` for ``d < d0`` and nothing in tension, so that bodies may separate.
    Returns the stored penalty energy ``sum k (d0 - d)^2 / 2``."""
    epot = 0.0
    for k in range(ca.size):
        i = ca[k]
        j = cb[k]
        d2 = 0.0
        dx = np.empty(3)
        for a in range(dim):
            dx[a] = X[j, a] + u[j, a] - X[i, a] - u[i, a]
            d2 += dx[a] * dx[a]
        d = math.sqrt(d2)
        gap = d0[k] - d
        if gap <= 0.0 or d == 0.0:
            continue
        fmag = kc[k] * gap
        epot += 0.5 * kc[k] * gap * gap
        for a in range(dim):
            fa = fmag * dx[a] / d
            acc[i, a] -= fa / m[i]
            acc[j, a] += fa / m[j]
    return epot
