"""JIT row assembly of the full-tensor meshless schemes (see :mod:`.mmpfa`)."""

from __future__ import annotations

import numba
import numpy as np

from ..kernels import rows as _rows
from ._isotropic_jit import GAMMA_STAR_RTOL, ROW_DIRICHLET, ROW_NEUMANN, _definite, write_columns

SCHEME_I, SCHEME_II, SCHEME_III, SCHEME_DIV = 0, 1, 2, 3
MEAN_ARITHMETIC, MEAN_HARMONIC = 0, 1
SHAPE_NEGATIVE_LIMIT = 1.0
K_ITERATION_RTOL = 1e-15  # the fixed-point iteration of _moment_shape stops when K no longer moves


@numba.njit(cache=True, error_model="numpy")
def _diagonal_mean(mean, a, b):
    """One diagonal component of the Scheme III pair mobility, Eq. (4.70) (see :func:`_pair_tensor`)."""
    if mean == MEAN_ARITHMETIC:
        return a + b  # Eq. (4.70b)
    return 4.0 * a * b / (a + b) if a + b > 0.0 else 0.0  # 2x Eq. (4.70a), see module notes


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
        out[p, p] = _diagonal_mean(mean, KI[p, p], KJ[p, p])


@numba.njit(cache=True, error_model="numpy")
def _solve_small(A, b, out, rtol, M, v):
    """Gaussian elimination with partial pivoting in the workspaces ``M``, ``v`` (at least A's size);
    False if a pivot is below rtol * max|A|."""
    n = A.shape[0]
    scale = 0.0
    for i in range(n):
        v[i] = b[i]
        for j in range(n):
            M[i, j] = A[i, j]
            scale = max(scale, abs(A[i, j]))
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
def _sym_index(dim, pp, qq, dg):
    """The ``dim (dim + 1) / 2`` index pairs ``p <= q`` (row-major) and the position of each ``(c, c)``."""
    m = 0
    for p in range(dim):
        for q in range(p, dim):
            pp[m] = p
            qq[m] = q
            if p == q:
                dg[p] = m
            m += 1


@numba.njit(cache=True, error_model="numpy")
def _row_geometry(n, dx, r, g, pp, qq, dg, rr, bq, E2, ecc, DD):
    """Per-neighbour quantities of one row that do not change while P and K are iterated:
    ``rr = r^2``, ``bq = dx . g / r^2``, ``E2_m = f_m dx_p dx_q / r^2`` (``f_m`` = 2 off the diagonal),
    ``ecc_c = dx_c^2 / r^2`` and the products ``DD_(m, k) = dx_pm dx_qm dx_pk dx_qk`` (m <= k)."""
    dim = dx.shape[1]
    ns = pp.shape[0]
    Dm = np.empty(ns)
    for j in range(n):
        rj = r[j] * r[j]
        rr[j] = rj
        inv = 1.0 / rj
        b = 0.0
        for c in range(dim):
            b += dx[j, c] * g[j, c]
        bq[j] = b * inv
        for m in range(ns):
            Dm[m] = dx[j, pp[m]] * dx[j, qq[m]]
            E2[j, m] = Dm[m] * inv if pp[m] == qq[m] else 2.0 * (Dm[m] * inv)
        for c in range(dim):
            ecc[j, c] = Dm[dg[c]] * inv
        t = 0
        for m in range(ns):
            for k in range(m, ns):
                DD[j, t] = Dm[m] * Dm[k]
                t += 1


@numba.njit(cache=True, error_model="numpy")
def _shape_factors(n, E2, ecc, pp, qq, P, z):
    """``z_(j, c) = e_c^2 (e^T P_c e)`` with ``e = dx / r`` (P symmetric): the shape weight of a
    neighbour is ``sum_c Md_c z_(j, c)``."""
    dim = P.shape[0]
    ns = pp.shape[0]
    Pv = np.empty((dim, ns))
    for c in range(dim):
        for m in range(ns):
            Pv[c, m] = P[c, pp[m], qq[m]]
    for j in range(n):
        for c in range(dim):
            ep = 0.0
            for m in range(ns):
                ep += E2[j, m] * Pv[c, m]
            z[j, c] = ecc[j, c] * ep


@numba.njit(cache=True, error_model="numpy")
def _row_K(n, a, indices, V, dx, gs, bq, z, Md, Kout, A, rhs, M, v):
    """Geometric correction vector K: the weights ``V_J w_J (b_J - K . g*_J)`` with
    ``w_J = sum_c 2 Md_c e_c^2 (e^T P_c e)`` (``z`` of :func:`_shape_factors`) have zero first moment
    (exact for linear fields)."""
    dim = dx.shape[1]
    for p in range(dim):
        rhs[p] = 0.0
        for q in range(dim):
            A[p, q] = 0.0
    for j in range(n):
        J = indices[a + j]
        w = 0.0
        for c in range(dim):
            w += Md[c] * z[j, c]
        vw = V[J] * (2.0 * w)
        vwb = vw * bq[j]
        for p in range(dim):
            rhs[p] += vwb * dx[j, p]
            vwd = vw * dx[j, p]
            for q in range(dim):
                A[p, q] += vwd * gs[j, q]
    return _solve_small(A, rhs, Kout, 1e-10, M, v)


@numba.njit(cache=True, error_model="numpy")
def _moment_shape(n, a, indices, V, dx, gs, Md, P, Kv, Kp, pp, qq, dg, rr, bq, E2, ecc, DD, z, S, F, rhs,
                  sol, A3, r3, M, v):
    """Shape tensors P_c (one per diagonal component) and the correction K of the consistent
    diagonal part.

    With ``T_J = V_J (b_J - K . g*_J) sum_c kbar_c,IJ e_c^2 (e^T P_c e)`` the moments
    ``S_c = sum_J V_J (b_J - K . g*_J) e_c^2 (e^T P_c e) dx dx^T`` are the unit matrices ``E_cc``, so
    the row is exact for quadratics with a constant diagonal tensor and keeps the first-order terms
    ``d_c k_cc d_c u`` of a variable one; K gives zero first moment. Fixed-point iteration on K (the
    problem is linear in P for fixed K). False if a system is singular.

    The moment matrix of component c is ``F_(m, k) = f_k sum_J t_J DD_(m, k)`` with
    ``t_J = V_J e_c^2 (b_J - K . g*_J) / r^2``; its symmetric part S is summed once per neighbour and
    component (21 products in 3D) instead of the full 6 x 6 matrix. On return ``z`` holds the shape
    factors of the final P."""
    dim = dx.shape[1]
    ns = pp.shape[0]
    for c in range(dim):
        for p in range(dim):
            for q in range(dim):
                P[c, p, q] = 1.0 if p == q else 0.0
    _shape_factors(n, E2, ecc, pp, qq, P, z)
    if not _row_K(n, a, indices, V, dx, gs, bq, z, Md, Kv, A3, r3, M, v):
        return False
    nt = ns * (ns + 1) // 2
    for it in range(4):
        if it > 0:
            # converged: K changed the weights b_J - K . g*_J by round-off only, so the remaining
            # iterations would rebuild the same systems (same P and K to round-off)
            dk = 0.0
            wk = 0.0
            for j in range(n):
                d = 0.0
                kg = 0.0
                for cc in range(dim):
                    d += (Kv[cc] - Kp[cc]) * gs[j, cc]
                    kg += Kv[cc] * gs[j, cc]
                dk = max(dk, abs(d))
                wk = max(wk, abs(bq[j] - kg))
            if dk <= K_ITERATION_RTOL * wk:
                break
        for cc in range(dim):
            Kp[cc] = Kv[cc]
        for c in range(dim):
            for t in range(nt):
                S[c, t] = 0.0
        for j in range(n):
            J = indices[a + j]
            kg = 0.0
            for cc in range(dim):
                kg += Kv[cc] * gs[j, cc]
            u = V[J] * (bq[j] - kg) / rr[j]
            for c in range(dim):
                uc = u * ecc[j, c]
                for t in range(nt):
                    S[c, t] += uc * DD[j, t]
        for c in range(dim):
            t = 0
            for m in range(ns):
                rhs[m] = 1.0 if m == dg[c] else 0.0
                for k in range(m, ns):
                    F[m, k] = S[c, t] * (1.0 if pp[k] == qq[k] else 2.0)
                    F[k, m] = S[c, t] * (1.0 if pp[m] == qq[m] else 2.0)
                    t += 1
            if not _solve_small(F, rhs, sol, 1e-8, M, v):
                return False
            for mm in range(ns):
                P[c, pp[mm], qq[mm]] = sol[mm]
                P[c, qq[mm], pp[mm]] = sol[mm]
        _shape_factors(n, E2, ecc, pp, qq, P, z)
        if not _row_K(n, a, indices, V, dx, gs, bq, z, Md, Kv, A3, r3, M, v):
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
    P = np.zeros((dim, dim, dim))
    q = np.zeros(maxdeg)
    Kv = np.zeros(dim)
    Kp = np.zeros(dim)
    T = np.zeros(maxdeg)
    # workspaces of the consistent diagonal part (see _moment_shape)
    ns = dim * (dim + 1) // 2
    pp = np.zeros(ns, np.int64)
    qq = np.zeros(ns, np.int64)
    dg = np.zeros(dim, np.int64)
    _sym_index(dim, pp, qq, dg)
    rr_ = np.zeros(maxdeg)
    bq = np.zeros(maxdeg)
    E2 = np.zeros((maxdeg, ns))
    ecc = np.zeros((maxdeg, dim))
    DD = np.zeros((maxdeg, ns * (ns + 1) // 2))
    z = np.zeros((maxdeg, dim))
    S = np.zeros((dim, ns * (ns + 1) // 2))
    F = np.zeros((ns, ns))
    rhs6 = np.zeros(ns)
    sol6 = np.zeros(ns)
    A3 = np.zeros((dim, dim))
    r3 = np.zeros(dim)
    Mw = np.zeros((ns, ns))
    vw = np.zeros(ns)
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
            _row_geometry(n, dx, r, g, pp, qq, dg, rr_, bq, E2, ecc, DD)
            use_shape = _moment_shape(n, a, indices, V, dx, gs, Md, P, Kv, Kp, pp, qq, dg, rr_, bq, E2, ecc,
                                      DD, z, S, F, rhs6, sol6, A3, r3, Mw, vw)
            for attempt in range(2):
                if not use_shape:
                    # fallback that stays exact for linear fields: P_c = I, K from the first moment,
                    # scaled so that the trace of the second moments is 2 tr(K_d,I)
                    fallback[I] = 1
                    for c in range(dim):
                        for p in range(dim):
                            for q_ in range(dim):
                                P[c, p, q_] = 1.0 if p == q_ else 0.0
                    _shape_factors(n, E2, ecc, pp, qq, P, z)
                    if not _row_K(n, a, indices, V, dx, gs, bq, z, Md, Kv, A3, r3, Mw, vw):
                        break
                pos_ = 0.0
                neg_ = 0.0
                m2 = 0.0
                for k in range(n):
                    J = indices[a + k]
                    kg = 0.0
                    wb = 0.0
                    wd = 0.0
                    for p in range(dim):
                        kg += Kv[p] * gs[k, p]
                        wb += _diagonal_mean(mean, K[I, p, p], K[J, p, p]) * z[k, p]
                        wd += Md[p] * z[k, p]
                    T[k] = wb * (bq[k] - kg)
                    m2 += V[J] * 2.0 * wd * (bq[k] - kg) * rr_[k]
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


# ---------------------------------------------------------------------------------------------
# The off-diagonal part -D (K_o G) of Schemes III and "divergence", Eqs. (4.71)-(4.72), row by row
# ---------------------------------------------------------------------------------------------


@numba.njit(cache=True, error_model="numpy")
def entry_particles(n_owned, indptr, indices, out_indptr, out_cols, gidx, loc):
    """Local particle index of every entry of the two-point CSR (neighbours sorted by global index,
    the diagonal in place, as :func:`write_columns` lays them out)."""
    for I in range(n_owned):
        a = indptr[I]
        o = out_indptr[I]
        n = out_indptr[I + 1] - o
        k = 0
        for kk in range(n):
            if out_cols[o + kk] == gidx[I]:
                loc[o + kk] = I
            else:
                loc[o + kk] = indices[a + k]
                k += 1


@numba.njit(cache=True, error_model="numpy")
def velocity_rows(n_owned, out_indptr, g_vals, Ko, h_vals):
    """Rows of ``H = K_o G`` on the pattern of G: ``h_(m, a) = sum_b Ko[I, a, b] g_(m, b)``."""
    dim = Ko.shape[1]
    for I in range(n_owned):
        for m in range(out_indptr[I], out_indptr[I + 1]):
            for p in range(dim):
                v = 0.0
                for q in range(dim):
                    v += Ko[I, p, q] * g_vals[m * dim + q]
                h_vals[m * dim + p] = v


@numba.njit(cache=True, error_model="numpy")
def _grown(a, used, need):
    """``a`` with room for ``need`` entries (the first ``used`` kept; at least 1.5 times larger)."""
    if need <= a.shape[0]:
        return a
    b = np.empty(max(need, a.shape[0] + a.shape[0] // 2 + 16), a.dtype)
    b[:used] = a[:used]
    return b


@numba.njit(cache=True, error_model="numpy")
def _byte_bits():
    """For every byte value: the number of set bits and their positions (ascending)."""
    cnt = np.zeros(256, np.int64)
    pos = np.zeros((256, 8), np.int64)
    for b in range(256):
        for t in range(8):
            if (b >> t) & 1:
                pos[b, cnt[b]] = t
                cnt[b] += 1
    return cnt, pos


@numba.njit(cache=True, error_model="numpy", inline="always")
def _accumulate(c, v, bits, acc, nb):
    """Add ``v`` to column ``c`` of the dense row accumulator ``acc``; the bit set ``bits`` marks the
    columns in use (a column met for the first time starts at ``v`` and counts in ``nb``)."""
    w = c >> 5
    bit = 1 << (c & 31)
    if bits[w] & bit:
        acc[c] += v
        return nb
    bits[w] |= bit
    acc[c] = v
    return nb + 1


@numba.njit(cache=True, error_model="numpy")
def product_rows(n_owned, dim, rstart, ip, cols, vals, g_vals, scheme_row, loc, h_ip, h_cols, h_vals, bits,
                 acc, cols_d, vals_d, cols_o, vals_o):
    """``A - D H`` as split CSR rows (diagonal block: owned columns ``rstart .. rstart + n_owned - 1`` in
    local numbering; off-diagonal block in global numbering; each row sorted), in one pass.

    The pattern of row I is the union of the H rows of its entries J, on every row (boundary rows keep
    it as stored zeros, as PETSc's symbolic product did); ``D[I, (J, a)]`` = ``g_vals`` of row I's
    entry J on scheme rows, zero on the others. Workspaces: ``acc`` (n_global) and the bit set ``bits``
    (n_global // 32 + 1 zeros, 32 columns a word; left zero): a row's columns are read off it in
    ascending order, so no sort is needed. ``cols_d, vals_d, cols_o, vals_o`` are first guesses of the
    output arrays (grown when full). Returns ``(ind_d, cols_d, vals_d, ind_o, cols_o, vals_o)``
    trimmed to size."""
    bcnt, bpos = _byte_bits()
    ind_d = np.zeros(n_owned + 1, cols_d.dtype)
    ind_o = np.zeros(n_owned + 1, cols_o.dtype)
    nd = 0
    no = 0
    for I in range(n_owned):
        sch = scheme_row[I]
        cmin = 1 << 62
        cmax = -1
        nb = 0
        for kk in range(ip[I], ip[I + 1]):
            J = loc[kk]
            m0 = h_ip[J]
            m1 = h_ip[J + 1]
            if m1 == m0:
                continue
            cmin = min(cmin, h_cols[m0])  # H rows are sorted
            cmax = max(cmax, h_cols[m1 - 1])
            if sch and dim == 3:
                d0 = g_vals[3 * kk]
                d1 = g_vals[3 * kk + 1]
                d2 = g_vals[3 * kk + 2]
                for m in range(m0, m1):
                    c = h_cols[m]
                    v = d0 * h_vals[3 * m] + d1 * h_vals[3 * m + 1] + d2 * h_vals[3 * m + 2]
                    nb = _accumulate(c, v, bits, acc, nb)
            elif sch and dim == 2:
                d0 = g_vals[2 * kk]
                d1 = g_vals[2 * kk + 1]
                for m in range(m0, m1):
                    c = h_cols[m]
                    v = d0 * h_vals[2 * m] + d1 * h_vals[2 * m + 1]
                    nb = _accumulate(c, v, bits, acc, nb)
            else:  # 1D scheme rows, or a boundary row (pattern only: D is zero there)
                d0 = g_vals[kk] if sch else 0.0
                for m in range(m0, m1):
                    c = h_cols[m]
                    v = d0 * h_vals[m * dim]
                    nb = _accumulate(c, v, bits, acc, nb)
        # A - D H, as MatAXPY(A, -1, DH) summed it (y + (-x), and -x off A's pattern); acc keeps the
        # negative, written out negated below (exact: rounding is symmetric in the sign)
        for kk in range(ip[I], ip[I + 1]):
            acc[cols[kk]] = -(vals[kk] - acc[cols[kk]])
        cols_d = _grown(cols_d, nd, nd + nb)
        vals_d = _grown(vals_d, nd, nd + nb)
        cols_o = _grown(cols_o, no, no + nb)
        vals_o = _grown(vals_o, no, no + nb)
        if cmax >= 0:
            for w in range(cmin >> 5, (cmax >> 5) + 1):
                word = bits[w]
                if word == 0:
                    continue
                bits[w] = 0
                for k in range(4):
                    b = (word >> (8 * k)) & 255
                    for t in range(bcnt[b]):
                        c = 32 * w + 8 * k + bpos[b, t]
                        if rstart <= c < rstart + n_owned:
                            cols_d[nd] = c - rstart
                            vals_d[nd] = -acc[c]
                            nd += 1
                        else:
                            cols_o[no] = c
                            vals_o[no] = -acc[c]
                            no += 1
        ind_d[I + 1] = nd
        ind_o[I + 1] = no
    return ind_d, cols_d[:nd], vals_d[:nd], ind_o, cols_o[:no], vals_o[:no]
