"""JIT-compiled row assembly of the isotropic meshless operators (see :mod:`.isotropic`).

:func:`assemble_rows_fused` serves every gradient definition; :func:`assemble_rows_radial` is the
lean path for the radial definition (2.31) and gives the same rows (checked to 1e-11 when it was
written, and by the operator tests through the public API)."""

from __future__ import annotations

import numba
import numpy as np

from ..kernels import _rows
from ..kernels.splines import kernel_dw

BROOKSHAW, BROOKSHAW_CORRECTED, SCHWAIGER, MSPH = 0, 1, 2, 3
MEAN_SUM, MEAN_HARMONIC = 0, 1
ROW_SCHEME, ROW_DIRICHLET, ROW_NEUMANN = 0, 1, 2
GAMMA_STAR_RTOL = 0.05


NORM_TRACE_INVERSE, NORM_INVERSE_TRACE = 0, 1
ROW_ZERO = 4


@numba.njit(cache=True, error_model="numpy")
def _trace_inv(G, scratch, norm):
    """``tr(G^-1)`` (the thesis' normalisation) or ``n^2 / tr(G)`` (so that ``t / n = n / tr G``)."""
    d = G.shape[0]
    if norm == NORM_INVERSE_TRACE:
        tr = 0.0
        for p in range(d):
            tr += G[p, p]
        return d * d / tr if tr != 0.0 else np.nan
    det = _rows.inv_small(G, scratch)
    if det == 0.0:
        return np.nan
    t = 0.0
    for p in range(d):
        t += scratch[p, p]
    return t


@numba.njit(cache=True, error_model="numpy")
def _definite(G, rtol, ref=None):
    """True where G is positive or negative definite with all Cholesky pivots above rtol |tr G|/n,
    and (if ``ref`` is given) ``|tr G| > rtol tr(ref)``: a Gamma* that is zero up to round-off
    relative to Gamma is "Gamma* = 0" of Eq. (4.45), whatever its round-off pattern."""
    if ref is not None:
        d = G.shape[0]
        tg = 0.0
        tr = 0.0
        for p in range(d):
            tg += G[p, p]
            tr += abs(ref[p, p])
        if not abs(tg) > rtol * tr:
            return False
    if _rows.is_well_conditioned_spd(G, rtol):
        return True
    return _rows.is_well_conditioned_spd(-G, rtol)


@numba.njit(cache=True, error_model="numpy")
def _rel_det(G, ref):
    """|det G| relative to (tr|ref| / n)^n: ~0 where G is (numerically) singular."""
    d = G.shape[0]
    tr = 0.0
    for p in range(d):
        tr += abs(ref[p, p])
    if tr == 0.0:
        return 0.0
    if d == 1:
        det = G[0, 0]
    elif d == 2:
        det = G[0, 0] * G[1, 1] - G[0, 1] * G[1, 0]
    else:
        det = (G[0, 0] * (G[1, 1] * G[2, 2] - G[1, 2] * G[2, 1])
               - G[0, 1] * (G[1, 0] * G[2, 2] - G[1, 2] * G[2, 0])
               + G[0, 2] * (G[1, 0] * G[2, 1] - G[1, 1] * G[2, 0]))
    return abs(det) / (tr / d) ** d


@numba.njit(cache=True, error_model="numpy", inline="always")
def write_columns(I, a, n, o, indices, gidx, out_cols):
    """Columns of row I (neighbours are sorted by global index; the diagonal goes in place).
    Returns the position of the diagonal in the row."""
    gI = gidx[I]
    pos = 0
    while pos < n and gidx[indices[a + pos]] < gI:
        pos += 1
    for k in range(pos):
        out_cols[o + k] = gidx[indices[a + k]]
    out_cols[o + pos] = gI
    for k in range(pos, n):
        out_cols[o + k + 1] = gidx[indices[a + k]]
    return pos


@numba.njit(cache=True, error_model="numpy")
def assemble_rows_fused(n_owned, x, V, h, m, gidx, indptr, indices, kid, sigma, gdef, scheme, mean,
                        row_kind, normal, keep_nt, norm, out_indptr, out_cols, out_vals, status,
                        fallback, scale_out):
    """Rows of all owned particles (diagonal included, columns sorted by global index).

    The moments are summed in one pass and the corrected gradients are never formed:
    ``K . g*_J = (C^T K) . g_J`` and ``n . C g_J = (C^T n) . g_J``.
    ``status[I]``: 0 ok, 1 isolated, 2 singular correction matrix, 3 singular Gamma, 4 zero row;
    ``fallback[I]``: 1 where Eq. (4.45) fell back from Gamma* to Gamma; ``scale_out[I]``: the row's
    normalisation factor."""
    dim = x.shape[1]
    maxdeg = 0
    for I in range(n_owned):
        maxdeg = max(maxdeg, indptr[I + 1] - indptr[I])
    dx = np.zeros((maxdeg, dim))
    r = np.zeros(maxdeg)
    w = np.zeros(maxdeg)
    g = np.zeros((maxdeg, dim))
    b = np.zeros(maxdeg)
    A = np.zeros((dim, dim))
    At = np.zeros((dim, dim))
    C = np.zeros((dim, dim))
    Gam = np.zeros((dim, dim))
    Gs = np.zeros((dim, dim))
    inv = np.zeros((dim, dim))
    Nv = np.zeros(dim)
    Nt = np.zeros(dim)
    xi = np.zeros(dim)
    for I in range(n_owned):
        a = indptr[I]
        n = indptr[I + 1] - a
        o = out_indptr[I]
        pos = write_columns(I, a, n, o, indices, gidx, out_cols)
        status[I] = 0
        fallback[I] = 0
        scale_out[I] = 1.0
        kind = row_kind[I]
        if kind == ROW_DIRICHLET or n == 0:
            if n == 0 and kind != ROW_DIRICHLET:
                status[I] = _rows.ROW_ISOLATED
            for k in range(n + 1):
                out_vals[o + k] = 0.0
            out_vals[o + pos] = 1.0
            continue
        _rows.row_gradients(I, x, V, h, indptr, indices, kid, sigma, gdef, dx, r, w, g)
        for p in range(dim):
            Nv[p] = 0.0
            Nt[p] = 0.0
            xi[p] = 0.0
            for q in range(dim):
                A[p, q] = 0.0
                Gam[p, q] = 0.0
        for k in range(n):  # one pass: A (2.37), N (4.30), N~ (4.42), Gamma (4.32)
            vj = V[indices[a + k]]
            dg = 0.0
            for p in range(dim):
                dg += dx[k, p] * g[k, p]
            bk = dg / (r[k] * r[k])
            b[k] = bk
            for p in range(dim):
                vdp = vj * dx[k, p]
                Nv[p] += vj * g[k, p]
                Nt[p] += vdp * bk
                for q in range(dim):
                    A[p, q] += vdp * g[k, q]
                    Gam[p, q] += vdp * bk * dx[k, q]
        need_c = kind == ROW_NEUMANN or scheme != BROOKSHAW
        if need_c:
            for p in range(dim):
                for q in range(dim):
                    At[p, q] = A[q, p]
            tr = 0.0
            for p in range(dim):
                tr += abs(A[p, p])
            det = _rows.inv_small(At, C)  # C = A^{-T}
            if not abs(det) > 1e-10 * (tr / dim) ** dim:
                status[I] = _rows.ROW_SINGULAR_C
                for k in range(n + 1):
                    out_vals[o + k] = 0.0
                out_vals[o + pos] = 1.0
                continue
        if kind == ROW_NEUMANN:  # Eq. (4.85) / h_I:  c_J = m_I V_J (C^T n) . g_J / h_I
            for q in range(dim):
                s_ = 0.0
                for p in range(dim):
                    s_ += C[p, q] * normal[I, p]
                xi[q] = s_
            diag = 0.0
            for k in range(n):
                J = indices[a + k]
                c = 0.0
                for q in range(dim):
                    c += xi[q] * g[k, q]
                c *= m[I] * V[J] / h[I]
                kk = k if k < pos else k + 1
                out_vals[o + kk] = c
                diag -= c
            out_vals[o + pos] = diag
            continue
        s = 1.0
        if scheme == BROOKSHAW_CORRECTED:
            if norm == NORM_INVERSE_TRACE:
                s = _trace_inv(Gam, inv, norm) / dim
            else:
                s = (C[0, 0] + (C[1, 1] if dim > 1 else 0.0) + (C[2, 2] if dim > 2 else 0.0)) / dim  # (4.28)
        elif scheme == SCHWAIGER:
            t = _trace_inv(Gam, inv, norm)  # Eq. (4.29)
            if not (t > 0.0):
                status[I] = _rows.ROW_SINGULAR_GAMMA
            s = t / dim
            for q in range(dim):  # xi = C^T N, Eq. (4.30)
                s_ = 0.0
                for p in range(dim):
                    s_ += C[p, q] * Nv[p]
                xi[q] = s_
        elif scheme == MSPH:
            for q in range(dim):  # xi = C^T N~, Eq. (4.42)
                s_ = 0.0
                for p in range(dim):
                    s_ += C[p, q] * Nt[p]
                xi[q] = s_
            for p in range(dim):  # Eq. (4.46): Gamma* = Gamma - sum_J V_J dx dx^T (xi . g_J)
                for q in range(dim):
                    Gs[p, q] = Gam[p, q]
            for k in range(n):
                vj = V[indices[a + k]]
                ng = 0.0
                for q in range(dim):
                    ng += xi[q] * g[k, q]
                ng *= vj
                for p in range(dim):
                    for q in range(dim):
                        Gs[p, q] -= ng * dx[k, p] * dx[k, q]
            if _definite(Gs, GAMMA_STAR_RTOL, Gam):  # Eq. (4.45)
                s = _trace_inv(Gs, inv, norm) / dim
            else:
                fallback[I] = 1
                t = _trace_inv(Gam, inv, norm)
                if not (t > 0.0):
                    status[I] = _rows.ROW_SINGULAR_GAMMA
                s = t / dim
                if not keep_nt:
                    for q in range(dim):
                        xi[q] = 0.0
        scale_out[I] = s
        diag = 0.0
        mi = m[I]
        tmax = 0.0
        bmax = 0.0
        for k in range(n):
            J = indices[a + k]
            mj = m[J]
            if mean == MEAN_SUM:
                mob = mi + mj  # Eq. (4.16)
            else:
                mob = 4.0 * mi * mj / (mi + mj) if mi + mj > 0.0 else 0.0  # 2x Eq. (4.64)
            kg = 0.0
            for q in range(dim):
                kg += xi[q] * g[k, q]
            tij = s * mob * V[J] * (b[k] - kg)  # Eqs. (4.14), (4.29), (4.44), (4.88)
            kk = k if k < pos else k + 1
            out_vals[o + kk] = -tij
            diag += tij
            tmax = max(tmax, abs(tij))
            bmax = max(bmax, abs(s * mob * V[J] * b[k]))
        out_vals[o + pos] = diag
        if not tmax > 1e-12 * bmax:
            # linear consistency leaves no freedom on this stencil (e.g. a lattice corner with only
            # its two edge neighbours, f < 0.71): the row is identically zero
            status[I] = ROW_ZERO
            for k in range(n + 1):
                out_vals[o + k] = 0.0


@numba.njit(cache=True, error_model="numpy")
def assemble_rows_radial(n_owned, x, V, h, m, gidx, indptr, indices, kid, sigma, scheme, mean,
                         row_kind, normal, keep_nt, norm, out_indptr, out_cols, out_vals, status,
                         fallback, scale_out):
    """:func:`assemble_rows_fused` for the standard gradient (2.31), which is radial:
    ``g_J = c_J dx_J`` with ``c_J = -W'(r)/r``, so ``b_J = c_J``, ``A = Gamma`` (Proposition 4.3),
    ``N = N~`` (Lemma 4.2) and ``xi . g_J = c_J (xi . dx_J)``; three passes of scalar work per row."""
    dim = x.shape[1]
    maxdeg = 0
    for I in range(n_owned):
        maxdeg = max(maxdeg, indptr[I + 1] - indptr[I])
    dx = np.zeros((maxdeg, dim))
    cc = np.zeros(maxdeg)
    Gam = np.zeros((dim, dim))
    Gs = np.zeros((dim, dim))
    C = np.zeros((dim, dim))
    inv = np.zeros((dim, dim))
    Nv = np.zeros(dim)
    xi = np.zeros(dim)
    for I in range(n_owned):
        a = indptr[I]
        n = indptr[I + 1] - a
        o = out_indptr[I]
        pos = write_columns(I, a, n, o, indices, gidx, out_cols)
        status[I] = 0
        fallback[I] = 0
        scale_out[I] = 1.0
        kind = row_kind[I]
        if kind == ROW_DIRICHLET or n == 0:
            if n == 0 and kind != ROW_DIRICHLET:
                status[I] = _rows.ROW_ISOLATED
            for k in range(n + 1):
                out_vals[o + k] = 0.0
            out_vals[o + pos] = 1.0
            continue
        for p in range(dim):
            Nv[p] = 0.0
            xi[p] = 0.0
            for q in range(dim):
                Gam[p, q] = 0.0
        hi = h[I]
        for k in range(n):  # pass 1: dx, c = -W'/r (Eq. (2.31)), N (4.30) and Gamma (4.32)
            J = indices[a + k]
            rr = 0.0
            for p in range(dim):
                d = x[J, p] - x[I, p]
                dx[k, p] = d
                rr += d * d
            rr = np.sqrt(rr)
            hij = 0.5 * (hi + h[J])
            hd = hij if dim == 1 else (hij * hij if dim == 2 else hij * hij * hij)
            c = -sigma / (hd * hij) * kernel_dw(kid, dim, rr / hij) / rr
            cc[k] = c
            vc = V[J] * c
            for p in range(dim):
                Nv[p] += vc * dx[k, p]
                for q in range(p, dim):
                    Gam[p, q] += vc * dx[k, p] * dx[k, q]
        for p in range(dim):
            for q in range(p):
                Gam[p, q] = Gam[q, p]
        need_c = kind == ROW_NEUMANN or scheme != BROOKSHAW
        if need_c:
            tr = 0.0
            for p in range(dim):
                tr += Gam[p, p]
            det = _rows.inv_small(Gam, C)  # C = Gamma^-1 (symmetric)
            if not abs(det) > 1e-10 * (tr / dim) ** dim:
                status[I] = _rows.ROW_SINGULAR_C
                for k in range(n + 1):
                    out_vals[o + k] = 0.0
                out_vals[o + pos] = 1.0
                continue
        if kind == ROW_NEUMANN:  # Eq. (4.85) / h_I: c_J = m_I V_J c_J (C n) . dx_J / h_I
            for q in range(dim):
                s_ = 0.0
                for p in range(dim):
                    s_ += C[q, p] * normal[I, p]
                xi[q] = s_
            diag = 0.0
            for k in range(n):
                J = indices[a + k]
                e = 0.0
                for q in range(dim):
                    e += xi[q] * dx[k, q]
                v = m[I] * V[J] * cc[k] * e / h[I]
                kk = k if k < pos else k + 1
                out_vals[o + kk] = v
                diag -= v
            out_vals[o + pos] = diag
            continue
        s = 1.0
        if scheme == BROOKSHAW_CORRECTED:
            if norm == NORM_INVERSE_TRACE:
                s = _trace_inv(Gam, inv, norm) / dim
            else:
                s = (C[0, 0] + (C[1, 1] if dim > 1 else 0.0) + (C[2, 2] if dim > 2 else 0.0)) / dim
        elif scheme == SCHWAIGER or scheme == MSPH:
            for q in range(dim):  # xi = C^T N = C N~
                s_ = 0.0
                for p in range(dim):
                    s_ += C[q, p] * Nv[p]
                xi[q] = s_
            if scheme == SCHWAIGER:
                t = _trace_inv(Gam, inv, norm)
                if not (t > 0.0):
                    status[I] = _rows.ROW_SINGULAR_GAMMA
                s = t / dim
            else:
                for p in range(dim):
                    for q in range(dim):
                        Gs[p, q] = Gam[p, q]
                for k in range(n):  # pass 2: Gamma* (4.46)
                    e = 0.0
                    for q in range(dim):
                        e += xi[q] * dx[k, q]
                    e *= V[indices[a + k]] * cc[k]
                    for p in range(dim):
                        for q in range(p, dim):
                            Gs[p, q] -= e * dx[k, p] * dx[k, q]
                for p in range(dim):
                    for q in range(p):
                        Gs[p, q] = Gs[q, p]
                if _definite(Gs, GAMMA_STAR_RTOL, Gam):  # Eq. (4.45)
                    s = _trace_inv(Gs, inv, norm) / dim
                else:
                    fallback[I] = 1
                    t = _trace_inv(Gam, inv, norm)
                    if not (t > 0.0):
                        status[I] = _rows.ROW_SINGULAR_GAMMA
                    s = t / dim
                    if not keep_nt:
                        for q in range(dim):
                            xi[q] = 0.0
        scale_out[I] = s
        diag = 0.0
        mi = m[I]
        tmax = 0.0
        bmax = 0.0
        for k in range(n):  # pass 3: T_IJ = s mob V_J c_J (1 - xi . dx_J), Eq. (4.89)
            J = indices[a + k]
            mj = m[J]
            if mean == MEAN_SUM:
                mob = mi + mj
            else:
                mob = 4.0 * mi * mj / (mi + mj) if mi + mj > 0.0 else 0.0
            e = 0.0
            for q in range(dim):
                e += xi[q] * dx[k, q]
            base = s * mob * V[J] * cc[k]
            tij = base * (1.0 - e)
            kk = k if k < pos else k + 1
            out_vals[o + kk] = -tij
            diag += tij
            tmax = max(tmax, abs(tij))
            bmax = max(bmax, abs(base))
        out_vals[o + pos] = diag
        if not tmax > 1e-12 * bmax:
            status[I] = ROW_ZERO
            for k in range(n + 1):
                out_vals[o + k] = 0.0
