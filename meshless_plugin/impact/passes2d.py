r"""The step-loop passes in plane strain (and axisymmetry): loops over the particles and the
pair list that call the physics of :mod:`~meshless_plugin.impact.terms` with ``dim = 2``.

The passes read the compact :class:`~meshless_plugin.impact.pairs.StepPairs` list (active bonds
only, ``V_J gfac`` and the hourglass coefficient folded in per pair) and test the mirror code
only when the scene has symmetry planes. The dimension is a constant here, so numba compiles the
terms (inlined) with scalar 2-component accumulators and without the out-of-plane components;
the same terms with ``dim = 3`` make the passes of :mod:`~meshless_plugin.impact.passes3d`.

``kinematics_and_stress_2d`` is a gather over the full (directed) pair list in ``prange`` chunks
of particles: each particle writes only its own entries. ``internal_forces_2d_half`` visits
each pair once (the half list) and adds the antisymmetric pair force to both particles; each
thread owns a contiguous block of particles and its own accumulation buffer, and a second
parallel pass (:func:`sum_block_buffers`) sums the buffers, so there are no write races and no
atomics. ``internal_forces_2d`` is the gather form of the same pass, kept as the reference for
tests.

References
----------
.. [Thesis] A. Lukyanov, Meshless numerical methods applied to multiphysics and multiscale
   problems, PhD thesis, TU Delft, 2019.
"""

from __future__ import annotations

import numba
import numpy as np

from .terms import (
    corrected_stress,
    deformation_gradient,
    pair_force,
    pair_signs,
    particle_fields,
    stress_update,
)

__all__ = ["kinematics_and_stress_2d", "internal_forces_2d", "internal_forces_2d_half",
           "block_top", "sum_block_buffers"]


@numba.njit(cache=True, parallel=True, fastmath=True, error_model="numpy")
def kinematics_and_stress_2d(dt, prm, mtab, mat, indptr, nbr, code, dX, vg, mirrored, C, u, v,
                             F, S, p, e, rho, rho0, eps_p, lam_dot, omega, alpha, Dent, failed,
                             T, d_rate, h, c, q_hg, sigma, P, B, dt_loc, nthreads, r_axis):
    r"""Groups ``kinematics`` (2.44)-(2.45) and ``constitutive`` in plane strain or
    axisymmetry (one pass of :func:`~meshless_plugin.impact.terms.deformation_gradient`,
    :func:`~meshless_plugin.impact.terms.stress_update` and
    :func:`~meshless_plugin.impact.terms.corrected_stress`).

    ``r_axis`` is empty in plane strain (``F_zz = 1``). In axisymmetry it holds the reference
    radius ``R_I`` (component 1 is ``r``, component 0 is ``z``; the third component is the hoop
    direction), see :class:`~meshless_plugin.impact.scheme.TLSPHScheme`.
    """
    n = u.shape[0]
    nchunk = 8 * nthreads
    size = (n + nchunk - 1) // nchunk
    for ch in numba.prange(nchunk):
        tmp = np.zeros((13, 3, 3))
        Fu = tmp[8]
        Fd = tmp[9]
        F_old = tmp[10]
        for I in range(ch * size, min(n, (ch + 1) * size)):
            deformation_gradient(2, I, indptr, nbr, code, dX, vg, mirrored, C, u, v, r_axis, Fu, Fd)
            for a in range(3):
                for b in range(3):
                    F_old[a, b] = F[I, a, b]
            dt_loc[I] = stress_update(I, dt, mtab[mat[I]], prm, F_old, Fu, Fd, S, p, e, rho,
                                      rho0, eps_p, lam_dot, omega, alpha, Dent, failed, T, d_rate,
                                      h, c, q_hg, sigma, P, tmp)
            for a in range(3):
                for b in range(3):
                    F[I, a, b] = Fu[a, b]
            corrected_stress(2, I, P, C, B)


@numba.njit(cache=True, parallel=True, fastmath=True, error_model="numpy")
def internal_forces_2d(hourglass, indptr, nbr, code, dX, vg, hgc, mirrored, V0, m, u, v, F, B,
                       acc, q_hg, nthreads):
    r"""Group ``forces`` in plane strain, gather form: ``a_I = sum_J f_IJ / m_I`` with the pair
    force of :func:`~meshless_plugin.impact.terms.pair_force` over the full directed list
    (``hgc`` per directed pair, as ``StepPairs.half_hgc``), each pair computed from both sides.
    The step loop uses :func:`internal_forces_2d_half`; tests compare the two.
    """
    n = u.shape[0]
    nchunk = 8 * nthreads
    size = (n + nchunk - 1) // nchunk
    for ch in numba.prange(nchunk):
        for I in range(ch * size, min(n, (ch + 1) * size)):
            uI, vI, FI, BI = particle_fields(2, I, u, v, F, B)
            VI = V0[I]
            f0 = 0.0
            f1 = 0.0
            qh = 0.0
            for k in range(indptr[I], indptr[I + 1]):
                s0, s1, s2 = pair_signs(2, code, k, mirrored)
                p0, p1, _, q = pair_force(2, hourglass, dX[k, 0], dX[k, 1], 0.0, VI * vg[k],
                                          hgc[k], s0, s1, s2, uI, vI, FI, BI, nbr[k], u, v, F, B)
                f0 += p0
                f1 += p1
                qh += q
            mI = m[I]
            acc[I, 0] = f0 / mI
            acc[I, 1] = f1 / mI
            acc[I, 2] = 0.0
            q_hg[I] = qh / mI


@numba.njit(cache=True, inline="always")
def block_top(indptr, nbr, lo, hi):
    """One past the largest particle that the half-list block ``[lo, hi)`` writes to (itself
    and its partners ``J >= I``)."""
    top = hi
    if hi > lo:
        for k in range(indptr[lo], indptr[hi]):
            if nbr[k] + 1 > top:
                top = nbr[k] + 1
    return top


@numba.njit(cache=True, parallel=True, fastmath=True, error_model="numpy")
def sum_block_buffers(dim, buf, tops, m, acc, q_hg):
    """Second pass of the half-list force passes: ``a_I = sum_t buf[t, I, :dim] / m_I`` and
    ``q_I = sum_t buf[t, I, dim] / m_I`` over the blocks ``t`` that wrote to ``I`` (block ``t``
    wrote to ``[t size, tops[t])``)."""
    nb = buf.shape[0]
    n = buf.shape[1]
    size = (n + nb - 1) // nb
    for I in numba.prange(n):
        s0 = 0.0
        s1 = 0.0
        s2 = 0.0
        s3 = 0.0
        for t in range(min(nb, I // size + 1)):
            if I >= tops[t]:
                continue
            s0 += buf[t, I, 0]
            s1 += buf[t, I, 1]
            s2 += buf[t, I, 2]
            if dim == 3:
                s3 += buf[t, I, 3]
        mI = m[I]
        acc[I, 0] = s0 / mI
        acc[I, 1] = s1 / mI
        if dim == 3:
            acc[I, 2] = s2 / mI
            q_hg[I] = s3 / mI
        else:
            acc[I, 2] = 0.0
            q_hg[I] = s2 / mI


@numba.njit(cache=True, parallel=True, fastmath=True, error_model="numpy")
def internal_forces_2d_half(hourglass, indptr, nbr, code, dX, vvg, hgc, mirrored, m, u, v, F, B,
                            buf, acc, q_hg):
    r"""Group ``forces`` in plane strain over the half pair list: each pair force
    (:func:`~meshless_plugin.impact.terms.pair_force`) is computed once and added to both
    particles (antisymmetry), ``a = f/m``.

    ``J`` receives ``-S f_IJ`` and the same hourglass heating (pairs of a particle with its own
    image act on it alone). Thread ``t`` owns a contiguous block of particles and accumulates
    into its own buffer ``buf[t]`` (``(n_threads, n, 3)``: force and hourglass heating), so there
    are no write races; :func:`sum_block_buffers` sums the buffers.
    """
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
            bt[i, 0] = 0.0
            bt[i, 1] = 0.0
            bt[i, 2] = 0.0
        for I in range(lo, hi):
            uI, vI, FI, BI = particle_fields(2, I, u, v, F, B)
            f0 = 0.0
            f1 = 0.0
            qh = 0.0
            for k in range(indptr[I], indptr[I + 1]):
                J = nbr[k]
                s0, s1, s2 = pair_signs(2, code, k, mirrored)
                p0, p1, _, q = pair_force(2, hourglass, dX[k, 0], dX[k, 1], 0.0, vvg[k], hgc[k],
                                          s0, s1, s2, uI, vI, FI, BI, J, u, v, F, B)
                f0 += p0
                f1 += p1
                qh += q
                if J != I:
                    bt[J, 0] -= s0 * p0
                    bt[J, 1] -= s1 * p1
                    bt[J, 2] += q
            bt[I, 0] += f0
            bt[I, 1] += f1
            bt[I, 2] += qh
    sum_block_buffers(2, buf, tops, m, acc, q_hg)
