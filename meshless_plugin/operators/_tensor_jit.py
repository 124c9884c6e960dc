"""JIT row assembly of the full-tensor meshless schemes (see :mod:`.mmpfa`)."""

from __future__ import annotations

import numba
import numpy as np

from ..kernels import rows as _rows
from ._isotropic_jit import GAMMA_STAR_RTOL, ROW_DIRICHLET, ROW_NEUMANN, _definite, write_columns

SCHEME_I, SCHEME_II, SCHEME_III, SCHEME_DIV = 0, 1, 2, 3
MEAN_ARITHMETIC, MEAN_HARMONIC = 0, 1
SHAPE_NEGATIVE_LIMIT = 1.0


@numba.njit(cache=True, error_model="numpy")
def _pair_tensor(scheme, mean, KI, KJ, out):
    """Pair mobility: ``K_I + K_J`` (Schemes I, II) or the diagonal mean (4.70) (Scheme III)."""
    d = KI.shape[0]
    for p in range(d):
        for q in range(d):
            out[p, q] = 0.0
    if scheme != SCHEME_III:
        for p in range(d):
            for q in range(d):
                out[p, q] = KI[p, q] + KJ[p, q]
        return
    for p in range(d):
        a, b = KI[p, p], KJ[p, p]
        if mean == MEAN_ARITHMETIC:
            out[p, p] = a + b  # Eq. (4.70b)
        else:
            out[p, p] = 4.0 * a * b / (a + b) if a + b > 0.0 else 0.0  # 2x Eq. (4.70a), see module notes


@numba.njit(cache=True, error_model="numpy")
def _solve_small(A, b, out, rtol):
    """Gaussian elimination with partial pivoting; False if a pivot is below rtol * max|A|."""
    n = A.shape[0]
    M = A.copy()
    v = b.copy()
    scale = 0.0
    for i in range(n):
        for j in range(n):
            scale = max(scale, abs(M[i, j]))
    if scale == 0.0:
        return False
    for c in range(n):
        piv = c
        for r_ in range(c + 1, n):
            if abs(M[r_, c]) > abs(M[piv, c]):
                piv = r_
        if abs(M[piv, c]) <= rtol * scale:
            return False
        if piv != c:
            for j in range(n):
                t = M[c, j]
                M[c, j] = M[piv, j]
                M[piv, j] = t
            t = v[c]
            v[c] = v[piv]
            v[piv] = t
        for r_ in range(c + 1, n):
            f = M[r_, c] / M[c, c]
            for j in range(c, n):
                M[r_, j] -= f * M[c, j]
            v[r_] -= f * v[c]
    for c in range(n - 1, -1, -1):
        t = v[c]
        for j in range(c + 1, n):
            t -= M[c, j] * out[j]
        out[c] = t / M[c, c]
    return True


@numba.njit(cache=True, error_model="numpy")
def _shape_weight(dx_j, rr, Md, P):
    """w = sum_c Md_c e_c^2 (e^T P_c e), e = dx / r."""
    dim = dx_j.shape[0]
    w = 0.0
    for c in range(dim):
        ep = 0.0
        for p in range(dim):
            for q in range(dim):
                ep += dx_j[p] * P[c, p, q] * dx_j[q]
        w += Md[c] * (dx_j[c] * dx_j[c] / rr) * (ep / rr)
    return w


@numba.njit(cache=True, error_model="numpy")
def _row_K(n, a, indices, V, dx, r, g, gs, Md, P, Kout):
    """Geometric correction vector K: the weights ``V_J w_J (b_J - K . g*_J)`` with
    ``w_J = sum_c 2 Md_c e_c^2 (e^T P_c e)`` have zero first moment (exact for linear fields)."""
    dim = dx.shape[1]
    A = np.zeros((dim, dim))
    rhs = np.zeros(dim)
    for j in range(n):
        J = indices[a + j]
        rr = r[j] * r[j]
        b = 0.0
        for c in range(dim):
            b += dx[j, c] * g[j, c]
        b /= rr
        w = 2.0 * _shape_weight(dx[j], rr, Md, P)
        for p in range(dim):
            rhs[p] += V[J] * w * b * dx[j, p]
            for q in range(dim):
                A[p, q] += V[J] * w * dx[j, p] * gs[j, q]
    return _solve_small(A, rhs, Kout, 1e-10)


@numba.njit(cache=True, error_model="numpy")
def _moment_shape(n, a, indices, V, dx, r, g, gs, Md, P, Kv):
    """Shape tensors P_c (one per diagonal component) and the correction K of the consistent
    diagonal part.

    With ``T_J = V_J (b_J - K . g*_J) sum_c kbar_c,IJ e_c^2 (e^T P_c e)`` the moments
    ``S_c = sum_J V_J (b_J - K . g*_J) e_c^2 (e^T P_c e) dx dx^T`` are the unit matrices ``E_cc``, so
    the row is exact for quadratics with a constant diagonal tensor and keeps the first-order terms
    ``d_c k_cc d_c u`` of a variable one; K gives zero first moment. Fixed-point iteration on K (the
    problem is linear in P for fixed K). False if a system is singular."""
    dim = dx.shape[1]
    ns = dim * (dim + 1) // 2
    pp = np.zeros(ns, np.int64)
    qq = np.zeros(ns, np.int64)
    m = 0
    for p in range(dim):
        for q in range(p, dim):
            pp[m] = p
            qq[m] = q
            m += 1
    for c in range(dim):
        for p in range(dim):
            for q in range(dim):
                P[c, p, q] = 1.0 if p == q else 0.0
    if not _row_K(n, a, indices, V, dx, r, g, gs, Md, P, Kv):
        return False
    F = np.zeros((ns, ns))
    rhs = np.zeros(ns)
    sol = np.zeros(ns)
    for it in range(4):
        for c in range(dim):
            for i1 in range(ns):
                rhs[i1] = 1.0 if (pp[i1] == c and qq[i1] == c) else 0.0
                for i2 in range(ns):
                    F[i1, i2] = 0.0
            for j in range(n):
                J = indices[a + j]
                rr = r[j] * r[j]
                b = 0.0
                kg = 0.0
                for cc in range(dim):
                    b += dx[j, cc] * g[j, cc]
                    kg += Kv[cc] * gs[j, cc]
                b /= rr
                t0 = V[J] * (dx[j, c] * dx[j, c] / rr) * (b - kg)
                for k in range(ns):
                    ek = dx[j, pp[k]] * dx[j, qq[k]] / rr
                    if pp[k] != qq[k]:
                        ek *= 2.0
                    for mm in range(ns):
                        F[mm, k] += t0 * ek * dx[j, pp[mm]] * dx[j, qq[mm]]
            if not _solve_small(F, rhs, sol, 1e-8):
                return False
            for mm in range(ns):
                P[c, pp[mm], qq[mm]] = sol[mm]
                P[c, qq[mm], pp[mm]] = sol[mm]
        if not _row_K(n, a, indices, V, dx, r, g, gs, Md, P, Kv):
            return False
    return True


@numba.njit(cache=True, error_model="numpy")
def assemble_tensor_rows(n_owned, x, V, h, K, gidx, indptr, indices, kid, sigma, gdef, scheme, mean,
                         consistent, row_kind, normal, out_indptr, out_cols, out_vals, status, fallback,
                         g_cols, g_vals):
    """Two-point part of the tensor schemes plus the corrected-gradient operator rows.

    Fills the CSR (diagonal included) of the two-point rows, and ``g_vals`` (n_owned*dim rows of the
    gradient operator ``G``: ``(G u)_{I,a} = sum_J V_J (u_J - u_I) g*_a``, same columns as the CSR)."""
    dim = x.shape[1]
    maxdeg = 0
    for I in range(n_owned):
        maxdeg = max(maxdeg, indptr[I + 1] - indptr[I])
    dx = np.zeros((maxdeg, dim))
    r = np.zeros(maxdeg)
    w = np.zeros(maxdeg)
    g = np.zeros((maxdeg, dim))
    gs = np.zeros((maxdeg, dim))
    C = np.zeros((dim, dim))
    N = np.zeros(dim)
    Nt = np.zeros(dim)
    Gam = np.zeros((dim, dim))
    Gs = np.zeros((dim, dim))
    Mb = np.zeros((dim, dim))
    Md = np.zeros(dim)
    Mdb = np.zeros(dim)
    P = np.zeros((dim, dim, dim))
    q = np.zeros(maxdeg)
    Kv = np.zeros(dim)
    T = np.zeros(maxdeg)
    for I in range(n_owned):
        a = indptr[I]
        n = indptr[I + 1] - a
        o = out_indptr[I]
        pos = write_columns(I, a, n, o, indices, gidx, out_cols)
        status[I] = 0
        fallback[I] = 0
        for k in range(n + 1):
            out_vals[o + k] = 0.0
            for p in range(dim):
                g_vals[(o + k) * dim + p] = 0.0
        dirichlet = row_kind[I] == ROW_DIRICHLET
        if n == 0:
            if not dirichlet:
                status[I] = _rows.ROW_ISOLATED
            out_vals[o + pos] = 1.0
            continue
        _rows.row_gradients(I, x, V, h, indptr, indices, kid, sigma, gdef, dx, r, w, g)
        det_rel = _rows.correction_matrix(n, a, indices, V, dx, g, C)
        if not abs(det_rel) > 1e-10:
            if not dirichlet:
                status[I] = _rows.ROW_SINGULAR_C
            out_vals[o + pos] = 1.0
            continue
        _rows.row_tensors(n, a, indices, V, dx, r, g, C, gs, N, Nt, Gam, Gs)
        # gradient operator rows, Eq. (4.72), at every particle (Dirichlet ones too: the off-diagonal
        # velocity (4.71) of a boundary particle enters its neighbours' divergence)
        for k in range(n):
            J = indices[a + k]
            kk = k if k < pos else k + 1
            for p in range(dim):
                v = V[J] * gs[k, p]
                g_vals[(o + kk) * dim + p] = v
                g_vals[(o + pos) * dim + p] -= v
        if dirichlet:
            out_vals[o + pos] = 1.0
            continue
        if row_kind[I] == ROW_NEUMANN:  # Eq. (4.85) with the full tensor, divided by h_I
            diag = 0.0
            for k in range(n):
                J = indices[a + k]
                c = 0.0
                for p in range(dim):
                    for s_ in range(dim):
                        c += normal[I, p] * K[I, p, s_] * gs[k, s_]
                c *= V[J] / h[I]
                T[k] = c
                diag -= c
            for k in range(n):
                kk = k if k < pos else k + 1
                out_vals[o + kk] = T[k]
            out_vals[o + pos] = diag
            continue
        if scheme == SCHEME_DIV:  # Remark 4.10: everything comes from -D (K G), added later
            continue
        # two-point part: q_J = dx^T Mbar g / r^2 (Eqs. (4.60)-(4.62), (4.69))
        use_shape = False
        shape_scale = 1.0
        if scheme == SCHEME_III and consistent:
            for p in range(dim):
                Md[p] = K[I, p, p]
            use_shape = _moment_shape(n, a, indices, V, dx, r, g, gs, Md, P, Kv)
            for attempt in range(2):
                if not use_shape:
                    # fallback that stays exact for linear fields: P_c = I, K from the first moment,
                    # scaled so that the trace of the second moments is 2 tr(K_d,I)
                    fallback[I] = 1
                    for c in range(dim):
                        for p in range(dim):
                            for q_ in range(dim):
                                P[c, p, q_] = 1.0 if p == q_ else 0.0
                    if not _row_K(n, a, indices, V, dx, r, g, gs, Md, P, Kv):
                        break
                pos_ = 0.0
                neg_ = 0.0
                m2 = 0.0
                for k in range(n):
                    J = indices[a + k]
                    _pair_tensor(scheme, mean, K[I], K[J], Mb)
                    rr = r[k] * r[k]
                    b = 0.0
                    kg = 0.0
                    for p in range(dim):
                        b += dx[k, p] * g[k, p]
                        kg += Kv[p] * gs[k, p]
                        Mdb[p] = Mb[p, p]
                    T[k] = _shape_weight(dx[k], rr, Mdb, P) * (b / rr - kg)
                    m2 += V[J] * 2.0 * _shape_weight(dx[k], rr, Md, P) * (b / rr - kg) * rr
                    if T[k] > 0.0:
                        pos_ += V[J] * T[k]
                    else:
                        neg_ -= V[J] * T[k]
                if not use_shape:
                    trm = 0.0
                    for p in range(dim):
                        trm += 2.0 * Md[p]
                    shape_scale = trm / m2 if m2 > 0.0 else 1.0
                    use_shape = m2 > 0.0
                    break
                # stability guard: negative weights above SHAPE_NEGATIVE_LIMIT of the positive ones
                if neg_ > SHAPE_NEGATIVE_LIMIT * pos_:
                    use_shape = False
                    continue
                break
        if not use_shape:
            for k in range(n):
                J = indices[a + k]
                _pair_tensor(scheme, mean, K[I], K[J], Mb)
                rr = r[k] * r[k]
                v = 0.0
                for p in range(dim):
                    for s_ in range(dim):
                        v += dx[k, p] * Mb[p, s_] * g[k, s_]
                q[k] = v / rr
                if scheme != SCHEME_I:  # Eq. (4.61) with N, Eq. (4.69) with N~: - N . Mbar g*
                    v2 = 0.0
                    for p in range(dim):
                        for s_ in range(dim):
                            v2 += (N[p] if scheme == SCHEME_II else Nt[p]) * Mb[p, s_] * gs[k, s_]
                    T[k] = q[k] - v2
        s = 1.0
        if scheme == SCHEME_I:  # Eq. (4.60) with the multiplier of (4.28)
            tr = 0.0
            for p in range(dim):
                tr += C[p, p]
            s = tr / dim
            for k in range(n):
                T[k] = q[k]
        elif scheme == SCHEME_II:  # tr(Gamma^-1)/n of (4.29)
            inv = np.zeros((dim, dim))
            det = _rows.inv_small(Gam, inv)
            tr = 0.0
            for p in range(dim):
                tr += inv[p, p]
            s = tr / dim if det != 0.0 else np.nan
        else:  # Scheme III diagonal part (4.69)
            if use_shape:
                s = shape_scale
            elif _definite(Gs, GAMMA_STAR_RTOL, Gam):
                tr = 0.0
                for p in range(dim):
                    tr += Gs[p, p]
                s = dim / tr
            else:
                fallback[I] = 1
                tr = 0.0
                for p in range(dim):
                    tr += Gam[p, p]
                s = dim / tr
        if not np.isfinite(s):
            status[I] = _rows.ROW_SINGULAR_GAMMA
            s = 1.0
        diag = 0.0
        for k in range(n):
            J = indices[a + k]
            tij = s * V[J] * T[k]
            kk = k if k < pos else k + 1
            out_vals[o + kk] = -tij
            diag += tij
        out_vals[o + pos] = diag
