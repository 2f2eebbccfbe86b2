"""Numba kernels of the cascade: rate and Jacobian evaluation, dense LU, the Rosenbrock integrator.

State vector y (length nb + 3): numbers of bodies in the nb flattened bins, then three passive
mass accumulators (g): collisional sink (below the smallest bin), removed (size-dependent removal),
supplied (constant source).  The linear invariant

    M = sum_k m_k y_k + y[nb] + y[nb+1] - y[nb+2]

is conserved exactly by the equations; a Rosenbrock method keeps every linear invariant of the
ODE to rounding (each stage solves (I - h d J) k = F with w^T J = 0 and w^T F = 0).

Method: the L-stable second-order Rosenbrock (W-)method with third-order error estimate of
Shampine & Reichelt (1997, SIAM J. Sci. Comput. 18, 1; MATLAB's ode23s), autonomous form:

    W = I - h d J,  d = 1 / (2 + sqrt 2),  e32 = 6 + sqrt 2
    k1 = W^-1 F(y);  F1 = F(y + h k1 / 2);  k2 = W^-1 (F1 - k1) + k1;  y1 = y + h k2
    k3 = W^-1 (F(y1) - e32 (k2 - F1) - 2 (k1 - F(y)));  err = h (k1 - 2 k2 + k3) / 6

The linear systems are solved in mass units (rows and columns scaled by the bin masses), which
keeps the invariant to ~1e-13 per step even for steps far beyond the stiff time scales.
Step size from err (max norm over bins, weights atol + rtol max(|y|, |y1|)), factor
0.9 err^(-1/3) limited to [0.2, 5]; steps giving a bin below -atol are rejected.
"""
from __future__ import annotations

import numpy as np
from numba import njit

__all__ = ["quadratic_rates", "integrate"]


@njit(cache=True)
def quadratic_rates(Ts, Ss, k0, k1, y, nb, Jt):
    """Transposed Jacobian of the collisional (quadratic) part, in place.

    Jt[l, k] = dF_k / dy_l = 2 sum_j Ts[l, j, k] y_j for bins k, and the sink row k = nb;
    the collision rate is then F_k = Jt[:, k] . y / 2 (F is homogeneous of degree 2).
    Rows/columns >= nb + 1 are left to the caller.  Cost: nb^2 x (bins reached) operations,
    ~1 ms for 101 bins.  Serial on purpose: with prange the thread start-up per call cost more than
    it saved on this 2-core machine under load (12 ms against 1.3 ms per call, measured).
    """
    ns = Jt.shape[0]
    for l in range(nb):
        for k in range(ns):
            Jt[l, k] = 0.0
        for j in range(nb):
            yj = y[j]
            if yj == 0.0:
                continue
            c = 2.0 * yj
            for k in range(k0[l, j], k1[l, j]):
                Jt[l, k] += c * Ts[l, j, k]
            Jt[l, nb] += c * Ss[l, j]
    for l in range(nb, ns):
        for k in range(ns):
            Jt[l, k] = 0.0


@njit(cache=True)
def _rhs(Ts, Ss, k0, k1, lam, mass, src, y, nb, Jt, F, with_jac):
    """F(y) (and, in Jt, the transposed Jacobian) of the full system: collisions, removal, source."""
    ns = y.shape[0]
    quadratic_rates(Ts, Ss, k0, k1, y, nb, Jt)
    for k in range(ns):
        acc = 0.0
        for l in range(nb):
            acc += Jt[l, k] * y[l]
        F[k] = 0.5 * acc
    removed = 0.0
    supplied = 0.0
    for k in range(nb):
        F[k] += src[k] - lam[k] * y[k]
        removed += lam[k] * mass[k] * y[k]
        supplied += src[k] * mass[k]
    F[nb + 1] = removed
    F[nb + 2] = supplied
    if with_jac:
        for k in range(nb):
            Jt[k, k] -= lam[k]
            Jt[k, nb + 1] = lam[k] * mass[k]


@njit(cache=True)
def _lu_factor(A, piv):
    """In-place LU factorisation with partial pivoting (A = P L U)."""
    n = A.shape[0]
    for c in range(n):
        p = c
        big = abs(A[c, c])
        for r in range(c + 1, n):
            if abs(A[r, c]) > big:
                big = abs(A[r, c])
                p = r
        piv[c] = p
        if p != c:
            for q in range(n):
                tmp = A[c, q]
                A[c, q] = A[p, q]
                A[p, q] = tmp
        d = A[c, c]
        if d == 0.0:
            continue
        for r in range(c + 1, n):
            A[r, c] /= d
            f = A[r, c]
            if f != 0.0:
                for q in range(c + 1, n):
                    A[r, q] -= f * A[c, q]


@njit(cache=True)
def _lu_solve(LU, piv, b):
    """Solve LU x = b in place (b becomes x)."""
    n = LU.shape[0]
    for c in range(n):
        p = piv[c]
        if p != c:
            tmp = b[c]
            b[c] = b[p]
            b[p] = tmp
    for r in range(n):
        acc = b[r]
        for q in range(r):
            acc -= LU[r, q] * b[q]
        b[r] = acc
    for r in range(n - 1, -1, -1):
        acc = b[r]
        for q in range(r + 1, n):
            acc -= LU[r, q] * b[q]
        b[r] = acc / LU[r, r]


@njit(cache=True)
def _solve_scaled(LU, piv, b, sc):
    """Solve W x = b with W' = S W S^-1 factorised: x = S^-1 W'^-1 S b."""
    for k in range(b.shape[0]):
        b[k] *= sc[k]
    _lu_solve(LU, piv, b)
    for k in range(b.shape[0]):
        b[k] /= sc[k]


@njit(cache=True)
def _invariant(y, mass, nb):
    """(mass invariant, its scale = sum of the absolute values of its terms), g."""
    tot = 0.0
    scale = 0.0
    for k in range(nb):
        tot += mass[k] * y[k]
        scale += abs(mass[k] * y[k])
    return tot + y[nb] + y[nb + 1] - y[nb + 2], scale + abs(y[nb]) + abs(y[nb + 1]) + abs(y[nb + 2])


@njit(cache=True)
def integrate(Ts, Ss, k0, k1, lam, mass, src, y0, t0, t_out, rtol, atol, h0, h_max, max_steps,
              st_target, st_projectile, st_coeff, st_yield, st_sink, seed, out):
    """Integrate from t0 through the increasing output times ``t_out`` (s); fills ``out[i] = y(t_out[i])``.

    Stochastic break-ups (``st_*`` non-empty): after every accepted step of length h, the number of
    collisions of each listed pair is drawn from a Poisson law of mean C N_t N_p h (seeded by
    ``seed`` >= 0) and the yields applied pair by pair, each pair limited to the bodies its target
    and projectile bins still hold (half of them when both are the same bin), so no bin goes
    negative (operator splitting: first order in h; limit h with ``h_max``).

    Returns (n_accepted, n_rejected, max over steps of |change of the mass invariant| divided by
    the sum of the absolute values of its terms (bins, sink, removed, supplied), status): status 0 ok, 1 too many steps, 2 step size underflow.
    """
    ns = y0.shape[0]
    nb = ns - 3
    d = 1.0 / (2.0 + np.sqrt(2.0))
    e32 = 6.0 + np.sqrt(2.0)
    y = y0.copy()
    Jt = np.zeros((ns, ns))
    W = np.zeros((ns, ns))
    piv = np.zeros(ns, dtype=np.int64)
    F0 = np.zeros(ns)
    F1 = np.zeros(ns)
    F2 = np.zeros(ns)
    k1v = np.zeros(ns)
    k2v = np.zeros(ns)
    k3v = np.zeros(ns)
    yt = np.zeros(ns)
    y1 = np.zeros(ns)
    Jscratch = np.zeros((ns, ns))
    nst = st_target.shape[0]
    if nst > 0 and seed >= 0:
        np.random.seed(seed)
    draws = np.zeros(nst)
    sc = np.ones(ns)
    for k in range(nb):
        sc[k] = mass[k]
    t = t0
    h = h0
    n_acc = 0
    n_rej = 0
    max_dm = 0.0
    status = 0
    need_jac = True
    for io in range(t_out.shape[0]):
        t_target = t_out[io]
        while t < t_target:
            if n_acc + n_rej >= max_steps:
                status = 1
                break
            if need_jac:
                _rhs(Ts, Ss, k0, k1, lam, mass, src, y, nb, Jt, F0, True)
                need_jac = False
            hs = min(h, h_max, t_target - t)
            last = hs >= t_target - t
            # W = I - hs d J  (J = Jt^T), factorised in mass units: W' = S W S^-1, S = diag(sc)
            for r in range(ns):
                for c in range(ns):
                    W[r, c] = -hs * d * Jt[c, r] * sc[r] / sc[c]
                W[r, r] += 1.0
            _lu_factor(W, piv)
            for k in range(ns):
                k1v[k] = F0[k]
            _solve_scaled(W, piv, k1v, sc)
            for k in range(ns):
                yt[k] = y[k] + 0.5 * hs * k1v[k]
            _rhs(Ts, Ss, k0, k1, lam, mass, src, yt, nb, Jscratch, F1, False)
            for k in range(ns):
                k2v[k] = F1[k] - k1v[k]
            _solve_scaled(W, piv, k2v, sc)
            for k in range(ns):
                k2v[k] += k1v[k]
                y1[k] = y[k] + hs * k2v[k]
            _rhs(Ts, Ss, k0, k1, lam, mass, src, y1, nb, Jscratch, F2, True)
            for k in range(ns):
                k3v[k] = F2[k] - e32 * (k2v[k] - F1[k]) - 2.0 * (k1v[k] - F0[k])
            _solve_scaled(W, piv, k3v, sc)
            err = 0.0
            neg = False
            for k in range(nb):
                wk = atol + rtol * max(abs(y[k]), abs(y1[k]))
                ek = abs(hs / 6.0 * (k1v[k] - 2.0 * k2v[k] + k3v[k])) / wk
                if ek > err:
                    err = ek
                if y1[k] < -atol:
                    neg = True
            if not np.isfinite(err):
                err = 1e10
            if err <= 1.0 and not neg:
                m_before, m_scale = _invariant(y, mass, nb)
                for k in range(ns):
                    y[k] = y1[k]
                if nst > 0:
                    for i in range(nst):
                        lamd = st_coeff[i] * y[st_target[i]] * y[st_projectile[i]] * hs
                        draws[i] = np.random.poisson(lamd) if lamd > 0.0 else 0.0
                    # apply the events pair by pair, never taking more bodies than a bin holds
                    for i in range(nst):
                        if draws[i] == 0.0:
                            continue
                        tgt = st_target[i]
                        prj = st_projectile[i]
                        avail = y[tgt] if tgt != prj else 0.5 * y[tgt]
                        if y[prj] < avail:
                            avail = y[prj]
                        nev = min(draws[i], max(avail, 0.0))
                        if nev > 0.0:
                            for k in range(nb):
                                y[k] += nev * st_yield[i, k]
                            y[nb] += nev * st_sink[i]
                        draws[i] = 0.0
                m_after, m_scale2 = _invariant(y, mass, nb)
                dm = abs(m_after - m_before) / max(m_scale, m_scale2, 1e-300)
                if dm > max_dm:
                    max_dm = dm
                t = t + hs if not last else t_target
                n_acc += 1
                # FSAL: F2 and its Jacobian are those of the new state (unless stochastic events)
                if nst > 0:
                    need_jac = True
                else:
                    for r in range(ns):
                        F0[r] = F2[r]
                        for c in range(ns):
                            Jt[r, c] = Jscratch[r, c]
                fac = 5.0 if err == 0.0 else min(5.0, max(0.2, 0.9 * err ** (-1.0 / 3.0)))
                if not last or fac < 1.0:
                    h = hs * fac
            else:
                n_rej += 1
                fac = 0.5 if neg else max(0.2, 0.9 * err ** (-1.0 / 3.0))
                h = hs * fac
                if h < 1e-12 * max(abs(t), 1.0):
                    status = 2
                    break
        if status != 0:
            break
        for k in range(ns):
            out[io, k] = y[k]
    return n_acc, n_rej, max_dm, status
