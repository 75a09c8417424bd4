"""The global method's compiled kernels (numba; compiled on first use and cached on
disk): the structured interior-point solver of :mod:`rrr_pin.redundancy.riccati` (its
recursions work in place on preallocated arrays, so an iteration allocates nothing in
them) and the positive part of symmetric 3x3 blocks (:func:`psd_part_3x3`, for
:func:`rrr_pin.redundancy.scp_model.positive_part`)."""

from __future__ import annotations

import numba
import numpy as np

__all__ = [
    "assemble",
    "backward",
    "block_matvec",
    "curvature_rows",
    "factor",
    "forward",
    "gtv",
    "gz",
    "ipm",
    "psd_part_3x3",
    "rest_multipliers",
    "weighted_normal_rows",
]


def _inner(function):
    """``numba.njit`` for the kernels called only from other kernels: no cache of their
    own (their code is part of each caller's cached library), which saves the cache
    set-up at import (measured: importing this module 0.46 -> 0.32 s)."""
    return numba.njit(function)


def _jit(function):
    """``numba.njit`` with the compiled code cached on disk; where no cache directory is
    writable (numba raises then), compiled anew in each process instead."""
    try:
        return numba.njit(cache=True)(function)
    except RuntimeError:
        return numba.njit(function)


@_inner
def factor(Q, C, alpha, beta, first, Gn, elim, T3, T2, L, K, M, P, Gam, Psi, H, Z):
    """Backward Riccati pass over rows first..0 of the matrices (module docstring):
    per row the Cholesky factor L of the accelerations' block, the gains K (state)
    and M (parameters), the value function's P and Gam, and the parameters' block
    Psi of row 0 (without the t-t term). The dynamics F = [alpha_c I; beta_c I] per
    column block c of (s, sd, u). Returns -1, or the row whose block is not
    positive definite."""
    mp = Gn.shape[1]
    P[first + 1] = 0.0
    Gam[first + 1] = Gn
    Psi[:, :] = 0.0
    if elim:
        # the end at rest eliminated: rows n-3 and n-2 are z = T x_{n-3} (see
        # riccati._rest_maps), their value function the substituted stage costs
        n = Q.shape[0]
        for a in range(6):
            for b in range(6):
                acc = 0.0
                for i in range(9):
                    ti3 = T3[i, a]
                    ti2 = T2[i, a]
                    for j in range(9):
                        acc += ti3 * Q[n - 3, i, j] * T3[j, b] + ti2 * Q[n - 2, i, j] * T2[j, b]
                P[first + 1, a, b] = acc
            for p in range(mp):
                acc = 0.0
                for i in range(9):
                    acc += T3[i, a] * C[n - 3, i, p] + T2[i, a] * C[n - 2, i, p]
                Gam[first + 1, a, p] = acc
    for k in range(first, -1, -1):
        Pp = P[k + 1]
        Gp = Gam[k + 1]
        # H = Q_k + F' P' F, block (a, b) = sum of alpha/beta-weighted 3x3 blocks
        for a in range(3):
            for b in range(a, 3):
                ss = alpha[a] * alpha[b]
                sv = alpha[a] * beta[b]
                vs = beta[a] * alpha[b]
                vv = beta[a] * beta[b]
                for i in range(3):
                    for j in range(3):
                        val = (
                            Q[k, 3 * a + i, 3 * b + j]
                            + ss * Pp[i, j]
                            + sv * Pp[i, 3 + j]
                            + vs * Pp[3 + i, j]
                            + vv * Pp[3 + i, 3 + j]
                        )
                        H[3 * a + i, 3 * b + j] = val
                        H[3 * b + j, 3 * a + i] = val
        for a in range(3):
            for i in range(3):
                for p in range(mp):
                    Z[3 * a + i, p] = (
                        C[k, 3 * a + i, p] + alpha[a] * Gp[i, p] + beta[a] * Gp[3 + i, p]
                    )
        Lk = L[k]
        for i in range(3):
            for j in range(i + 1):
                acc = H[6 + i, 6 + j]
                for m_ in range(j):
                    acc -= Lk[i, m_] * Lk[j, m_]
                if i == j:
                    if not acc > 0.0:
                        return k
                    Lk[i, i] = np.sqrt(acc)
                else:
                    Lk[i, j] = acc / Lk[j, j]
        # K = -Huu^-1 Hux, M = -Huu^-1 Zu
        for col in range(6 + mp):
            v0 = H[6, col] if col < 6 else Z[6, col - 6]
            v1 = H[7, col] if col < 6 else Z[7, col - 6]
            v2 = H[8, col] if col < 6 else Z[8, col - 6]
            v0 = v0 / Lk[0, 0]
            v1 = (v1 - Lk[1, 0] * v0) / Lk[1, 1]
            v2 = (v2 - Lk[2, 0] * v0 - Lk[2, 1] * v1) / Lk[2, 2]
            v2 = v2 / Lk[2, 2]
            v1 = (v1 - Lk[2, 1] * v2) / Lk[1, 1]
            v0 = (v0 - Lk[1, 0] * v1 - Lk[2, 0] * v2) / Lk[0, 0]
            if col < 6:
                K[k, 0, col] = -v0
                K[k, 1, col] = -v1
                K[k, 2, col] = -v2
            else:
                M[k, 0, col - 6] = -v0
                M[k, 1, col - 6] = -v1
                M[k, 2, col - 6] = -v2
        for a in range(6):
            for b in range(a, 6):
                acc = H[a, b] + H[a, 6] * K[k, 0, b] + H[a, 7] * K[k, 1, b] + H[a, 8] * K[k, 2, b]
                P[k, a, b] = acc
                P[k, b, a] = acc
            for p in range(mp):
                Gam[k, a, p] = (
                    Z[a, p] + H[a, 6] * M[k, 0, p] + H[a, 7] * M[k, 1, p] + H[a, 8] * M[k, 2, p]
                )
        for p in range(mp):
            for r in range(mp):
                Psi[p, r] += Z[6, p] * M[k, 0, r] + Z[7, p] * M[k, 1, r] + Z[8, p] * M[k, 2, r]
    return -1


@_inner
def backward(r, alpha, beta, L, K, M, first, elim, T3, T2, p, kk, psi):
    """The backward pass of a right-hand side r (n, 9): the value function's linear
    terms p, the feed-forward accelerations kk and the parameters' linear term psi."""
    mp = M.shape[2]
    p[first + 1] = 0.0
    psi[:] = 0.0
    if elim:
        n = r.shape[0]
        for a in range(6):
            acc = 0.0
            for i in range(9):
                acc += T3[i, a] * r[n - 3, i] + T2[i, a] * r[n - 2, i]
            p[first + 1, a] = acc
    g = np.zeros(9)
    for k in range(first, -1, -1):
        for a in range(3):
            for i in range(3):
                g[3 * a + i] = r[k, 3 * a + i] + alpha[a] * p[k + 1, i] + beta[a] * p[k + 1, 3 + i]
        Lk = L[k]
        v0 = g[6] / Lk[0, 0]
        v1 = (g[7] - Lk[1, 0] * v0) / Lk[1, 1]
        v2 = (g[8] - Lk[2, 0] * v0 - Lk[2, 1] * v1) / Lk[2, 2]
        v2 = v2 / Lk[2, 2]
        v1 = (v1 - Lk[2, 1] * v2) / Lk[1, 1]
        v0 = (v0 - Lk[1, 0] * v1 - Lk[2, 0] * v2) / Lk[0, 0]
        kk[k, 0] = -v0
        kk[k, 1] = -v1
        kk[k, 2] = -v2
        for a in range(6):
            p[k, a] = g[a] + K[k, 0, a] * g[6] + K[k, 1, a] * g[7] + K[k, 2, a] * g[8]
        for q in range(mp):
            psi[q] += M[k, 0, q] * g[6] + M[k, 1, q] * g[7] + M[k, 2, q] * g[8]


@_inner
def forward(alpha, beta, K, M, kk, P, Gam, p, pi, first, elim, T3, T2, dz, y):
    """The rows' steps dz from the fixed first state, and the dynamics' multipliers
    y_k = -(gradient of row k+1's value function at x_{k+1})."""
    n = K.shape[0]
    mp = M.shape[2]
    x = np.zeros(6)
    xn = np.zeros(6)
    dz[:, :] = 0.0
    y[:, :] = 0.0
    for k in range(first + 1):
        for i in range(3):
            acc = kk[k, i]
            for a in range(6):
                acc += K[k, i, a] * x[a]
            for q in range(mp):
                acc += M[k, i, q] * pi[q]
            dz[k, 6 + i] = acc
        for a in range(6):
            dz[k, a] = x[a]
        if k < n - 1:
            for i in range(3):
                xn[i] = alpha[0] * dz[k, i] + alpha[1] * dz[k, 3 + i] + alpha[2] * dz[k, 6 + i]
                xn[3 + i] = beta[0] * dz[k, i] + beta[1] * dz[k, 3 + i] + beta[2] * dz[k, 6 + i]
            for a in range(6):
                acc = p[k + 1, a]
                for b in range(6):
                    acc += P[k + 1, a, b] * xn[b]
                for q in range(mp):
                    acc += Gam[k + 1, a, q] * pi[q]
                y[k, a] = -acc
            for a in range(6):
                x[a] = xn[a]
    if elim:  # rows n-3 and n-2 from x_{n-3}; row n-1 stays 0
        for m_ in range(2):
            for i in range(9):
                acc = 0.0
                for a in range(6):
                    acc += (T3[i, a] if m_ == 0 else T2[i, a]) * x[a]
                dz[n - 3 + m_, i] = acc


@_inner
def rest_multipliers(Q, r, C, pi, dz, Winv, y):
    """The dynamics' multipliers of the last two steps with the end at rest eliminated:
    the stationarity of row n-2's variables and of row n-3's accelerations,
    [E' -F'; B' 0] (y_{n-3}, y_{n-2}) = (-g_{n-2}, g_{n-3, u}), with g = Q z + r + C pi
    (``Winv``: the inverse of that constant 12x12 matrix)."""
    n = Q.shape[0]
    mp = C.shape[2]
    rhs = np.zeros(12)
    for m_ in range(2):
        k = n - 2 - m_
        for i in range(9):
            if m_ == 1 and i < 6:
                continue
            acc = r[k, i]
            for j in range(9):
                acc += Q[k, i, j] * dz[k, j]
            for q in range(mp):
                acc += C[k, i, q] * pi[q]
            if m_ == 0:
                rhs[i] = -acc
            else:
                rhs[9 + i - 6] = acc
    for a in range(12):
        acc = 0.0
        for b in range(12):
            acc += Winv[a, b] * rhs[b]
        if a < 6:
            y[n - 3, a] = acc
        else:
            y[n - 2, a - 6] = acc


@_inner
def gz(g, g_row, c, z, t, out):
    """out_r = g_r . z_k(r) + c_r t."""
    for r in range(g.shape[0]):
        k = g_row[r]
        acc = c[r] * t
        for i in range(9):
            acc += g[r, i] * z[k, i]
        out[r] = acc


@_inner
def gtv(g, g_row, c, v, out):
    """out (n, 9) += sum_r v_r g_r on row k(r); returns sum_r v_r c_r (t's part)."""
    acc_t = 0.0
    for r in range(g.shape[0]):
        k = g_row[r]
        for i in range(9):
            out[k, i] += v[r] * g[r, i]
        acc_t += v[r] * c[r]
    return acc_t


@_inner
def assemble(Q0, sig, g, g_row, c, sig_g, t_col, paired, Q, C):
    """Q = Q0 + diag(sig) + sum_r sig_g_r g_r g_r' per row, C[k, :, t_col] = sum_r
    sig_g_r c_r g_r (t's coupling); returns the t-t term sum_r sig_g_r c_r^2.
    ``paired``: rows 2c and 2c + 1 are g and -g with one c (the epigraph's two sides of
    one torque), summed as one rank-1 term. The rank-1 terms fill the upper triangles,
    mirrored at the end."""
    n = Q0.shape[0]
    Q[:, :, :] = Q0
    C[:, :, :] = 0.0
    for k in range(n):
        for i in range(9):
            Q[k, i, i] += sig[k, i]
    dtt = 0.0
    step = 2 if paired else 1
    touched = np.zeros(n, np.bool_)
    for r in range(0, g.shape[0], step):
        k = g_row[r]
        touched[k] = True
        if paired:
            s = sig_g[r] + sig_g[r + 1]
            sc = c[r] * (sig_g[r] - sig_g[r + 1])  # (g_{r+1} = -g_r)
        else:
            s = sig_g[r]
            sc = s * c[r]
        for i in range(9):
            gi = s * g[r, i]
            if gi != 0.0:
                for j in range(i, 9):
                    Q[k, i, j] += gi * g[r, j]
        if t_col >= 0:
            for i in range(9):
                C[k, i, t_col] += sc * g[r, i]
            dtt += s * c[r] * c[r]
    for k in range(n):
        if touched[k]:
            for i in range(9):
                for j in range(i):
                    Q[k, i, j] = Q[k, j, i]
    return dtt


@_inner
def block_matvec(Q, z, out):
    for k in range(Q.shape[0]):
        for i in range(9):
            acc = 0.0
            for j in range(9):
                acc += Q[k, i, j] * z[k, j]
            out[k, i] = acc


@_inner
def _ay(y, alpha, beta, out):
    """out (n, 9) = A' y on the rows' variables for the dynamics rows x_{k+1} - F z_k."""
    out[:, :] = 0.0
    for k in range(y.shape[0]):
        for i in range(3):
            ys = y[k, i]
            yv = y[k, 3 + i]
            for a in range(3):
                out[k, 3 * a + i] -= alpha[a] * ys + beta[a] * yv
            out[k + 1, i] += ys
            out[k + 1, 3 + i] += yv


@_jit
def ipm(
    Q0,
    q,
    lb,
    ub,
    has_lo,
    has_up,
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
):
    """Mehrotra predictor-corrector on the stage problem (see riccati.solve).

    ``z`` (nv,) is the start (overwritten by the solution): the rows' variables, then t
    (``t_col`` 0) if there is one. Bounds on ``z`` where ``has_lo`` / ``has_up``; rows
    ``g_r . z_k(r) + c_r t <= h_r``. Stops when the primal residual, the relative dual
    residual and the total complementarity w . zeta are below eps_p, eps_d, eps_g.
    Returns the best iterate met (z, and (iteration, status, y, multipliers of the lower
    and upper bounds and of the rows)): status 0 converged, 1 iteration cap, 2 a Newton
    system not positive definite."""
    n = Q0.shape[0]
    nz = 9 * n
    nv = z.shape[0]
    peak = t_col >= 0
    mp = Gn.shape[1]
    mg = h.shape[0]
    zs = z[:nz].reshape(n, 9)
    m_all = 0
    for i in range(nv):
        m_all += has_lo[i] + has_up[i]
    m_all += mg
    w_lo = np.zeros(nv)
    w_up = np.zeros(nv)
    ze_lo = np.zeros(nv)
    ze_up = np.zeros(nv)
    for i in range(nv):
        if has_lo[i]:
            w_lo[i] = max(z[i] - lb[i], floor * max(1.0, abs(lb[i])))
            ze_lo[i] = zeta0
        if has_up[i]:
            w_up[i] = max(ub[i] - z[i], floor * max(1.0, abs(ub[i])))
            ze_up[i] = zeta0
    tz = z[nz] if peak else 0.0
    Gz = np.zeros(mg)
    gz(g, g_row, c, zs, tz, Gz)
    w_g = np.zeros(mg)
    ze_g = np.full(mg, zeta0)
    for r in range(mg):
        w_g[r] = max(h[r] - Gz[r], floor * max(1.0, abs(h[r])))
    y = np.zeros((n - 1, 6))
    y_new = np.zeros((n - 1, 6))
    # work arrays
    L = np.zeros((n, 3, 3))
    K = np.zeros((n, 3, 6))
    M = np.zeros((n, 3, mp))
    Pm = np.zeros((n + 1, 6, 6))
    Gam = np.zeros((n + 1, 6, mp))
    Psi = np.zeros((mp, mp))
    Hw = np.zeros((9, 9))
    Zw = np.zeros((9, mp))
    Qe = np.zeros((n, 9, 9))
    Ce = np.zeros((n, 9, mp))
    pv = np.zeros((n + 1, 6))
    kk = np.zeros((n, 3))
    psi = np.zeros(mp)
    dzs = np.zeros((n, 9))
    dz = np.zeros(nv)
    Qz = np.zeros((n, 9))
    GT = np.zeros((n, 9))
    AY = np.zeros((n, 9))
    r_lo = np.zeros(nv)
    r_up = np.zeros(nv)
    r_g = np.zeros(mg)
    r_d0 = np.zeros(nv)
    sig = np.zeros(nv)
    iw_lo = np.zeros(nv)
    iw_up = np.zeros(nv)
    iw_g = np.zeros(mg)
    s_g = np.zeros(mg)
    rhs = np.zeros((n, 9))
    v_lo = np.zeros(nv)
    v_up = np.zeros(nv)
    v_g = np.zeros(mg)
    dw_lo = np.zeros(nv)
    dw_up = np.zeros(nv)
    dw_g = np.zeros(mg)
    dze_lo = np.zeros(nv)
    dze_up = np.zeros(nv)
    dze_g = np.zeros(mg)
    a_lo = np.zeros(nv)  # affine products (corrector terms)
    a_up = np.zeros(nv)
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
    best_lo = ze_lo.copy()
    best_up = ze_up.copy()
    best_g = ze_g.copy()
    for it in range(1, max_iter + 1):
        tz = z[nz] if peak else 0.0
        gz(g, g_row, c, zs, tz, Gz)
        block_matvec(Q0, zs, Qz)
        GT[:, :] = 0.0
        gt = gtv(g, g_row, c, ze_g, GT)
        _ay(y, alpha, beta, AY)
        primal = 0.0
        dual = 0.0
        gap = 0.0
        pzmax = 0.0
        for i in range(nv):
            r_lo[i] = (-z[i] + w_lo[i] + lb[i]) if has_lo[i] else 0.0
            r_up[i] = (z[i] + w_up[i] - ub[i]) if has_up[i] else 0.0
            primal = max(primal, abs(r_lo[i]), abs(r_up[i]))
            gap += w_lo[i] * ze_lo[i] + w_up[i] * ze_up[i]
            if i < nz:
                k = i // 9
                j = i % 9
                r_d0[i] = Qz[k, j] + q[i] - ze_lo[i] + ze_up[i] + GT[k, j]
                pzmax = max(pzmax, abs(Qz[k, j]))
                if free[i]:
                    dual = max(dual, abs(r_d0[i] + AY[k, j]))
            else:
                r_d0[i] = q[i] - ze_lo[i] + ze_up[i] + gt
                dual = max(dual, abs(r_d0[i]))
        for r in range(mg):
            r_g[r] = Gz[r] + w_g[r] - h[r]
            primal = max(primal, abs(r_g[r]))
            gap += w_g[r] * ze_g[r]
        mu = gap / m_all
        dual = dual / (1.0 + max(qmax, pzmax))
        merit = max(primal / eps_p, dual / eps_d, gap / eps_g)
        if merit < best_merit:
            # the best iterate so far (returned if the iterations end unconverged)
            best_merit = merit
            best_it = it
            best_z[:] = z
            best_y[:, :] = y
            best_lo[:] = ze_lo
            best_up[:] = ze_up
            best_g[:] = ze_g
        if merit <= 1.0:
            status = 0
            break
        # (one division per slack per iteration: the rest multiply by its inverse)
        for i in range(nv):
            iw_lo[i] = 1.0 / w_lo[i] if has_lo[i] else 0.0
            iw_up[i] = 1.0 / w_up[i] if has_up[i] else 0.0
            sig[i] = ze_lo[i] * iw_lo[i] + ze_up[i] * iw_up[i]
        for r in range(mg):
            iw_g[r] = 1.0 / w_g[r]
            s_g[r] = ze_g[r] * iw_g[r]
        dtt = assemble(Q0, sig[:nz].reshape(n, 9), g, g_row, c, s_g, t_col, paired, Qe, Ce)
        if peak:
            dtt += sig[nz]
        bad = factor(Qe, Ce, alpha, beta, first, Gn, elim, T3, T2, L, K, M, Pm, Gam, Psi, Hw, Zw)
        if bad >= 0:
            status = 2
            break
        if peak:
            Psi[t_col, t_col] += dtt
        sigma_mu = 0.0
        for phase in range(2):
            # r_c = w zeta (+ affine products - sigma mu); v = (zeta r_w - r_c) / w
            for i in range(nv):
                v_lo[i] = 0.0
                v_up[i] = 0.0
                if has_lo[i]:
                    rc = w_lo[i] * ze_lo[i] + a_lo[i] - sigma_mu
                    v_lo[i] = (ze_lo[i] * r_lo[i] - rc) * iw_lo[i]
                if has_up[i]:
                    rc = w_up[i] * ze_up[i] + a_up[i] - sigma_mu
                    v_up[i] = (ze_up[i] * r_up[i] - rc) * iw_up[i]
            for r in range(mg):
                rc = w_g[r] * ze_g[r] + a_g[r] - sigma_mu
                v_g[r] = (ze_g[r] * r_g[r] - rc) * iw_g[r]
            GT[:, :] = 0.0
            vt = gtv(g, g_row, c, v_g, GT)
            for k in range(n):
                for j in range(9):
                    i = 9 * k + j
                    rhs[k, j] = r_d0[i] - v_lo[i] + v_up[i] + GT[k, j]
            backward(rhs, alpha, beta, L, K, M, first, elim, T3, T2, pv, kk, psi)
            if peak:
                psi[t_col] += r_d0[nz] - v_lo[nz] + v_up[nz] + vt
            pi = np.linalg.solve(Psi, -psi) if mp > 0 else np.zeros(0)
            forward(alpha, beta, K, M, kk, Pm, Gam, pv, pi, first, elim, T3, T2, dzs, y_new)
            if elim:
                rest_multipliers(Qe, rhs, Ce, pi, dzs, Winv, y_new)
            for k in range(n):
                for j in range(9):
                    dz[9 * k + j] = dzs[k, j]
            dtz = pi[t_col] if peak else 0.0
            if peak:
                dz[nz] = dtz
            gz(g, g_row, c, dzs, dtz, Gd)
            a_p = 1.0
            a_d = 1.0
            for i in range(nv):
                if has_lo[i]:
                    rc = w_lo[i] * ze_lo[i] + a_lo[i] - sigma_mu
                    dw_lo[i] = -r_lo[i] + dz[i]
                    dze_lo[i] = (-rc - ze_lo[i] * dw_lo[i]) * iw_lo[i]
                    if -dw_lo[i] * a_p > w_lo[i]:
                        a_p = -w_lo[i] / dw_lo[i]
                    if -dze_lo[i] * a_d > ze_lo[i]:
                        a_d = -ze_lo[i] / dze_lo[i]
                if has_up[i]:
                    rc = w_up[i] * ze_up[i] + a_up[i] - sigma_mu
                    dw_up[i] = -r_up[i] - dz[i]
                    dze_up[i] = (-rc - ze_up[i] * dw_up[i]) * iw_up[i]
                    if -dw_up[i] * a_p > w_up[i]:
                        a_p = -w_up[i] / dw_up[i]
                    if -dze_up[i] * a_d > ze_up[i]:
                        a_d = -ze_up[i] / dze_up[i]
            for r in range(mg):
                rc = w_g[r] * ze_g[r] + a_g[r] - sigma_mu
                dw_g[r] = -r_g[r] - Gd[r]
                dze_g[r] = (-rc - ze_g[r] * dw_g[r]) * iw_g[r]
                if -dw_g[r] * a_p > w_g[r]:
                    a_p = -w_g[r] / dw_g[r]
                if -dze_g[r] * a_d > ze_g[r]:
                    a_d = -ze_g[r] / dze_g[r]
            if phase == 0:
                gap_aff = 0.0
                for i in range(nv):
                    if has_lo[i]:
                        gap_aff += (w_lo[i] + a_p * dw_lo[i]) * (ze_lo[i] + a_d * dze_lo[i])
                        a_lo[i] = dw_lo[i] * dze_lo[i]
                    if has_up[i]:
                        gap_aff += (w_up[i] + a_p * dw_up[i]) * (ze_up[i] + a_d * dze_up[i])
                        a_up[i] = dw_up[i] * dze_up[i]
                for r in range(mg):
                    gap_aff += (w_g[r] + a_p * dw_g[r]) * (ze_g[r] + a_d * dze_g[r])
                    a_g[r] = dw_g[r] * dze_g[r]
                sigma = (gap_aff / gap) ** 3 if gap > 0.0 else 0.0
                sigma_mu = sigma * mu
        a_p *= tau
        a_d *= tau
        for i in range(nv):
            z[i] += a_p * dz[i]
            w_lo[i] += a_p * dw_lo[i] if has_lo[i] else 0.0
            w_up[i] += a_p * dw_up[i] if has_up[i] else 0.0
            ze_lo[i] += a_d * dze_lo[i] if has_lo[i] else 0.0
            ze_up[i] += a_d * dze_up[i] if has_up[i] else 0.0
            a_lo[i] = 0.0
            a_up[i] = 0.0
        for r in range(mg):
            w_g[r] += a_p * dw_g[r]
            ze_g[r] += a_d * dze_g[r]
            a_g[r] = 0.0
        for k in range(n - 1):
            for a in range(6):
                y[k, a] += a_d * (y_new[k, a] - y[k, a])
    z[:] = best_z
    return best_it, status, best_y, best_lo, best_up, best_g


@_jit
def psd_part_3x3(blocks, out):
    """out[b] = the positive semidefinite part of the symmetric 3x3 block blocks[b]
    (eigenvalues below 0 set to 0), by cyclic Jacobi rotations to round-off."""
    nb = blocks.shape[0]
    A = np.zeros((3, 3))
    V = np.zeros((3, 3))
    for b in range(nb):
        for i in range(3):
            for j in range(3):
                A[i, j] = 0.5 * (blocks[b, i, j] + blocks[b, j, i])
                V[i, j] = 1.0 if i == j else 0.0
        scale = 0.0
        for i in range(3):
            for j in range(3):
                scale = max(scale, abs(A[i, j]))
        if scale == 0.0:
            out[b] = 0.0
            continue
        for _sweep in range(50):
            off = abs(A[0, 1]) + abs(A[0, 2]) + abs(A[1, 2])
            if off <= 1e-17 * scale:
                break
            for p, q in ((0, 1), (0, 2), (1, 2)):
                apq = A[p, q]
                if abs(apq) <= 1e-300:
                    continue
                theta = 0.5 * (A[q, q] - A[p, p]) / apq
                t = (1.0 if theta >= 0.0 else -1.0) / (abs(theta) + np.sqrt(theta * theta + 1.0))
                cs = 1.0 / np.sqrt(t * t + 1.0)
                sn = t * cs
                for k in range(3):  # A <- A J (columns p, q)
                    akp = A[k, p]
                    akq = A[k, q]
                    A[k, p] = cs * akp - sn * akq
                    A[k, q] = sn * akp + cs * akq
                for k in range(3):  # A <- J' A (rows p, q)
                    apk = A[p, k]
                    aqk = A[q, k]
                    A[p, k] = cs * apk - sn * aqk
                    A[q, k] = sn * apk + cs * aqk
                for k in range(3):  # V <- V J
                    vkp = V[k, p]
                    vkq = V[k, q]
                    V[k, p] = cs * vkp - sn * vkq
                    V[k, q] = sn * vkp + cs * vkq
        for i in range(3):
            for j in range(3):
                acc = 0.0
                for k in range(3):
                    lam = A[k, k]
                    if lam > 0.0:
                        acc += V[i, k] * lam * V[j, k]
                out[b, i, j] = acc


@_jit
def weighted_normal_rows(J, r, w, step, H, g):
    """H[step_j] += w_j J_j' J_j and g[step_j] += w_j J_j' r_j over the samples j
    (J: (M, 3, 9), r: (M, 3), w: (M,)): the Gauss-Newton blocks of weighted sums of
    squares ``w_j ||r_j + J_j x||^2 / 2`` per row (the SCP's subproblem objective)."""
    for m_ in range(J.shape[0]):
        k = step[m_]
        wm = w[m_]
        if wm == 0.0:
            continue
        for a in range(3):
            ra = wm * r[m_, a]
            for i in range(9):
                ja = wm * J[m_, a, i]
                if ja == 0.0:
                    continue
                g[k, i] += ra * J[m_, a, i]
                for j in range(9):
                    H[k, i, j] += ja * J[m_, a, j]


@_jit
def curvature_rows(hss, hsd, offset, step, out):
    """out[step_j, i] += M_j' [[hss_ji, hsd_ji], [hsd_ji, 0]] M_j per sample j and
    slider i, M_j = [[1, o, o^2/2], [0, 1, o]] (o = offset_j): a sample's curvature in
    its own (s, sd) as a block in its row's (s, sd, u) (out: (n, 3, 3, 3))."""
    for m_ in range(hss.shape[0]):
        k = step[m_]
        o = offset[m_]
        m0 = (1.0, o, 0.5 * o * o)
        m1 = (0.0, 1.0, o)
        for i in range(3):
            a = hss[m_, i]
            b = hsd[m_, i]
            if a == 0.0 and b == 0.0:
                continue
            for p in range(3):
                for q in range(3):
                    out[k, i, p, q] += a * m0[p] * m0[q] + b * (m0[p] * m1[q] + m1[p] * m0[q])
