r"""The force pass of :mod:`~meshless_plugin.impact.terms` over the half pair list, 3D.

As :func:`~meshless_plugin.impact.passes2d.internal_forces_2d_half` with three components: each
pair of :class:`~meshless_plugin.impact.pairs.StepPairs` is visited once and the antisymmetric
pair force (2.50) and the hourglass force are added to both particles, through one accumulation
buffer per thread. In 3D the kinematics and constitutive pass stays the generic
:func:`~meshless_plugin.impact.terms.kinematics_and_stress` (a second copy of the inlined
constitutive update would add about 20 s of first-call compilation for a small gain). The
results agree with the generic passes to round-off (a test checks this).

References
----------
.. [Thesis] A. Lukyanov, Meshless numerical methods applied to multiphysics and multiscale
   problems, PhD thesis, TU Delft, 2019.
"""

from __future__ import annotations

import numba
import numpy as np

from .terms import sign_of

__all__ = ["internal_forces_3d_half"]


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
        top = hi
        if hi > lo:
            for k in range(indptr[lo], indptr[hi]):
                if nbr[k] + 1 > top:
                    top = nbr[k] + 1
        tops[t] = top
        for i in range(lo, top):
            for a in range(4):
                bt[i, a] = 0.0
        sv = np.ones(3)
        g = np.zeros(3)
        dx = np.zeros(3)
        pf = np.zeros(3)
        f = np.zeros(3)
        for I in range(lo, hi):
            for a in range(3):
                f[a] = 0.0
            qh = 0.0
            for k in range(indptr[I], indptr[I + 1]):
                J = nbr[k]
                w = vvg[k]
                if mirrored:
                    cd = code[k]
                    for a in range(3):
                        sv[a] = sign_of(cd, a)
                for a in range(3):
                    g[a] = w * dX[k, a]
                for a in range(3):
                    pa = 0.0
                    pb = 0.0
                    for b in range(3):
                        pa += B[I, a, b] * g[b]
                        pb += B[J, a, b] * (sv[b] * g[b])
                    pf[a] = pa + sv[a] * pb  # Eq. (2.50): (B_I + S B_J S) V_I V_J g_IJ
                q = 0.0
                if hourglass:
                    r2 = 0.0
                    for a in range(3):
                        dx[a] = dX[k, a] + sv[a] * u[J, a] - u[I, a]
                        r2 += dx[a] * dx[a]
                    dI = 0.0
                    dJ = 0.0
                    for a in range(3):
                        fi = 0.0
                        fj = 0.0
                        for b in range(3):
                            fi += F[I, a, b] * dX[k, b]
                            fj += F[J, a, b] * (sv[b] * dX[k, b])
                        dI += (fi - dx[a]) * dx[a]
                        dJ += (sv[a] * fj - dx[a]) * dx[a]
                    s = hgc[k] * (dI + dJ) / r2
                    for a in range(3):
                        fh = s * dx[a]
                        pf[a] += fh
                        q -= 0.5 * fh * (v[I, a] - sv[a] * v[J, a])
                for a in range(3):
                    f[a] += pf[a]
                qh += q
                if J != I:
                    for a in range(3):
                        bt[J, a] -= sv[a] * pf[a]
                    bt[J, 3] += q
            for a in range(3):
                bt[I, a] += f[a]
            bt[I, 3] += qh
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
            s3 += buf[t, I, 3]
        mI = m[I]
        acc[I, 0] = s0 / mI
        acc[I, 1] = s1 / mI
        acc[I, 2] = s2 / mI
        q_hg[I] = s3 / mI
