"""The numba kernels the C period map and worst-case sums replaced, kept as the tests' oracle.

The period map of the sampled loop (the same window step as :meth:`SampledLoop.step`).

One call runs the N windows of one orbit period: window averages, the median of the
last m, law (8) with its switched constants, the held command and the switched plant in
closed form, with each window's Jacobians. It is the Python step of
:mod:`ebvs_cert.certify.sampled` compiled with numba (tests check the two agree to
rounding on every window); the Python step stays the readable reference.

Law (8) appears here as its formula, the same as the Python step's
:func:`ebvs_cert.model.loop.law_and_gradient` (a copy in this file: numba's on-disk cache
would not see a change in another file); tests check both and their gradients against the
symbolic :func:`~ebvs_cert.model.control_law.law_expression`.

Flags per window (bits of ``flags``): :data:`TIE_Q`, :data:`TIE_L` (the median ties),
:data:`HIGH_GAIN_ZONE`, :data:`SATURATED`, :data:`STUCK`, :data:`ZERO_VELOCITY`.
"""

from __future__ import annotations

import math

import numba
import numpy as np

from ebvs_cert.certify.sampled_kernel import HIGH_GAIN_ZONE, SATURATED, STUCK, TIE_L, TIE_Q, ZERO_VELOCITY

__all__ = ["period_map", "law_and_gradient", "_responses", "_peak_rows"]

# the flag bits are the package's own: the oracle sets the same bits as the code it checks


@numba.njit(cache=True)
def law_and_gradient(t, xv, vh, p1, p2, p3, a, w, K):  # pragma: no cover - compiled
    """Law (8): u and its partial derivatives in (xv_hat, v_hat, p1, p2, p3), as
    :func:`ebvs_cert.model.loop.law_and_gradient`. Its own copy, not that function compiled:
    numba's cache checks only this file, so a kernel calling a function of another file would
    keep running the old code after that file changed."""
    s, c = math.sin(w * t), math.cos(w * t)
    num = p3 + a * w * p1 * c - a * w * w * s - K * (xv * vh - a ** 3 * w * w * s * c * c)
    u = num / p2
    return u, -K * vh / p2, -K * xv / p2, a * w * c / p2, -u / p2, 1.0 / p2


@numba.njit(cache=True, inline="always")
def _median_index(w, m, tie_tol):  # pragma: no cover - compiled
    """Index of the median of w[:m] in a stable sort, and whether two sorted values tie."""
    order = np.argsort(w[:m], kind="mergesort")
    scale = 1e-12
    for j in range(m):
        scale = max(scale, abs(w[j]))
    tie = False
    for j in range(m - 1):
        if w[order[j + 1]] - w[order[j]] <= tie_tol * scale:
            tie = True
    return order[m // 2], tie


@numba.njit(cache=True, inline="always")
def _mode_flow(x0, v0, u, h, p1, p2, p3, J):  # pragma: no cover - compiled
    c = (p2 * u - p3) / p1
    e = math.exp(-p1 * h)
    x1 = x0 + c * h + (v0 - c) * (1.0 - e) / p1
    v1 = c + (v0 - c) * e
    dc_du = p2 / p1
    J[0, 0], J[0, 1], J[0, 2] = 1.0, (1.0 - e) / p1, dc_du * (h - (1.0 - e) / p1)
    J[1, 0], J[1, 1], J[1, 2] = 0.0, e, dc_du * (1.0 - e)
    return x1, v1


@numba.njit(cache=True, inline="always")
def _window_flow(x0, v0, u, h, pf, pb, J):  # pragma: no cover - compiled
    """WindowFlow.__call__: end state, Jacobian J (2, 3) in (x0, v0, u), stuck flag."""
    fwd = v0 > 0
    p = pf if fwd else pb
    q = pb if fwd else pf
    c = (p[1] * u - p[2]) / p[0]
    if (c > 0) == fwd or c == 0.0:
        x1, v1 = _mode_flow(x0, v0, u, h, p[0], p[1], p[2], J)
        return x1, v1, False
    ratio = -c / (v0 - c)
    tau = -math.log(ratio) / p[0]
    if tau >= h:
        x1, v1 = _mode_flow(x0, v0, u, h, p[0], p[1], p[2], J)
        return x1, v1, False
    p1 = p[0]
    dc_du = p[1] / p1
    dtau0, dtau1, dtau2 = 0.0, 1.0 / (p1 * (v0 - c)), -dc_du * v0 / (p1 * c * (v0 - c))
    xc = x0 + c * tau + v0 / p1
    dxc0 = 1.0 + c * dtau0
    dxc1 = 1.0 / p1 + c * dtau1
    dxc2 = dc_du * tau + c * dtau2
    cq = (q[1] * u - q[2]) / q[0]
    if (cq > 0) == fwd or cq == 0.0:
        J[0, 0], J[0, 1], J[0, 2] = dxc0, dxc1, dxc2
        J[1, 0], J[1, 1], J[1, 2] = 0.0, 0.0, 0.0
        return xc, 0.0, True
    r = h - tau
    J2 = np.empty((2, 3))
    x1, v1 = _mode_flow(xc, 0.0, u, r, q[0], q[1], q[2], J2)
    acc2 = q[1] * u - q[2]
    f0, f1 = v1, -q[0] * v1 + acc2
    dxc = (dxc0, dxc1, dxc2)
    dtau = (dtau0, dtau1, dtau2)
    for i in range(3):
        J[0, i] = J2[0, 0] * dxc[i] - f0 * dtau[i]
        J[1, i] = J2[1, 0] * dxc[i] - f1 * dtau[i]
    J[0, 2] += J2[0, 2]
    J[1, 2] += J2[1, 2]
    return x1, v1, False


@numba.njit(cache=True)
def period_map(phase, z0, steps, dt, m, pf, pb, a, w, K, beta, on_reference, sharp, u_max,
               tie_tol, high_gain, lf, lb):  # pragma: no cover - compiled
    """Run ``steps`` windows from z0 at t_k = phase + k dt.

    The car follows the plant (pf, pb: (p1, p2, p3) forward and backward); law (8) is built on
    (lf, lb) and ``beta`` (the plant's own constants, or a model of them: a plant-parameter error).

    Returns (z_end, zs (N, n), A (N, n, n), B (N, n, 2), u (N,), flags (N,), sel (N, 2): the
    windows the medians selected, 0 the newest; du (N, n) and dud (N, 2): the command's gradients
    in the state and in the errors of (xv_hat, v_hat)); ``u_max``
    <= 0 means no limit, ``on_reference`` switches the law on cos(omega t) (else on v_hat),
    ``sharp`` switches by sign (else the tanh blend).
    """
    n = m + 2
    zs = np.empty((steps, n))
    As = np.zeros((steps, n, n))
    Bs = np.zeros((steps, n, 2))
    us = np.empty(steps)
    flags = np.zeros(steps, np.int64)
    sel = np.zeros((steps, 2), np.int64)
    dus = np.zeros((steps, n))
    duds = np.zeros((steps, 2))
    z = z0.copy()
    xs = np.empty(m + 1)
    q = np.empty(m)
    ell = np.empty(m)
    J = np.empty((2, 3))
    du = np.empty(n)
    for k in range(steps):
        t = phase + k * dt
        zs[k] = z
        xs[0] = z[0]
        for j in range(1, m + 1):
            xs[j] = z[1 + j]
        for j in range(m):
            q[j] = (xs[j] * xs[j] - xs[j + 1] * xs[j + 1]) / (2 * dt)
            ell[j] = (xs[j] - xs[j + 1]) / dt
        iq, tq = _median_index(q, m, tie_tol)
        il, tl = _median_index(ell, m, tie_tol)
        sel[k, 0], sel[k, 1] = iq, il
        fl = (TIE_Q if tq else 0) | (TIE_L if tl else 0)
        vh = ell[il]
        sw = math.cos(w * t) if on_reference else vh
        if sharp:
            s, ds = (1.0 if sw > 0 else 0.0), 0.0
        else:
            th = math.tanh(beta * sw)
            s, ds = 0.5 * (1.0 + th), 0.5 * beta * (1.0 - th * th)
        p1 = s * lf[0] + (1 - s) * lb[0]
        p2 = s * lf[1] + (1 - s) * lb[1]
        p3 = s * lf[2] + (1 - s) * lb[2]
        u, g0, g1, g2, g3, g4 = law_and_gradient(t, q[iq], vh, p1, p2, p3, a, w, K)
        if ds != 0.0 and not on_reference:
            g1 += ds * (g2 * (lf[0] - lb[0]) + g3 * (lf[1] - lb[1]) + g4 * (lf[2] - lb[2]))
        if not sharp and not on_reference and abs(beta * vh) < high_gain:
            fl |= HIGH_GAIN_ZONE
        du[:] = 0.0
        pos_q0 = 0 if iq == 0 else 1 + iq
        pos_l0 = 0 if il == 0 else 1 + il
        du[pos_q0] += g0 * xs[iq] / dt
        du[1 + iq + 1] -= g0 * xs[iq + 1] / dt
        du[pos_l0] += g1 / dt
        du[1 + il + 1] -= g1 / dt
        d0, d1 = g0, g1
        if u_max > 0 and abs(u) > u_max:
            u = math.copysign(u_max, u)
            du[:] = 0.0
            d0 = d1 = 0.0
            fl |= SATURATED
        dus[k] = du
        duds[k, 0], duds[k, 1] = d0, d1
        if z[1] == 0.0:
            flags[k] = fl | ZERO_VELOCITY
            return z, zs, As, Bs, us, flags, sel, dus, duds
        x1, v1, stuck = _window_flow(z[0], z[1], u, dt, pf, pb, J)
        if stuck:
            fl |= STUCK
        for i in range(2):
            As[k, i, 0] += J[i, 0]
            As[k, i, 1] += J[i, 1]
            for j in range(n):
                As[k, i, j] += J[i, 2] * du[j]
            Bs[k, i, 0] = J[i, 2] * d0
            Bs[k, i, 1] = J[i, 2] * d1
        As[k, 2, 0] = 1.0
        for j in range(3, n):
            As[k, j, j - 1] = 1.0
        znew = np.empty(n)
        znew[0], znew[1], znew[2] = x1, v1, z[0]
        for j in range(3, n):
            znew[j] = z[j - 1]
        z = znew
        us[k] = u
        flags[k] = fl
    return z, zs, As, Bs, us, flags, sel, dus, duds


@numba.njit(cache=True, nogil=True)
def _responses(A, B):  # pragma: no cover - compiled
    """G[k, j]: the response at step k to the input of step k - N + j (the last period before k)."""
    N, n, _ = A.shape
    p = B.shape[2]
    G = np.zeros((N, N, n, p))
    Phi = np.eye(n)
    for s in range(N):
        j = (N - 1 - s) % N
        G[0, N - 1 - s] = Phi @ B[j]
        Phi = Phi @ A[j]
    for k in range(1, N):
        for j in range(N - 1):
            G[k, j] = A[k - 1] @ G[k - 1, j + 1]
        G[k, N - 1] = B[k - 1]
    return G


@numba.njit(cache=True, nogil=True)
def _peak_rows(A, G, d, C, tail_tol, max_periods, k0, k1):  # pragma: no cover - compiled
    """The sums, rest bounds and fewest periods of the steps k0 <= k < k1 (see :func:`peak_sums`)."""
    N, n, _ = A.shape
    p = G.shape[3]
    D = C.shape[0]
    total = np.zeros((k1 - k0, D))
    tail = np.zeros((k1 - k0, D))
    periods = max_periods
    dw = np.empty(N * p)
    for j in range(N):
        dw[j * p:(j + 1) * p] = d
    for k in range(k0, k1):
        i = k - k0
        M = np.eye(n)  # Phi(k, k - N) = A_{k-1} ... A_{k-N}
        for s in range(N):
            M = A[(k + s) % N] @ M
        Gk = np.empty((n, N * p))  # columns: the responses of one period's inputs
        for j in range(N):
            for q in range(p):
                Gk[:, j * p + q] = G[k, j, :, q]
        F = 0.0
        for col in range(N * p):
            F += math.sqrt(np.sum(Gk[:, col] ** 2)) * dw[col]
        S, Mq, Q = 0.0, np.eye(n), 0
        while Q < 100 * max_periods:
            nq = math.sqrt(np.sum(Mq * Mq))
            if nq <= 0.5 and Q > 0:
                S = S / (1.0 - nq)
                break
            S += nq
            Mq = Mq @ M
            Q += 1
        else:
            S = math.inf
        W = C.copy()
        done = np.zeros(D, np.bool_)
        it = 0
        while True:
            R = np.abs(W @ Gk) @ dw
            it += 1
            W = W @ M
            all_done = True
            for c in range(D):
                if not done[c]:
                    total[i, c] += R[c]
                    tail[i, c] = F * math.sqrt(np.sum(W[c] ** 2)) * S
                    if tail[i, c] <= tail_tol * total[i, c] or it >= max_periods:
                        done[c] = True
                        periods = min(periods, it)
                    else:
                        all_done = False
            if all_done:
                break
    return total, tail, periods
