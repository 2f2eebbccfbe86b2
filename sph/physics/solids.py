"""Solid-physics modules for the ``sph`` integrator (plug-in API of ``sph/INTERFACE.md``).

Order matters and is fixed by :func:`solid_modules`:

1. :class:`Fracture` (``prepare``): sigma_eff = -P_d I + (1 - D) S with P_d = (1 - D) P in tension,
   overwriting the core's undamaged sigma_eff; (``rates``) d(D^(1/3))/dt from the largest tensile
   principal stress of sigma_eff - P_l I (``sph.physics.fracture.damage``, ``sph.physics.fracture.overburden``); (``max_dt``) the
   damage-growth step limit; (``finish_step``) the cap D <= n_a / n_tot.
2. :class:`ArtificialStress` (``prepare``): R_i from the positive principal values of sigma_eff
   (``sph.physics.artificial_stress``); needs ``Integrator(..., artificial_stress=True, dp=...)``.
3. :class:`Strength` (``rates``): dS/dt by Hooke's law with the Jaumann rate from the pair loop's
   gradv (``sph.physics.strength``); (``finish_step``) von Mises radial return with melt softening.

Material constants come from :class:`SolidMaterial` (one per entry of the run's EOS material list,
same order): ``SolidMaterial.from_table("basalt")`` reads Tables I-II via ``qdstar.tables``.
Each module accumulates the wall time of its hooks in ``self.seconds`` (benchmark shares).
"""
from __future__ import annotations

import math
import time
from dataclasses import dataclass

import numpy as np

from qdstar.tables import material as _table_material

from sph.physics.artificial_stress import artificial_stress_tensor
from sph.physics.fracture.damage import (FractureParams, assign_body_flaws, damage_cap, damage_max_dt,
                                         damage_particle_max_dt, damage_rates, effective_stress_dcube)
from sph.physics.strength import YIELD_RETURNS, deviatoric_stress_rate, remove_below_density, von_mises_return

__all__ = ["SolidMaterial", "Strength", "Fracture", "ArtificialStress", "solid_modules", "flaw_particles"]


@dataclass(frozen=True)
class SolidMaterial:
    """Strength and fracture constants of one material (CGS).

    shear_modulus mu dyn/cm^2 (0: fluid); yield_strength Y0 dyn/cm^2 (inf: purely elastic);
    melt_energy E_melt erg/g (inf: no softening); young_modulus E dyn/cm^2 (0: no fracture);
    weibull_k cm^-3, weibull_m (only for flaw assignment); rho0 g/cm^3 (body volume for flaws).
    """

    name: str
    shear_modulus: float
    yield_strength: float = math.inf
    melt_energy: float = math.inf
    young_modulus: float = 0.0
    weibull_k: float = math.nan
    weibull_m: float = math.nan
    rho0: float = math.nan

    def __post_init__(self):
        for f in ("shear_modulus", "yield_strength", "melt_energy", "young_modulus"):
            v = getattr(self, f)
            if not (v >= 0) or math.isnan(v):
                raise ValueError(f"{f}={v!r} of material {self.name!r} must be >= 0")

    @classmethod
    def from_table(cls, name: str) -> "SolidMaterial":
        """Tables I-II constants of ``name`` ("basalt", "ice")."""
        m = _table_material(name)
        return cls(m.name, m.shear_modulus, m.yield_strength, m.melt_energy, m.young_modulus,
                   m.weibull_k, m.weibull_m, m.rho0)

    @classmethod
    def elastic(cls, shear_modulus: float, name: str = "elastic") -> "SolidMaterial":
        """A purely elastic, unbreakable solid (test problems)."""
        return cls(name, float(shear_modulus))


def _as_solid_materials(materials):
    out = []
    for k, m in enumerate(materials):
        if isinstance(m, SolidMaterial):
            out.append(m)
        elif isinstance(m, str):
            out.append(SolidMaterial.from_table(m))
        else:
            raise ValueError(f"materials[{k}]={m!r} is not a SolidMaterial or a table material name")
    if not out:
        raise ValueError("materials is empty; give one SolidMaterial per EOS material")
    return out


def _check_particles(p, n_mat, who):
    if not p.solid or p.S.shape[0] != p.n:
        raise ValueError(f"{who} needs solid particle arrays (Particles(..., solid=True) or p.enable_solid())")
    if p.mat.max() >= n_mat:
        raise ValueError(f"{who}: Particles.mat has index {int(p.mat.max())} but only {n_mat} solid materials were given")


class _Timed:
    seconds: dict

    def _tic(self):
        return time.perf_counter()

    def _toc(self, key, t0):
        self.seconds[key] = self.seconds.get(key, 0.0) + time.perf_counter() - t0


def _subset(module):
    """The particles whose rates the module's integrator will use (``Integrator.rate_subset``:
    None = all; the block scheme's active ones)."""
    integ = getattr(module, "_integ", None)
    return None if integ is None else integ.rate_subset


class Strength(_Timed):
    """Hooke's law + Jaumann rate (rates) and von Mises return with melt softening (finish_step).

    materials : SolidMaterial per EOS material (or table names); plastic : apply von Mises.
    rho_limit : below rho_limit * rho0 (each material's rho0) S = 0 and dS/dt = 0: a solid expanded
        that far is fragmented and carries no shear stress, as its Tillotson pressure is 0 there
        (``sph.physics.eos.tillotson(rho_limit=...)``; impact runs use 0.9 for both, the
        miluphcuda default, Schaefer et al. 2016).  0 = off; materials without rho0 are never cut.
    yield_return : "radial" (onto the yield surface, the default) or "ba94" (Benz & Asphaug 1994's
        factor Y^2/(3 J2)); ``sph.physics.strength``.
    """

    evolved = {"S": "dS"}

    def __init__(self, materials, plastic: bool = True, rho_limit: float = 0.0, yield_return: str = "radial"):
        self.materials = _as_solid_materials(materials)
        self.plastic = bool(plastic)
        if yield_return not in YIELD_RETURNS:
            raise ValueError(f"yield_return={yield_return!r} is not allowed; use one of {', '.join(YIELD_RETURNS)}")
        self.yield_return = yield_return
        if not (isinstance(rho_limit, (int, float)) and 0.0 <= rho_limit < 1.0):
            raise ValueError(f"rho_limit={rho_limit!r} is not allowed; it must be a number in [0, 1) "
                             "(a fraction of rho0; 0 = off)")
        self.rho_limit = float(rho_limit)
        r0 = np.array([m.rho0 for m in self.materials], dtype=np.float64)
        self.rho_cut = np.where(np.isfinite(r0), self.rho_limit * r0, 0.0)     # g/cm^3 per material
        self.n_removed = 0
        self.mu = np.array([m.shear_modulus for m in self.materials], dtype=np.float64)
        self.Y0 = np.array([m.yield_strength for m in self.materials], dtype=np.float64)
        self.Em = np.array([m.melt_energy for m in self.materials], dtype=np.float64)
        self.seconds = {}

    def setup(self, p, integrator=None):
        _check_particles(p, len(self.materials), "Strength")
        self._integ = integrator
        p.add_array("dS", (3, 3), "f8", "dyn cm-2 s-1", "deviatoric stress rate", kind="rate")
        self._yielded = np.zeros(p.n, dtype=np.int8)

    def prepare(self, p, t):
        pass

    def rates(self, p, t):
        t0 = self._tic()
        deviatoric_stress_rate(p.gradv, p.S, self.mu, p.mat, p.dS, _subset(self))
        if self.rho_limit > 0.0:
            remove_below_density(p.S, p.dS, p.rho, self.rho_cut, p.mat)
        self._toc("rates", t0)

    def max_dt(self, p):
        return math.inf

    def finish_step(self, p, t, dt):
        if self.plastic:
            t0 = self._tic()
            von_mises_return(p.S, p.u, self.Y0, self.Em, p.mat, self._yielded, self.yield_return == "ba94")
            self._toc("finish_step", t0)
        if self.rho_limit > 0.0:
            self.n_removed = int(remove_below_density(p.S, p.dS[:0], p.rho, self.rho_cut, p.mat))

    @property
    def n_yielded(self) -> int:
        """Particles returned to the yield surface in the last step."""
        return int(self._yielded.sum())


class Fracture(_Timed):
    """Benz & Asphaug (1995) explicit-flaw damage (see ``sph.physics.fracture.damage`` for the model and defaults).

    materials : SolidMaterial per EOS material; params : FractureParams; lithostatic : iterable of
    ``sph.physics.fracture.overburden.Lithostatic`` (the overburden of each spherical body; empty = off).
    Evolves ``dcube`` = D^(1/3) (attached to the particles), keeps ``p.damage`` = dcube^3.
    """

    evolved = {"dcube": "ddcube"}

    def __init__(self, materials, params: FractureParams | None = None, lithostatic=()):
        self.materials = _as_solid_materials(materials)
        self.params = params if params is not None else FractureParams()
        if not isinstance(self.params, FractureParams):
            raise ValueError(f"params={params!r} must be a FractureParams")
        self.lithostatic = list(lithostatic)
        self.E = np.array([m.young_modulus for m in self.materials], dtype=np.float64)
        self.mu = np.array([m.shear_modulus for m in self.materials], dtype=np.float64)
        self.seconds = {}

    def setup(self, p, integrator=None):
        _check_particles(p, len(self.materials), "Fracture")
        self._integ = integrator
        if p.flaw_start.shape != (p.n + 1,):
            raise ValueError("Fracture: Particles.flaw_start must have N+1 entries (use p.set_flaws)")
        fresh = "dcube" not in p.specs  # a restarted run keeps its checkpointed D^(1/3) bit for bit
        dc = p.add_array("dcube", (), "f8", "1", "cube root of the damage D^(1/3)", kind="state")
        if fresh:
            dc[:] = np.cbrt(np.clip(p.damage, 0.0, 1.0))
        p.add_array("ddcube", (), "f8", "s-1", "rate of D^(1/3)", kind="rate")
        p.add_array("strain", (), "f8", "1", "local tensile strain of the fracture criterion", kind="derived")
        self._pl = np.zeros(p.n if self.lithostatic else 0)
        self._pl_one = np.zeros(p.n if self.lithostatic else 0)

    def prepare(self, p, t):
        t0 = self._tic()
        effective_stress_dcube(p.P, p.S, p.dcube, p.sigma_eff)
        self._toc("prepare", t0)

    def rates(self, p, t):
        t0 = self._tic()
        if len(self.lithostatic) == 1:
            self.lithostatic[0].fill(p.x, p.body, self._pl)
        elif self.lithostatic:
            self._pl[:] = 0.0
            for L in self.lithostatic:
                L.fill(p.x, p.body, self._pl_one)
                self._pl += self._pl_one
        pr = self.params
        damage_rates(p.sigma_eff, self._pl, p.dcube, p.mat, self.E, self.mu, p.cs, p.rho, p.h,
                     p.flaw_start, p.flaw_eps, p.n_active, pr.growth_code, pr.rs_factor, pr.cg_factor,
                     p.ddcube, p.strain, pr.keeps_rate_past_cap, _subset(self))
        self._toc("rates", t0)

    def max_dt(self, p):
        return float(damage_max_dt(p.ddcube, self.params.dt_factor))

    def particle_max_dt(self, p, out):
        """Each particle's damage limit (s) into ``out`` (scheme="block"; their minimum is max_dt)."""
        damage_particle_max_dt(p.ddcube, self.params.dt_factor, out)

    def finish_step(self, p, t, dt):
        t0 = self._tic()
        pr = self.params
        damage_cap(p.dcube, p.n_active, p.flaw_start, pr.cap, p.damage, p.ddcube if pr.keeps_rate_past_cap else None)
        self._toc("finish_step", t0)

    @property
    def lithostatic_pressure(self) -> np.ndarray:
        """P_l (dyn/cm^2) of the last rate evaluation (size 0 when off)."""
        return self._pl


class ArtificialStress(_Timed):
    """Monaghan/Gray artificial stress R_i = -eps sum_{s_a > 0} s_a e_a e_a^T / rho_i^2.

    eps : dimensionless strength (0.3, Gray et al. 2001).  Requires the integrator's
    artificial-stress pair loop (``Integrator(..., artificial_stress=True, dp=...)``).
    """

    evolved: dict = {}

    def __init__(self, eps: float = 0.3):
        if not (math.isfinite(eps) and eps >= 0):
            raise ValueError(f"eps={eps!r} must be a finite number >= 0")
        self.eps = float(eps)
        self.seconds = {}

    def setup(self, p, integrator=None):
        if integrator is not None and not getattr(integrator, "artificial_stress", False):
            raise ValueError("ArtificialStress needs Integrator(..., artificial_stress=True, dp=<spacing>)")
        if p.R.shape[0] != p.n:
            raise ValueError("ArtificialStress needs solid particle arrays")
        self._work = np.zeros((p.n, 3, 3))
        self._V = np.zeros((p.n, 3, 3))
        self._w = np.zeros((p.n, 3))

    def prepare(self, p, t):
        t0 = self._tic()
        artificial_stress_tensor(p.sigma_eff, p.rho, self.eps, p.R, self._work, self._V, self._w)
        self._toc("prepare", t0)

    def rates(self, p, t):
        pass

    def max_dt(self, p):
        return math.inf

    def finish_step(self, p, t, dt):
        pass


def solid_modules(materials, *, strength: bool = True, plastic: bool = True, fracture: bool = True,
                  fracture_params: FractureParams | None = None, lithostatic=(),
                  artificial_stress: float | None = None, rho_limit: float = 0.0, yield_return: str = "radial"):
    """The solid modules in their required order (Fracture, ArtificialStress, Strength).

    artificial_stress : eps (e.g. 0.3) or None for off; rho_limit, yield_return : :class:`Strength`'s.
    """
    mats = _as_solid_materials(materials)
    mods = []
    if fracture:
        mods.append(Fracture(mats, fracture_params, lithostatic))
    if artificial_stress is not None:
        mods.append(ArtificialStress(artificial_stress))
    if strength:
        mods.append(Strength(mats, plastic=plastic, rho_limit=rho_limit, yield_return=yield_return))
    return mods


def flaw_particles(p, materials, seed: int, n_flaws_per_body=None) -> None:
    """Assign explicit flaws to every body of ``p`` (``sph.physics.fracture.damage.assign_body_flaws``), in place."""
    mats = _as_solid_materials(materials)
    fs, fe = assign_body_flaws(p.body, p.m, p.mat, mats, seed, n_flaws_per_body)
    p.set_flaws(fs, fe)
