r"""The physics terms of total-Lagrangian SPH for solids, Eqs. (2.43)-(2.61) and (3.23)-(3.49) of
[Thesis]_.

Each term is a small inline JIT function with its equation; the scheme fuses the terms of a
group into one pass over the particles (a gather over the reference pair list, no write races),
so that the step loop runs two parallel passes and no Python loop over particles:

``kinematics``  :func:`deformation_gradient` (2.45) and its rate, density from ``det F`` (2.44)
``constitutive`` :func:`stress_update`: Jaumann rate (3.33), radial return (3.42)-(3.49),
                 damage (3.34), Mie-Gruneisen (3.28), energy (2.52), heating (3.23),
                 entropy criterion (3.38), artificial viscosity (2.58)-(2.61), time step (2.62)
``forces``      :func:`pair_force` (2.50), :func:`hourglass_force` (Ganzenmueller 2015)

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

__all__ = ["kinematics_and_stress", "internal_forces", "contact_forces", "PRM",
           "deformation_gradient", "stress_update", "pair_force", "hourglass_force"]

# indices into the material table
_RHO0, _G, _C0, _S1, _S2, _S3 = _P["rho0"], _P["G"], _P["c0"], _P["S1"], _P["S2"], _P["S3"]
_GAM0, _A, _Y0, _EP, _CV = _P["gamma0"], _P["a"], _P["Y0"], _P["Ep"], _P["cv"]
_B, _BETA, _SSTAR, _ETA0 = _P["B"], _P["beta"], _P["sigma_star"], _P["eta0"]
_CAL, _EUS, _LW, _LA, _DSTAR, _EMOD = (_P["C_alpha"], _P["eps_u_star"], _P["Lambda_omega"],
                                       _P["Lambda_alpha"], _P["D_star"], _P["E"])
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


@numba.njit(cache=True, inline="always", fastmath=True, error_model="numpy")
def deformation_gradient(I, indptr, nbr, code, dX, gfac, active, C, V0, u, v, Fu, Fd, Gu, Gv):
    r"""``F_I = I + sum_J V_J (u_J - u_I) (x) g*_IJ`` (Eq. (2.45)) and
    ``dF_I/dt = sum_J V_J (v_J - v_I) (x) g*_IJ`` with ``g*_IJ = C_I g_IJ`` (2.36).

    The sums are taken with the raw gradient and multiplied by ``C_I^T`` once. The thesis writes
    (2.45) with ``u_I - u_J`` for its gradient sign convention; with ``g_IJ = grad_{X_I}
    W(X_J - X_I)`` and the consistency (2.38) the sign above reproduces ``F`` exactly for linear
    displacement fields.
    """
    for a in range(3):
        for b in range(3):
            Gu[a, b] = 0.0
            Gv[a, b] = 0.0
    for k in range(indptr[I], indptr[I + 1]):
        if active[k] == 0:
            continue
        J = nbr[k]
        cd = code[k]
        Vg = V0[J] * gfac[k]
        d0 = dX[k, 0]
        d1 = dX[k, 1]
        d2 = dX[k, 2]
        for a in range(3):
            sa = sign_of(cd, a)
            du = Vg * (sa * u[J, a] - u[I, a])
            dv = Vg * (sa * v[J, a] - v[I, a])
            Gu[a, 0] += du * d0
            Gu[a, 1] += du * d1
            Gu[a, 2] += du * d2
            Gv[a, 0] += dv * d0
            Gv[a, 1] += dv * d1
            Gv[a, 2] += dv * d2
    for a in range(3):
        for b in range(3):
            fu = 0.0
            fd = 0.0
            for c in range(3):
                fu += Gu[a, c] * C[I, b, c]
                fd += Gv[a, c] * C[I, b, c]
            Fu[a, b] = fu + (1.0 if a == b else 0.0)
            Fd[a, b] = fd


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


@numba.njit(cache=True, parallel=True, fastmath=True, error_model="numpy")
def kinematics_and_stress(dt, dim, prm, mtab, mat, indptr, nbr, code, dX, gfac, active, C, V0,
                          u, v, F, S, p, e, rho, rho0, eps_p, lam_dot, omega, alpha, Dent, failed,
                          T, d_rate, h, c, q_hg, sigma, P, B, dt_loc, nthreads):
    """Groups ``kinematics`` and ``constitutive``: one parallel pass over the particles.

    Also forms ``B_I = P_I C_I`` for the force pass.
    """
    n = u.shape[0]
    nchunk = 8 * nthreads
    size = (n + nchunk - 1) // nchunk
    for ch in numba.prange(nchunk):
        tmp = np.empty((13, 3, 3))
        Fu = tmp[8]
        Fd = tmp[9]
        F_old = tmp[10]
        Gu = tmp[11]
        Gv = tmp[12]
        for I in range(ch * size, min(n, (ch + 1) * size)):
            deformation_gradient(I, indptr, nbr, code, dX, gfac, active, C, V0, u, v, Fu, Fd,
                                 Gu, Gv)
            for a in range(3):
                for b in range(3):
                    F_old[a, b] = F[I, a, b]
            dt_loc[I] = stress_update(I, dt, mtab[mat[I]], prm, F_old, Fu, Fd, S, p, e, rho,
                                      rho0, eps_p, lam_dot, omega, alpha, Dent, failed, T, d_rate,
                                      h, c, q_hg, sigma, P, tmp)
            for a in range(3):
                for b in range(3):
                    F[I, a, b] = Fu[a, b]
                    acc = 0.0
                    for k in range(3):
                        acc += P[I, a, k] * C[I, k, b]
                    B[I, a, b] = acc


@numba.njit(cache=True, inline="always", fastmath=True, error_model="numpy")
def pair_force(J, k, sv, VV, dX, gfac, B, sg, f):
    r"""Conservative stress force (2.50) for corrected gradients,

    ``f_I = sum_J V_I V_J (P_I g*_IJ - P_J' g*_J'I) = sum_J V_I V_J (B_I + S B_J S) g_IJ``

    with ``B = P C`` and ``P_J' = S P_J S`` (``sv = diag S``). The ``B_I`` part is accumulated as
    ``sg += V_I V_J g_IJ`` and applied once per particle; the partner part goes into ``f``.
    """
    gk = VV * gfac[k]
    d0 = dX[k, 0]
    d1 = dX[k, 1]
    d2 = dX[k, 2]
    sg[0] += gk * d0
    sg[1] += gk * d1
    sg[2] += gk * d2
    e0 = sv[0] * d0
    e1 = sv[1] * d1
    e2 = sv[2] * d2
    for i in range(3):
        f[i] += gk * sv[i] * (B[J, i, 0] * e0 + B[J, i, 1] * e1 + B[J, i, 2] * e2)


@numba.njit(cache=True, inline="always", fastmath=True, error_model="numpy")
def hourglass_force(I, J, k, sv, dX, w, F, u, coef, dx, f):
    """Ganzenmueller (2015) hourglass pair force on ``I`` (see module notes), into ``f``."""
    r2 = 0.0
    R2 = 0.0
    for a in range(3):
        dx[a] = dX[k, a] + sv[a] * u[J, a] - u[I, a]
        r2 += dx[a] * dx[a]
        R2 += dX[k, a] * dX[k, a]
    e0 = sv[0] * dX[k, 0]
    e1 = sv[1] * dX[k, 1]
    e2 = sv[2] * dX[k, 2]
    dI = 0.0
    dJ = 0.0
    for a in range(3):
        fi = F[I, a, 0] * dX[k, 0] + F[I, a, 1] * dX[k, 1] + F[I, a, 2] * dX[k, 2]
        fj = sv[a] * (F[J, a, 0] * e0 + F[J, a, 1] * e1 + F[J, a, 2] * e2)
        dI += (fi - dx[a]) * dx[a]
        dJ += (fj - dx[a]) * dx[a]
    s = -0.5 * coef * w[k] / R2 * (dI + dJ) / r2
    for a in range(3):
        f[a] = s * dx[a]


@numba.njit(cache=True, parallel=True, fastmath=True, error_model="numpy")
def internal_forces(dim, prm, mtab, mat, indptr, nbr, code, dX, w, gfac, active, V0, m, u, v,
                    F, B, acc, q_hg, nthreads):
    """Group ``forces``: conservative stress force (2.50) and hourglass control; ``acc = f/m``."""
    n = u.shape[0]
    ahg = prm[3]
    nchunk = 8 * nthreads
    size = (n + nchunk - 1) // nchunk
    for ch in numba.prange(nchunk):
        f = np.zeros(3)
        fh = np.zeros(3)
        dxs = np.zeros(3)
        sg = np.zeros(3)
        sv = np.ones(3)
        for I in range(ch * size, min(n, (ch + 1) * size)):
            for a in range(3):
                f[a] = 0.0
                sg[a] = 0.0
            qh = 0.0
            VI = V0[I]
            EI = mtab[mat[I], _EMOD]
            for k in range(indptr[I], indptr[I + 1]):
                if active[k] == 0:
                    continue
                J = nbr[k]
                cd = code[k]
                VV = VI * V0[J]
                for a in range(3):
                    sv[a] = sign_of(cd, a)
                pair_force(J, k, sv, VV, dX, gfac, B, sg, f)
                if ahg > 0.0:
                    coef = ahg * VV * 0.5 * (EI + mtab[mat[J], _EMOD])
                    hourglass_force(I, J, k, sv, dX, w, F, u, coef, dxs, fh)
                    for a in range(3):
                        f[a] += fh[a]
                        qh -= 0.5 * fh[a] * (v[I, a] - sv[a] * v[J, a])
            mI = m[I]
            for a in range(3):
                acc_a = f[a]
                for b in range(3):
                    acc_a += B[I, a, b] * sg[b]
                acc[I, a] = acc_a / mI if a < dim else 0.0
            q_hg[I] = qh / mI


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
