"""The SCP's arithmetic around the subproblem solver, compiled
(:mod:`rrr_pin.redundancy._compiled`; used by :mod:`rrr_pin.redundancy.scp` and its
parts): the rows' linearisation, the effort samples and their linear models, the
curvature and the positive part of its 3x3 blocks (:func:`psd_part_3x3`, for
:func:`rrr_pin.redundancy.scp_model.positive_part`), the subproblem's blocks, bounds and
epigraph rows, the clean-up of a solution, and the checks' products, each one pass over
the rows where NumPy took tens of temporaries."""

from __future__ import annotations

import numpy as np

from ._compiled_base import F1, F2, F3, F4, I1, _inlined, _inner, _jit, b1, f8, i8

__all__ = [
    "block_matvec",
    "block_quadratic",
    "bound_complementarity",
    "clean_up",
    "dynamics_rows",
    "dynamics_transpose",
    "epigraph_rows",
    "integrate_rows",
    "linearise_rows",
    "point_samples",
    "psd_part_3x3",
    "row_samples",
    "sample_curvature_rows",
    "sample_products",
    "stage_blocks",
    "stage_bounds",
    "step_states",
    "weighted_normal_rows",
]


@_jit(F3, F2, F2)
def block_matvec(Q, z, out):
    """out[k] = Q[k] @ z[k] for the rows' (3 ns)x(3 ns) blocks (the IPM's, and the
    verification's products by the stage form,
    :func:`rrr_pin.redundancy.scp.verify_solution`)."""
    nv = Q.shape[1]
    for k in range(Q.shape[0]):
        for i in range(nv):
            acc = 0.0
            for j in range(nv):
                acc += Q[k, i, j] * z[k, j]
            out[k, i] = acc


@_jit(F3, F3)
def psd_part_3x3(blocks, out):
    """out[b] = the positive semidefinite part of the symmetric 3x3 block blocks[b]
    (eigenvalues below 0 set to 0).

    In closed form where that is exact to round-off: the eigenvalues by the
    trigonometric formula; where all three have one sign the part is the block or 0,
    else it needs only the eigenvector of the eigenvalue of the other sign (lambda v v'
    for one positive, A - lambda v v' for one negative), which that sign keeps apart
    from the other two (gap >= |lambda|), by cross products of the rows of A - lambda I,
    its eigenvalue then the Rayleigh quotient. A block with an eigenvalue within 10x the
    formula's error bound of zero (its sign unsure) or an eigenvector whose residual
    exceeds 1e-14 of the block goes to cyclic Jacobi rotations to round-off
    (:func:`_psd_part_jacobi`)."""
    nb = blocks.shape[0]
    A = np.zeros((3, 3))
    V = np.zeros((3, 3))
    for b in range(nb):
        a00 = blocks[b, 0, 0]
        a11 = blocks[b, 1, 1]
        a22 = blocks[b, 2, 2]
        a01 = 0.5 * (blocks[b, 0, 1] + blocks[b, 1, 0])
        a02 = 0.5 * (blocks[b, 0, 2] + blocks[b, 2, 0])
        a12 = 0.5 * (blocks[b, 1, 2] + blocks[b, 2, 1])
        scale = max(abs(a00), abs(a11), abs(a22), abs(a01), abs(a02), abs(a12))
        if scale == 0.0:
            out[b] = 0.0
            continue
        q = (a00 + a11 + a22) / 3.0
        p1 = a01 * a01 + a02 * a02 + a12 * a12
        d0, d1, d2 = a00 - q, a11 - q, a22 - q
        pp = np.sqrt((d0 * d0 + d1 * d1 + d2 * d2 + 2.0 * p1) / 6.0)
        done = False
        if pp > 0.0 and p1 > 0.0:
            ip = 1.0 / pp
            b00, b11, b22 = d0 * ip, d1 * ip, d2 * ip
            b01, b02, b12 = a01 * ip, a02 * ip, a12 * ip
            det = b00 * (b11 * b22 - b12 * b12) - b01 * (b01 * b22 - b12 * b02)
            det += b02 * (b01 * b12 - b11 * b02)
            r = min(max(0.5 * det, -1.0), 1.0)
            phi = np.arccos(r) / 3.0
            l1 = q + 2.0 * pp * np.cos(phi)
            l3 = q + 2.0 * pp * np.cos(phi + 2.0 * np.pi / 3.0)
            l2 = 3.0 * q - l1 - l3
            # the eigenvalues' error bound: an error dr ~ 1e-15 in r moves phi by
            # min(dr / sqrt(1 - r^2), sqrt(2 dr)) (large only for a nearly repeated
            # pair), each eigenvalue by 2/3 p that
            dr = 1e-15
            one = 1.0 - r * r
            dphi = min(dr / np.sqrt(one), np.sqrt(2.0 * dr)) if one > 0.0 else np.sqrt(2.0 * dr)
            tol = 10.0 * (2.0 * pp * dphi + 1e-15 * scale)
            if min(abs(l1), abs(l2), abs(l3)) > tol:
                if l3 > 0.0:  # positive definite
                    out[b, 0, 0], out[b, 1, 1], out[b, 2, 2] = a00, a11, a22
                    out[b, 0, 1] = out[b, 1, 0] = a01
                    out[b, 0, 2] = out[b, 2, 0] = a02
                    out[b, 1, 2] = out[b, 2, 1] = a12
                    done = True
                elif l1 < 0.0:  # negative definite
                    out[b] = 0.0
                    done = True
                else:
                    lam = l1 if l2 < 0.0 else l3  # the eigenvalue of the other sign
                    m00, m11, m22 = a00 - lam, a11 - lam, a22 - lam
                    # cross products of the rows of A - lam I; the largest is v's direction
                    c0 = a01 * a12 - a02 * m11
                    c1 = a02 * a01 - m00 * a12
                    c2 = m00 * m11 - a01 * a01
                    e0 = a01 * m22 - a02 * a12
                    e1 = a02 * a02 - m00 * m22
                    e2 = m00 * a12 - a01 * a02
                    f0 = m11 * m22 - a12 * a12
                    f1 = a12 * a02 - a01 * m22
                    f2 = a01 * a12 - m11 * a02
                    nc = c0 * c0 + c1 * c1 + c2 * c2
                    ne = e0 * e0 + e1 * e1 + e2 * e2
                    nf = f0 * f0 + f1 * f1 + f2 * f2
                    if ne > nc and ne >= nf:
                        c0, c1, c2, nc = e0, e1, e2, ne
                    elif nf > nc:
                        c0, c1, c2, nc = f0, f1, f2, nf
                    if nc > 0.0:
                        inv = 1.0 / np.sqrt(nc)
                        v0, v1, v2 = c0 * inv, c1 * inv, c2 * inv
                        w0 = a00 * v0 + a01 * v1 + a02 * v2
                        w1 = a01 * v0 + a11 * v1 + a12 * v2
                        w2 = a02 * v0 + a12 * v1 + a22 * v2
                        lam = v0 * w0 + v1 * w1 + v2 * w2  # (Rayleigh quotient)
                        res = max(abs(w0 - lam * v0), abs(w1 - lam * v1), abs(w2 - lam * v2))
                        if res <= 1e-14 * scale:
                            # lam v v' (lam the one positive eigenvalue), else A - lam v v'
                            # (lam the one negative one)
                            if lam > 0.0:
                                o00, o11, o22 = lam * v0 * v0, lam * v1 * v1, lam * v2 * v2
                                o01, o02, o12 = lam * v0 * v1, lam * v0 * v2, lam * v1 * v2
                            else:
                                o00 = a00 - lam * v0 * v0
                                o11 = a11 - lam * v1 * v1
                                o22 = a22 - lam * v2 * v2
                                o01 = a01 - lam * v0 * v1
                                o02 = a02 - lam * v0 * v2
                                o12 = a12 - lam * v1 * v2
                            out[b, 0, 0], out[b, 1, 1], out[b, 2, 2] = o00, o11, o22
                            out[b, 0, 1] = out[b, 1, 0] = o01
                            out[b, 0, 2] = out[b, 2, 0] = o02
                            out[b, 1, 2] = out[b, 2, 1] = o12
                            done = True
        if not done:
            _psd_part_jacobi(blocks, b, A, V, out)


@_inner
def _psd_part_jacobi(blocks, b, A, V, out):
    """out[b] = the positive semidefinite part of block b, by cyclic Jacobi rotations to
    round-off (A, V: 3x3 work arrays)."""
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
        return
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


@_jit(F3, F2, F1, I1, F3, F2)
def weighted_normal_rows(J, r, w, step, H, g):
    """H[step_j] += w_j J_j' J_j and g[step_j] += w_j J_j' r_j over the samples j
    (J: (M, ns, 3 ns), r: (M, ns), w: (M,); ns sliders): the Gauss-Newton blocks of weighted sums of
    squares ``w_j ||r_j + J_j x||^2 / 2`` per row (the SCP's subproblem objective).
    The blocks' upper triangles are summed, then mirrored into the rows touched, whose
    lower triangles are overwritten (H must come in symmetric; it leaves symmetric to the
    last bit): 0.25 against 0.46 ms per call for summing every entry, on the paper run's
    1,357 samples."""
    ne, nv = J.shape[1], J.shape[2]
    if ne == 3 and nv == 9:
        _weighted_normal_rows(J, r, w, step, H, g, 3, 9)
    else:
        _weighted_normal_rows(J, r, w, step, H, g, ne, nv)


@_inlined
def _weighted_normal_rows(J, r, w, step, H, g, ne, nv):
    """:func:`weighted_normal_rows` with its sizes ne, nv given: constants where its
    caller's are (the 3-RRR's, a fast path: the loops unrolled), inlined."""
    n = H.shape[0]
    touched = np.zeros(n, np.bool_)
    for m_ in range(J.shape[0]):
        k = step[m_]
        wm = w[m_]
        if wm == 0.0:
            continue
        touched[k] = True
        for a in range(ne):
            ra = wm * r[m_, a]
            for i in range(nv):
                ja = wm * J[m_, a, i]
                if ja == 0.0:
                    continue
                g[k, i] += ra * J[m_, a, i]
                for j in range(i, nv):
                    H[k, i, j] += ja * J[m_, a, j]
    for k in range(n):
        if touched[k]:
            for i in range(nv):
                for j in range(i):
                    H[k, i, j] = H[k, j, i]


@_jit(F3, F2, f8, F4, F2, F2, F2, f8)
def stage_blocks(H, g, reg, Hc, s, sd, u, scale):
    """The subproblem's row blocks from the Gauss-Newton sums of
    :func:`weighted_normal_rows`, in place: ``H <- scale (2 (H + reg I_u) + Hc)`` and
    ``g <- scale (2 g - Hc xbar)``. ``reg`` is added to the accelerations' diagonal
    (2 ns .. 3 ns - 1, ns sliders); ``Hc`` (n, ns, 3, 3) is the curvature's block per row
    and slider j in its (s_j, sd_j, u_j), i.e. on the entries (ns a + j, ns c + j), taken
    about the iterate ``xbar = (s, sd, u)`` (each (n, ns)); an empty ``Hc`` (0 rows) adds
    none. (One pass
    over the rows instead of NumPy's seven temporaries: 0.15 against 1.6 ms per
    subproblem on the paper run, line-profiled.)"""
    n = H.shape[0]
    ns = s.shape[1]
    nv = 3 * ns
    curv = Hc.shape[0] > 0
    for k in range(n):
        for i in range(nv):
            for j in range(nv):
                v = H[k, i, j]
                if i == j and i >= 2 * ns:
                    v += reg
                H[k, i, j] = 2.0 * v
            g[k, i] = 2.0 * g[k, i]
        if curv:
            for j in range(ns):
                x0, x1, x2 = s[k, j], sd[k, j], u[k, j]
                for a in range(3):
                    for c in range(3):
                        H[k, ns * a + j, ns * c + j] += Hc[k, j, a, c]
                    hx = Hc[k, j, a, 0] * x0 + Hc[k, j, a, 1] * x1 + Hc[k, j, a, 2] * x2
                    g[k, ns * a + j] -= hx
        for i in range(nv):
            for j in range(nv):
                H[k, i, j] = scale * H[k, i, j]
            g[k, i] = scale * g[k, i]


@_inner
def curvature_rows(hss, hsd, offset, step, out):
    """out[step_j, i] += M_j' [[hss_ji, hsd_ji], [hsd_ji, 0]] M_j per sample j and
    slider i, M_j = [[1, o, o^2/2], [0, 1, o]] (o = offset_j): a sample's curvature in
    its own (s, sd) as a block in its row's (s, sd, u) (out: (n, ns, 3, 3))."""
    for m_ in range(hss.shape[0]):
        k = step[m_]
        o = offset[m_]
        m0 = (1.0, o, 0.5 * o * o)
        m1 = (0.0, 1.0, o)
        for i in range(hss.shape[1]):
            a = hss[m_, i]
            b = hsd[m_, i]
            if a == 0.0 and b == 0.0:
                continue
            for p in range(3):
                for q in range(3):
                    out[k, i, p, q] += a * m0[p] * m0[q] + b * (m0[p] * m1[q] + m1[p] * m0[q])


@_jit(F3, F2, I1, F2)
def sample_products(J, x, step, out):
    """out[m] = J[m] @ x[step[m]]: the linear part of each effort sample's model
    (J: (M, ns, 3 ns) its derivatives in its step's row state, x: (n, 3 ns) the rows'
    states;
    measured on the paper run's 1,357 samples: 51 against 175 us for NumPy's einsum of
    the gathered states)."""
    for m_ in range(J.shape[0]):
        k = step[m_]
        for a in range(J.shape[1]):
            acc = 0.0
            for i in range(J.shape[2]):
                acc += J[m_, a, i] * x[k, i]
            out[m_, a] = acc


@_jit(F2, F3, F3, F3, F3, F2, F2, F2, F2, F2, F2, F2, F2, F2, F3, F3, F2, F2)
def linearise_rows(tau0, Ts, Tsd, Tss, Tssd, b, f0, fs, fsdd, s, sd, u, tau, f, dtau, df, tb, fb):
    """The efforts of the path's rows at the slider state (s, sd, u) (each (n, ns), ns
    sliders) from their polynomials (:class:`rrr_pin.redundancy.scp_model.PathPolynomials`),
    with their derivatives in (s, sd, u) (dtau, df: (n, ns, 3 ns), every entry written)
    and the efforts just before rows 1..n-1 (tb, fb: (n - 1, ns); the rows' own with the
    previous row's acceleration, exact: the efforts are affine in it). One pass instead
    of NumPy's ~30 temporaries."""
    ns = s.shape[1]
    if ns == 3:
        _linearise_rows(
            tau0, Ts, Tsd, Tss, Tssd, b, f0, fs, fsdd, s, sd, u, tau, f, dtau, df, tb, fb, 3
        )
    else:
        _linearise_rows(
            tau0, Ts, Tsd, Tss, Tssd, b, f0, fs, fsdd, s, sd, u, tau, f, dtau, df, tb, fb, ns
        )


@_inlined
def _linearise_rows(
    tau0, Ts, Tsd, Tss, Tssd, b, f0, fs, fsdd, s, sd, u, tau, f, dtau, df, tb, fb, ns
):
    """:func:`linearise_rows` with its sizes ns given: constants where its
    caller's are (the 3-RRR's, a fast path: the loops unrolled), inlined."""
    n = s.shape[0]
    for k in range(n):
        for a in range(ns):
            t = tau0[k, a]
            acc = 0.0
            for j in range(ns):
                acc += Ts[k, a, j] * s[k, j]
            t += acc
            acc = 0.0
            for j in range(ns):
                acc += Tsd[k, a, j] * sd[k, j]
            t += acc
            acc = 0.0
            for j in range(ns):
                acc += Tss[k, a, j] * (s[k, j] * s[k, j])
            t += acc
            acc = 0.0
            for j in range(ns):
                acc += Tssd[k, a, j] * (s[k, j] * sd[k, j])
            t += acc
            tau[k, a] = t + b[k, a] * u[k, a]
            f[k, a] = f0[k, a] + fs[k, a] * s[k, a] + fsdd[k, a] * u[k, a]
            for j in range(ns):
                dtau[k, a, j] = (
                    Ts[k, a, j] + 2.0 * Tss[k, a, j] * s[k, j] + Tssd[k, a, j] * sd[k, j]
                )
                dtau[k, a, ns + j] = Tsd[k, a, j] + Tssd[k, a, j] * s[k, j]
                dtau[k, a, 2 * ns + j] = 0.0
                df[k, a, j] = 0.0
                df[k, a, ns + j] = 0.0
                df[k, a, 2 * ns + j] = 0.0
            dtau[k, a, 2 * ns + a] = b[k, a]
            df[k, a, a] = fs[k, a]
            df[k, a, 2 * ns + a] = fsdd[k, a]
    for k in range(1, n):
        for a in range(ns):
            du = u[k - 1, a] - u[k, a]
            tb[k - 1, a] = tau[k, a] + b[k, a] * du
            fb[k - 1, a] = f[k, a] + fsdd[k, a] * du


@_inlined
def _sample_model(d, src, o, val, k, s, sd, u, J, c, m_, ns):
    """J[m_] = the derivatives d[src] (ns, 3 ns) in the sliders' own (s, sd, sdd) at ``o`` [s]
    into step k, carried to row k's state x = (s, sd, u) through the step's law
    s = s_k + o sd_k + o^2/2 u_k, sd = sd_k + o u_k (o = 0: the row's own, unchanged);
    c[m_] = val - J[m_] x_k, the linear model's constant."""
    h2 = 0.5 * o * o
    for a in range(ns):
        for j in range(ns):
            d0 = d[src, a, j]
            d1 = d[src, a, ns + j]
            d2 = d[src, a, 2 * ns + j]
            J[m_, a, j] = d0
            J[m_, a, ns + j] = d1 + o * d0
            J[m_, a, 2 * ns + j] = d2 + (h2 * d0 + o * d1)
        acc = 0.0
        for j in range(ns):
            acc += J[m_, a, j] * s[k, j]
        for j in range(ns):
            acc += J[m_, a, ns + j] * sd[k, j]
        for j in range(ns):
            acc += J[m_, a, 2 * ns + j] * u[k, j]
        c[m_, a] = val[a] - acc


@_jit(F2, F2, F3, F2, F2, F2, f8, F3, F2)
def row_samples(tau, tb, dtau, s, sd, u, dt, J, c):
    """The linear models ``tau_j ~ c_j + J_j x_step_j`` of the rows' effort samples:
    rows 0..n-1 (J_j = dtau_j, the rows' own derivatives), then the values just before
    rows 1..n-1 (row k + 1's derivatives carried through row k's law over a whole step
    dt: s = s_k + dt sd_k + dt^2/2 u_k, sd = sd_k + dt u_k) in the state x = (s, sd, u)
    of row k. J: (2n - 1, ns, 3 ns), c: (2n - 1, ns) (the first 2n - 1 rows written)."""
    ns = s.shape[1]
    if ns == 3:
        _row_samples(tau, tb, dtau, s, sd, u, dt, J, c, 3)
    else:
        _row_samples(tau, tb, dtau, s, sd, u, dt, J, c, ns)


@_inlined
def _row_samples(tau, tb, dtau, s, sd, u, dt, J, c, ns):
    """:func:`row_samples` with its sizes ns given: constants where its
    caller's are (the 3-RRR's, a fast path: the loops unrolled), inlined."""
    n = s.shape[0]
    for m_ in range(n):
        _sample_model(dtau, m_, 0.0, tau[m_], m_, s, sd, u, J, c, m_, ns)
    for k in range(n - 1):
        _sample_model(dtau, k + 1, dt, tb[k], k, s, sd, u, J, c, n + k, ns)


@_jit(F2, F3, F3, F1, I1, F4)
def sample_curvature_rows(w, Tss, Tssd, offset, step, out):
    """out[step_j] += the curvature of ``w_j . tau_j`` (w: (M, ns)) per sample j, in its
    row's (s, sd, u) per slider (out: (n, ns, 3, 3)): the torques' second derivatives in
    the sample's own (s_i, sd_i) are ``[[2 sum_a w_a Tss_ai, sum_a w_a Tssd_ai],
    [., 0]]`` (Tss, Tssd: (M, ns, ns)), carried to the row as in :func:`curvature_rows`."""
    ns = w.shape[1]
    if ns == 3:
        _sample_curvature_rows(w, Tss, Tssd, offset, step, out, 3)
    else:
        _sample_curvature_rows(w, Tss, Tssd, offset, step, out, ns)


@_inlined
def _sample_curvature_rows(w, Tss, Tssd, offset, step, out, ns):
    """:func:`sample_curvature_rows` with its sizes ns given: constants where its
    caller's are (the 3-RRR's, a fast path: the loops unrolled), inlined."""
    hss = np.empty((w.shape[0], ns))
    hsd = np.empty((w.shape[0], ns))
    for m_ in range(w.shape[0]):
        for i in range(ns):
            a_ss = 0.0
            a_sd = 0.0
            for a in range(ns):
                a_ss += w[m_, a] * Tss[m_, a, i]
                a_sd += w[m_, a] * Tssd[m_, a, i]
            hss[m_, i] = 2.0 * a_ss
            hsd[m_, i] = a_sd
    curvature_rows(hss, hsd, offset, step, out)


@_jit(F1, i8, f8, f8, b1, f8, F2, F2, F2)
def clean_up(z, n, a, margin, rest, dt, s, sd, u):
    """The SCP's clean-up of a subproblem's solution z (rows' (s, sd, u) in its first
    3 ns n entries, ns sliders): accelerations clipped to +-a; at rest, the last row's
    set to 0 and the minimum-norm correction of the free rows' (|u| < a (1 - margin), not
    the last) accelerations that brings each slider to rest on the last row, clipped
    again; then (s, sd) integrated exactly from rest at 0 (s, sd, u: (n, ns), written)."""
    ns = u.shape[1]
    nv = 3 * ns
    for k in range(n):
        for i in range(ns):
            v = z[nv * k + 2 * ns + i]
            u[k, i] = min(max(v, -a), a)
    if rest and n > 2:
        for i in range(ns):
            u[n - 1, i] = 0.0
        lim = a * (1.0 - margin)
        for i in range(ns):
            # end state (s, sd) on the last row: E u with E[0, k] = dt^2 (m - 1/2),
            # E[1, k] = dt, m = n - 1 - k steps to go
            e0 = 0.0
            e1 = 0.0
            g00 = 0.0
            g01 = 0.0
            g11 = 0.0
            count = 0
            for k in range(n - 1):
                m = n - 1 - k
                c0 = dt * dt * (m - 0.5)
                e0 += c0 * u[k, i]
                e1 += dt * u[k, i]
                if abs(u[k, i]) < lim:
                    g00 += c0 * c0
                    g01 += c0 * dt
                    g11 += dt * dt
                    count += 1
            if count >= 2:
                det = g00 * g11 - g01 * g01
                d0 = (g11 * e0 - g01 * e1) / det
                d1 = (g00 * e1 - g01 * e0) / det
                for k in range(n - 1):
                    if abs(u[k, i]) < lim:
                        c0 = dt * dt * (n - 1 - k - 0.5)
                        v = u[k, i] - (c0 * d0 + dt * d1)
                        u[k, i] = min(max(v, -a), a)
    integrate_rows(u, dt, s, sd)


@_jit(F2, f8, F2, F2)
def integrate_rows(u, dt, s, sd):
    """(s, sd) (n, ns) of piecewise-constant accelerations u (n, ns) from rest at 0,
    exactly: sd_k+1 = sd_k + dt u_k, s_k+1 = s_k + dt sd_k + dt^2/2 u_k."""
    n, ns = u.shape[0], u.shape[1]
    h2 = 0.5 * dt * dt
    for i in range(ns):
        s[0, i] = 0.0
        sd[0, i] = 0.0
    for k in range(1, n):
        for i in range(ns):
            sd[k, i] = sd[k - 1, i] + dt * u[k - 1, i]
            s[k, i] = s[k - 1, i] + (dt * sd[k - 1, i] + h2 * u[k - 1, i])


@_jit(F2, f8, b1, F1)
def dynamics_rows(zs, dt, rest, out):
    """A z of the stage form's equalities (zs: (n, 3 ns) rows' (s, sd, u), ns sliders):
    entries 2 (ns k + i) and 2 (ns k + i) + 1 are slider i's integration of s and sd from
    row k to k + 1, then the first row's (s, sd) and, at rest, the last row's 3 ns
    variables."""
    n, nv = zs.shape[0], zs.shape[1]
    ns = nv // 3
    h2 = 0.5 * dt * dt
    me = ns * (n - 1)
    for k in range(n - 1):
        for i in range(ns):
            r = 2 * (ns * k + i)
            out[r] = zs[k + 1, i] - zs[k, i] - dt * zs[k, ns + i] - h2 * zs[k, 2 * ns + i]
            out[r + 1] = zs[k + 1, ns + i] - zs[k, ns + i] - dt * zs[k, 2 * ns + i]
    for i in range(2 * ns):
        out[2 * me + i] = zs[0, i]
    if rest:
        for i in range(nv):
            out[2 * me + 2 * ns + i] = zs[n - 1, i]


@_jit(F1, f8, b1, F2)
def dynamics_transpose(v, dt, rest, out):
    """out (n, 3 ns) += A' v for the equalities of :func:`dynamics_rows`."""
    n, nv = out.shape[0], out.shape[1]
    ns = nv // 3
    h2 = 0.5 * dt * dt
    me = ns * (n - 1)
    for k in range(n - 1):
        for i in range(ns):
            ys = v[2 * (ns * k + i)]
            yv = v[2 * (ns * k + i) + 1]
            out[k + 1, i] += ys
            out[k + 1, ns + i] += yv
            out[k, i] -= ys
            out[k, ns + i] -= dt * ys + yv
            out[k, 2 * ns + i] -= h2 * ys + dt * yv
    for i in range(2 * ns):
        out[0, i] += v[2 * me + i]
    if rest:
        for i in range(nv):
            out[n - 1, i] += v[2 * me + 2 * ns + i]


@_jit(F4, F2, F2, F2)
def block_quadratic(H, d0, d1, d2):
    """``sum_k,j d_kj' H_kj d_kj`` with d_kj = (d0, d1, d2)[k, j] (each (n, ns)) for blocks
    H (n, ns, 3, 3): :func:`rrr_pin.redundancy.scp_model.quadratic_form` of 3x3 blocks."""
    acc = 0.0
    for k in range(H.shape[0]):
        for j in range(H.shape[1]):
            x0 = d0[k, j]
            x1 = d1[k, j]
            x2 = d2[k, j]
            for a in range(3):
                xa = x0 if a == 0 else (x1 if a == 1 else x2)
                acc += xa * (H[k, j, a, 0] * x0 + H[k, j, a, 1] * x1 + H[k, j, a, 2] * x2)
    return acc


@_jit(F1, F1, F1, F1)
def bound_complementarity(z, lb, ub, zb):
    """The largest |multiplier x slack| of the bounds lb <= z <= ub whose multiplier
    zb (its lower bound's part negative, its upper's positive) is active, and 0 if none:
    a solution's complementarity (:func:`rrr_pin.redundancy.scp.verify_solution`; an
    infinite slack with an active multiplier gives inf)."""
    worst = 0.0
    for i in range(z.shape[0]):
        m = zb[i]
        if m < 0.0:
            v = -m * (z[i] - lb[i])
        elif m > 0.0:
            v = m * (ub[i] - z[i])
        else:
            continue
        if v > worst or v != v:
            worst = v
    return worst


@_jit(F3, F2, I1, f8, F2, I1, F1)
def epigraph_rows(J, c, step, scale, g, g_row, h):
    """The ``peak`` epigraph's rows in stage form, two per sample m and torque a
    (r = ns m + a, ns torques): ``scale (c + J x) <= t`` and ``-scale (c + J x) <= t`` on
    the sample's row, i.e. g[2r] = scale J[m, a], g[2r + 1] = -g[2r], h[2r] = -scale
    c[m, a], h[2r + 1] = -h[2r] (J: (M, ns, 3 ns), c: (M, ns); g: (2 ns M, 3 ns), g_row,
    h: (2 ns M,))."""
    ns, nv = J.shape[1], J.shape[2]
    if ns == 3 and nv == 9:
        _epigraph_rows(J, c, step, scale, g, g_row, h, 3, 9)
    else:
        _epigraph_rows(J, c, step, scale, g, g_row, h, ns, nv)


@_inlined
def _epigraph_rows(J, c, step, scale, g, g_row, h, ns, nv):
    """:func:`epigraph_rows` with its sizes ns, nv given: constants where its
    caller's are (the 3-RRR's, a fast path: the loops unrolled), inlined."""
    for m_ in range(J.shape[0]):
        k = step[m_]
        for a in range(ns):
            r = 2 * (ns * m_ + a)
            for i in range(nv):
                v = scale * J[m_, a, i]
                g[r, i] = v
                g[r + 1, i] = -v
            g_row[r] = k
            g_row[r + 1] = k
            ch = scale * c[m_, a]
            h[r] = -ch
            h[r + 1] = ch


@_jit(I1, F1, F2, F2, F2, F2, F2, F2)
def step_states(step, offset, s, sd, u, s_out, sd_out, u_out):
    """The sliders' state at instants ``offset`` [s] into steps ``step`` on the step's
    law: s = s_k + o sd_k + o^2/2 u_k, sd = sd_k + o u_k, sdd = u_k (outputs (m, ns))."""
    for m_ in range(step.shape[0]):
        k = step[m_]
        o = offset[m_]
        for i in range(s.shape[1]):
            s_out[m_, i] = s[k, i] + o * sd[k, i] + 0.5 * o * o * u[k, i]
            sd_out[m_, i] = sd[k, i] + o * u[k, i]
            u_out[m_, i] = u[k, i]


@_jit(F2, F3, F1, I1, F2, F2, F2, F3, F2)
def point_samples(tau, dtau, offset, step, s, sd, u, J, c):
    """Linear models ``tau_m ~ c_m + J_m x_step_m`` of effort samples at instants
    ``offset`` into their steps (tau: (m, ns) their efforts, dtau: (m, ns, 3 ns) derivatives in
    their own (s, sd, sdd)), in the state x = (s, sd, u) of their step's row: the
    derivatives carried through the step's law (as :func:`row_samples` does over a whole
    step). J: (m, ns, 3 ns), c: (m, ns)."""
    for m_ in range(step.shape[0]):
        _sample_model(dtau, m_, offset[m_], tau[m_], step[m_], s, sd, u, J, c, m_, s.shape[1])


@_jit(F2, F2, f8, f8, f8, f8, F2, F2)
def stage_bounds(s, sd, radius, l2m, vm, a, lb, ub):
    """The subproblem's bounds of the rows' (s, sd, u) (lb, ub: (n, 3 ns), ns sliders):
    positions within +-l2m and the trust radius about the iterate s, speeds within +-vm,
    accelerations within +-a; the iterate itself always inside its box (it may sit in the
    margin band of the limits)."""
    ns = s.shape[1]
    for k in range(s.shape[0]):
        for i in range(ns):
            x = s[k, i]
            lb[k, i] = min(max(-l2m, x - radius), x)
            ub[k, i] = max(min(l2m, x + radius), x)
            v = sd[k, i]
            lb[k, ns + i] = min(-vm, v)
            ub[k, ns + i] = max(vm, v)
            lb[k, 2 * ns + i] = -a
            ub[k, 2 * ns + i] = a
