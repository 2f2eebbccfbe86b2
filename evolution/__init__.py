"""evolution: collisional cascade of asteroid size distributions using the qdstar laws.

Quick use::

    >>> import qdstar, evolution as ev
    >>> grid = ev.SizeGrid("1m", "1000km", 10**0.06)
    >>> law = qdstar.published_law("basalt", "5km/s")
    >>> pop = ev.Population("belt", law, initial=ev.mainbelt.initial_distribution(grid))
    >>> ds = ev.Cascade(grid, [pop]).run("4.5Gyr")

CGS inside (cm, g, s, erg); see the module docstrings for conventions.
"""
from .bins import SizeGrid, sphere_diameter, sphere_mass
from .boundary import bottom_slope, self_consistent_steady_state
from .cascade import Cascade, Population
from .io import cumulative, differential, load_fit_law, n_greater, read_observed_mainbelt, save_dataset
from .outcomes import PowerLawStrength, remnant_fraction
from .rates import MAIN_BELT_P_I, MAIN_BELT_V, intrinsic_probability
from .theory import dohnanyi_slope, obrien_greenberg_slope

__all__ = [
    "SizeGrid", "sphere_mass", "sphere_diameter", "Cascade", "Population", "cumulative", "differential",
    "n_greater", "read_observed_mainbelt", "save_dataset", "load_fit_law", "PowerLawStrength", "remnant_fraction",
    "MAIN_BELT_P_I", "MAIN_BELT_V", "intrinsic_probability", "dohnanyi_slope", "obrien_greenberg_slope",
    "bottom_slope", "self_consistent_steady_state",
]

from . import mainbelt  # noqa: E402  (the main-belt set-up; imports qdstar's published law)

__all__.append("mainbelt")
