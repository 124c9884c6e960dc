r"""The step-loop passes in 3D: loops over the particles and the pair list that call the physics
of :mod:`~meshless_plugin.impact.terms` with ``dim = 3``.

As :mod:`~meshless_plugin.impact.passes2d` with three components: ``kinematics_and_stress_3d``
is a gather over the compact :class:`~meshless_plugin.impact.pairs.StepPairs` list, and
``internal_forces_3d_half`` visits each pair of the half list once and adds the antisymmetric
pair force (2.50) and the hourglass force to both particles, through one accumulation buffer per
thread. With ``specialised = false`` the scheme runs these passes on 2D problems too (the
generic 3x3 passes); the results agree with the plane-strain passes to round-off (a test checks
this).

References
----------
.. [Thesis] A. Lukyanov, Meshless numerical methods applied to multiphysics and multiscale
   problems, PhD thesis, TU Delft, 2019.
"""

from __future__ import annotations

import numba
import numpy as np

from .passes2d import block_top, sum_block_buffers
from .terms import (
    corrected_stress,
    deformation_gradient,
    pair_force,
    pair_signs,
    particle_fields,
    stress_update,
)

__all__ = ["kinematics_and_stress_3d", "internal_forces_3d_half"]


@numba.njit(cache=True, parallel=True, fastmath=True, error_model="numpy")
def kinematics_and_stress_3d(dt, prm, mtab, mat, indptr, nbr, code, dX, vg, mirrored, C, u, v,
                             F, S, p, e, rho, rho0, eps_p, lam_dot, omega, alpha, Dent, failed,
                             T, d_rate, h, c, q_hg, sigma, P, B, dt_loc, nthreads):
    """Groups ``kinematics`` (2.44)-(2.45) and ``constitutive`` in 3D (one pass of
    :func:`~meshless_plugin.impact.terms.deformation_gradient`,
    :func:`~meshless_plugin.impact.terms.stress_update` and
    :func:`~meshless_plugin.impact.terms.corrected_stress`)."""
    n = u.shape[0]
    nchunk = 8 * nthreads
    size = (n + nchunk - 1) // nchunk
    no_axis = np.zeros(0)
    for ch in numba.prange(nchunk):
        tmp = np.zeros((13, 3, 3))
        Fu = tmp[8]
        Fd = tmp[9]
        F_old = tmp[10]
        for I in range(ch * size, min(n, (ch + 1) * size)):
            deformation_gradient(3, I, indptr, nbr, code, dX, vg, mirrored, C, u, v, no_axis,
                                 Fu, Fd)
            for a in range(3):
                for b in range(3):
                    F_old[a, b] = F[I, a, b]
            dt_loc[I] = stress_update(I, dt, mtab[mat[I]], prm, F_old, Fu, Fd, S, p, e, rho,
                                      rho0, eps_p, lam_dot, omega, alpha, Dent, failed, T, d_rate,
                                      h, c, q_hg, sigma, P, tmp)
            for a in range(3):
                for b in range(3):
                    F[I, a, b] = Fu[a, b]
            corrected_stress(3, I, P, C, B)


@numba.njit(cache=True, parallel=True, fastmath=True, error_model="numpy")
def internal_forces_3d_half(hourglass, indptr, nbr, code, dX, vvg, hgc, mirrored, m, u, v, F, B,
                            buf, acc, q_hg):
    r"""Group ``forces`` in 3D over the half pair list; see
    :func:`~meshless_plugin.impact.passes2d.internal_forces_2d_half` (``buf`` is
    ``(n_blocks, n, 4)``: force and hourglass heating)."""
    n = u.shape[0]
    nb = buf.shape[0]
    size = (n + nb - 1) // nb
    tops = np.zeros(nb, np.int64)
    for t in numba.prange(nb):
        bt = buf[t]
        lo = t * size
        hi = min(n, (t + 1) * size)
        top = block_top(indptr, nbr, lo, hi)
        tops[t] = top
        for i in range(lo, top):
            for a in range(4):
                bt[i, a] = 0.0
        for I in range(lo, hi):
            uI, vI, FI, BI = particle_fields(3, I, u, v, F, B)
            f0 = 0.0
            f1 = 0.0
            f2 = 0.0
            qh = 0.0
            for k in range(indptr[I], indptr[I + 1]):
                J = nbr[k]
                s0, s1, s2 = pair_signs(3, code, k, mirrored)
                p0, p1, p2, q = pair_force(3, hourglass, dX[k, 0], dX[k, 1], dX[k, 2], vvg[k],
                                           hgc[k], s0, s1, s2, uI, vI, FI, BI, J, u, v, F, B)
                f0 += p0
                f1 += p1
                f2 += p2
                qh += q
                if J != I:
                    bt[J, 0] -= s0 * p0
                    bt[J, 1] -= s1 * p1
                    bt[J, 2] -= s2 * p2
                    bt[J, 3] += q
            bt[I, 0] += f0
            bt[I, 1] += f1
            bt[I, 2] += f2
            bt[I, 3] += qh
    sum_block_buffers(3, buf, tops, m, acc, q_hg)
