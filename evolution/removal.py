"""Size-dependent removal of bodies other than by collisions (rates in s^-1).

Removal acts as a linear loss dN_k/dt = -lambda_k N_k; the removed mass is accounted in the
integrator's ``removed`` accumulator, so the mass budget still closes.

* Yarkovsky-like drift into resonances: small bodies drift faster (da/dt ~ 1/D), so their
  residence time in the belt grows with size, tau(D) = tau_1km (D / 1 km)^alpha (alpha = 1 for the
  Yarkovsky drift rate); applied below ``d_max`` only (larger bodies hardly drift).
* Dynamical depletion: a size-independent loss rate 1 / tau_dyn (exponential decay of a population
  on the time scale tau_dyn, e.g. the slow leakage of the belt through chaotic diffusion).
"""
from __future__ import annotations

import numpy as np

from qdstar.units import parse_quantity

__all__ = ["yarkovsky_rate", "depletion_rate"]


def yarkovsky_rate(diameters, tau_1km, alpha: float = 1.0, d_max="100km") -> np.ndarray:
    """Loss rate lambda(D) = 1 / tau(D), tau = tau_1km (D / 1 km)^alpha, zero for D > d_max.

    ``diameters`` in cm; ``tau_1km`` in s or with a unit ("500Myr"); returns s^-1.
    """
    tau = parse_quantity(tau_1km, "time", "tau_1km")
    if not tau > 0:
        raise ValueError(f"tau_1km={tau_1km!r} must be a positive time")
    if not np.isfinite(alpha):
        raise ValueError(f"alpha={alpha!r} must be finite")
    dcut = parse_quantity(d_max, "length", "d_max")
    d = np.asarray(diameters, dtype=float)
    lam = 1.0 / (tau * (d / 1e5) ** alpha)
    return np.where(d <= dcut, lam, 0.0)


def depletion_rate(diameters, tau_dyn) -> np.ndarray:
    """Size-independent loss rate 1 / tau_dyn (s^-1) for every bin; ``tau_dyn`` in s or with a unit."""
    tau = parse_quantity(tau_dyn, "time", "tau_dyn")
    if not tau > 0:
        raise ValueError(f"tau_dyn={tau_dyn!r} must be a positive time")
    return np.full(np.shape(diameters), 1.0 / tau)
