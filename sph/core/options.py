"""The solver's options: one definition, with units and reasons, read by every layer that sets them.

:class:`SolverOptions` is the single list of the integrator's settings.  It is read by
:class:`sph.core.integrate.Integrator` (keyword arguments or an instance), by
:class:`sph.core.simulation.Simulation`, by the ``[integrator]`` table of scene files
(:mod:`sph.setup.scene_file`), by the impact solver (:mod:`sph.runs.solver`, which changes a few
defaults for impacts and adds its own keys), and it generates the options table of
``sph/INTERFACE.md`` (``python -m sph.core.options``; a test keeps the two equal).

Each field's metadata gives its unit ("1" for dimensionless, "" for flags and names) and a
one-line reason; the checks that need no particles live in :meth:`SolverOptions.__post_init__`
(one ValueError line naming the option, its value and what is allowed).
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field, fields, replace

import numba
import numpy as np

__all__ = ["SolverOptions", "option_names", "markdown_table", "SCHEMES"]

#: time-integration schemes (:mod:`sph.core.integrate`)
SCHEMES = ("midpoint", "leapfrog", "block")


def _opt(default, unit, doc):
    return field(default=default, metadata={"unit": unit, "doc": doc})


@dataclass(frozen=True)
class SolverOptions:
    """Settings of the SPH integrator (CGS); see each field's ``doc`` metadata."""

    solid: bool | None = _opt(None, "", "solid pair loop (stress sigma_eff, velocity gradient); None: the particles' own `solid` flag")
    artificial_stress: bool = _opt(False, "", "compile-time variant of the solid loop with the Monaghan/Gray f^n (R_i + R_j) term; needs dp")
    dp: float | None = _opt(None, "cm", "initial particle spacing, the reference distance of the artificial stress")
    correction: bool = _opt(False, "", "multiply the velocity gradient by the linear-consistency matrix L_i (solid loop only)")
    alpha: float = _opt(1.0, "1", "linear artificial-viscosity coefficient (Monaghan)")
    beta: float = _opt(2.0, "1", "quadratic artificial-viscosity coefficient (Monaghan)")
    courant: float = _opt(0.3, "1", "Courant factor C of dt = C h / (c + 1.2 (alpha c + beta max|mu|))")
    accel_courant: float = _opt(0.3, "1", "factor C_a of the acceleration limit dt = C_a sqrt(h / |a|)")
    density_courant: float = _opt(0.1, "1", "factor C_rho of the density limit dt = C_rho rho / |drho/dt|")
    skin: float = _opt(0.1, "1", "relative Verlet skin of the neighbour list (0: rebuild at every evaluation)")
    h_mode: str = _opt("evolve", "", "'evolve' (dh/dt = (h/dim) div v) or 'density' (h = eta_h (m/rho)^(1/dim))")
    eta_h: float = _opt(1.2, "1", "h = eta_h (m/rho)^(1/dim) in h_mode='density'")
    h_min: float = _opt(0.0, "cm", "lower clip of h")
    h_max: float = _opt(math.inf, "cm", "upper clip of h")
    dt_max: float = _opt(math.inf, "s", "upper bound of the time step")
    threads: int | None = _opt(None, "", "numba threads; None: 1 below serial_below particles, else numba's current count")
    serial_below: int = _opt(20000, "", "particle count below which threads=None means one thread (parallel regions cost more there)")
    density: str = _opt("continuity", "", "'continuity' (solids with free surfaces) or 'summation' (gas dynamics)")
    skip_isolated: bool = _opt(False, "", "particles with no neighbour move ballistically and skip the pair loops and the EOS (exact)")
    scheme: str = _opt("midpoint", "", "'midpoint' (2 evaluations per step), 'leapfrog' (kick-drift-kick, 1 evaluation) or 'block' (the midpoint rule with a power-of-two step per particle)")
    small_h_reach: float | None = _opt(None, "1", "the neighbour list is built with the h of particles below half the largest h raised by this fraction, so their motion triggers fewer rebuilds (exact to round-off); None: 1 with scheme='block', else 0")
    block_levels: int = _opt(6, "", "scheme='block': bins of the top step at a block's start (it is at most 2^(levels-1) x the smallest step; 1 = the midpoint scheme)")
    av_reconstruction: bool = _opt(False, "", "limited linear velocity reconstruction in the viscosity (hydro only)")
    conductivity: float = _opt(0.0, "1", "alpha_u of the Price (2008) artificial conductivity (hydro only; 0 = off)")
    symmetric: bool | None = _opt(None, "", "pair loop visiting each pair once; None: on one thread and up to 1e5 particles")
    density_floor: float = _opt(0.0, "1", "fraction of each material's rho0 at which a particle's density is held (0 = off)")

    def __post_init__(self):
        if self.scheme not in SCHEMES:
            raise ValueError(f"scheme={self.scheme!r} is not allowed; use one of {', '.join(map(repr, SCHEMES))}")
        r = self.small_h_reach
        if r is not None and not (isinstance(r, (int, float)) and not isinstance(r, bool) and 0.0 <= r <= 2.0):
            raise ValueError(f"small_h_reach={r!r} is not allowed; use None or a number in [0, 2]")
        b = self.block_levels
        if not (isinstance(b, (int, np.integer)) and not isinstance(b, bool) and 1 <= b <= 30):
            raise ValueError(f"block_levels={b!r} is not allowed; use an integer in 1..30")
        if not isinstance(self.av_reconstruction, (bool, np.bool_)):
            raise ValueError(f"av_reconstruction={self.av_reconstruction!r} is not allowed; it must be a bool")
        c = self.conductivity
        if not (isinstance(c, (int, float)) and math.isfinite(c) and c >= 0):
            raise ValueError(f"conductivity={c!r} is not allowed; it must be a finite number >= 0 "
                             "(alpha_u of the artificial conductivity; 0 = off)")
        f = self.density_floor
        if not (isinstance(f, (int, float)) and 0.0 <= f < 1.0):
            raise ValueError(f"density_floor={f!r} is not allowed; it must be a number in [0, 1) "
                             "(a fraction of each material's rho0; 0 = off)")
        t = self.threads
        if t is not None and not (isinstance(t, int) and 1 <= t <= numba.config.NUMBA_NUM_THREADS):
            raise ValueError(f"threads={t!r} is not allowed; use an integer in 1..{numba.config.NUMBA_NUM_THREADS}")
        if self.symmetric is not None and not isinstance(self.symmetric, (bool, np.bool_)):
            raise ValueError(f"symmetric={self.symmetric!r} is not allowed; use None (auto), True or False")
        for name in ("alpha", "beta"):
            val = getattr(self, name)
            if not (math.isfinite(val) and val >= 0.0):
                raise ValueError(f"{name}={val!r} is not allowed; it must be a finite number >= 0.0")
        for name in ("courant", "accel_courant", "density_courant"):
            val = getattr(self, name)
            if not (math.isfinite(val) and 0 < val <= 1):
                raise ValueError(f"{name}={val!r} is not allowed; it must be in (0, 1]")
        if self.density not in ("continuity", "summation"):
            raise ValueError(f"density={self.density!r} is not allowed; use 'continuity' or 'summation'")
        if self.h_mode not in ("evolve", "density"):
            raise ValueError(f"h_mode={self.h_mode!r} is not allowed; use 'evolve' or 'density'")
        if not (0 <= self.h_min < self.h_max):
            raise ValueError(f"h_min={self.h_min!r}, h_max={self.h_max!r}: need 0 <= h_min < h_max")
        if not (self.dt_max > 0):
            raise ValueError(f"dt_max={self.dt_max!r} is not allowed; it must be > 0")

    @classmethod
    def of(cls, options: "SolverOptions | None" = None, **kw) -> "SolverOptions":
        """``options`` (or the defaults) with the keywords ``kw`` replaced; unknown keys are an error."""
        unknown = set(kw) - set(option_names())
        if unknown:
            raise ValueError(f"unknown solver option(s) {sorted(unknown)}; allowed: {', '.join(option_names())}")
        base = cls() if options is None else options
        if not isinstance(base, cls):
            raise ValueError(f"options={options!r} must be a SolverOptions")
        return replace(base, **kw) if kw else base

    def changed(self) -> dict:
        """The options that differ from the defaults, as keywords."""
        default = SolverOptions()
        return {f.name: getattr(self, f.name) for f in fields(self) if getattr(self, f.name) != getattr(default, f.name)}


def option_names() -> tuple[str, ...]:
    """Names of the solver options, in definition order."""
    return tuple(f.name for f in fields(SolverOptions))


def markdown_table() -> str:
    """The options as a Markdown table (name, default, unit, meaning) for ``sph/INTERFACE.md``."""
    rows = ["| option | default | unit | meaning |", "|---|---|---|---|"]
    for f in fields(SolverOptions):
        doc = f.metadata["doc"].replace("|", "\\|")   # a bar inside a cell would end it
        rows.append(f"| `{f.name}` | `{f.default!r}` | {f.metadata['unit']} | {doc} |")
    return "\n".join(rows) + "\n"


if __name__ == "__main__":
    print(markdown_table(), end="")
