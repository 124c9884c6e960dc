"""JIT-compiled row assembly of the isotropic meshless operators (see :mod:`.isotropic`).

:func:`assemble_rows_fused` serves every gradient definition; :func:`assemble_rows_radial` is the
lean path for the radial definition (2.31) and gives the same rows (checked to 1e-11 when it was
written, and by the operator tests through the public API)."""

from __future__ import annotations

import numba
import numpy as np

from ..cloud.neighbours import gather_row, row_search_workspace
from ..kernels import rows as _rows
from ..kernels.splines import kernel_dw_over_z

BROOKSHAW, BROOKSHAW_CORRECTED, SCHWAIGER, MSPH = 0, 1, 2, 3
MEAN_SUM, MEAN_HARMONIC = 0, 1
ROW_SCHEME, ROW_DIRICHLET, ROW_NEUMANN = 0, 1, 2
GAMMA_STAR_RTOL = 0.05
#: LLVM flags for the row kernels: contraction into FMAs, reassociation of the moment sums and
#: reciprocal division; NaN/inf semantics are kept (the status checks rely on them)
FASTMATH = {"contract", "reassoc", "arcp"}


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


@numba.njit(cache=True, error_model="numpy", inline="always")
def _sym3(M, dim, s00, s01, s02, s11, s12, s22):
    """Fill the leading ``dim x dim`` block of a symmetric matrix from its upper triangle."""
    M[0, 0] = s00
    if dim > 1:
        M[0, 1] = s01
        M[1, 0] = s01
        M[1, 1] = s11
    if dim > 2:
        M[0, 2] = s02
        M[2, 0] = s02
        M[1, 2] = s12
        M[2, 1] = s12
        M[2, 2] = s22


@numba.njit(cache=True, error_model="numpy", inline="always")
def split_columns(I, nbr, a, n, n_owned, od, oo, gidx, cols_d, cols_o, dest):
    """Columns of owned row ``I`` in MPIAIJ's split form, neighbours ``nbr[a:a + n]`` sorted by
    global index: owned neighbours (local index < ``n_owned``, whose global indices are the offset
    plus the local one) and the diagonal go to ``cols_d[od:]`` in local numbering, ghosts to
    ``cols_o[oo:]`` in global numbering. ``dest[k]`` is where neighbour ``k``'s value goes
    (``>= 0``: ``vals_d`` position; ``< 0``: ``vals_o[-1 - dest]``). Returns
    ``(diagonal position in vals_d, diagonal-block length, off-diagonal-block length)``."""
    pos = -1
    nd = od
    no = oo
    for k in range(n):
        J = nbr[a + k]
        if J < n_owned:
            if pos < 0 and J > I:
                cols_d[nd] = I
                pos = nd
                nd += 1
            cols_d[nd] = J
            dest[k] = nd
            nd += 1
        else:
            cols_o[no] = gidx[J]
            dest[k] = -1 - no
            no += 1
    if pos < 0:
        cols_d[nd] = I
        pos = nd
        nd += 1
    return pos, nd - od, no - oo


@numba.njit(cache=True, error_model="numpy", inline="always")
def _put(v, d, vals_d, vals_o):
    if d >= 0:
        vals_d[d] = v
    else:
        vals_o[-1 - d] = v


@numba.njit(cache=True, error_model="numpy", inline="always")
def _zero_row(n, pos, diagonal, dest, vals_d, vals_o):
    for k in range(n):
        _put(0.0, dest[k], vals_d, vals_o)
    vals_d[pos] = diagonal


@numba.njit(cache=True, error_model="numpy", fastmath=FASTMATH)
def radial_row(I, nbr, a, n, od, oo, n_owned, x, V, h, m, gidx, kid, sigma, scheme, mean, kind,
               normal, keep_nt, norm, cols_d, vals_d, cols_o, vals_o, dest, dx, cc, Gam, Gs, C, inv,
               Nv, xi):
    """Row ``I`` of :func:`assemble_rows_radial`, its neighbours ``nbr[a:a + n]`` (sorted by global
    index), written in split form (:func:`split_columns`) at offsets ``od`` (diagonal block) and
    ``oo`` (off-diagonal block); returns ``(status, fallback, scale, diagonal-block length,
    off-diagonal-block length)``.

    For the standard gradient (2.31), which is radial: ``g_J = c_J dx_J`` with ``c_J = -W'(r)/r``,
    so ``b_J = c_J``, ``A = Gamma`` (Proposition 4.3), ``N = N~`` (Lemma 4.2) and
    ``xi . g_J = c_J (xi . dx_J)``; three passes of scalar work, the moments in registers (the
    components beyond ``dim`` are zero). ``dx`` is ``(3, >= n)``, the others scratch."""
    dim = x.shape[1]
    pos, nd, no = split_columns(I, nbr, a, n, n_owned, od, oo, gidx, cols_d, cols_o, dest)
    if kind == ROW_DIRICHLET or n == 0:
        _zero_row(n, pos, 1.0, dest, vals_d, vals_o)
        if n == 0 and kind != ROW_DIRICHLET:
            return _rows.ROW_ISOLATED, 0, 1.0, nd, no
        return 0, 0, 1.0, nd, no
    hi = h[I]
    inv_hi = 1.0 / hi
    # c = -W'(r)/r = -sigma / h^(dim+2) * (dw/dz)/z with z = r/h: one division fewer per neighbour
    coef_i = -sigma * inv_hi ** (dim + 2)
    xi0 = x[I, 0]
    xi1 = x[I, 1] if dim > 1 else 0.0
    xi2 = x[I, 2] if dim > 2 else 0.0
    n0 = n1 = n2 = 0.0
    s00 = s01 = s02 = s11 = s12 = s22 = 0.0
    for k in range(n):  # pass 1: dx, c (Eq. (2.31)), N (4.30) and Gamma (4.32)
        J = nbr[a + k]
        d0 = x[J, 0] - xi0
        d1 = x[J, 1] - xi1 if dim > 1 else 0.0
        d2 = x[J, 2] - xi2 if dim > 2 else 0.0
        dx[0, k] = d0
        dx[1, k] = d1
        dx[2, k] = d2
        rr = np.sqrt(d0 * d0 + d1 * d1 + d2 * d2)
        hj = h[J]
        if hj == hi:
            c = coef_i * kernel_dw_over_z(kid, dim, rr * inv_hi)
        else:
            hij = 0.5 * (hi + hj)  # Eq. (2.39)
            c = -sigma / hij ** (dim + 2) * kernel_dw_over_z(kid, dim, rr / hij)
        vc = V[J] * c
        cc[k] = vc  # V_J c_J: what passes 2 and 3 need
        e0 = vc * d0
        e1 = vc * d1
        e2 = vc * d2
        n0 += e0
        n1 += e1
        n2 += e2
        s00 += e0 * d0
        s01 += e0 * d1
        s02 += e0 * d2
        s11 += e1 * d1
        s12 += e1 * d2
        s22 += e2 * d2
    _sym3(Gam, dim, s00, s01, s02, s11, s12, s22)
    Nv[0] = n0
    if dim > 1:
        Nv[1] = n1
    if dim > 2:
        Nv[2] = n2
    if kind == ROW_NEUMANN or scheme != BROOKSHAW:
        tr = s00 + s11 + s22
        det = _rows.inv_small(Gam, C)  # C = Gamma^-1 (symmetric)
        if not abs(det) > 1e-10 * (tr / dim) ** dim:
            _zero_row(n, pos, 1.0, dest, vals_d, vals_o)
            return _rows.ROW_SINGULAR_C, 0, 1.0, nd, no
    for p in range(3):
        xi[p] = 0.0
    if kind == ROW_NEUMANN:  # Eq. (4.85) / h_I: c_J = m_I V_J c_J (C n) . dx_J / h_I
        for q in range(dim):
            s_ = 0.0
            for p in range(dim):
                s_ += C[q, p] * normal[I, p]
            xi[q] = s_
        x0, x1, x2 = xi[0], xi[1], xi[2]
        diag = 0.0
        mh = m[I] * inv_hi
        for k in range(n):
            e = x0 * dx[0, k] + x1 * dx[1, k] + x2 * dx[2, k]
            v = mh * cc[k] * e
            _put(v, dest[k], vals_d, vals_o)
            diag -= v
        vals_d[pos] = diag
        return 0, 0, 1.0, nd, no
    s = 1.0
    status = 0
    fb = 0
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
                status = _rows.ROW_SINGULAR_GAMMA
            s = t / dim
        else:
            x0, x1, x2 = xi[0], xi[1], xi[2]
            for k in range(n):  # pass 2: Gamma* (4.46) = Gamma - sum_J V_J c_J (xi . dx) dx dx^T
                d0 = dx[0, k]
                d1 = dx[1, k]
                d2 = dx[2, k]
                e = (x0 * d0 + x1 * d1 + x2 * d2) * cc[k]
                e0 = e * d0
                e1 = e * d1
                e2 = e * d2
                s00 -= e0 * d0
                s01 -= e0 * d1
                s02 -= e0 * d2
                s11 -= e1 * d1
                s12 -= e1 * d2
                s22 -= e2 * d2
            _sym3(Gs, dim, s00, s01, s02, s11, s12, s22)
            if _definite(Gs, GAMMA_STAR_RTOL, Gam):  # Eq. (4.45)
                s = _trace_inv(Gs, inv, norm) / dim
            else:
                fb = 1
                t = _trace_inv(Gam, inv, norm)
                if not (t > 0.0):
                    status = _rows.ROW_SINGULAR_GAMMA
                s = t / dim
                if not keep_nt:
                    for q in range(3):
                        xi[q] = 0.0
    x0, x1, x2 = xi[0], xi[1], xi[2]
    diag = 0.0
    mi = m[I]
    tmax = 0.0
    bmax = 0.0
    for k in range(n):  # pass 3: T_IJ = s mob V_J c_J (1 - xi . dx_J), Eq. (4.89)
        J = nbr[a + k]
        mj = m[J]
        if mean == MEAN_SUM:
            mob = mi + mj
        else:
            mob = 4.0 * mi * mj / (mi + mj) if mi + mj > 0.0 else 0.0
        e = x0 * dx[0, k] + x1 * dx[1, k] + x2 * dx[2, k]
        base = s * mob * cc[k]
        tij = base * (1.0 - e)
        _put(-tij, dest[k], vals_d, vals_o)
        diag += tij
        tmax = max(tmax, abs(tij))
        bmax = max(bmax, abs(base))
    vals_d[pos] = diag
    if not tmax > 1e-12 * bmax:
        _zero_row(n, pos, 0.0, dest, vals_d, vals_o)
        return ROW_ZERO, fb, s, nd, no
    return status, fb, s, nd, no


@numba.njit(cache=True, error_model="numpy")
def _radial_scratch(cap, dim):
    return (np.zeros((3, cap)), np.zeros(cap), np.zeros((dim, dim)), np.zeros((dim, dim)),
            np.zeros((dim, dim)), np.zeros((dim, dim)), np.zeros(dim), np.zeros(3),
            np.zeros(cap, np.int64))


@numba.njit(cache=True, error_model="numpy")
def assemble_rows_radial(n_owned, x, V, h, m, gidx, indptr, indices, kid, sigma, scheme, mean,
                         row_kind, normal, keep_nt, norm, indptr_d, cols_d, vals_d, indptr_o,
                         cols_o, vals_o, status, fallback, scale_out):
    """:func:`assemble_rows_fused` for the standard gradient (2.31) on precomputed neighbour lists,
    rows by :func:`radial_row` in split form (the arrays must hold every row: ``cols_d`` the
    pairs to owned particles plus the diagonals, ``cols_o`` the pairs to ghosts)."""
    dim = x.shape[1]
    maxdeg = 1
    for I in range(n_owned):
        maxdeg = max(maxdeg, indptr[I + 1] - indptr[I])
    dx, cc, Gam, Gs, C, inv, Nv, xi, dest = _radial_scratch(maxdeg, dim)
    od = 0
    oo = 0
    indptr_d[0] = 0
    indptr_o[0] = 0
    for I in range(n_owned):
        a = indptr[I]
        st, fb, s, nd, no = radial_row(I, indices, a, indptr[I + 1] - a, od, oo, n_owned, x, V, h, m,
                                       gidx, kid, sigma, scheme, mean, row_kind[I], normal, keep_nt,
                                       norm, cols_d, vals_d, cols_o, vals_o, dest, dx, cc, Gam, Gs, C,
                                       inv, Nv, xi)
        status[I] = st
        fallback[I] = fb
        scale_out[I] = s
        od += nd
        oo += no
        indptr_d[I + 1] = od
        indptr_o[I + 1] = oo


@numba.njit(cache=True, error_model="numpy")
def assemble_rows_radial_cells(I0, od0, oo0, n_owned, x, V, h, m, gidx, support, dup_tol, kid, sigma,
                               scheme, mean, row_kind, normal, keep_nt, norm, cells, indptr_d,
                               cols_d, vals_d, indptr_o, cols_o, vals_o, status, fallback,
                               scale_out):
    """:func:`assemble_rows_radial` with the neighbour search fused in: each row's neighbours come
    from the cell list ``cells`` (:func:`~meshless_plugin.cloud.neighbours.build_cells`) into a
    small buffer and are never stored, so the only large arrays are the matrix' own.

    Starts at row ``I0`` with block offsets ``od0``, ``oo0``; stops before a row that does not fit
    in ``cols_d`` / ``cols_o``. Returns ``(next row, its offsets od, oo, first duplicate pair
    (i, j) or (-1, -1))``."""
    dim = x.shape[1]
    lo, nc, cs, start, pts, maxocc = cells
    ws = row_search_workspace(dim, maxocc)
    buf = ws[0]
    dx, cc, Gam, Gs, C, inv, Nv, xi, dest = _radial_scratch(buf.size, dim)
    cap_d = cols_d.size
    cap_o = cols_o.size
    od = od0
    oo = oo0
    dup_i = -1
    dup_j = -1
    if I0 == 0:
        indptr_d[0] = 0
        indptr_o[0] = 0
    for I in range(I0, n_owned):
        n, dup = gather_row(I, x, h, gidx, support, dup_tol, lo, nc, cs, start, pts, ws)
        if dup >= 0 and dup_i < 0:
            dup_i = I
            dup_j = dup
        if od + n + 1 > cap_d or oo + n > cap_o:
            return I, od, oo, dup_i, dup_j
        st, fb, s, nd, no = radial_row(I, buf, 0, n, od, oo, n_owned, x, V, h, m, gidx, kid, sigma,
                                       scheme, mean, row_kind[I], normal, keep_nt, norm, cols_d,
                                       vals_d, cols_o, vals_o, dest, dx, cc, Gam, Gs, C, inv, Nv, xi)
        status[I] = st
        fallback[I] = fb
        scale_out[I] = s
        od += nd
        oo += no
        indptr_d[I + 1] = od
        indptr_o[I + 1] = oo
    return n_owned, od, oo, dup_i, dup_j
