"""The interior-point iteration of the structured solver (:mod:`rrr_pin.redundancy.riccati`),
compiled (:mod:`rrr_pin.redundancy._compiled`): :func:`ipm` and its parts (the
inequality rows' products and rank-one terms, the bounds' terms, the corrector), the
list of the bounds kept (:func:`bound_list`), and the rows' products the checks use
(:func:`row_products`, :func:`row_transpose`, :func:`paired_rows`)."""

from __future__ import annotations

import numpy as np

from ._compiled_base import B1, F1, F2, F3, I1, _inlined, _inner, _jit, b1, f8, i8
from ._compiled_factor import backward, factor, forward, rest_multipliers

__all__ = [
    "bound_list",
    "bound_terms",
    "corrector_terms",
    "gtv",
    "gz",
    "ipm",
    "paired_rows",
    "rank1_terms",
    "row_product",
    "row_products",
    "row_transpose",
]

#: SHA-256 of the kernels' modules whose kernels this module's cached ones inline
#: (:func:`ipm`: the Riccati recursions). numba's cache checks the time stamp of a
#: kernel's own file only (a documented limit: changes to functions of another file are
#: not detected), so a change to one of those files has to change this one too, or the
#: cached ipm would keep the old code: scripts/generate_factor.py rewrites these
#: digests, tests/test_compiled.py checks them.
INLINED_DIGESTS = {
    "_compiled_factor.py": "f73738e63688d6a699a9b9de751f8f6f4f32c0360bda825e7fb4bd1de91db5c8",
    "_compiled_factor_sizes.py": "c61239995a9416d2143aaf09abe15e91c4bba220bb20a1a8ae7206bf44323782",
}


@_inner
def gz(g, g_row, c, z, t, out, paired, nw):
    """out_r = g_r . z_k(r) + c_r t over rows of nw = g.shape[1] variables (passed, so
    that a caller's constant width unrolls the loops). (``paired``: see
    :func:`rank1_terms`; the products of a pair's rows differ in sign only, so they are
    formed once.)"""
    if paired:
        for r in range(0, g.shape[0], 2):
            k = g_row[r]
            acc = c[r] * t
            acc2 = acc
            for i in range(nw):
                p = g[r, i] * z[k, i]
                acc += p
                acc2 -= p
            out[r] = acc
            out[r + 1] = acc2
        return
    for r in range(g.shape[0]):
        k = g_row[r]
        acc = c[r] * t
        for i in range(nw):
            acc += g[r, i] * z[k, i]
        out[r] = acc


@_inner
def gtv(g, g_row, c, v, out, paired, nw):
    """out (n, nw) += sum_r v_r g_r on row k(r); returns sum_r v_r c_r (t's part).
    (``paired``, ``nw``: as in :func:`gz`.)"""
    acc_t = 0.0
    if paired:
        for r in range(0, g.shape[0], 2):
            k = g_row[r]
            v0 = v[r]
            v1 = v[r + 1]
            for i in range(nw):
                gi = g[r, i]
                out[k, i] = out[k, i] + v0 * gi - v1 * gi
            acc_t += v0 * c[r]
            acc_t += v1 * c[r]
        return acc_t
    for r in range(g.shape[0]):
        k = g_row[r]
        for i in range(nw):
            out[k, i] += v[r] * g[r, i]
        acc_t += v[r] * c[r]
    return acc_t


@_inner
def rank1_terms(g, g_row, c, sig_g, t_col, paired, Q, C, touched, nw):
    """Q += sum_r sig_g_r g_r g_r' per row, C = 0 but C[k, :, t_col] = sum_r sig_g_r c_r
    g_r (t's coupling); returns the t-t term sum_r sig_g_r c_r^2 (the rows' part of the
    Newton matrix; its block diagonal Q0 + diag(sigma) is written by :func:`ipm`).
    ``paired``: rows 2c and 2c + 1 are g and -g with one c (the epigraph's two sides of
    one torque), summed as one rank-1 term. The rank-1 terms fill the upper triangles,
    mirrored at the end. (touched: the rows with rank-1 terms; nw = Q.shape[1], as in
    :func:`gz`.)"""
    n, nv = Q.shape[0], nw
    C[:, :, :] = 0.0
    dtt = 0.0
    step = 2 if paired else 1
    for r in range(0, g.shape[0], step):
        k = g_row[r]
        if paired:
            s = sig_g[r] + sig_g[r + 1]
            sc = c[r] * (sig_g[r] - sig_g[r + 1])  # (g_{r+1} = -g_r)
        else:
            s = sig_g[r]
            sc = s * c[r]
        for i in range(nv):
            gi = s * g[r, i]
            if gi != 0.0:
                for j in range(i, nv):
                    Q[k, i, j] += gi * g[r, j]
        if t_col >= 0:
            for i in range(nv):
                C[k, i, t_col] += sc * g[r, i]
            dtt += s * c[r] * c[r]
    for k in range(n):
        if touched[k]:
            for i in range(nv):
                for j in range(i):
                    Q[k, i, j] = Q[k, j, i]
    return dtt


@_inner
def row_product(Q0, zs, k, touched, Qe, Qz):
    """Qz = Q0[k] zs[k], and Q0[k] copied into Qe[k] where ``touched``: :func:`ipm`'s
    product of any size (the 3-RRR's 9 variables are unrolled there, the same sums in
    the same order)."""
    nw = Q0.shape[1]
    for a in range(nw):
        acc = 0.0
        for j in range(nw):
            qaj = Q0[k, a, j]
            acc += qaj * zs[k, j]
            if touched:
                Qe[k, a, j] = qaj
        Qz[a] = acc


@_inner
def bound_terms(b0, b1, zi, upd, keep, a_p, a_d, bounds):
    """:func:`ipm`'s main pass over one variable's bounds b0 .. b1 - 1 at its value zi
    (``bounds``: the list's sides and values and the kernel's arrays per bound): applies
    the last step to their slacks and multipliers (``upd``; saving the multipliers first
    where ``keep``), stores their slack inverses and residuals, and returns (w, zeta,
    1 / w, residual, v) of the lower bound, then of the upper one (0 where there is
    none), v = (zeta r - w zeta) / w."""
    b_low, b_val, w_b, ze_b, dw_b, dze_b, iw_b, r_b, best_b = bounds
    wl = zl = il = rl = vl = 0.0
    wu = zu = iu = ru = vu = 0.0
    for b in range(b0, b1):
        wb = w_b[b]
        zb = ze_b[b]
        if upd:
            if keep:
                best_b[b] = zb
            wb += a_p * dw_b[b]
            zb += a_d * dze_b[b]
            w_b[b] = wb
            ze_b[b] = zb
        ib = 1.0 / wb
        iw_b[b] = ib
        if b_low[b]:
            rl = -zi + wb + b_val[b]
            r_b[b] = rl
            wl, zl, il = wb, zb, ib
            vl = (zl * rl - wl * zl) * il
        else:
            ru = zi + wb - b_val[b]
            r_b[b] = ru
            wu, zu, iu = wb, zb, ib
            vu = (zu * ru - wu * zu) * iu
    return wl, zl, il, rl, vl, wu, zu, iu, ru, vu


@_inner
def corrector_terms(b0, b1, sigma_mu, b_low, w_b, ze_b, a_b, r_b, iw_b):
    """The corrector's v = (zeta r - r_c) / w of one variable's bounds b0 .. b1 - 1,
    r_c = w zeta + affine product - sigma mu: (lower, upper), 0 where there is none."""
    vl = vu = 0.0
    for b in range(b0, b1):
        rc = w_b[b] * ze_b[b] + a_b[b] - sigma_mu
        v = (ze_b[b] * r_b[b] - rc) * iw_b[b]
        if b_low[b]:
            vl = v
        else:
            vu = v
    return vl, vu


@_inlined
def _ipm(
    Q0,
    q,
    b_var,
    b_low,
    b_val,
    b_start,
    g,
    g_row,
    c,
    h,
    alpha,
    beta,
    first,
    Gn,
    elim,
    T3,
    T2,
    Winv,
    t_col,
    paired,
    free,
    z,
    settings,
    warm,
    ze_b0,
    ze_g0,
    y0,
    nw,
):
    """:func:`ipm` on rows of ``nw`` variables (its caller's constant, or the blocks'
    width); inlined into :func:`ipm` at each call, so that a constant width is one.
    ``settings``: (max_iter, eps_p, eps_d, eps_g, tau, floor, zeta0) in one tuple (a call
    of more than 30 arguments compiles to a call with ``*args``, which numba does not
    inline)."""
    max_iter, eps_p, eps_d, eps_g, tau, floor, zeta0 = settings
    n = Q0.shape[0]
    ns = nw // 3
    nx = 2 * ns
    nz = nw * n
    nv = z.shape[0]
    peak = t_col >= 0
    mp = Gn.shape[1]
    mg = h.shape[0]
    mb = b_var.shape[0]
    zs = z[:nz].reshape(n, nw)
    m_all = mb + mg
    # the bounds' slacks, multipliers, residuals, slack inverses, steps, affine products
    w_b = np.zeros(mb)
    ze_b = np.zeros(mb)
    for b in range(mb):
        i = b_var[b]
        bv = b_val[b]
        if b_low[b]:
            w_b[b] = max(z[i] - bv, floor * max(1.0, abs(bv)))
        else:
            w_b[b] = max(bv - z[i], floor * max(1.0, abs(bv)))
        ze_b[b] = max(zeta0, ze_b0[b]) if warm else zeta0
    tz = z[nz] if peak else 0.0
    Gz = np.zeros(mg)
    gz(g, g_row, c, zs, tz, Gz, paired, nw)
    w_g = np.zeros(mg)
    ze_g = np.full(mg, zeta0)
    for r in range(mg):
        w_g[r] = max(h[r] - Gz[r], floor * max(1.0, abs(h[r])))
        if warm:
            ze_g[r] = max(zeta0, ze_g0[r])
    y = np.zeros((n - 1, nx))
    if warm:
        y[:, :] = y0
    y_new = np.zeros((n - 1, nx))
    # work arrays
    L = np.zeros((n, ns, ns))
    K = np.zeros((n, ns, nx))
    M = np.zeros((n, ns, mp))
    Pm = np.zeros((n + 1, nx, nx))
    Gam = np.zeros((n + 1, nx, mp))
    Psi = np.zeros((mp, mp))
    Zw = np.zeros((nw, mp))
    Qe = Q0.copy()  # (the rows without rank-1 terms keep Q0's off-diagonal entries)
    Ce = np.zeros((n, nw, mp))
    touched = np.zeros(n, np.bool_)  # the rows with rank-1 terms
    for r in range(mg):
        touched[g_row[r]] = True
    pv = np.zeros((n + 1, nx))
    kk = np.zeros((n, ns))
    psi = np.zeros(mp)
    pi = np.zeros(mp)
    dz = np.zeros(nv)
    dzs = dz[:nz].reshape(n, nw)
    Qz = np.zeros(nw)
    ayr = np.zeros(nw)
    GT = np.zeros((n, nw))
    r_b = np.zeros(mb)
    r_g = np.zeros(mg)
    r_d0 = np.zeros(nv)
    iw_b = np.zeros(mb)
    iw_g = np.zeros(mg)
    s_g = np.zeros(mg)
    rhs = np.zeros((n, nw))
    v_g = np.zeros(mg)
    dw_b = np.zeros(mb)
    dw_g = np.zeros(mg)
    dze_b = np.zeros(mb)
    dze_g = np.zeros(mg)
    a_b = np.zeros(mb)  # affine products (corrector terms)
    a_g = np.zeros(mg)
    Gd = np.zeros(mg)
    qmax = 0.0
    for i in range(nv):
        qmax = max(qmax, abs(q[i]))
    it = 0
    status = 1
    best_merit = np.inf
    best_it = 0
    best_z = z.copy()
    best_y = y.copy()
    best_b = ze_b.copy()
    bounds = (b_low, b_val, w_b, ze_b, dw_b, dze_b, iw_b, r_b, best_b)  # (bound_terms)
    best_g = ze_g.copy()
    a_p = 0.0  # the last step's lengths, applied at the top of the next iteration
    a_d = 0.0
    for it in range(1, max_iter + 1):
        upd = it > 1
        # the best iterate so far is kept (returned if the iterations end unconverged):
        # where that is the last one, it is saved here before the step is applied
        keep = upd and best_it == it - 1
        if upd:
            for r in range(mg):
                if keep:
                    best_g[r] = ze_g[r]
                w_g[r] += a_p * dw_g[r]
                ze_g[r] += a_d * dze_g[r]
            for k in range(n - 1):
                for a in range(nx):
                    if keep:
                        best_y[k, a] = y[k, a]
                    y[k, a] += a_d * (y_new[k, a] - y[k, a])
        if mg > 0:
            GT[:, :] = 0.0
        gt = gtv(g, g_row, c, ze_g, GT, paired, nw)
        primal = 0.0
        dual = 0.0
        gap = 0.0
        pzmax = 0.0
        # r_c = w zeta (+ affine products - sigma mu); v = (zeta r_w - r_c) / w
        for k in range(n):
            if upd:
                for j in range(nw):
                    if keep:
                        best_z[nw * k + j] = zs[k, j]
                    zs[k, j] += a_p * dz[nw * k + j]
            # Q0 z, and the Newton matrix's block diagonal Q0 + diag(sigma) (the rows
            # without rank-1 terms keep Q0's off-diagonal entries from the start); the
            # 3-RRR's 9 variables unrolled (the same sums in the same order as the loop)
            if nw == 9:
                z0, z1, z2, z3, z4 = zs[k, 0], zs[k, 1], zs[k, 2], zs[k, 3], zs[k, 4]
                z5, z6, z7, z8 = zs[k, 5], zs[k, 6], zs[k, 7], zs[k, 8]
                for a in range(9):
                    q0, q1, q2 = Q0[k, a, 0], Q0[k, a, 1], Q0[k, a, 2]
                    q3, q4, q5 = Q0[k, a, 3], Q0[k, a, 4], Q0[k, a, 5]
                    q6, q7, q8 = Q0[k, a, 6], Q0[k, a, 7], Q0[k, a, 8]
                    acc = 0.0 + q0 * z0 + q1 * z1 + q2 * z2 + q3 * z3 + q4 * z4
                    Qz[a] = acc + q5 * z5 + q6 * z6 + q7 * z7 + q8 * z8
                    if touched[k]:
                        Qe[k, a, 0] = q0
                        Qe[k, a, 1] = q1
                        Qe[k, a, 2] = q2
                        Qe[k, a, 3] = q3
                        Qe[k, a, 4] = q4
                        Qe[k, a, 5] = q5
                        Qe[k, a, 6] = q6
                        Qe[k, a, 7] = q7
                        Qe[k, a, 8] = q8
            else:
                row_product(Q0, zs, k, touched[k], Qe, Qz)
            # A' y on the row's variables, for the dynamics rows x_{k+1} - F z_k
            for j in range(nw):
                ayr[j] = 0.0
            if k >= 1:
                for j in range(nx):
                    ayr[j] += y[k - 1, j]
            if k < n - 1:
                for a in range(3):
                    for i0 in range(ns):
                        ayr[ns * a + i0] -= alpha[a] * y[k, i0] + beta[a] * y[k, ns + i0]
            for j in range(nw):
                i = nw * k + j
                qzj = Qz[j]
                pzmax = max(pzmax, abs(qzj))
                b0, b1 = b_start[i], b_start[i + 1]
                if b0 == b1:
                    # no bound: the terms below with the bounds' at 0 (Qe's diagonal
                    # stays Q0's; primal and gap do not move)
                    rd = qzj + q[i] - 0.0 + 0.0 + (GT[k, j] if mg > 0 else 0.0)
                    r_d0[i] = rd
                    if free[i]:
                        dual = max(dual, abs(rd + ayr[j]))
                    rhs[k, j] = rd - 0.0 + 0.0
                    continue
                wl, zl, il, rl, vl, wu, zu, iu, ru, vu = bound_terms(
                    b0, b1, zs[k, j], upd, keep, a_p, a_d, bounds
                )
                primal = max(primal, abs(rl), abs(ru))
                gap += wl * zl + wu * zu
                Qe[k, j, j] = Q0[k, j, j] + (zl * il + zu * iu)
                # the dual residual
                rd = qzj + q[i] - zl + zu + (GT[k, j] if mg > 0 else 0.0)
                r_d0[i] = rd
                if free[i]:
                    dual = max(dual, abs(rd + ayr[j]))
                rhs[k, j] = rd - vl + vu
        sig_t = 0.0
        vl_t = 0.0
        vu_t = 0.0
        if peak:
            i = nz
            if upd:
                if keep:
                    best_z[i] = z[i]
                z[i] += a_p * dz[i]
            wl, zl, il, rl, vl_t, wu, zu, iu, ru, vu_t = bound_terms(
                b_start[i], b_start[i + 1], z[i], upd, keep, a_p, a_d, bounds
            )
            primal = max(primal, abs(rl), abs(ru))
            gap += wl * zl + wu * zu
            sig_t = zl * il + zu * iu
            r_d0[i] = q[i] - zl + zu + gt
            dual = max(dual, abs(r_d0[i]))
        vt = 0.0
        if mg > 0:
            tz = z[nz] if peak else 0.0
            gz(g, g_row, c, zs, tz, Gz, paired, nw)
            for r in range(mg):
                r_g[r] = Gz[r] + w_g[r] - h[r]
                primal = max(primal, abs(r_g[r]))
                gap += w_g[r] * ze_g[r]
                iw_g[r] = 1.0 / w_g[r]
                s_g[r] = ze_g[r] * iw_g[r]
                v_g[r] = (ze_g[r] * r_g[r] - w_g[r] * ze_g[r]) * iw_g[r]
            GT[:, :] = 0.0
            vt = gtv(g, g_row, c, v_g, GT, paired, nw)
            for k in range(n):
                for j in range(nw):
                    rhs[k, j] += GT[k, j]
        mu = gap / m_all
        dual = dual / (1.0 + max(qmax, pzmax))
        merit = max(primal / eps_p, dual / eps_d, gap / eps_g)
        if merit < best_merit:
            best_merit = merit
            best_it = it
        if merit <= 1.0:
            status = 0
            break
        dtt = 0.0
        if mg > 0 or mp > 0:
            dtt = rank1_terms(g, g_row, c, s_g, t_col, paired, Qe, Ce, touched, nw)
        if peak:
            dtt += sig_t
        bad = factor(Qe, Ce, alpha, beta, first, Gn, elim, T3, T2, L, K, M, Pm, Gam, Psi, Zw)
        if bad >= 0:
            status = 2
            break
        if peak:
            Psi[t_col, t_col] += dtt
        sigma_mu = 0.0
        for phase in range(2):
            if phase == 1:
                # the corrector's right-hand side
                for r in range(mg):
                    rc = w_g[r] * ze_g[r] + a_g[r] - sigma_mu
                    v_g[r] = (ze_g[r] * r_g[r] - rc) * iw_g[r]
                if mg > 0:
                    GT[:, :] = 0.0
                vt = gtv(g, g_row, c, v_g, GT, paired, nw)
                for k in range(n):
                    for j in range(nw):
                        i = nw * k + j
                        b0, b1 = b_start[i], b_start[i + 1]
                        if b0 == b1:
                            rhs[k, j] = r_d0[i] - 0.0 + 0.0 + (GT[k, j] if mg > 0 else 0.0)
                            continue
                        vl, vu = corrector_terms(b0, b1, sigma_mu, b_low, w_b, ze_b, a_b, r_b, iw_b)
                        rhs[k, j] = r_d0[i] - vl + vu + (GT[k, j] if mg > 0 else 0.0)
                if peak:
                    i = nz
                    vl_t, vu_t = corrector_terms(
                        b_start[i], b_start[i + 1], sigma_mu, b_low, w_b, ze_b, a_b, r_b, iw_b
                    )
            backward(rhs, alpha, beta, L, K, M, first, elim, T3, T2, pv, kk, psi)
            if peak:
                psi[t_col] += r_d0[nz] - vl_t + vu_t + vt
            if mp > 0:
                pi = np.linalg.solve(Psi, -psi)
            corr = phase == 1  # (the predictor's multipliers y are not needed)
            forward(alpha, beta, K, M, kk, Pm, Gam, pv, pi, first, elim, T3, T2, dzs, y_new, corr)
            if elim and corr:
                rest_multipliers(Qe, rhs, Ce, pi, dzs, Winv, y_new)
            dtz = pi[t_col] if peak else 0.0
            if peak:
                dz[nz] = dtz
            if mg > 0:
                gz(g, g_row, c, dzs, dtz, Gd, paired, nw)
            # the step lengths (the predictor's: also the affine products; the
            # corrector's r_c adds them and - sigma mu)
            a_p = 1.0
            a_d = 1.0
            for b in range(mb):
                wb = w_b[b]
                zb = ze_b[b]
                rc = wb * zb
                if corr:
                    rc = rc + a_b[b] - sigma_mu
                if b_low[b]:
                    dw = -r_b[b] + dz[b_var[b]]
                else:
                    dw = -r_b[b] - dz[b_var[b]]
                dze = (-rc - zb * dw) * iw_b[b]
                dw_b[b] = dw
                dze_b[b] = dze
                if not corr:
                    a_b[b] = dw * dze
                if -dw * a_p > wb:
                    a_p = -wb / dw
                if -dze * a_d > zb:
                    a_d = -zb / dze
            for r in range(mg):
                rc = w_g[r] * ze_g[r]
                if corr:
                    rc = rc + a_g[r] - sigma_mu
                dw = -r_g[r] - Gd[r]
                dze = (-rc - ze_g[r] * dw) * iw_g[r]
                dw_g[r] = dw
                dze_g[r] = dze
                if not corr:
                    a_g[r] = dw * dze
                if -dw * a_p > w_g[r]:
                    a_p = -w_g[r] / dw
                if -dze * a_d > ze_g[r]:
                    a_d = -ze_g[r] / dze
            if phase == 0:
                gap_aff = 0.0
                for b in range(mb):
                    gap_aff += (w_b[b] + a_p * dw_b[b]) * (ze_b[b] + a_d * dze_b[b])
                for r in range(mg):
                    gap_aff += (w_g[r] + a_p * dw_g[r]) * (ze_g[r] + a_d * dze_g[r])
                sigma = (gap_aff / gap) ** 3 if gap > 0.0 else 0.0
                sigma_mu = sigma * mu
        a_p *= tau
        a_d *= tau
    if best_it == it:  # (the last iterate: left in place, not yet stepped from)
        return best_it, status, y, ze_b, ze_g
    z[:] = best_z
    return best_it, status, best_y, best_b, best_g


@_jit(
    F3,
    F1,
    I1,
    B1,
    F1,
    I1,
    F2,
    I1,
    F1,
    F1,
    F1,
    F1,
    i8,
    F2,
    b1,
    F2,
    F2,
    F2,
    i8,
    b1,
    B1,
    F1,
    i8,
    f8,
    f8,
    f8,
    f8,
    f8,
    f8,
    b1,
    F1,
    F1,
    F2,
)
def ipm(
    Q0,
    q,
    b_var,
    b_low,
    b_val,
    b_start,
    g,
    g_row,
    c,
    h,
    alpha,
    beta,
    first,
    Gn,
    elim,
    T3,
    T2,
    Winv,
    t_col,
    paired,
    free,
    z,
    max_iter,
    eps_p,
    eps_d,
    eps_g,
    tau,
    floor,
    zeta0,
    warm,
    ze_b0,
    ze_g0,
    y0,
):
    """Mehrotra predictor-corrector on the stage problem (see riccati.solve).

    ``z`` (nv,) is the start (overwritten by the solution): the rows' variables, then t
    (``t_col`` 0) if there is one. The bounds are a list: bound b is on variable
    ``b_var[b]``, a lower bound ``z >= b_val[b]`` where ``b_low[b]``, else an upper bound
    ``z <= b_val[b]``, sorted by variable and a variable's lower bound first; those of
    variable i are b_start[i] .. b_start[i + 1] - 1 (so a bound left out of the solve
    costs nothing in its loops). Rows ``g_r . z_k(r) + c_r t <= h_r``. Stops when the
    primal residual, the relative dual residual and the total complementarity w . zeta
    are below eps_p, eps_d, eps_g. Returns the best iterate met (z, and (iteration,
    status, y, multipliers of the bounds and of the rows)): status 0 converged, 1
    iteration cap, 2 a Newton system not positive definite.

    ``warm``: start the multipliers from ``ze_b0`` and ``ze_g0`` (floored at ``zeta0``)
    and the dynamics' multipliers from ``y0`` (n - 1, 2 ns) instead of zeta0 and 0 (a
    previous, similar subproblem's solution; the slacks are floored by ``floor`` as in
    a cold start).

    Per iteration the variables are swept twice and the bounds three times besides the
    recursions (measured on the paper run's tracking subproblems, machine otherwise
    idle: 1.07 -> 0.67 ms per iteration against separate loops per quantity, with every
    bound in): one pass per row applies the previous step (saving the iterate first
    where it is the best so far, instead of copying every improving iterate), forms the
    residuals, the slacks' inverses, Q0 z and the diagonal of the Newton matrix (the
    off-diagonal entries of rows without rank-1 terms stay Q0's), and the predictor's
    right-hand side; then the step lengths of each phase (the predictor's with the
    affine products), the predictor's complementarity at its step, and the corrector's
    right-hand side. The predictor's multipliers y are not formed. Each quantity is
    computed by the same operations in the same order as by separate loops over every
    variable with absent bounds at 0, so the iterates are those of that formulation bit
    for bit.

    The sizes come from the blocks: Q0 (n, 3 ns, 3 ns) for ns sliders (the rows'
    (s, sd, u)); the state is (s, sd), 2 ns. The iteration (:func:`_ipm`) is compiled
    once with the 3-RRR's row width 9 as a constant, which unrolls its loops over a row's
    variables, and once for any other width (the same operations in the same order, so
    the same iterates: measured in one process on the paper run's peak subproblems, a
    solve with the width read from the blocks took 1.18 times the constant's)."""
    nw = Q0.shape[1]
    settings = (max_iter, eps_p, eps_d, eps_g, tau, floor, zeta0)
    if nw == 9:
        return _ipm(
            Q0,
            q,
            b_var,
            b_low,
            b_val,
            b_start,
            g,
            g_row,
            c,
            h,
            alpha,
            beta,
            first,
            Gn,
            elim,
            T3,
            T2,
            Winv,
            t_col,
            paired,
            free,
            z,
            settings,
            warm,
            ze_b0,
            ze_g0,
            y0,
            9,
        )
    return _ipm(
        Q0,
        q,
        b_var,
        b_low,
        b_val,
        b_start,
        g,
        g_row,
        c,
        h,
        alpha,
        beta,
        first,
        Gn,
        elim,
        T3,
        T2,
        Winv,
        t_col,
        paired,
        free,
        z,
        settings,
        warm,
        ze_b0,
        ze_g0,
        y0,
        nw,
    )


@_jit(B1, B1, F1, F1, F1, F1)
def bound_list(lo, up, lb, ub, ze_lo, ze_up):
    """:func:`ipm`'s list of the bounds where ``lo`` / ``up`` (per variable): their
    variables, whether each is a lower bound, their values, each variable's start in
    the list (nv + 1), and their multipliers from ``ze_lo`` / ``ze_up`` (empty: none,
    a cold start)."""
    nv = lo.shape[0]
    mb = 0
    for i in range(nv):
        mb += lo[i] + up[i]
    b_var = np.empty(mb, np.int64)
    b_low = np.empty(mb, np.bool_)
    b_val = np.empty(mb)
    b_start = np.empty(nv + 1, np.int64)
    warm = ze_lo.shape[0] > 0
    ze_b = np.empty(mb if warm else 0)
    b = 0
    for i in range(nv):
        b_start[i] = b
        for side in range(2):  # (the lower bound first)
            low = side == 0
            if lo[i] if low else up[i]:
                b_var[b] = i
                b_low[b] = low
                b_val[b] = lb[i] if low else ub[i]
                if warm:
                    ze_b[b] = ze_lo[i] if low else ze_up[i]
                b += 1
    b_start[nv] = b
    return b_var, b_low, b_val, b_start, ze_b


@_jit(F2, I1, F1, F2, f8, b1, F1)
def row_products(g, g_row, c, z, t, paired, out):
    """out_r = g_r . z_k(r) + c_r t: G z by the stage form's rows (:func:`gz`; the
    3-RRR's width 9 a constant)."""
    if g.shape[1] == 9:
        gz(g, g_row, c, z, t, out, paired, 9)
    else:
        gz(g, g_row, c, z, t, out, paired, g.shape[1])


@_jit(F2, I1, F1, F1, b1, F2)
def row_transpose(g, g_row, c, v, paired, out):
    """out (n, 3 ns) += sum_r v_r g_r on row k(r); returns sum_r v_r c_r: G' v by the stage
    form's rows (:func:`gtv`; the 3-RRR's width 9 a constant)."""
    if g.shape[1] == 9:
        return gtv(g, g_row, c, v, out, paired, 9)
    return gtv(g, g_row, c, v, out, paired, g.shape[1])


@_jit(F2, F1, I1)
def paired_rows(g, c, k):
    """Whether rows (g, c, k) come in pairs g, -g with one c and one row k (the epigraph's
    two sides of each torque): :func:`rrr_pin.redundancy.riccati._paired`."""
    m = g.shape[0]
    if m % 2:
        return False
    for r in range(0, m, 2):
        if c[r + 1] != c[r] or k[r + 1] != k[r]:
            return False
        for i in range(g.shape[1]):
            if g[r + 1, i] != -g[r, i]:
                return False
    return True
