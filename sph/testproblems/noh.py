"""Noh (1987) implosion: cold gas (gamma = 5/3) moving at speed u0 = 1 towards the origin (planar:
towards the plane x = 0 from both sides; spherical: radially).  Exact solution: a shock moving out
at u0 (gamma-1)/2 = 1/3, post-shock density rho0 ((gamma+1)/(gamma-1))^d = 4 (planar), 16
(cylindrical), 64 (spherical); pre-shock density rho0 (1 + u0 t / r)^(d-1).
"""
from __future__ import annotations

import numpy as np

from ..eos import ideal_gas
from ..particles import Particles

__all__ = ["noh_particles", "noh_exact_density", "noh_shock_radius"]


def noh_shock_radius(t, gamma=5.0 / 3.0, u0=1.0):
    return 0.5 * (gamma - 1.0) * u0 * t


def noh_exact_density(r, t, geometry="planar", gamma=5.0 / 3.0, rho0=1.0, u0=1.0):
    """Exact density at distance r (from the plane / centre) and time t."""
    d = {"planar": 1, "cylindrical": 2, "spherical": 3}.get(geometry)
    if d is None:
        raise ValueError(f"geometry={geometry!r} is not allowed; use planar, cylindrical or spherical")
    r = np.asarray(r, float)
    rs = noh_shock_radius(t, gamma, u0)
    post = rho0 * ((gamma + 1.0) / (gamma - 1.0)) ** d
    pre = rho0 * (1.0 + u0 * t / np.maximum(r, 1e-300)) ** (d - 1)
    return np.where(r < rs, post, pre)


def noh_particles(n: int, geometry="planar", gamma=5.0 / 3.0, rho0=1.0, u0=1.0, eta=1.2,
                  u_floor=1e-8):
    """Noh set-up.  planar: 1-D, 2n particles on [-1, 1] (spacing 1/n), v = -u0 sign(x);
    spherical: 3-D cubic lattice of spacing 2/n inside the unit sphere, v = -u0 x/|x|.
    Returns (Particles, [ideal_gas(gamma)], dx)."""
    if geometry == "planar":
        dx = 1.0 / n
        x = -1.0 + (np.arange(2 * n) + 0.5) * dx
        p = Particles(x.size, dim=1)
        p.x[:, 0] = x
        p.v[:, 0] = -u0 * np.sign(x)
        p.m[:] = rho0 * dx
    elif geometry == "spherical":
        dx = 2.0 / n
        g = (np.arange(n) + 0.5) * dx - 1.0
        X, Y, Z = np.meshgrid(g, g, g, indexing="ij")
        x = np.stack([X.ravel(), Y.ravel(), Z.ravel()], axis=1)
        r = np.sqrt((x ** 2).sum(axis=1))
        x = x[r < 1.0]
        r = r[r < 1.0]
        p = Particles(x.shape[0], dim=3)
        p.x[:] = x
        p.v[:] = -u0 * x / r[:, None]
        p.m[:] = rho0 * dx ** 3
    else:
        raise ValueError(f"geometry={geometry!r} is not allowed; use 'planar' or 'spherical'")
    p.rho[:] = rho0
    p.u[:] = u_floor
    p.h[:] = eta * dx
    return p, [ideal_gas(gamma)], dx
