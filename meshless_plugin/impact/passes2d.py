r"""The step-loop passes of :mod:`~meshless_plugin.impact.terms` specialised to plane strain.

In 2D the pair sums of (2.45) and (2.50) and the hourglass force have two non-zero components,
the deformation gradient is ``[[F_2x2, 0], [0, 1]]`` and the correction matrix is block-diagonal,
so the passes here loop over two components with scalar accumulators, read the compact
:class:`~meshless_plugin.impact.pairs.StepPairs` list (active bonds only, ``V_J gfac`` and the
hourglass coefficient folded in per pair), and test the mirror code only when the scene has
symmetry planes. The constitutive update is the same :func:`~meshless_plugin.impact.terms.
stress_update` as in 3D. The results agree with the generic 3x3 passes to round-off (a test
checks this); only the order of the floating-point operations differs.

``kinematics_and_stress_2d`` is a gather over the full (directed) pair list in ``prange`` chunks
of particles: each particle writes only its own entries. ``internal_forces_2d_half`` visits
each pair once (the half list) and adds the antisymmetric pair force to both particles; each
thread owns a contiguous block of particles and its own accumulation buffer, and a second
parallel pass sums the buffers, so there are no write races and no atomics.
``internal_forces_2d`` is the gather form of the same pass, kept as the reference for tests.

References
----------
.. [Thesis] A. Lukyanov, Meshless numerical methods applied to multiphysics and multiscale
   problems, PhD thesis, TU Delft, 2019.
"""

from __future__ import annotations

import numba
import numpy as np

from .terms import stress_update

__all__ = ["kinematics_and_stress_2d", "internal_forces_2d", "internal_forces_2d_half"]


@numba.njit(cache=True, inline="always")
def _signs(code, k, mirrored):
    """Mirror signs ``(s_x, s_y)`` of pair ``k`` (``(1, 1)`` for a real partner); a per-pair
    value rather than a loop-carried one, so that the loops unswitch on ``mirrored``."""
    if mirrored:
        cd = code[k]
        return 1.0 - 2.0 * (cd & 1), 1.0 - 2.0 * ((cd >> 1) & 1)
    return 1.0, 1.0


@numba.njit(cache=True, inline="always")
def _hourglass_pair_2d(X0, X1, sx, sy, J, uI0, uI1, FI00, FI01, FI10, FI11, u, F, c):
    """Plane-strain hourglass pair force on ``I`` from ``J`` (reference separation ``X``, mirror
    signs ``sx, sy``, coefficient ``c``), as :func:`~meshless_plugin.impact.terms.hourglass_force`."""
    dx0 = X0 + sx * u[J, 0] - uI0
    dx1 = X1 + sy * u[J, 1] - uI1
    r2 = dx0 * dx0 + dx1 * dx1
    E0 = sx * X0
    E1 = sy * X1
    dI = (FI00 * X0 + FI01 * X1 - dx0) * dx0 + (FI10 * X0 + FI11 * X1 - dx1) * dx1
    dJ = ((sx * (F[J, 0, 0] * E0 + F[J, 0, 1] * E1) - dx0) * dx0
          + (sy * (F[J, 1, 0] * E0 + F[J, 1, 1] * E1) - dx1) * dx1)
    s = c * (dI + dJ) / r2
    return s * dx0, s * dx1


@numba.njit(cache=True, parallel=True, fastmath=True, error_model="numpy")
def kinematics_and_stress_2d(dt, prm, mtab, mat, indptr, nbr, code, dX, vg, mirrored, C, u, v,
                             F, S, p, e, rho, rho0, eps_p, lam_dot, omega, alpha, Dent, failed,
                             T, d_rate, h, c, q_hg, sigma, P, B, dt_loc, nthreads, r_axis):
    r"""Groups ``kinematics`` (2.44)-(2.45) and ``constitutive`` in plane strain or
    axisymmetry (one pass).

    ``F_I = I + sum_J V_J (u_J - u_I) (x) C_I g_IJ`` and its rate with ``v`` (Eq. (2.45)), then
    :func:`~meshless_plugin.impact.terms.stress_update`, then ``B_I = P_I C_I`` (2x2 block).

    ``r_axis`` is empty in plane strain (``F_zz = 1``). In axisymmetry it holds the reference
    radius ``R_I`` (component 1 is ``r``, component 0 is ``z``; the third component is the hoop
    direction): then ``F_thth = r / R = 1 + u_r / R`` with rate ``v_r / R`` (see
    :class:`~meshless_plugin.impact.scheme.TLSPHScheme`).
    """
    axisym = r_axis.size > 0
    n = u.shape[0]
    nchunk = 8 * nthreads
    size = (n + nchunk - 1) // nchunk
    for ch in numba.prange(nchunk):
        tmp = np.zeros((13, 3, 3))
        Fu = tmp[8]
        Fd = tmp[9]
        F_old = tmp[10]
        Fu[2, 2] = 1.0
        for I in range(ch * size, min(n, (ch + 1) * size)):
            uI0 = u[I, 0]
            uI1 = u[I, 1]
            vI0 = v[I, 0]
            vI1 = v[I, 1]
            gu00 = 0.0
            gu01 = 0.0
            gu10 = 0.0
            gu11 = 0.0
            gv00 = 0.0
            gv01 = 0.0
            gv10 = 0.0
            gv11 = 0.0
            for k in range(indptr[I], indptr[I + 1]):
                J = nbr[k]
                w = vg[k]
                d0 = w * dX[k, 0]
                d1 = w * dX[k, 1]
                sx, sy = _signs(code, k, mirrored)
                du0 = sx * u[J, 0] - uI0
                du1 = sy * u[J, 1] - uI1
                dv0 = sx * v[J, 0] - vI0
                dv1 = sy * v[J, 1] - vI1
                gu00 += du0 * d0
                gu01 += du0 * d1
                gu10 += du1 * d0
                gu11 += du1 * d1
                gv00 += dv0 * d0
                gv01 += dv0 * d1
                gv10 += dv1 * d0
                gv11 += dv1 * d1
            c00 = C[I, 0, 0]
            c01 = C[I, 0, 1]
            c10 = C[I, 1, 0]
            c11 = C[I, 1, 1]
            if axisym:  # hoop stretch F_thth = r / R and its rate v_r / R
                Fu[2, 2] = 1.0 + uI1 / r_axis[I]
                Fd[2, 2] = vI1 / r_axis[I]
            # F = I + G C^T (Eq. (2.45)); C is block-diagonal in 2D
            Fu[0, 0] = gu00 * c00 + gu01 * c01 + 1.0
            Fu[0, 1] = gu00 * c10 + gu01 * c11
            Fu[1, 0] = gu10 * c00 + gu11 * c01
            Fu[1, 1] = gu10 * c10 + gu11 * c11 + 1.0
            Fd[0, 0] = gv00 * c00 + gv01 * c01
            Fd[0, 1] = gv00 * c10 + gv01 * c11
            Fd[1, 0] = gv10 * c00 + gv11 * c01
            Fd[1, 1] = gv10 * c10 + gv11 * c11
            for a in range(3):
                for b in range(3):
                    F_old[a, b] = F[I, a, b]
            dt_loc[I] = stress_update(I, dt, mtab[mat[I]], prm, F_old, Fu, Fd, S, p, e, rho,
                                      rho0, eps_p, lam_dot, omega, alpha, Dent, failed, T, d_rate,
                                      h, c, q_hg, sigma, P, tmp)
            F[I, 0, 0] = Fu[0, 0]
            F[I, 0, 1] = Fu[0, 1]
            F[I, 1, 0] = Fu[1, 0]
            F[I, 1, 1] = Fu[1, 1]
            F[I, 2, 2] = Fu[2, 2]
            p00 = P[I, 0, 0]
            p01 = P[I, 0, 1]
            p10 = P[I, 1, 0]
            p11 = P[I, 1, 1]
            B[I, 0, 0] = p00 * c00 + p01 * c10
            B[I, 0, 1] = p00 * c01 + p01 * c11
            B[I, 1, 0] = p10 * c00 + p11 * c10
            B[I, 1, 1] = p10 * c01 + p11 * c11


@numba.njit(cache=True, parallel=True, fastmath=True, error_model="numpy")
def internal_forces_2d(hourglass, indptr, nbr, code, dX, vg, hgc, mirrored, V0, m, u, v, F, B,
                       acc, q_hg, nthreads):
    r"""Group ``forces`` in plane strain: stress force (2.50) and hourglass control, ``a = f/m``.

    ``f_I = V_I (B_I s_I + sum_J S B_J S V_J g_IJ) + f^hg_I`` with ``s_I = sum_J V_J g_IJ``;
    the hourglass pair force and its heating ``q_hg`` are those of
    :func:`~meshless_plugin.impact.terms.hourglass_force`. The gather form over the full list
    (``hgc`` per directed pair, as ``StepPairs.half_hgc``), each pair computed from both sides;
    the step loop uses :func:`internal_forces_2d_half`, and tests compare the two.
    """
    n = u.shape[0]
    nchunk = 8 * nthreads
    size = (n + nchunk - 1) // nchunk
    for ch in numba.prange(nchunk):
        for I in range(ch * size, min(n, (ch + 1) * size)):
            uI0 = u[I, 0]
            uI1 = u[I, 1]
            vI0 = v[I, 0]
            vI1 = v[I, 1]
            FI00 = F[I, 0, 0]
            FI01 = F[I, 0, 1]
            FI10 = F[I, 1, 0]
            FI11 = F[I, 1, 1]
            s0 = 0.0
            s1 = 0.0
            f0 = 0.0
            f1 = 0.0
            h0 = 0.0
            h1 = 0.0
            qh = 0.0
            for k in range(indptr[I], indptr[I + 1]):
                J = nbr[k]
                X0 = dX[k, 0]
                X1 = dX[k, 1]
                w = vg[k]
                g0 = w * X0
                g1 = w * X1
                sx, sy = _signs(code, k, mirrored)
                s0 += g0
                s1 += g1
                e0 = sx * g0
                e1 = sy * g1
                f0 += sx * (B[J, 0, 0] * e0 + B[J, 0, 1] * e1)  # Eq. (2.50), partner part
                f1 += sy * (B[J, 1, 0] * e0 + B[J, 1, 1] * e1)
                if hourglass:
                    fh0, fh1 = _hourglass_pair_2d(X0, X1, sx, sy, J, uI0, uI1, FI00, FI01, FI10, FI11,
                                                  u, F, hgc[k])
                    h0 += fh0
                    h1 += fh1
                    qh -= 0.5 * (fh0 * (vI0 - sx * v[J, 0]) + fh1 * (vI1 - sy * v[J, 1]))
            VI = V0[I]
            mI = m[I]
            acc[I, 0] = (VI * (f0 + B[I, 0, 0] * s0 + B[I, 0, 1] * s1) + h0) / mI
            acc[I, 1] = (VI * (f1 + B[I, 1, 0] * s0 + B[I, 1, 1] * s1) + h1) / mI
            acc[I, 2] = 0.0
            q_hg[I] = qh / mI


@numba.njit(cache=True, parallel=True, fastmath=True, error_model="numpy")
def internal_forces_2d_half(hourglass, indptr, nbr, code, dX, vvg, hgc, mirrored, m, u, v, F, B,
                            buf, acc, q_hg):
    r"""Group ``forces`` in plane strain over the half pair list: each pair force is computed
    once and added to both particles (antisymmetry), ``a = f/m``.

    The pair force on ``I`` from ``J`` (image ``J'``, mirror ``S``) is

    .. math:: \mathbf f_{IJ} = V_I V_J (\mathbf B_I + \mathbf S \mathbf B_J \mathbf S)
              \mathbf g_{IJ} + \mathbf f^{hg}_{IJ}

    (Eq. (2.50) with ``B = P C``, and the hourglass force of
    :func:`~meshless_plugin.impact.terms.hourglass_force`); ``J`` receives ``-S f_IJ`` and the
    same hourglass heating (pairs of a particle with its own image act on it alone). Thread
    ``t`` owns a contiguous block of particles and accumulates into its own buffer ``buf[t]``
    (``(n_threads, n, 3)``: force and hourglass heating), so there are no write races; a second
    pass sums the buffers.
    """
    n = u.shape[0]
    nb = buf.shape[0]
    size = (n + nb - 1) // nb
    tops = np.zeros(nb, np.int64)
    for t in numba.prange(nb):
        bt = buf[t]
        lo = t * size
        hi = min(n, (t + 1) * size)
        # this block and its partners (J > I) write at most up to the largest partner index
        top = hi
        if hi > lo:
            for k in range(indptr[lo], indptr[hi]):
                if nbr[k] + 1 > top:
                    top = nbr[k] + 1
        tops[t] = top
        for i in range(lo, top):
            bt[i, 0] = 0.0
            bt[i, 1] = 0.0
            bt[i, 2] = 0.0
        for I in range(lo, hi):
            uI0 = u[I, 0]
            uI1 = u[I, 1]
            vI0 = v[I, 0]
            vI1 = v[I, 1]
            FI00 = F[I, 0, 0]
            FI01 = F[I, 0, 1]
            FI10 = F[I, 1, 0]
            FI11 = F[I, 1, 1]
            BI00 = B[I, 0, 0]
            BI01 = B[I, 0, 1]
            BI10 = B[I, 1, 0]
            BI11 = B[I, 1, 1]
            f0 = 0.0
            f1 = 0.0
            qh = 0.0
            for k in range(indptr[I], indptr[I + 1]):
                J = nbr[k]
                X0 = dX[k, 0]
                X1 = dX[k, 1]
                w = vvg[k]
                g0 = w * X0
                g1 = w * X1
                sx, sy = _signs(code, k, mirrored)
                e0 = sx * g0
                e1 = sy * g1
                p0 = BI00 * g0 + BI01 * g1 + sx * (B[J, 0, 0] * e0 + B[J, 0, 1] * e1)  # (2.50)
                p1 = BI10 * g0 + BI11 * g1 + sy * (B[J, 1, 0] * e0 + B[J, 1, 1] * e1)
                q = 0.0
                if hourglass:
                    fh0, fh1 = _hourglass_pair_2d(X0, X1, sx, sy, J, uI0, uI1, FI00, FI01, FI10, FI11,
                                                  u, F, hgc[k])
                    p0 += fh0
                    p1 += fh1
                    q = -0.5 * (fh0 * (vI0 - sx * v[J, 0]) + fh1 * (vI1 - sy * v[J, 1]))
                f0 += p0
                f1 += p1
                qh += q
                if J != I:
                    bt[J, 0] -= sx * p0
                    bt[J, 1] -= sy * p1
                    bt[J, 2] += q
            bt[I, 0] += f0
            bt[I, 1] += f1
            bt[I, 2] += qh
    # block t wrote to [t size, tops[t]): sum the buffers that hold particle I
    for I in numba.prange(n):
        s0 = 0.0
        s1 = 0.0
        s2 = 0.0
        for t in range(min(nb, I // size + 1)):
            if I >= tops[t]:
                continue
            s0 += buf[t, I, 0]
            s1 += buf[t, I, 1]
            s2 += buf[t, I, 2]
        mI = m[I]
        acc[I, 0] = s0 / mI
        acc[I, 1] = s1 / mI
        acc[I, 2] = 0.0
        q_hg[I] = s2 / mI
