"""The Riccati factorisations of the structured interior-point solver, one kernel per
slider count (``factor_<ns>``, ns in scripts/generate_factor.py's SIZES), written by
scripts/generate_factor.py (do not edit: run it);
:func:`rrr_pin.redundancy._compiled_factor.factor` calls the one of its blocks' size.

Each kernel's per-row work (the (3 ns)x(3 ns) block H = Q_k + F' P_{k+1} F, the ns x ns
Cholesky factor of its accelerations' block, the gains and the next value function) is
written out in scalars: with every entry a local variable, the compiler keeps them in
registers, where loops over small arrays made it reload them around every store
(measured on the paper run's 679 rows, ns = 3: 0.145 against 0.26 ms per
factorisation)."""

from __future__ import annotations

import numpy as np

from ._compiled_base import _inner

__all__ = ["factor_2", "factor_3"]


@_inner
def factor_2(Q, C, alpha, beta, first, Gn, elim, T3, T2, L, K, M, P, Gam, Psi, Z):
    """Backward Riccati pass over rows first..0 of the matrices, 2 sliders
    (:mod:`rrr_pin.redundancy._compiled_factor`): per row the Cholesky factor L of the
    accelerations' block, the gains K (state) and M (parameters), the value function's
    P and Gam, and the parameters' block Psi of row 0 (without the t-t term). The
    dynamics F = [alpha_c I; beta_c I] per column block c of (s, sd, u). Returns -1, or
    the row whose block is not positive definite. (Z: (6, mp) work array.)"""
    mp = Gn.shape[1]
    P[first + 1] = 0.0
    Gam[first + 1] = Gn
    Psi[:, :] = 0.0
    if elim:
        # the end at rest eliminated: rows n-3 and n-2 are z = T x_{n-3} (see
        # riccati._rest_maps), their value function the substituted stage costs
        n = Q.shape[0]
        for a in range(4):
            for b in range(4):
                acc = 0.0
                for i in range(6):
                    ti3 = T3[i, a]
                    ti2 = T2[i, a]
                    for j in range(6):
                        acc += ti3 * Q[n - 3, i, j] * T3[j, b] + ti2 * Q[n - 2, i, j] * T2[j, b]
                P[first + 1, a, b] = acc
            for p in range(mp):
                acc = 0.0
                for i in range(6):
                    acc += T3[i, a] * C[n - 3, i, p] + T2[i, a] * C[n - 2, i, p]
                Gam[first + 1, a, p] = acc
    # products of the dynamics' coefficients, per column blocks (a, b)
    aa00 = alpha[0] * alpha[0]
    bb00 = beta[0] * beta[0]
    ab00 = alpha[0] * beta[0]
    aa01 = alpha[0] * alpha[1]
    bb01 = beta[0] * beta[1]
    ab01 = alpha[0] * beta[1]
    aa02 = alpha[0] * alpha[2]
    bb02 = beta[0] * beta[2]
    ab02 = alpha[0] * beta[2]
    ab10 = alpha[1] * beta[0]
    aa11 = alpha[1] * alpha[1]
    bb11 = beta[1] * beta[1]
    ab11 = alpha[1] * beta[1]
    aa12 = alpha[1] * alpha[2]
    bb12 = beta[1] * beta[2]
    ab12 = alpha[1] * beta[2]
    ab20 = alpha[2] * beta[0]
    ab21 = alpha[2] * beta[1]
    aa22 = alpha[2] * alpha[2]
    bb22 = beta[2] * beta[2]
    ab22 = alpha[2] * beta[2]
    # one parameter: its Gam column and Psi in locals, carried row to row
    psi00 = 0.0
    g0 = Gam[first + 1, 0, 0] if mp == 1 else 0.0
    g1 = Gam[first + 1, 1, 0] if mp == 1 else 0.0
    g2 = Gam[first + 1, 2, 0] if mp == 1 else 0.0
    g3 = Gam[first + 1, 3, 0] if mp == 1 else 0.0
    for k in range(first, -1, -1):
        Pp = P[k + 1]
        Gp = Gam[k + 1]
        Qk = Q[k]
        p00 = Pp[0, 0]
        p01 = Pp[0, 1]
        p02 = Pp[0, 2]
        p03 = Pp[0, 3]
        p11 = Pp[1, 1]
        p12 = Pp[1, 2]
        p13 = Pp[1, 3]
        p22 = Pp[2, 2]
        p23 = Pp[2, 3]
        p33 = Pp[3, 3]
        # H = Q_k + F' P' F (upper triangle)
        h00 = Qk[0, 0] + aa00 * p00 + ab00 * p02 + ab00 * p02 + bb00 * p22
        h01 = Qk[0, 1] + aa00 * p01 + ab00 * p03 + ab00 * p12 + bb00 * p23
        h02 = Qk[0, 2] + aa01 * p00 + ab01 * p02 + ab10 * p02 + bb01 * p22
        h03 = Qk[0, 3] + aa01 * p01 + ab01 * p03 + ab10 * p12 + bb01 * p23
        h04 = Qk[0, 4] + aa02 * p00 + ab02 * p02 + ab20 * p02 + bb02 * p22
        h05 = Qk[0, 5] + aa02 * p01 + ab02 * p03 + ab20 * p12 + bb02 * p23
        h11 = Qk[1, 1] + aa00 * p11 + ab00 * p13 + ab00 * p13 + bb00 * p33
        h12 = Qk[1, 2] + aa01 * p01 + ab01 * p12 + ab10 * p03 + bb01 * p23
        h13 = Qk[1, 3] + aa01 * p11 + ab01 * p13 + ab10 * p13 + bb01 * p33
        h14 = Qk[1, 4] + aa02 * p01 + ab02 * p12 + ab20 * p03 + bb02 * p23
        h15 = Qk[1, 5] + aa02 * p11 + ab02 * p13 + ab20 * p13 + bb02 * p33
        h22 = Qk[2, 2] + aa11 * p00 + ab11 * p02 + ab11 * p02 + bb11 * p22
        h23 = Qk[2, 3] + aa11 * p01 + ab11 * p03 + ab11 * p12 + bb11 * p23
        h24 = Qk[2, 4] + aa12 * p00 + ab12 * p02 + ab21 * p02 + bb12 * p22
        h25 = Qk[2, 5] + aa12 * p01 + ab12 * p03 + ab21 * p12 + bb12 * p23
        h33 = Qk[3, 3] + aa11 * p11 + ab11 * p13 + ab11 * p13 + bb11 * p33
        h34 = Qk[3, 4] + aa12 * p01 + ab12 * p12 + ab21 * p03 + bb12 * p23
        h35 = Qk[3, 5] + aa12 * p11 + ab12 * p13 + ab21 * p13 + bb12 * p33
        h44 = Qk[4, 4] + aa22 * p00 + ab22 * p02 + ab22 * p02 + bb22 * p22
        h45 = Qk[4, 5] + aa22 * p01 + ab22 * p03 + ab22 * p12 + bb22 * p23
        h55 = Qk[5, 5] + aa22 * p11 + ab22 * p13 + ab22 * p13 + bb22 * p33
        # Cholesky factor of the accelerations' block Huu
        if not h44 > 0.0:
            return k
        l00 = np.sqrt(h44)
        l10 = h45 / l00
        d1 = h55 - l10 * l10
        if not d1 > 0.0:
            return k
        l11 = np.sqrt(d1)
        Lk = L[k]
        Lk[0, 0] = l00
        Lk[1, 0] = l10
        Lk[1, 1] = l11
        i00 = 1.0 / l00
        i11 = 1.0 / l11
        # K = -Huu^-1 Hux
        v0 = h04 * i00
        v1 = (h05 - l10 * v0) * i11
        v1 = v1 * i11
        v0 = (v0 - l10 * v1) * i00
        k00 = -v0
        K[k, 0, 0] = k00
        k10 = -v1
        K[k, 1, 0] = k10
        v0 = h14 * i00
        v1 = (h15 - l10 * v0) * i11
        v1 = v1 * i11
        v0 = (v0 - l10 * v1) * i00
        k01 = -v0
        K[k, 0, 1] = k01
        k11 = -v1
        K[k, 1, 1] = k11
        v0 = h24 * i00
        v1 = (h25 - l10 * v0) * i11
        v1 = v1 * i11
        v0 = (v0 - l10 * v1) * i00
        k02 = -v0
        K[k, 0, 2] = k02
        k12 = -v1
        K[k, 1, 2] = k12
        v0 = h34 * i00
        v1 = (h35 - l10 * v0) * i11
        v1 = v1 * i11
        v0 = (v0 - l10 * v1) * i00
        k03 = -v0
        K[k, 0, 3] = k03
        k13 = -v1
        K[k, 1, 3] = k13
        # P = Hxx + Hxu K
        acc = h00 + h04 * k00 + h05 * k10
        P[k, 0, 0] = acc
        acc = h01 + h04 * k01 + h05 * k11
        P[k, 0, 1] = acc
        P[k, 1, 0] = acc
        acc = h02 + h04 * k02 + h05 * k12
        P[k, 0, 2] = acc
        P[k, 2, 0] = acc
        acc = h03 + h04 * k03 + h05 * k13
        P[k, 0, 3] = acc
        P[k, 3, 0] = acc
        acc = h11 + h14 * k01 + h15 * k11
        P[k, 1, 1] = acc
        acc = h12 + h14 * k02 + h15 * k12
        P[k, 1, 2] = acc
        P[k, 2, 1] = acc
        acc = h13 + h14 * k03 + h15 * k13
        P[k, 1, 3] = acc
        P[k, 3, 1] = acc
        acc = h22 + h24 * k02 + h25 * k12
        P[k, 2, 2] = acc
        acc = h23 + h24 * k03 + h25 * k13
        P[k, 2, 3] = acc
        P[k, 3, 2] = acc
        acc = h33 + h34 * k03 + h35 * k13
        P[k, 3, 3] = acc
        # the parameters: Z = C_k + F' Gam', M = -Huu^-1 Zu, Gam = Zx + Hxu M
        if mp == 1:
            z0 = C[k, 0, 0] + alpha[0] * g0 + beta[0] * g2
            z1 = C[k, 1, 0] + alpha[0] * g1 + beta[0] * g3
            z2 = C[k, 2, 0] + alpha[1] * g0 + beta[1] * g2
            z3 = C[k, 3, 0] + alpha[1] * g1 + beta[1] * g3
            z4 = C[k, 4, 0] + alpha[2] * g0 + beta[2] * g2
            z5 = C[k, 5, 0] + alpha[2] * g1 + beta[2] * g3
            v0 = z4 * i00
            v1 = (z5 - l10 * v0) * i11
            v1 = v1 * i11
            v0 = (v0 - l10 * v1) * i00
            M[k, 0, 0] = -v0
            M[k, 1, 0] = -v1
            g0 = z0 - h04 * v0 - h05 * v1
            Gam[k, 0, 0] = g0
            g1 = z1 - h14 * v0 - h15 * v1
            Gam[k, 1, 0] = g1
            g2 = z2 - h24 * v0 - h25 * v1
            Gam[k, 2, 0] = g2
            g3 = z3 - h34 * v0 - h35 * v1
            Gam[k, 3, 0] = g3
            psi00 += z4 * -v0 + z5 * -v1
            continue
        for q_ in range(mp):
            z0 = C[k, 0, q_] + alpha[0] * Gp[0, q_] + beta[0] * Gp[2, q_]
            z1 = C[k, 1, q_] + alpha[0] * Gp[1, q_] + beta[0] * Gp[3, q_]
            z2 = C[k, 2, q_] + alpha[1] * Gp[0, q_] + beta[1] * Gp[2, q_]
            z3 = C[k, 3, q_] + alpha[1] * Gp[1, q_] + beta[1] * Gp[3, q_]
            z4 = C[k, 4, q_] + alpha[2] * Gp[0, q_] + beta[2] * Gp[2, q_]
            z5 = C[k, 5, q_] + alpha[2] * Gp[1, q_] + beta[2] * Gp[3, q_]
            Z[4, q_] = z4
            Z[5, q_] = z5
            v0 = z4 * i00
            v1 = (z5 - l10 * v0) * i11
            v1 = v1 * i11
            v0 = (v0 - l10 * v1) * i00
            M[k, 0, q_] = -v0
            M[k, 1, q_] = -v1
            Gam[k, 0, q_] = z0 - h04 * v0 - h05 * v1
            Gam[k, 1, q_] = z1 - h14 * v0 - h15 * v1
            Gam[k, 2, q_] = z2 - h24 * v0 - h25 * v1
            Gam[k, 3, q_] = z3 - h34 * v0 - h35 * v1
        for q_ in range(mp):
            for r_ in range(mp):
                Psi[q_, r_] += Z[4, q_] * M[k, 0, r_] + Z[5, q_] * M[k, 1, r_]
    if mp == 1:
        Psi[0, 0] = psi00
    return -1


@_inner
def factor_3(Q, C, alpha, beta, first, Gn, elim, T3, T2, L, K, M, P, Gam, Psi, Z):
    """Backward Riccati pass over rows first..0 of the matrices, 3 sliders
    (:mod:`rrr_pin.redundancy._compiled_factor`): per row the Cholesky factor L of the
    accelerations' block, the gains K (state) and M (parameters), the value function's
    P and Gam, and the parameters' block Psi of row 0 (without the t-t term). The
    dynamics F = [alpha_c I; beta_c I] per column block c of (s, sd, u). Returns -1, or
    the row whose block is not positive definite. (Z: (9, mp) work array.)"""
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
    # products of the dynamics' coefficients, per column blocks (a, b)
    aa00 = alpha[0] * alpha[0]
    bb00 = beta[0] * beta[0]
    ab00 = alpha[0] * beta[0]
    aa01 = alpha[0] * alpha[1]
    bb01 = beta[0] * beta[1]
    ab01 = alpha[0] * beta[1]
    aa02 = alpha[0] * alpha[2]
    bb02 = beta[0] * beta[2]
    ab02 = alpha[0] * beta[2]
    ab10 = alpha[1] * beta[0]
    aa11 = alpha[1] * alpha[1]
    bb11 = beta[1] * beta[1]
    ab11 = alpha[1] * beta[1]
    aa12 = alpha[1] * alpha[2]
    bb12 = beta[1] * beta[2]
    ab12 = alpha[1] * beta[2]
    ab20 = alpha[2] * beta[0]
    ab21 = alpha[2] * beta[1]
    aa22 = alpha[2] * alpha[2]
    bb22 = beta[2] * beta[2]
    ab22 = alpha[2] * beta[2]
    # one parameter: its Gam column and Psi in locals, carried row to row
    psi00 = 0.0
    g0 = Gam[first + 1, 0, 0] if mp == 1 else 0.0
    g1 = Gam[first + 1, 1, 0] if mp == 1 else 0.0
    g2 = Gam[first + 1, 2, 0] if mp == 1 else 0.0
    g3 = Gam[first + 1, 3, 0] if mp == 1 else 0.0
    g4 = Gam[first + 1, 4, 0] if mp == 1 else 0.0
    g5 = Gam[first + 1, 5, 0] if mp == 1 else 0.0
    for k in range(first, -1, -1):
        Pp = P[k + 1]
        Gp = Gam[k + 1]
        Qk = Q[k]
        p00 = Pp[0, 0]
        p01 = Pp[0, 1]
        p02 = Pp[0, 2]
        p03 = Pp[0, 3]
        p04 = Pp[0, 4]
        p05 = Pp[0, 5]
        p11 = Pp[1, 1]
        p12 = Pp[1, 2]
        p13 = Pp[1, 3]
        p14 = Pp[1, 4]
        p15 = Pp[1, 5]
        p22 = Pp[2, 2]
        p23 = Pp[2, 3]
        p24 = Pp[2, 4]
        p25 = Pp[2, 5]
        p33 = Pp[3, 3]
        p34 = Pp[3, 4]
        p35 = Pp[3, 5]
        p44 = Pp[4, 4]
        p45 = Pp[4, 5]
        p55 = Pp[5, 5]
        # H = Q_k + F' P' F (upper triangle)
        h00 = Qk[0, 0] + aa00 * p00 + ab00 * p03 + ab00 * p03 + bb00 * p33
        h01 = Qk[0, 1] + aa00 * p01 + ab00 * p04 + ab00 * p13 + bb00 * p34
        h02 = Qk[0, 2] + aa00 * p02 + ab00 * p05 + ab00 * p23 + bb00 * p35
        h03 = Qk[0, 3] + aa01 * p00 + ab01 * p03 + ab10 * p03 + bb01 * p33
        h04 = Qk[0, 4] + aa01 * p01 + ab01 * p04 + ab10 * p13 + bb01 * p34
        h05 = Qk[0, 5] + aa01 * p02 + ab01 * p05 + ab10 * p23 + bb01 * p35
        h06 = Qk[0, 6] + aa02 * p00 + ab02 * p03 + ab20 * p03 + bb02 * p33
        h07 = Qk[0, 7] + aa02 * p01 + ab02 * p04 + ab20 * p13 + bb02 * p34
        h08 = Qk[0, 8] + aa02 * p02 + ab02 * p05 + ab20 * p23 + bb02 * p35
        h11 = Qk[1, 1] + aa00 * p11 + ab00 * p14 + ab00 * p14 + bb00 * p44
        h12 = Qk[1, 2] + aa00 * p12 + ab00 * p15 + ab00 * p24 + bb00 * p45
        h13 = Qk[1, 3] + aa01 * p01 + ab01 * p13 + ab10 * p04 + bb01 * p34
        h14 = Qk[1, 4] + aa01 * p11 + ab01 * p14 + ab10 * p14 + bb01 * p44
        h15 = Qk[1, 5] + aa01 * p12 + ab01 * p15 + ab10 * p24 + bb01 * p45
        h16 = Qk[1, 6] + aa02 * p01 + ab02 * p13 + ab20 * p04 + bb02 * p34
        h17 = Qk[1, 7] + aa02 * p11 + ab02 * p14 + ab20 * p14 + bb02 * p44
        h18 = Qk[1, 8] + aa02 * p12 + ab02 * p15 + ab20 * p24 + bb02 * p45
        h22 = Qk[2, 2] + aa00 * p22 + ab00 * p25 + ab00 * p25 + bb00 * p55
        h23 = Qk[2, 3] + aa01 * p02 + ab01 * p23 + ab10 * p05 + bb01 * p35
        h24 = Qk[2, 4] + aa01 * p12 + ab01 * p24 + ab10 * p15 + bb01 * p45
        h25 = Qk[2, 5] + aa01 * p22 + ab01 * p25 + ab10 * p25 + bb01 * p55
        h26 = Qk[2, 6] + aa02 * p02 + ab02 * p23 + ab20 * p05 + bb02 * p35
        h27 = Qk[2, 7] + aa02 * p12 + ab02 * p24 + ab20 * p15 + bb02 * p45
        h28 = Qk[2, 8] + aa02 * p22 + ab02 * p25 + ab20 * p25 + bb02 * p55
        h33 = Qk[3, 3] + aa11 * p00 + ab11 * p03 + ab11 * p03 + bb11 * p33
        h34 = Qk[3, 4] + aa11 * p01 + ab11 * p04 + ab11 * p13 + bb11 * p34
        h35 = Qk[3, 5] + aa11 * p02 + ab11 * p05 + ab11 * p23 + bb11 * p35
        h36 = Qk[3, 6] + aa12 * p00 + ab12 * p03 + ab21 * p03 + bb12 * p33
        h37 = Qk[3, 7] + aa12 * p01 + ab12 * p04 + ab21 * p13 + bb12 * p34
        h38 = Qk[3, 8] + aa12 * p02 + ab12 * p05 + ab21 * p23 + bb12 * p35
        h44 = Qk[4, 4] + aa11 * p11 + ab11 * p14 + ab11 * p14 + bb11 * p44
        h45 = Qk[4, 5] + aa11 * p12 + ab11 * p15 + ab11 * p24 + bb11 * p45
        h46 = Qk[4, 6] + aa12 * p01 + ab12 * p13 + ab21 * p04 + bb12 * p34
        h47 = Qk[4, 7] + aa12 * p11 + ab12 * p14 + ab21 * p14 + bb12 * p44
        h48 = Qk[4, 8] + aa12 * p12 + ab12 * p15 + ab21 * p24 + bb12 * p45
        h55 = Qk[5, 5] + aa11 * p22 + ab11 * p25 + ab11 * p25 + bb11 * p55
        h56 = Qk[5, 6] + aa12 * p02 + ab12 * p23 + ab21 * p05 + bb12 * p35
        h57 = Qk[5, 7] + aa12 * p12 + ab12 * p24 + ab21 * p15 + bb12 * p45
        h58 = Qk[5, 8] + aa12 * p22 + ab12 * p25 + ab21 * p25 + bb12 * p55
        h66 = Qk[6, 6] + aa22 * p00 + ab22 * p03 + ab22 * p03 + bb22 * p33
        h67 = Qk[6, 7] + aa22 * p01 + ab22 * p04 + ab22 * p13 + bb22 * p34
        h68 = Qk[6, 8] + aa22 * p02 + ab22 * p05 + ab22 * p23 + bb22 * p35
        h77 = Qk[7, 7] + aa22 * p11 + ab22 * p14 + ab22 * p14 + bb22 * p44
        h78 = Qk[7, 8] + aa22 * p12 + ab22 * p15 + ab22 * p24 + bb22 * p45
        h88 = Qk[8, 8] + aa22 * p22 + ab22 * p25 + ab22 * p25 + bb22 * p55
        # Cholesky factor of the accelerations' block Huu
        if not h66 > 0.0:
            return k
        l00 = np.sqrt(h66)
        l10 = h67 / l00
        l20 = h68 / l00
        d1 = h77 - l10 * l10
        if not d1 > 0.0:
            return k
        l11 = np.sqrt(d1)
        l21 = (h78 - l20 * l10) / l11
        d2 = h88 - l20 * l20 - l21 * l21
        if not d2 > 0.0:
            return k
        l22 = np.sqrt(d2)
        Lk = L[k]
        Lk[0, 0] = l00
        Lk[1, 0] = l10
        Lk[1, 1] = l11
        Lk[2, 0] = l20
        Lk[2, 1] = l21
        Lk[2, 2] = l22
        i00 = 1.0 / l00
        i11 = 1.0 / l11
        i22 = 1.0 / l22
        # K = -Huu^-1 Hux
        v0 = h06 * i00
        v1 = (h07 - l10 * v0) * i11
        v2 = (h08 - l20 * v0 - l21 * v1) * i22
        v2 = v2 * i22
        v1 = (v1 - l21 * v2) * i11
        v0 = (v0 - l10 * v1 - l20 * v2) * i00
        k00 = -v0
        K[k, 0, 0] = k00
        k10 = -v1
        K[k, 1, 0] = k10
        k20 = -v2
        K[k, 2, 0] = k20
        v0 = h16 * i00
        v1 = (h17 - l10 * v0) * i11
        v2 = (h18 - l20 * v0 - l21 * v1) * i22
        v2 = v2 * i22
        v1 = (v1 - l21 * v2) * i11
        v0 = (v0 - l10 * v1 - l20 * v2) * i00
        k01 = -v0
        K[k, 0, 1] = k01
        k11 = -v1
        K[k, 1, 1] = k11
        k21 = -v2
        K[k, 2, 1] = k21
        v0 = h26 * i00
        v1 = (h27 - l10 * v0) * i11
        v2 = (h28 - l20 * v0 - l21 * v1) * i22
        v2 = v2 * i22
        v1 = (v1 - l21 * v2) * i11
        v0 = (v0 - l10 * v1 - l20 * v2) * i00
        k02 = -v0
        K[k, 0, 2] = k02
        k12 = -v1
        K[k, 1, 2] = k12
        k22 = -v2
        K[k, 2, 2] = k22
        v0 = h36 * i00
        v1 = (h37 - l10 * v0) * i11
        v2 = (h38 - l20 * v0 - l21 * v1) * i22
        v2 = v2 * i22
        v1 = (v1 - l21 * v2) * i11
        v0 = (v0 - l10 * v1 - l20 * v2) * i00
        k03 = -v0
        K[k, 0, 3] = k03
        k13 = -v1
        K[k, 1, 3] = k13
        k23 = -v2
        K[k, 2, 3] = k23
        v0 = h46 * i00
        v1 = (h47 - l10 * v0) * i11
        v2 = (h48 - l20 * v0 - l21 * v1) * i22
        v2 = v2 * i22
        v1 = (v1 - l21 * v2) * i11
        v0 = (v0 - l10 * v1 - l20 * v2) * i00
        k04 = -v0
        K[k, 0, 4] = k04
        k14 = -v1
        K[k, 1, 4] = k14
        k24 = -v2
        K[k, 2, 4] = k24
        v0 = h56 * i00
        v1 = (h57 - l10 * v0) * i11
        v2 = (h58 - l20 * v0 - l21 * v1) * i22
        v2 = v2 * i22
        v1 = (v1 - l21 * v2) * i11
        v0 = (v0 - l10 * v1 - l20 * v2) * i00
        k05 = -v0
        K[k, 0, 5] = k05
        k15 = -v1
        K[k, 1, 5] = k15
        k25 = -v2
        K[k, 2, 5] = k25
        # P = Hxx + Hxu K
        acc = h00 + h06 * k00 + h07 * k10 + h08 * k20
        P[k, 0, 0] = acc
        acc = h01 + h06 * k01 + h07 * k11 + h08 * k21
        P[k, 0, 1] = acc
        P[k, 1, 0] = acc
        acc = h02 + h06 * k02 + h07 * k12 + h08 * k22
        P[k, 0, 2] = acc
        P[k, 2, 0] = acc
        acc = h03 + h06 * k03 + h07 * k13 + h08 * k23
        P[k, 0, 3] = acc
        P[k, 3, 0] = acc
        acc = h04 + h06 * k04 + h07 * k14 + h08 * k24
        P[k, 0, 4] = acc
        P[k, 4, 0] = acc
        acc = h05 + h06 * k05 + h07 * k15 + h08 * k25
        P[k, 0, 5] = acc
        P[k, 5, 0] = acc
        acc = h11 + h16 * k01 + h17 * k11 + h18 * k21
        P[k, 1, 1] = acc
        acc = h12 + h16 * k02 + h17 * k12 + h18 * k22
        P[k, 1, 2] = acc
        P[k, 2, 1] = acc
        acc = h13 + h16 * k03 + h17 * k13 + h18 * k23
        P[k, 1, 3] = acc
        P[k, 3, 1] = acc
        acc = h14 + h16 * k04 + h17 * k14 + h18 * k24
        P[k, 1, 4] = acc
        P[k, 4, 1] = acc
        acc = h15 + h16 * k05 + h17 * k15 + h18 * k25
        P[k, 1, 5] = acc
        P[k, 5, 1] = acc
        acc = h22 + h26 * k02 + h27 * k12 + h28 * k22
        P[k, 2, 2] = acc
        acc = h23 + h26 * k03 + h27 * k13 + h28 * k23
        P[k, 2, 3] = acc
        P[k, 3, 2] = acc
        acc = h24 + h26 * k04 + h27 * k14 + h28 * k24
        P[k, 2, 4] = acc
        P[k, 4, 2] = acc
        acc = h25 + h26 * k05 + h27 * k15 + h28 * k25
        P[k, 2, 5] = acc
        P[k, 5, 2] = acc
        acc = h33 + h36 * k03 + h37 * k13 + h38 * k23
        P[k, 3, 3] = acc
        acc = h34 + h36 * k04 + h37 * k14 + h38 * k24
        P[k, 3, 4] = acc
        P[k, 4, 3] = acc
        acc = h35 + h36 * k05 + h37 * k15 + h38 * k25
        P[k, 3, 5] = acc
        P[k, 5, 3] = acc
        acc = h44 + h46 * k04 + h47 * k14 + h48 * k24
        P[k, 4, 4] = acc
        acc = h45 + h46 * k05 + h47 * k15 + h48 * k25
        P[k, 4, 5] = acc
        P[k, 5, 4] = acc
        acc = h55 + h56 * k05 + h57 * k15 + h58 * k25
        P[k, 5, 5] = acc
        # the parameters: Z = C_k + F' Gam', M = -Huu^-1 Zu, Gam = Zx + Hxu M
        if mp == 1:
            z0 = C[k, 0, 0] + alpha[0] * g0 + beta[0] * g3
            z1 = C[k, 1, 0] + alpha[0] * g1 + beta[0] * g4
            z2 = C[k, 2, 0] + alpha[0] * g2 + beta[0] * g5
            z3 = C[k, 3, 0] + alpha[1] * g0 + beta[1] * g3
            z4 = C[k, 4, 0] + alpha[1] * g1 + beta[1] * g4
            z5 = C[k, 5, 0] + alpha[1] * g2 + beta[1] * g5
            z6 = C[k, 6, 0] + alpha[2] * g0 + beta[2] * g3
            z7 = C[k, 7, 0] + alpha[2] * g1 + beta[2] * g4
            z8 = C[k, 8, 0] + alpha[2] * g2 + beta[2] * g5
            v0 = z6 * i00
            v1 = (z7 - l10 * v0) * i11
            v2 = (z8 - l20 * v0 - l21 * v1) * i22
            v2 = v2 * i22
            v1 = (v1 - l21 * v2) * i11
            v0 = (v0 - l10 * v1 - l20 * v2) * i00
            M[k, 0, 0] = -v0
            M[k, 1, 0] = -v1
            M[k, 2, 0] = -v2
            g0 = z0 - h06 * v0 - h07 * v1 - h08 * v2
            Gam[k, 0, 0] = g0
            g1 = z1 - h16 * v0 - h17 * v1 - h18 * v2
            Gam[k, 1, 0] = g1
            g2 = z2 - h26 * v0 - h27 * v1 - h28 * v2
            Gam[k, 2, 0] = g2
            g3 = z3 - h36 * v0 - h37 * v1 - h38 * v2
            Gam[k, 3, 0] = g3
            g4 = z4 - h46 * v0 - h47 * v1 - h48 * v2
            Gam[k, 4, 0] = g4
            g5 = z5 - h56 * v0 - h57 * v1 - h58 * v2
            Gam[k, 5, 0] = g5
            psi00 += z6 * -v0 + z7 * -v1 + z8 * -v2
            continue
        for q_ in range(mp):
            z0 = C[k, 0, q_] + alpha[0] * Gp[0, q_] + beta[0] * Gp[3, q_]
            z1 = C[k, 1, q_] + alpha[0] * Gp[1, q_] + beta[0] * Gp[4, q_]
            z2 = C[k, 2, q_] + alpha[0] * Gp[2, q_] + beta[0] * Gp[5, q_]
            z3 = C[k, 3, q_] + alpha[1] * Gp[0, q_] + beta[1] * Gp[3, q_]
            z4 = C[k, 4, q_] + alpha[1] * Gp[1, q_] + beta[1] * Gp[4, q_]
            z5 = C[k, 5, q_] + alpha[1] * Gp[2, q_] + beta[1] * Gp[5, q_]
            z6 = C[k, 6, q_] + alpha[2] * Gp[0, q_] + beta[2] * Gp[3, q_]
            z7 = C[k, 7, q_] + alpha[2] * Gp[1, q_] + beta[2] * Gp[4, q_]
            z8 = C[k, 8, q_] + alpha[2] * Gp[2, q_] + beta[2] * Gp[5, q_]
            Z[6, q_] = z6
            Z[7, q_] = z7
            Z[8, q_] = z8
            v0 = z6 * i00
            v1 = (z7 - l10 * v0) * i11
            v2 = (z8 - l20 * v0 - l21 * v1) * i22
            v2 = v2 * i22
            v1 = (v1 - l21 * v2) * i11
            v0 = (v0 - l10 * v1 - l20 * v2) * i00
            M[k, 0, q_] = -v0
            M[k, 1, q_] = -v1
            M[k, 2, q_] = -v2
            Gam[k, 0, q_] = z0 - h06 * v0 - h07 * v1 - h08 * v2
            Gam[k, 1, q_] = z1 - h16 * v0 - h17 * v1 - h18 * v2
            Gam[k, 2, q_] = z2 - h26 * v0 - h27 * v1 - h28 * v2
            Gam[k, 3, q_] = z3 - h36 * v0 - h37 * v1 - h38 * v2
            Gam[k, 4, q_] = z4 - h46 * v0 - h47 * v1 - h48 * v2
            Gam[k, 5, q_] = z5 - h56 * v0 - h57 * v1 - h58 * v2
        for q_ in range(mp):
            for r_ in range(mp):
                Psi[q_, r_] += (
                    Z[6, q_] * M[k, 0, r_] + Z[7, q_] * M[k, 1, r_] + Z[8, q_] * M[k, 2, r_]
                )
    if mp == 1:
        Psi[0, 0] = psi00
    return -1
