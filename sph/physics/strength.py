"""Elastic-perfectly-plastic strength: Hooke's law with the Jaumann rate, von Mises yielding.

Conventions (CGS): stress in dyn/cm^2, tension positive; total stress sigma = -P I + S with S the
deviatoric stress (symmetric, traceless, always stored as a full 3x3 tensor).
Velocity gradient ``gradv[i, a, b] = d v_a / d x_b`` (s^-1), written by the core's solid pair loop.

Strain rate     epsdot = (gradv + gradv^T) / 2
Rotation rate   R      = (gradv - gradv^T) / 2          (R_ab = (dv_a/dx_b - dv_b/dx_a) / 2)
Hooke + Jaumann dS/dt  = 2 mu (epsdot - tr(epsdot) I / 3) + R S - S R
                       = 2 mu (epsdot - tr(epsdot) I / 3) + S R^T + R S     (R^T = -R)

Sign check: for a rigid rotation v = w x r, gradv = R is the spin tensor and S(t) = Q(t) S0 Q(t)^T
with dQ/dt = R Q solves dS/dt = R S - S R exactly, so the invariants of S are conserved (tested).
In 1-D and 2-D runs the unused velocity components are zero, so this is uniaxial strain (1-D) and
plane strain (2-D) with the 3-D deviator (S_zz = -(S_xx + S_yy) in plane strain).

Von Mises: J2 = S:S / 2; yield when sqrt(3 J2) > Y.  Radial return S <- f S with
f = min(1, Y / sqrt(3 J2)), which puts the state exactly on the yield surface sqrt(3 J2) = Y.
(Benz & Asphaug (1994) write f = min(1, Y^2 / (3 J2)); that is the factor by which
J2 itself must shrink, i.e. the square of the factor for S.  Applied to S it over-relaxes the
state to sqrt(3 J2) = Y^2/sqrt(3 J2_trial) < Y, so we use its square root.  Their form is kept as
an option, ``squared=True`` (solver key ``yield_return = "ba94"``; codes of the miluphcuda lineage
apply it so): a trial state at k Y returns to Y/k instead of Y.  The two agree to first order in
the overshoot (sqrt(3 J2_trial) = Y (1 + d): Y (1 - d) against Y), so they differ where one step
carries the state far past the surface, as in a shock.)
Melt softening: Y(u) = Y0 (1 - u / E_melt) for 0 <= u < E_melt, Y = 0 for u >= E_melt, Y = Y0 for
u < 0 (u the specific internal energy in erg/g).
"""
from __future__ import annotations

import math

import numpy as np
from numba import njit, prange

#: how a stress past the yield surface is returned: "radial" (S <- Y/sqrt(3 J2) S, onto the surface;
#: the default) or "ba94" (S <- Y^2/(3 J2) S, Benz & Asphaug 1994's factor, below it; see the module
#: docstring)
YIELD_RETURNS = ("radial", "ba94")

__all__ = ["YIELD_RETURNS", "deviatoric_stress_rate", "von_mises_return", "yield_stress", "j2", "remove_below_density"]


@njit(cache=True, inline="always")
def _stress_rate_one(i, gradv, S, mu_mat, mat, dS):
    mu = mu_mat[mat[i]]
    if mu == 0.0:
        for a in range(3):
            for b in range(3):
                dS[i, a, b] = 0.0
        return
    g = gradv[i]
    s = S[i]
    tr3 = (g[0, 0] + g[1, 1] + g[2, 2]) / 3.0
    for a in range(3):
        for b in range(a, 3):
            e = 0.5 * (g[a, b] + g[b, a])
            if a == b:
                e -= tr3
            # (R S - S R)_ab with R_ck = (g_ck - g_kc)/2
            rot = 0.0
            for c in range(3):
                rot += 0.5 * (g[a, c] - g[c, a]) * s[c, b] - s[a, c] * 0.5 * (g[c, b] - g[b, c])
            val = 2.0 * mu * e + rot
            dS[i, a, b] = val
            dS[i, b, a] = val


@njit(cache=True, parallel=True)
def deviatoric_stress_rate(gradv, S, mu_mat, mat, dS, idx=None):
    """Fill ``dS (N,3,3)`` (dyn cm^-2 s^-1) from Hooke's law with the Jaumann rate.

    gradv (N,3,3) s^-1 (dv_a/dx_b); S (N,3,3) dyn/cm^2; mu_mat (n_mat,) shear modulus dyn/cm^2 per
    material; mat (N,) int32 material index.  Particles whose material has mu = 0 get dS = 0.
    idx : int64 indices of the particles to compute (None: all; the block scheme's active ones).
    """
    if idx is None:
        for i in prange(S.shape[0]):
            _stress_rate_one(i, gradv, S, mu_mat, mat, dS)
    else:
        for q in prange(idx.shape[0]):
            _stress_rate_one(idx[q], gradv, S, mu_mat, mat, dS)


@njit(cache=True, inline="always")
def yield_stress(Y0, E_melt, u):
    """Melt-softened yield stress (dyn/cm^2) at specific internal energy u (erg/g)."""
    if u <= 0.0:
        return Y0
    if u >= E_melt:
        return 0.0
    return Y0 * (1.0 - u / E_melt)


@njit(cache=True, parallel=True)
def von_mises_return(S, u, Y0_mat, Emelt_mat, mat, n_yielded, squared=False):
    """Radial return of ``S`` onto the (melt-softened) von Mises surface, in place.

    S (N,3,3) dyn/cm^2; u (N,) erg/g; Y0_mat, Emelt_mat (n_mat,) dyn/cm^2 and erg/g; mat (N,) int32.
    ``n_yielded (N,)`` int8 scratch: 1 where the particle was returned (diagnostic).
    Materials with E_melt <= 0 are treated as strengthless (S = 0).  ``squared``: scale a state past
    the surface by Y^2/(3 J2) (Benz & Asphaug 1994) instead of Y/sqrt(3 J2).
    """
    n = S.shape[0]
    for i in prange(n):
        k = mat[i]
        Em = Emelt_mat[k]
        Y = yield_stress(Y0_mat[k], Em, u[i]) if Em > 0.0 else 0.0
        s = S[i]
        J2 = 0.0
        for a in range(3):
            for b in range(3):
                J2 += s[a, b] * s[a, b]
        J2 *= 0.5
        n_yielded[i] = 0
        if 3.0 * J2 > Y * Y:
            f = (Y * Y / (3.0 * J2) if squared else Y / math.sqrt(3.0 * J2)) if J2 > 0.0 else 0.0
            n_yielded[i] = 1
            for a in range(3):
                for b in range(3):
                    s[a, b] *= f


@njit(cache=True)
def remove_below_density(S, dS, rho, rho_lim_mat, mat):
    """S = dS = 0 (dyn/cm^2, dyn/cm^2/s) where rho < rho_lim_mat[mat] (g/cm^3), in place; returns
    the number of particles affected.  Expanded below that density the solid is fragmented and
    carries no shear stress (the rule of :class:`sph.physics.solids.Strength`, ``rho_limit``)."""
    n = 0
    for i in range(S.shape[0]):
        if rho[i] < rho_lim_mat[mat[i]]:
            n += 1
            for a in range(3):
                for b in range(3):
                    S[i, a, b] = 0.0
                    if dS.shape[0]:
                        dS[i, a, b] = 0.0
    return n


def j2(S: np.ndarray) -> np.ndarray:
    """Second invariant J2 = S:S / 2 of each deviator in ``S (N,3,3)`` (dyn^2/cm^4)."""
    S = np.asarray(S, dtype=np.float64)
    return 0.5 * np.einsum("nab,nab->n", S, S)
