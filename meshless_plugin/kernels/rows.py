r"""JIT-compiled per-particle routines shared by the SPH core and the operators.

For one owned particle ``I`` with neighbours ``J`` (CSR row), :func:`row_gradients` fills, for every
neighbour, the separation ``dx = r_J - r_I``, its length, the kernel value and the kernel gradient of
the chosen definition (2.31)-(2.34); :func:`row_tensors` then forms the correction matrix ``C`` of
Eq. (2.37), the corrected gradients (2.36), and the tensors ``N`` (4.30), ``N~`` (4.42), ``Gamma``
(4.32) and ``Gamma*`` (4.46).

Sign convention: ``grad W_IJ = nabla_{r_I} W(r_J - r_I, h_IJ) = -(W'(r)/r) (r_J - r_I)``, which points
from ``I`` to ``J`` (``W' <= 0``); this is the thesis' Definition 2.1 and ``G = h W' <= 0`` of
Eq. (2.35).
"""

from __future__ import annotations

import numba
import numpy as np

from .splines import kernel_dw, kernel_w

# gradient definitions
GRAD_STANDARD = 0  # Eq. (2.31)
GRAD_NORMALIZED_FULL = 1  # Eq. (2.32)
GRAD_NORMALIZED = 2  # Eq. (2.33)
GRAD_NORMALIZED_PAIR = 3  # Eq. (2.34)

# row status codes
ROW_OK = 0
ROW_ISOLATED = 1
ROW_SINGULAR_C = 2
ROW_SINGULAR_GAMMA = 3


@numba.njit(cache=True, error_model="numpy")
def inv_small(a, out):
    """Inverse of a 1x1, 2x2 or 3x3 matrix into ``out``; returns the determinant."""
    d = a.shape[0]
    if d == 1:
        det = a[0, 0]
        if det != 0.0:
            out[0, 0] = 1.0 / det
        return det
    if d == 2:
        det = a[0, 0] * a[1, 1] - a[0, 1] * a[1, 0]
        if det != 0.0:
            out[0, 0] = a[1, 1] / det
            out[1, 1] = a[0, 0] / det
            out[0, 1] = -a[0, 1] / det
            out[1, 0] = -a[1, 0] / det
        return det
    c00 = a[1, 1] * a[2, 2] - a[1, 2] * a[2, 1]
    c01 = a[1, 2] * a[2, 0] - a[1, 0] * a[2, 2]
    c02 = a[1, 0] * a[2, 1] - a[1, 1] * a[2, 0]
    det = a[0, 0] * c00 + a[0, 1] * c01 + a[0, 2] * c02
    if det != 0.0:
        out[0, 0] = c00 / det
        out[1, 0] = c01 / det
        out[2, 0] = c02 / det
        out[0, 1] = (a[0, 2] * a[2, 1] - a[0, 1] * a[2, 2]) / det
        out[1, 1] = (a[0, 0] * a[2, 2] - a[0, 2] * a[2, 0]) / det
        out[2, 1] = (a[0, 1] * a[2, 0] - a[0, 0] * a[2, 1]) / det
        out[0, 2] = (a[0, 1] * a[1, 2] - a[0, 2] * a[1, 1]) / det
        out[1, 2] = (a[0, 2] * a[1, 0] - a[0, 0] * a[1, 2]) / det
        out[2, 2] = (a[0, 0] * a[1, 1] - a[0, 1] * a[1, 0]) / det
    return det


@numba.njit(cache=True, error_model="numpy")
def is_well_conditioned_spd(a, rtol):
    """Cholesky test of the symmetric part with pivots above ``rtol * trace / d`` (d <= 3, no
    allocation)."""
    d = a.shape[0]
    tr = 0.0
    for i in range(d):
        tr += a[i, i]
    if not tr > 0.0:
        return False
    tol = rtol * tr / d
    s00 = a[0, 0]
    if not s00 > tol:
        return False
    if d == 1:
        return True
    l00 = np.sqrt(s00)
    l10 = 0.5 * (a[1, 0] + a[0, 1]) / l00
    s11 = a[1, 1] - l10 * l10
    if not s11 > tol:
        return False
    if d == 2:
        return True
    l11 = np.sqrt(s11)
    l20 = 0.5 * (a[2, 0] + a[0, 2]) / l00
    l21 = (0.5 * (a[2, 1] + a[1, 2]) - l20 * l10) / l11
    s22 = a[2, 2] - l20 * l20 - l21 * l21
    return s22 > tol


@numba.njit(cache=True, error_model="numpy")
def row_gradients(I, x, V, h, indptr, indices, kid, sigma, gdef, dx, r, w, g, want_w=False):
    """Fill ``dx, r, w, g`` for the neighbours of ``I``; returns their number.

    ``w`` is the kernel value ``W(r_IJ, h_IJ)`` (filled only if the definition needs it or ``want_w``)
    and ``g`` the kernel gradient of definition ``gdef``:
    0 = Eq. (2.31), 1 = Eq. (2.32), 2 = Eq. (2.33), 3 = Eq. (2.34).
    """
    dim = x.shape[1]
    a = indptr[I]
    n = indptr[I + 1] - a
    hi = h[I]
    nu = 0.0
    gnu0 = 0.0
    gnu1 = 0.0
    gnu2 = 0.0
    for k in range(n):
        J = indices[a + k]
        rr = 0.0
        for c in range(dim):
            d = x[J, c] - x[I, c]
            dx[k, c] = d
            rr += d * d
        rr = np.sqrt(rr)
        r[k] = rr
        hij = 0.5 * (hi + h[J])  # Eq. (2.39)
        z = rr / hij
        hd = hij if dim == 1 else (hij * hij if dim == 2 else hij * hij * hij)
        if gdef != GRAD_STANDARD or want_w:
            w[k] = sigma / hd * kernel_w(kid, dim, z)
        dwdr = sigma / (hd * hij) * kernel_dw(kid, dim, z)
        f = -dwdr / rr  # grad_{r_I} W = -(W'/r) (r_J - r_I), Eq. (2.31)
        for c in range(dim):
            g[k, c] = f * dx[k, c]
        if gdef != GRAD_STANDARD:
            nu += w[k] * V[J]
            gnu0 += g[k, 0] * V[J]
            if dim > 1:
                gnu1 += g[k, 1] * V[J]
            if dim > 2:
                gnu2 += g[k, 2] * V[J]
    if gdef == GRAD_STANDARD:
        return n
    # self term of the Shepard sum (2.29)
    nu += sigma / (hi if dim == 1 else (hi * hi if dim == 2 else hi * hi * hi)) * kernel_w(kid, dim, 0.0) * V[I]
    if gdef == GRAD_NORMALIZED_FULL:  # Eq. (2.32)
        for k in range(n):
            for c in range(dim):
                gc = gnu0 if c == 0 else (gnu1 if c == 1 else gnu2)
                g[k, c] = g[k, c] / nu - w[k] * gc / (nu * nu)
    elif gdef == GRAD_NORMALIZED:  # Eq. (2.33)
        for k in range(n):
            for c in range(dim):
                g[k, c] = g[k, c] / nu
    else:  # Eq. (2.34)
        for k in range(n):
            J = indices[a + k]
            fac = (1.0 - w[k] * V[J] / nu) / nu
            for c in range(dim):
                g[k, c] = g[k, c] * fac
    return n


@numba.njit(cache=True, error_model="numpy")
def correction_matrix(n, a, indices, V, dx, g, C):
    """``C = A^{-T}`` with ``A_{gb} = sum_J V_J dx^g g^b`` (Eq. (2.37)); returns det(A) / scale.

    With ``C = A^{-T}`` the corrected gradient ``g* = C g`` satisfies Eq. (2.38),
    ``sum_J V_J dx^g g*_a = delta_{ga}``, also for the non-symmetric ``A`` of Eq. (2.32).
    """
    dim = dx.shape[1]
    A = np.zeros((dim, dim))
    for k in range(n):
        vj = V[indices[a + k]]
        for p in range(dim):
            for q in range(dim):
                A[p, q] += vj * dx[k, p] * g[k, q]
    At = A.T.copy()
    tr = 0.0
    for p in range(dim):
        tr += abs(A[p, p])
    det = inv_small(At, C)
    scale = (tr / dim) ** dim if tr > 0 else 1.0
    return det / scale


@numba.njit(cache=True, error_model="numpy")
def row_tensors(n, a, indices, V, dx, r, g, C, gs, N, Nt, Gam, Gs):
    """Corrected gradients ``gs = C g`` (2.36) and the tensors N (4.30), N~ (4.42), Gamma (4.32) and
    Gamma* (4.46) of one particle. ``C`` must hold the correction matrix."""
    dim = dx.shape[1]
    for p in range(dim):
        N[p] = 0.0
        Nt[p] = 0.0
        for q in range(dim):
            Gam[p, q] = 0.0
            Gs[p, q] = 0.0
    for k in range(n):
        vj = V[indices[a + k]]
        dg = 0.0
        for c in range(dim):
            dg += dx[k, c] * g[k, c]
        b = dg / (r[k] * r[k])
        for p in range(dim):
            s = 0.0
            for q in range(dim):
                s += C[p, q] * g[k, q]
            gs[k, p] = s
            N[p] += vj * g[k, p]  # Eq. (4.30)
            Nt[p] += vj * dx[k, p] * b  # Eq. (4.42)
            for q in range(dim):
                Gam[p, q] += vj * b * dx[k, p] * dx[k, q]  # Eq. (4.32)
    # Eq. (4.46): Gamma*_ab = Gamma_ab - N~^c sum_J V_J dx^a dx^b g*_c
    for k in range(n):
        vj = V[indices[a + k]]
        ng = 0.0
        for c in range(dim):
            ng += Nt[c] * gs[k, c]
        for p in range(dim):
            for q in range(dim):
                Gs[p, q] += vj * dx[k, p] * dx[k, q] * ng
    for p in range(dim):
        for q in range(dim):
            Gs[p, q] = Gam[p, q] - Gs[p, q]
