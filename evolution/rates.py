"""Particle-in-a-box collision rates between size bins (CGS inside).

For one target of radius R_t and one projectile of radius R_p moving through the same swarm,
the mean number of collisions per unit time is

    rate = P_i (R_t + R_p)^2 F_grav,       F_grav = 1 + v_esc^2 / v^2 (optional focusing),
    v_esc^2 = 2 G (m_t + m_p) / (R_t + R_p),

with P_i the *intrinsic collision probability* (Wetherill 1967; Bottke et al. 1994) in
cm^-2 s^-1 and v the mean impact speed.  Note the convention: the cross section is written
(R_t + R_p)^2, without a factor pi -- pi is absorbed in P_i, as in the published main-belt value
P_i = 2.86e-18 km^-2 yr^-1 (Bottke et al. 1994; Farinella & Davis 1992), v = 5.3 km/s.

Between two bins holding N_a and N_b bodies the collision rate is ``C_ab N_a N_b`` with the
coefficient ``C_ab`` of ``collision_coefficients``; collisions of a bin with itself are counted
once per unordered pair (rate C_aa N_a^2, C_aa carrying the factor 1/2 of N(N-1)/2 ~ N^2/2).
"""
from __future__ import annotations

import numpy as np

from qdstar.units import UNITS

__all__ = [
    "G_CGS",
    "KM2_YR",
    "MAIN_BELT_P_I",
    "MAIN_BELT_V",
    "intrinsic_probability",
    "collision_coefficients",
]

G_CGS = 6.674e-8
"""Newton's constant, cm^3 g^-1 s^-2."""

KM2_YR = 1.0 / (1e10 * UNITS["time"]["yr"])
"""1 km^-2 yr^-1 expressed in cm^-2 s^-1."""

MAIN_BELT_P_I = 2.86e-18 * KM2_YR
"""Main-belt intrinsic collision probability, cm^-2 s^-1 (2.86e-18 km^-2 yr^-1, Bottke et al. 1994)."""

MAIN_BELT_V = 5.0e5
"""Main-belt mean impact speed used here, cm/s (5 km/s; Bottke et al. 1994 give 5.3 km/s)."""


def intrinsic_probability(value, unit: str = "km-2 yr-1") -> float:
    """Convert an intrinsic collision probability to CGS (cm^-2 s^-1).

    ``unit`` is ``"km-2 yr-1"`` (the usual way it is quoted) or ``"cm-2 s-1"``.
    """
    x = float(value)
    if not (np.isfinite(x) and x >= 0):
        raise ValueError(f"intrinsic probability {value!r} must be a finite number >= 0")
    if unit == "km-2 yr-1":
        return x * KM2_YR
    if unit == "cm-2 s-1":
        return x
    raise ValueError(f"unit={unit!r} not understood; allowed: 'km-2 yr-1', 'cm-2 s-1'")


def collision_coefficients(radius_a, mass_a, radius_b, mass_b, p_i, velocity,
                           focusing: bool = False, same_population: bool = False) -> np.ndarray:
    """Collision-rate coefficients C[i, j] (s^-1 per pair of bodies) between bins of two populations.

    Parameters
    ----------
    radius_a, mass_a : bin radii (cm) and masses (g) of population a (length n_a).
    radius_b, mass_b : the same for population b (length n_b).
    p_i : intrinsic collision probability, cm^-2 s^-1 (>= 0).
    velocity : mean impact speed, cm/s (> 0).
    focusing : include gravitational focusing 1 + v_esc^2 / v^2.
    same_population : a and b are the same population: the diagonal gets the factor 1/2
        (a pair of bodies from one bin is counted once).

    Returns
    -------
    C : (n_a, n_b) array; the number of collisions per second between bin i of a and bin j of b is
        ``C[i, j] * N_a[i] * N_b[j]``.
    """
    ra = np.asarray(radius_a, dtype=float)[:, None]
    rb = np.asarray(radius_b, dtype=float)[None, :]
    if not (np.isfinite(p_i) and p_i >= 0):
        raise ValueError(f"p_i={p_i!r} must be a finite intrinsic probability >= 0 (cm^-2 s^-1)")
    if not (np.isfinite(velocity) and velocity > 0):
        raise ValueError(f"velocity={velocity!r} must be a positive impact speed (cm/s)")
    rsum = ra + rb
    c = p_i * rsum**2
    if focusing:
        msum = np.asarray(mass_a, dtype=float)[:, None] + np.asarray(mass_b, dtype=float)[None, :]
        c = c * (1.0 + 2.0 * G_CGS * msum / rsum / velocity**2)
    if same_population:
        if c.shape[0] != c.shape[1]:
            raise ValueError("same_population=True needs equal bin counts")
        c = c.copy()
        c[np.diag_indices_from(c)] *= 0.5
    return c
