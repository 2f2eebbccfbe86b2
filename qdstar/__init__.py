"""qdstar: catastrophic-disruption scaling laws of Benz & Asphaug (1999) as labelled data.

Quick use::

    >>> import qdstar
    >>> law = qdstar.published_law("basalt", "3km/s")
    >>> law.qdstar(1e5)          # Qbar_D* (erg/g) of a 1 km radius basalt target
    >>> law.r_weak() / 100       # radius of the weakest body, m

Units are CGS throughout (cm, g, s, erg).
"""
from .laws import ThresholdLaw, published_law, published_laws
from .tables import Material, material, material_names
from .units import parse_quantity

__version__ = "0.1.0"

__all__ = [
    "ThresholdLaw",
    "published_law",
    "published_laws",
    "Material",
    "material",
    "material_names",
    "parse_quantity",
]
