"""Logarithmic diameter bins for size distributions (CGS: diameters in cm, masses in g).

Bin ``k`` has centre ``D_k = d_min * ratio**k`` (k = 0 .. n-1) and edges ``D_k / sqrt(ratio)``,
``D_k * sqrt(ratio)``; the bins tile ``[d_min / sqrt(ratio), d_max * sqrt(ratio)]`` without gaps.
A population stores the *number of bodies per bin* (not per unit diameter); a body in bin ``k``
is represented by the centre diameter and the centre mass ``m_k = rho pi D_k^3 / 6``.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from qdstar.units import parse_quantity

__all__ = ["SizeGrid", "sphere_mass", "sphere_diameter"]


def sphere_mass(diameter, rho):
    """Mass (g) of a sphere of ``diameter`` (cm) and density ``rho`` (g/cm^3)."""
    return rho * np.pi / 6.0 * np.asarray(diameter, dtype=float) ** 3


def sphere_diameter(mass, rho):
    """Diameter (cm) of a sphere of ``mass`` (g) and density ``rho`` (g/cm^3)."""
    return (6.0 * np.asarray(mass, dtype=float) / (np.pi * rho)) ** (1.0 / 3.0)


@dataclass(frozen=True)
class SizeGrid:
    """Logarithmic diameter grid.

    Parameters
    ----------
    d_min, d_max : centre diameters of the smallest and largest bins, cm (numbers in cm or strings
        with a unit, e.g. ``"1m"``, ``"1000km"``).  ``d_max`` is rounded to the nearest whole number
        of bins; the actual largest centre is ``centres[-1]``.
    ratio : diameter ratio of adjacent bins, > 1 (e.g. ``2**0.25``; ``10**0.06`` gives 101 bins from
        1 m to 1000 km).
    """

    d_min: float
    d_max: float
    ratio: float

    def __init__(self, d_min, d_max, ratio):
        dmin = parse_quantity(d_min, "length", "d_min")
        dmax = parse_quantity(d_max, "length", "d_max")
        r = float(ratio)
        if not dmin > 0:
            raise ValueError(f"d_min={d_min!r} must be a positive length")
        if not dmax > dmin:
            raise ValueError(f"d_max={d_max!r} must exceed d_min={d_min!r}")
        if not (np.isfinite(r) and r > 1.0):
            raise ValueError(f"ratio={ratio!r} must be a finite number > 1 (diameter ratio of adjacent bins)")
        n = int(round(np.log(dmax / dmin) / np.log(r))) + 1
        if n < 3:
            raise ValueError(f"the grid d_min={d_min!r}, d_max={d_max!r}, ratio={ratio!r} has {n} bins; need >= 3")
        object.__setattr__(self, "d_min", dmin)
        object.__setattr__(self, "d_max", dmin * r ** (n - 1))
        object.__setattr__(self, "ratio", r)

    @property
    def n(self) -> int:
        """Number of bins."""
        return int(round(np.log(self.d_max / self.d_min) / np.log(self.ratio))) + 1

    @property
    def centres(self) -> np.ndarray:
        """Bin-centre diameters D_k, cm (geometric centres)."""
        return self.d_min * self.ratio ** np.arange(self.n)

    @property
    def edges(self) -> np.ndarray:
        """n + 1 bin edges in diameter, cm."""
        return self.d_min * self.ratio ** (np.arange(self.n + 1) - 0.5)

    @property
    def widths(self) -> np.ndarray:
        """Bin widths in diameter, cm (for dN/dD = N_k / width_k)."""
        e = self.edges
        return e[1:] - e[:-1]

    def masses(self, rho: float) -> np.ndarray:
        """Bin-centre masses m_k (g) for bulk density ``rho`` (g/cm^3)."""
        if not (np.isfinite(rho) and rho > 0):
            raise ValueError(f"rho={rho!r} must be a positive density in g/cm^3")
        return sphere_mass(self.centres, rho)

    def cumulative(self, number) -> np.ndarray:
        """N(>D_lower edge of bin k) = sum of ``number`` over bins k..n-1 (last axis)."""
        number = np.asarray(number, dtype=float)
        return np.flip(np.cumsum(np.flip(number, -1), -1), -1)

    def index_of(self, diameter) -> int:
        """Index of the bin whose edges contain ``diameter`` (cm); ValueError outside the grid."""
        d = float(diameter)
        e = self.edges
        if not (e[0] <= d < e[-1]):
            raise ValueError(f"diameter={diameter!r} cm lies outside the grid [{e[0]:.4g}, {e[-1]:.4g}) cm")
        return int(np.searchsorted(e, d, side="right") - 1)
