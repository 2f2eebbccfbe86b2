"""SPH pair loops (gather, parallel over i, no write to j): the hydro and the solid variants.

Conventions.  x_ij = x_i - x_j, v_ij = v_i - v_j, r = |x_ij|, hbar = (h_i + h_j)/2,
grad_i W_ij = x_ij/r dW/dr(r, hbar) (cubic spline, :mod:`sph.kernel`), sums over the neighbour
list of :mod:`sph.neighbours` (pairs with r < h_i + h_j).  Monaghan artificial viscosity for
approaching pairs (v_ij . x_ij < 0):
    mu_ij = hbar v_ij.x_ij / (r^2 + 0.01 hbar^2),
    Pi_ij = (-alpha cbar mu_ij + beta mu_ij^2) / rhobar   (cbar, rhobar pair means), else 0.

Hydro variant (pressure only; no S, no gradv):
    drho_i/dt = sum_j m_j v_ij . grad_i W_ij
    dv_i/dt   = -sum_j m_j (P_i/rho_i^2 + P_j/rho_j^2 + Pi_ij) grad_i W_ij
    du_i/dt   = sum_j m_j (P_i/rho_i^2 + Pi_ij/2) v_ij . grad_i W_ij
Solid variant (sigma = sigma_eff, tension positive; sigma = -P I for a fluid):
    dv_i/dt   = sum_j m_j (sigma_i/rho_i^2 + sigma_j/rho_j^2 - Pi_ij I [+ f_ij^n (R_i + R_j)]) . grad_i W_ij
    du_i/dt   = -sum_j m_j (sigma_i/rho_i^2 [+ f_ij^n (R_i+R_j)/2]) : (v_ij (x) grad_i W_ij)
                + 1/2 sum_j m_j Pi_ij v_ij . grad_i W_ij
    gradv_i   = sum_j (m_j/rho_j) (v_j - v_i) (x) grad_i W_ij   [. L_i if corrected]
    L_i       = (sum_j (m_j/rho_j) (x_j - x_i) (x) grad_i W_ij)^-1  on the dim x dim block
with the artificial stress (Monaghan 2000; Gray, Monaghan & Swift 2001) f_ij = W(r, hbar)/W(dp, hbar),
n = 4 (dp the initial particle spacing), in a separately compiled function (off costs nothing).
With these forms total momentum is conserved to round-off and total energy (kinetic + internal)
exactly in the time-continuous limit.

Every loop also returns, per particle, ``maxmu`` = max_j |mu_ij| over approaching pairs
(cm/s; for the time step).  Rates are overwritten (not accumulated).
"""
from __future__ import annotations

import math

import numpy as np
from numba import njit, prange

from .kernel import dw_shape, hpow, sigma, w_shape

__all__ = ["hydro_pair_loop", "solid_pair_loop", "solid_pair_loop_as", "density_summation", "ARTIFICIAL_STRESS_N"]

ARTIFICIAL_STRESS_N = 4


@njit(parallel=True, cache=True, fastmath={"contract", "arcp", "nsz"})
def hydro_pair_loop(order, start, nb, x, v, m, rho, P, cs, h, dim, alpha, beta,
                    drho, dv, du, maxmu):
    """Hydrodynamic rates; see the module docstring.  All arrays indexed by particle except
    order/start (rank space) and nb (CSR neighbour indices)."""
    n = order.shape[0]
    sg = sigma(dim)
    for k in prange(n):
        i = order[k]
        xi0 = x[i, 0]
        xi1 = x[i, 1]
        xi2 = x[i, 2]
        vi0 = v[i, 0]
        vi1 = v[i, 1]
        vi2 = v[i, 2]
        hi = h[i]
        ci = cs[i]
        rhoi = rho[i]
        pri = P[i] / (rhoi * rhoi)
        a0 = 0.0
        a1 = 0.0
        a2 = 0.0
        dr = 0.0
        de = 0.0
        mm = 0.0
        for jj in range(start[k], start[k + 1]):
            j = nb[jj]
            d0 = xi0 - x[j, 0]
            d1 = xi1 - x[j, 1]
            d2 = xi2 - x[j, 2]
            r2 = d0 * d0 + d1 * d1 + d2 * d2
            hij = 0.5 * (hi + h[j])
            if r2 >= 4.0 * hij * hij or r2 == 0.0:
                continue
            r = math.sqrt(r2)
            fac = sg / (hpow(hij, dim) * hij) * dw_shape(r / hij) / r
            g0 = d0 * fac
            g1 = d1 * fac
            g2 = d2 * fac
            w0 = vi0 - v[j, 0]
            w1 = vi1 - v[j, 1]
            w2 = vi2 - v[j, 2]
            vg = w0 * g0 + w1 * g1 + w2 * g2
            vr = w0 * d0 + w1 * d1 + w2 * d2
            mj = m[j]
            pij = 0.0
            if vr < 0.0:
                mu = hij * vr / (r2 + 0.01 * hij * hij)
                rhoj = rho[j]
                pij = (-alpha * 0.5 * (ci + cs[j]) * mu + beta * mu * mu) / (0.5 * (rhoi + rhoj))
                if -mu > mm:
                    mm = -mu
            rhoj = rho[j]
            f = mj * (pri + P[j] / (rhoj * rhoj) + pij)
            a0 -= f * g0
            a1 -= f * g1
            a2 -= f * g2
            dr += mj * vg
            de += mj * (pri + 0.5 * pij) * vg
        drho[i] = dr
        dv[i, 0] = a0
        dv[i, 1] = a1
        dv[i, 2] = a2
        du[i] = de
        maxmu[i] = mm


@njit(cache=True, inline="always")
def _invert_block(M, dim, L):
    """L = inverse of the dim x dim block of M (3x3), zero elsewhere; identity if singular."""
    for a in range(3):
        for b in range(3):
            L[a, b] = 0.0
    if dim == 1:
        if M[0, 0] != 0.0:
            L[0, 0] = 1.0 / M[0, 0]
        else:
            L[0, 0] = 1.0
        return
    if dim == 2:
        det = M[0, 0] * M[1, 1] - M[0, 1] * M[1, 0]
        if abs(det) < 1e-300:
            L[0, 0] = 1.0
            L[1, 1] = 1.0
            return
        L[0, 0] = M[1, 1] / det
        L[1, 1] = M[0, 0] / det
        L[0, 1] = -M[0, 1] / det
        L[1, 0] = -M[1, 0] / det
        return
    c00 = M[1, 1] * M[2, 2] - M[1, 2] * M[2, 1]
    c01 = M[1, 2] * M[2, 0] - M[1, 0] * M[2, 2]
    c02 = M[1, 0] * M[2, 1] - M[1, 1] * M[2, 0]
    det = M[0, 0] * c00 + M[0, 1] * c01 + M[0, 2] * c02
    if abs(det) < 1e-300:
        L[0, 0] = 1.0
        L[1, 1] = 1.0
        L[2, 2] = 1.0
        return
    L[0, 0] = c00 / det
    L[1, 0] = c01 / det
    L[2, 0] = c02 / det
    L[0, 1] = (M[0, 2] * M[2, 1] - M[0, 1] * M[2, 2]) / det
    L[1, 1] = (M[0, 0] * M[2, 2] - M[0, 2] * M[2, 0]) / det
    L[2, 1] = (M[0, 1] * M[2, 0] - M[0, 0] * M[2, 1]) / det
    L[0, 2] = (M[0, 1] * M[1, 2] - M[0, 2] * M[1, 1]) / det
    L[1, 2] = (M[0, 2] * M[1, 0] - M[0, 0] * M[1, 2]) / det
    L[2, 2] = (M[0, 0] * M[1, 1] - M[0, 1] * M[1, 0]) / det


@njit(cache=True, inline="always")
def _finish_gradv(i, G, M, dim, correct, gradv, L):
    if correct:
        _invert_block(M, dim, L)
        for a in range(3):
            for b in range(3):
                s = 0.0
                for c in range(3):
                    s += G[a, c] * L[c, b]
                gradv[i, a, b] = s
    else:
        for a in range(3):
            for b in range(3):
                gradv[i, a, b] = G[a, b]


@njit(parallel=True, cache=True, fastmath={"contract", "arcp", "nsz"})
def solid_pair_loop(order, start, nb, x, v, m, rho, cs, h, sig, dim, alpha, beta, correct,
                    drho, dv, du, gradv, maxmu):
    """Solid rates with stress sig = sigma_eff (N,3,3) dyn/cm^2; no artificial stress.

    ``correct`` (bool): multiply gradv by the linear-consistency matrix L_i (per particle, not per
    pair).  Writes drho, dv, du, gradv, maxmu."""
    n = order.shape[0]
    sg = sigma(dim)
    for k in prange(n):
        i = order[k]
        T = np.zeros((3, 3))     # sum_j m_j v_ij (x) g
        G = np.zeros((3, 3))     # sum_j V_j (v_j - v_i) (x) g
        M = np.zeros((3, 3))     # sum_j V_j (x_j - x_i) (x) g
        L = np.empty((3, 3))
        si = np.empty((3, 3))
        rhoi = rho[i]
        for a in range(3):
            for b in range(3):
                si[a, b] = sig[i, a, b] / (rhoi * rhoi)
        xi0 = x[i, 0]
        xi1 = x[i, 1]
        xi2 = x[i, 2]
        vi0 = v[i, 0]
        vi1 = v[i, 1]
        vi2 = v[i, 2]
        hi = h[i]
        ci = cs[i]
        a0 = 0.0
        a1 = 0.0
        a2 = 0.0
        av = 0.0
        mm = 0.0
        for jj in range(start[k], start[k + 1]):
            j = nb[jj]
            d0 = xi0 - x[j, 0]
            d1 = xi1 - x[j, 1]
            d2 = xi2 - x[j, 2]
            r2 = d0 * d0 + d1 * d1 + d2 * d2
            hij = 0.5 * (hi + h[j])
            if r2 >= 4.0 * hij * hij or r2 == 0.0:
                continue
            r = math.sqrt(r2)
            fac = sg / (hpow(hij, dim) * hij) * dw_shape(r / hij) / r
            g0 = d0 * fac
            g1 = d1 * fac
            g2 = d2 * fac
            w0 = vi0 - v[j, 0]
            w1 = vi1 - v[j, 1]
            w2 = vi2 - v[j, 2]
            vg = w0 * g0 + w1 * g1 + w2 * g2
            vr = w0 * d0 + w1 * d1 + w2 * d2
            mj = m[j]
            rhoj = rho[j]
            pij = 0.0
            if vr < 0.0:
                mu = hij * vr / (r2 + 0.01 * hij * hij)
                pij = (-alpha * 0.5 * (ci + cs[j]) * mu + beta * mu * mu) / (0.5 * (rhoi + rhoj))
                if -mu > mm:
                    mm = -mu
            rj2 = 1.0 / (rhoj * rhoj)
            # (sigma_i/rho_i^2 + sigma_j/rho_j^2 - Pi I) . g
            s00 = si[0, 0] + sig[j, 0, 0] * rj2 - pij
            s11 = si[1, 1] + sig[j, 1, 1] * rj2 - pij
            s22 = si[2, 2] + sig[j, 2, 2] * rj2 - pij
            s01 = si[0, 1] + sig[j, 0, 1] * rj2
            s02 = si[0, 2] + sig[j, 0, 2] * rj2
            s12 = si[1, 2] + sig[j, 1, 2] * rj2
            a0 += mj * (s00 * g0 + s01 * g1 + s02 * g2)
            a1 += mj * (s01 * g0 + s11 * g1 + s12 * g2)
            a2 += mj * (s02 * g0 + s12 * g1 + s22 * g2)
            av += mj * pij * vg
            T[0, 0] += mj * w0 * g0
            T[0, 1] += mj * w0 * g1
            T[0, 2] += mj * w0 * g2
            T[1, 0] += mj * w1 * g0
            T[1, 1] += mj * w1 * g1
            T[1, 2] += mj * w1 * g2
            T[2, 0] += mj * w2 * g0
            T[2, 1] += mj * w2 * g1
            T[2, 2] += mj * w2 * g2
            Vj = mj / rhoj
            G[0, 0] -= Vj * w0 * g0
            G[0, 1] -= Vj * w0 * g1
            G[0, 2] -= Vj * w0 * g2
            G[1, 0] -= Vj * w1 * g0
            G[1, 1] -= Vj * w1 * g1
            G[1, 2] -= Vj * w1 * g2
            G[2, 0] -= Vj * w2 * g0
            G[2, 1] -= Vj * w2 * g1
            G[2, 2] -= Vj * w2 * g2
            M[0, 0] -= Vj * d0 * g0
            M[0, 1] -= Vj * d0 * g1
            M[0, 2] -= Vj * d0 * g2
            M[1, 0] -= Vj * d1 * g0
            M[1, 1] -= Vj * d1 * g1
            M[1, 2] -= Vj * d1 * g2
            M[2, 0] -= Vj * d2 * g0
            M[2, 1] -= Vj * d2 * g1
            M[2, 2] -= Vj * d2 * g2
        work = 0.0
        for a in range(3):
            for b in range(3):
                work += si[a, b] * T[a, b]
        drho[i] = T[0, 0] + T[1, 1] + T[2, 2]
        dv[i, 0] = a0
        dv[i, 1] = a1
        dv[i, 2] = a2
        du[i] = -work + 0.5 * av
        maxmu[i] = mm
        _finish_gradv(i, G, M, dim, correct, gradv, L)


@njit(parallel=True, cache=True, fastmath={"contract", "arcp", "nsz"})
def solid_pair_loop_as(order, start, nb, x, v, m, rho, cs, h, sig, Rs, dp, dim, alpha, beta, correct,
                       drho, dv, du, gradv, maxmu):
    """As :func:`solid_pair_loop` plus the artificial stress f_ij^4 (R_i + R_j), f_ij = W(r)/W(dp)
    (Rs (N,3,3) symmetric, in units of sigma/rho^2, filled by the solids module; dp cm)."""
    n = order.shape[0]
    sg = sigma(dim)
    for k in prange(n):
        i = order[k]
        T = np.zeros((3, 3))
        G = np.zeros((3, 3))
        M = np.zeros((3, 3))
        L = np.empty((3, 3))
        si = np.empty((3, 3))
        ri = np.empty((3, 3))
        rhoi = rho[i]
        for a in range(3):
            for b in range(3):
                si[a, b] = sig[i, a, b] / (rhoi * rhoi)
                ri[a, b] = Rs[i, a, b]
        xi0 = x[i, 0]
        xi1 = x[i, 1]
        xi2 = x[i, 2]
        vi0 = v[i, 0]
        vi1 = v[i, 1]
        vi2 = v[i, 2]
        hi = h[i]
        ci = cs[i]
        a0 = 0.0
        a1 = 0.0
        a2 = 0.0
        av = 0.0
        asw = 0.0
        mm = 0.0
        for jj in range(start[k], start[k + 1]):
            j = nb[jj]
            d0 = xi0 - x[j, 0]
            d1 = xi1 - x[j, 1]
            d2 = xi2 - x[j, 2]
            r2 = d0 * d0 + d1 * d1 + d2 * d2
            hij = 0.5 * (hi + h[j])
            if r2 >= 4.0 * hij * hij or r2 == 0.0:
                continue
            r = math.sqrt(r2)
            fac = sg / (hpow(hij, dim) * hij) * dw_shape(r / hij) / r
            g0 = d0 * fac
            g1 = d1 * fac
            g2 = d2 * fac
            w0 = vi0 - v[j, 0]
            w1 = vi1 - v[j, 1]
            w2 = vi2 - v[j, 2]
            vg = w0 * g0 + w1 * g1 + w2 * g2
            vr = w0 * d0 + w1 * d1 + w2 * d2
            mj = m[j]
            rhoj = rho[j]
            pij = 0.0
            if vr < 0.0:
                mu = hij * vr / (r2 + 0.01 * hij * hij)
                pij = (-alpha * 0.5 * (ci + cs[j]) * mu + beta * mu * mu) / (0.5 * (rhoi + rhoj))
                if -mu > mm:
                    mm = -mu
            f = w_shape(r / hij) / w_shape(dp / hij)
            f2 = f * f
            fn = f2 * f2
            rj2 = 1.0 / (rhoj * rhoj)
            s00 = si[0, 0] + sig[j, 0, 0] * rj2 - pij + fn * (ri[0, 0] + Rs[j, 0, 0])
            s11 = si[1, 1] + sig[j, 1, 1] * rj2 - pij + fn * (ri[1, 1] + Rs[j, 1, 1])
            s22 = si[2, 2] + sig[j, 2, 2] * rj2 - pij + fn * (ri[2, 2] + Rs[j, 2, 2])
            s01 = si[0, 1] + sig[j, 0, 1] * rj2 + fn * (ri[0, 1] + Rs[j, 0, 1])
            s02 = si[0, 2] + sig[j, 0, 2] * rj2 + fn * (ri[0, 2] + Rs[j, 0, 2])
            s12 = si[1, 2] + sig[j, 1, 2] * rj2 + fn * (ri[1, 2] + Rs[j, 1, 2])
            a0 += mj * (s00 * g0 + s01 * g1 + s02 * g2)
            a1 += mj * (s01 * g0 + s11 * g1 + s12 * g2)
            a2 += mj * (s02 * g0 + s12 * g1 + s22 * g2)
            av += mj * pij * vg
            # work of the artificial stress, 1/2 (R_i + R_j) : (v_ij (x) g) f^n m_j
            asw += 0.5 * mj * fn * (
                (ri[0, 0] + Rs[j, 0, 0]) * w0 * g0 + (ri[1, 1] + Rs[j, 1, 1]) * w1 * g1
                + (ri[2, 2] + Rs[j, 2, 2]) * w2 * g2
                + (ri[0, 1] + Rs[j, 0, 1]) * (w0 * g1 + w1 * g0)
                + (ri[0, 2] + Rs[j, 0, 2]) * (w0 * g2 + w2 * g0)
                + (ri[1, 2] + Rs[j, 1, 2]) * (w1 * g2 + w2 * g1))
            T[0, 0] += mj * w0 * g0
            T[0, 1] += mj * w0 * g1
            T[0, 2] += mj * w0 * g2
            T[1, 0] += mj * w1 * g0
            T[1, 1] += mj * w1 * g1
            T[1, 2] += mj * w1 * g2
            T[2, 0] += mj * w2 * g0
            T[2, 1] += mj * w2 * g1
            T[2, 2] += mj * w2 * g2
            Vj = mj / rhoj
            G[0, 0] -= Vj * w0 * g0
            G[0, 1] -= Vj * w0 * g1
            G[0, 2] -= Vj * w0 * g2
            G[1, 0] -= Vj * w1 * g0
            G[1, 1] -= Vj * w1 * g1
            G[1, 2] -= Vj * w1 * g2
            G[2, 0] -= Vj * w2 * g0
            G[2, 1] -= Vj * w2 * g1
            G[2, 2] -= Vj * w2 * g2
            M[0, 0] -= Vj * d0 * g0
            M[0, 1] -= Vj * d0 * g1
            M[0, 2] -= Vj * d0 * g2
            M[1, 0] -= Vj * d1 * g0
            M[1, 1] -= Vj * d1 * g1
            M[1, 2] -= Vj * d1 * g2
            M[2, 0] -= Vj * d2 * g0
            M[2, 1] -= Vj * d2 * g1
            M[2, 2] -= Vj * d2 * g2
        work = 0.0
        for a in range(3):
            for b in range(3):
                work += si[a, b] * T[a, b]
        drho[i] = T[0, 0] + T[1, 1] + T[2, 2]
        dv[i, 0] = a0
        dv[i, 1] = a1
        dv[i, 2] = a2
        du[i] = -work - asw + 0.5 * av
        maxmu[i] = mm
        _finish_gradv(i, G, M, dim, correct, gradv, L)


@njit(parallel=True, cache=True, fastmath={"contract", "arcp", "nsz"})
def density_summation(order, start, nb, x, m, h, dim, rho):
    """rho_i = m_i W(0, h_i) + sum_j m_j W(r_ij, hbar_ij)  (g/cm^3), over the neighbour list."""
    n = order.shape[0]
    sg = sigma(dim)
    for k in prange(n):
        i = order[k]
        hi = h[i]
        s = m[i] * sg / hpow(hi, dim)
        for jj in range(start[k], start[k + 1]):
            j = nb[jj]
            d0 = x[i, 0] - x[j, 0]
            d1 = x[i, 1] - x[j, 1]
            d2 = x[i, 2] - x[j, 2]
            r2 = d0 * d0 + d1 * d1 + d2 * d2
            hij = 0.5 * (hi + h[j])
            if r2 >= 4.0 * hij * hij:
                continue
            s += m[j] * sg / hpow(hij, dim) * w_shape(math.sqrt(r2) / hij)
        rho[i] = s
