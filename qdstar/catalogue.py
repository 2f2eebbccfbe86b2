r"""A catalogue of published disruption laws Q_D*(R), read from ``data/laws.toml``, at any impact speed.

``qdstar.law(NAME)`` returns a :class:`CatalogueLaw`; ``qdstar.threshold(law_or_material, v, R)``
evaluates one.  Parameters and citations live in ``data/laws.toml`` (the paper's Table III rows in
``data/table3_qdstar_fits.csv``); nothing numerical about a law is typed here.  CGS throughout.

Forms
-----
``eq6`` (Benz & Asphaug 1999, Eq. 6), one impact speed:

    Q_D*(R) = Q0 (R / 1 cm)^a + B rho (R / 1 cm)^b                          [erg/g]

``interpolated``: the paper gives Eq. 6 at two speeds per material (basalt 3 and 5 km/s, ice 0.5
and 3 km/s).  Between the speeds v1 < v2 of neighbouring members, with w = ln(v/v1) / ln(v2/v1),

    ln Q0(v) = (1-w) ln Q0_1 + w ln Q0_2,   ln B(v) likewise,
    a(v) = (1-w) a_1 + w a_2,               b(v) likewise,

so at every radius each term (strength, gravity) is a power law in v, the form point-source
scaling gives each regime (Housen & Holsapple 1990), and the result is again an Eq. 6 law (R_weak
by Eq. 7).  w = 0 and w = 1 return the members themselves, exactly.  Outside [v_min, v_max] the
speed is refused: two speeds fix no trend beyond them (the ordering of the ice laws in the
strength regime is opposite to that of basalt, Sect. 4.1, so even the sign of an extrapolation is
unknown).  Laws strictly between members carry ``interpolated=True``.

``ls12`` (Leinhardt & Stewart 2012, ApJ 745, 79), in their variables: total mass M_tot = M_t + m_p,
R_C1 the radius of M_tot at density rho1 = 1 g/cm^3, gamma = m_p / M_t, Q_R = mu V^2 / (2 M_tot)
with mu = m_p M_t / M_tot, i.e. Q_R = V^2 gamma / (2 (1 + gamma)^2); head-on catastrophic
disruption when Q_R reaches

    Q*_RD(gamma) = c* (4/5) pi rho1 G R_C1^2 [(1 + gamma)^2 / (4 gamma)]^(2/(3 mu_bar) - 1)

(Eq. 28 for gamma = 1, Eq. 23 for the mass ratio).  For a target of radius R (density rho) hit at
speed V the disrupting mass ratio gamma* is the root of Q_R(gamma) = Q*_RD(gamma) with gamma <= 1
(``_ls12_gamma``), and the threshold in the variables of Benz & Asphaug (1999), Q = m_p V^2 / (2 M_t),
is Q_D* = gamma* V^2 / 2.  For gamma* << 1 this gives Q_D* ~ V^(2 - 3 mu_bar): the speed dependence
comes from the law itself.  No strength term: gravity regime only.

``sl09`` (Stewart & Leinhardt 2009, ApJ 691, L133), strength and gravity terms with their speed
dependence, in the same variables as ``ls12`` (R_C1 at rho1, Q_R):

    Q*_RD(R_C1, V) = q_s R_C1^(9 mu / (3 - 2 phi)) V^(2 - 3 mu) + q_g R_C1^(3 mu) V^(2 - 3 mu)

(R_C1 in cm, V in cm/s, Q*_RD in erg/g).  A target of radius R hit at V is disrupted by the mass
ratio gamma* that solves Q_R(gamma) = Q*_RD(R_C1(gamma), V) (``_rd_gamma``; no LS12 mass-ratio
factor), and Q_D* = gamma* V^2 / 2 as for ``ls12``.  d ln Q*_RD / d ln R_C1 rises with R_C1, so
ln Q_R - ln Q*_RD has a single maximum in ln gamma and the root below it is unique.

``two-power`` (the debris-disc law of Loehne et al. 2008 / Krivov et al. 2018, Eq. 1):

    Q_D*(R, v) = (v / v0)^k [A_s (R / R_s)^(3 b_s) + A_g (R / R_g)^(3 b_g)]        [erg/g]

(b_s, b_g are exponents on the mass, hence 3 b on the radius).  At one speed it is an Eq. 6 law with
Q0 = (v/v0)^k A_s (R_s / 1 cm)^(-3 b_s), a = 3 b_s, b = 3 b_g and B rho = (v/v0)^k A_g
(R_g / 1 cm)^(-3 b_g); the law has no density, so rho = 1 g/cm^3 is a bookkeeping value and a
density override is refused.
"""
from __future__ import annotations

import math
import tomllib
from dataclasses import dataclass, field, replace
from functools import lru_cache

import numpy as np
from scipy.optimize import brentq, minimize_scalar

from .laws import ThresholdLaw, _positive_radius, radius_cm
from .remnant import G_CGS
from .tables import data_path, read_table
from .units import parse_quantity

__all__ = ["CatalogueLaw", "LS12Law", "SL09Law", "law", "law_names", "threshold", "resolve", "CATALOGUE_FILE"]

CATALOGUE_FILE = "laws.toml"
_SPEED_MATCH = 0.01        # a single-speed law answers for speeds within 1 % of its own (as published_law)
_EXACT = 1e-9              # relative distance in speed below which an interpolating family returns a member


@dataclass(frozen=True, kw_only=True)
class _MassRatioLaw:
    """Q_D* of a law stated as the disrupting projectile-to-target mass ratio gamma* at one speed
    (LS12, SL09): Q_D* = gamma* V^2 / 2.  The subclass gives its constants and ``_gamma(radius_cm)``.

    rho1 : g/cm^3 of the laws' R_C1 (1.0); rho : target (and projectile) density, g/cm^3;
    velocity : impact speed, cm/s; r_min, r_max : validity range, cm.
    """

    rho1: float
    rho: float
    velocity: float
    name: str = ""
    citation: str = ""
    r_min: float = 3.0
    r_max: float = 1e7
    s: float | None = None
    interpolated: bool = False
    material: str = ""

    def mass_ratio(self, radius) -> np.ndarray:
        """gamma* = m_p / M_t that disrupts a target of ``radius`` (cm or "1km") at this speed."""
        radius = radius_cm(radius)
        r = np.atleast_1d(_positive_radius(radius)).astype(float)
        out = np.array([self._gamma(float(x)) for x in r.ravel()]).reshape(r.shape)
        return out if np.ndim(radius) else float(out[0])

    def qdstar(self, radius):
        """Q_D* = gamma* V^2 / 2 (erg/g) of a target of ``radius`` (cm): scalar in, float out."""
        radius = radius_cm(radius)
        q = 0.5 * np.asarray(self.mass_ratio(radius)) * self.velocity**2
        return float(q) if np.ndim(q) == 0 else q

    __call__ = qdstar

    def in_range(self, radius):
        r = np.asarray(radius_cm(radius), dtype=float)
        return (r >= self.r_min) & (r <= self.r_max)


@dataclass(frozen=True, kw_only=True)
class LS12Law(_MassRatioLaw):
    """Leinhardt & Stewart (2012) head-on threshold at one impact speed (module docstring; CGS).

    c_star, mu_bar : LS12 fit constants; the shared fields as ``_MassRatioLaw``.
    ``qdstar(R)`` is Q_D* = gamma* V^2 / 2 in erg/g.
    """

    c_star: float
    mu_bar: float
    r_min: float = 1e5

    def equal_mass_threshold(self, r_c1):
        """Q*_RD for gamma = 1 (LS12 Eq. 28) in erg/g; ``r_c1`` in cm."""
        return self.c_star * 0.8 * math.pi * self.rho1 * G_CGS * np.asarray(r_c1, dtype=float) ** 2

    def _gamma(self, radius: float) -> float:
        return _ls12_gamma(self, radius)


def _ls12_gamma(law: LS12Law, radius: float) -> float:
    """Root gamma of ln Q_R(gamma) = ln Q*_RD(gamma) on (0, gamma_0] (LS12 Eqs. 23, 28).

    ln Q_R - ln Q*_RD rises from -inf at gamma -> 0 to a maximum at
    gamma_0 = (1 + k) / (5/3 + k), k = 2/(3 mu_bar) - 1, and falls beyond, so the root below gamma_0
    is unique; no root there means no projectile up to gamma_0 M_t disrupts the target at this speed.
    """
    k = 2.0 / (3.0 * law.mu_bar) - 1.0
    m_t = 4.0 / 3.0 * math.pi * law.rho * radius**3
    v2 = law.velocity**2

    def f(lng):
        g = math.exp(lng)
        r_c1 = (3.0 * m_t * (1.0 + g) / (4.0 * math.pi * law.rho1)) ** (1.0 / 3.0)
        q_r = 0.5 * v2 * g / (1.0 + g) ** 2
        q_rd = float(law.equal_mass_threshold(r_c1)) * ((1.0 + g) ** 2 / (4.0 * g)) ** k
        return math.log(q_r) - math.log(q_rd)

    g0 = (1.0 + k) / (5.0 / 3.0 + k)
    hi = math.log(g0)
    if f(hi) < 0:
        raise ValueError(
            f"{law.name or 'ls12'}: at velocity={law.velocity / 1e5:g} km/s no projectile up to "
            f"{g0:.2f} of the target mass disrupts a target of radius {radius / 1e5:g} km; use a higher speed")
    lo = hi - 1.0
    while f(lo) > 0:
        lo -= 10.0
    return math.exp(brentq(f, lo, hi, xtol=1e-14, rtol=1e-13, maxiter=200))


@dataclass(frozen=True, kw_only=True)
class SL09Law(_MassRatioLaw):
    """Stewart & Leinhardt (2009) head-on threshold at one impact speed (module docstring; CGS).

    q_s, q_g, phi, mu : SL09 constants (R_C1 in cm, V in cm/s); the shared fields as
    ``_MassRatioLaw``.  ``qdstar(R)`` = gamma* V^2 / 2, erg/g.
    """

    q_s: float
    q_g: float
    phi: float
    mu: float

    def reduced_threshold(self, r_c1):
        """Q*_RD(R_C1, V) of SL09 in erg/g; ``r_c1`` in cm."""
        r = np.asarray(r_c1, dtype=float)
        vfac = self.velocity ** (2.0 - 3.0 * self.mu)
        return (self.q_s * r ** (9.0 * self.mu / (3.0 - 2.0 * self.phi)) + self.q_g * r ** (3.0 * self.mu)) * vfac

    def _gamma(self, radius: float) -> float:
        return _rd_gamma(self, radius)


def _rd_gamma(law: SL09Law, radius: float) -> float:
    """Root gamma <= 1 of ln Q_R(gamma) = ln Q*_RD(R_C1(gamma), V) (SL09 law; module docstring)."""
    m_t = 4.0 / 3.0 * math.pi * law.rho * radius**3
    v2 = law.velocity**2

    def f(lng):
        g = math.exp(lng)
        r_c1 = (3.0 * m_t * (1.0 + g) / (4.0 * math.pi * law.rho1)) ** (1.0 / 3.0)
        return math.log(0.5 * v2 * g / (1.0 + g) ** 2) - math.log(float(law.reduced_threshold(r_c1)))

    top = minimize_scalar(lambda x: -f(x), bounds=(-60.0, 0.0), method="bounded", options={"xatol": 1e-10})
    hi = float(top.x)
    if f(hi) < 0:
        raise ValueError(
            f"{law.name or 'sl09'}: at velocity={law.velocity / 1e5:g} km/s no projectile up to "
            f"{math.exp(hi):.2f} of the target mass disrupts a target of radius {radius / 1e5:g} km; use a higher speed")
    lo = hi - 1.0
    while f(lo) > 0:
        lo -= 10.0
    return math.exp(brentq(f, lo, hi, xtol=1e-14, rtol=1e-13, maxiter=200))


@dataclass(frozen=True)
class CatalogueLaw:
    """One entry of ``data/laws.toml``: a published law, or a documented interpolation between some.

    ``at(velocity)`` gives the law at one speed (a :class:`qdstar.ThresholdLaw` for the Eq. 6 forms,
    an :class:`LS12Law`), with ``interpolated`` set when it lies strictly between published speeds;
    ``qdstar(radius, velocity)`` evaluates it.  ``velocity_range`` (cm/s) is where ``at`` answers.
    """

    name: str
    form: str
    citation: str
    source: str
    notes: str
    angle: str
    velocity_range: tuple
    r_min: float
    r_max: float
    members: tuple = ()
    _fixed: object = field(default=None, repr=False, compare=False)
    _params: dict = field(default_factory=dict, repr=False, compare=False)

    @property
    def speed_dependent(self) -> bool:
        return self.velocity_range[0] < self.velocity_range[1]

    @property
    def material(self) -> str:
        if self._fixed is not None:
            return self._fixed.material
        if self.members:
            return law(self.members[0]).material
        return self._params.get("material", "")

    def speeds_text(self) -> str:
        lo, hi = self.velocity_range
        return f"{lo / 1e5:g} km/s" if lo == hi else f"{lo / 1e5:g}-{hi / 1e5:g} km/s"

    def check_velocity(self, velocity) -> float:
        """``velocity`` (cm/s or "4km/s") in CGS, or ValueError naming this law's speed range."""
        v = parse_quantity(velocity, "velocity", "velocity")
        lo, hi = self.velocity_range
        if not v > 0:
            raise ValueError(f"velocity={velocity!r} must be positive")
        if lo == hi:
            if abs(v - lo) > _SPEED_MATCH * lo:
                raise ValueError(f"velocity={v / 1e5:g} km/s: law {self.name!r} is published at {lo / 1e5:g} km/s "
                                 f"only; speed-dependent laws: {', '.join(n for n in law_names() if law(n).speed_dependent)}")
            return lo
        if v < lo * (1 - _EXACT) or v > hi * (1 + _EXACT):
            why = ("the paper's laws are interpolated between its speeds, never extrapolated"
                   if self.form == "interpolated" else "the range of this catalogue entry")
            raise ValueError(f"velocity={v / 1e5:g} km/s is outside {self.speeds_text()} for law {self.name!r} ({why})")
        return min(max(v, lo), hi)

    def at(self, velocity=None, rho=None):
        """The law at impact speed ``velocity`` (default: its own, for a single-speed law); ``rho`` overrides
        the target density (g/cm^3)."""
        if velocity is None:
            if self.speed_dependent:
                raise ValueError(f"law {self.name!r} depends on speed ({self.speeds_text()}); give a velocity")
            velocity = self.velocity_range[0]
        v = self.check_velocity(velocity)
        if self.form == "eq6":
            out = self._fixed
        elif self.form == "interpolated":
            out = _interpolate([law(m).at() for m in self.members], v, self)
        elif self.form == "two-power":
            p = self._params
            if rho is not None:
                raise ValueError(f"law {self.name!r} has no density (its gravity term is A_g (R/R_g)^(3 b_g)); "
                                 f"rho={rho!r} cannot be applied")
            f = (v / (p["v0_kms"] * 1e5)) ** p["v_exponent"]
            a, b = 3.0 * p["b_s"], 3.0 * p["b_g"]
            out = ThresholdLaw(Q0=f * p["A_s"] * (p["R_s_m"] * 1e2) ** (-a), B=f * p["A_g"] * (p["R_g_m"] * 1e2) ** (-b),
                               a=a, b=b, rho=1.0, material=p["material"], velocity=v, r_min=self.r_min,
                               r_max=self.r_max, citation=self.citation, name=self.name)
        elif self.form == "sl09":
            p = self._params
            out = SL09Law(q_s=p["q_s"], q_g=p["q_g"], phi=p["phi"], mu=p["mu"], rho1=p["rho1"], rho=p["rho"],
                          velocity=v, name=self.name, citation=self.citation, r_min=self.r_min, r_max=self.r_max,
                          material=p["material"])
        else:
            p = self._params
            out = LS12Law(c_star=p["c_star"], mu_bar=p["mu_bar"], rho1=p["rho1"], rho=p["rho"], velocity=v,
                          name=self.name, citation=self.citation, r_min=self.r_min, r_max=self.r_max)
        if rho is not None:
            rho = parse_quantity(rho, "density", "rho")
            if not (math.isfinite(rho) and rho > 0):
                raise ValueError(f"rho={rho!r} must be a positive density (g/cm3)")
            out = replace(out, rho=float(rho))
        return out

    def qdstar(self, radius, velocity=None, rho=None):
        """Q_D* (erg/g) at ``radius`` (cm or "1km") and ``velocity``; arrays of radii in cm are accepted."""
        return self.at(velocity, rho=rho).qdstar(radius_cm(radius))

    def to_dict(self) -> dict:
        return {"name": self.name, "form": self.form, "material": self.material, "speeds": self.speeds_text(),
                "velocity_min_kms": self.velocity_range[0] / 1e5, "velocity_max_kms": self.velocity_range[1] / 1e5,
                "r_min_m": self.r_min / 1e2, "r_max_m": self.r_max / 1e2, "angle": self.angle,
                "citation": self.citation, "source": self.source, "notes": self.notes}


def _interpolate(members, v: float, entry: CatalogueLaw) -> ThresholdLaw:
    """Eq. 6 law at speed ``v`` between the members (sorted by speed) bracketing it (module docstring)."""
    members = sorted(members, key=lambda m: m.velocity)
    for m in members:
        if abs(v / m.velocity - 1.0) < _EXACT:
            return m
    i = int(np.searchsorted([m.velocity for m in members], v)) - 1
    lo, hi = members[i], members[i + 1]
    if lo.rho != hi.rho:
        raise ValueError(f"law {entry.name!r}: members have different densities ({lo.rho}, {hi.rho})")
    w = math.log(v / lo.velocity) / math.log(hi.velocity / lo.velocity)

    def loglin(x, y):
        return math.exp((1.0 - w) * math.log(x) + w * math.log(y))

    s = None if lo.s is None or hi.s is None else (1.0 - w) * lo.s + w * hi.s
    return ThresholdLaw(Q0=loglin(lo.Q0, hi.Q0), B=loglin(lo.B, hi.B), a=(1.0 - w) * lo.a + w * hi.a,
                        b=(1.0 - w) * lo.b + w * hi.b, rho=lo.rho, material=lo.material, velocity=v,
                        r_min=max(lo.r_min, hi.r_min), r_max=min(lo.r_max, hi.r_max), s=s,
                        citation=f"{entry.citation} (INTERPOLATED at {v / 1e5:g} km/s)", name=entry.name,
                        interpolated=True)


def _need(d: dict, key: str, name: str):
    if key not in d:
        raise ValueError(f"{CATALOGUE_FILE}: law {name!r} lacks the key {key!r}")
    return d[key]


@lru_cache(maxsize=None)
def _catalogue() -> dict:
    with open(data_path(CATALOGUE_FILE), "rb") as fh:
        raw = tomllib.load(fh)["laws"]
    out = {}
    for name, d in raw.items():
        form = _need(d, "form", name)
        common = dict(name=name, form=form, citation=_need(d, "citation", name), source=d.get("source", ""),
                      notes=d.get("notes", ""), angle=d.get("angle", ""),
                      r_min=float(_need(d, "r_min_m", name)) * 1e2, r_max=float(_need(d, "r_max_m", name)) * 1e2)
        if form == "eq6":
            if "table" in d:
                t = d["table"]
                rows = [r for r in read_table(t["file"]) if r["material"] == t["material"]
                        and abs(r["velocity"] - t["velocity_kms"] * 1e5) <= 1e-9 * r["velocity"]]
                if len(rows) != 1:
                    raise ValueError(f"{CATALOGUE_FILE}: law {name!r}: {len(rows)} rows of {t['file']} match {t}")
                p = dict(rows[0])
                p["material"] = t["material"]
            else:
                p = {k: _need(d, k, name) for k in ("Q0", "B", "a", "b", "rho")}
                p["velocity"] = float(_need(d, "velocity_kms", name)) * 1e5
                p["s"] = d.get("s")
                p["material"] = d.get("material", "")
            fixed = ThresholdLaw(Q0=float(p["Q0"]), B=float(p["B"]), a=float(p["a"]), b=float(p["b"]),
                                 rho=float(p["rho"]), material=p["material"], velocity=float(p["velocity"]),
                                 r_min=common["r_min"], r_max=common["r_max"],
                                 s=None if p.get("s") is None else float(p["s"]), citation=common["citation"],
                                 name=name)
            out[name] = CatalogueLaw(**common, velocity_range=(fixed.velocity, fixed.velocity), _fixed=fixed)
        elif form == "interpolated":
            members = tuple(_need(d, "members", name))
            vr = (float(_need(d, "velocity_min_kms", name)) * 1e5, float(_need(d, "velocity_max_kms", name)) * 1e5)
            out[name] = CatalogueLaw(**common, velocity_range=vr, members=members)
        elif form == "ls12":
            p = {k: float(_need(d, k, name)) for k in ("c_star", "mu_bar", "rho1", "rho")}
            if not 0 < p["mu_bar"] < 2.0 / 3.0:
                raise ValueError(f"{CATALOGUE_FILE}: law {name!r}: mu_bar={p['mu_bar']} must lie in (0, 2/3)")
            vr = (float(_need(d, "velocity_min_kms", name)) * 1e5, float(_need(d, "velocity_max_kms", name)) * 1e5)
            out[name] = CatalogueLaw(**common, velocity_range=vr, _params=p)
        elif form in ("two-power", "sl09"):
            keys = (("A_s", "R_s_m", "b_s", "A_g", "R_g_m", "b_g", "v0_kms", "v_exponent") if form == "two-power"
                    else ("q_s", "q_g", "phi", "mu", "rho1", "rho"))
            p = {k: float(_need(d, k, name)) for k in keys}
            p["material"] = d.get("material", "")
            if form == "sl09" and not (0 < p["mu"] < 2.0 / 3.0 and p["phi"] > 1.5):
                raise ValueError(f"{CATALOGUE_FILE}: law {name!r}: mu={p['mu']} must lie in (0, 2/3) and "
                                 f"phi={p['phi']} above 3/2")
            vr = (float(_need(d, "velocity_min_kms", name)) * 1e5, float(_need(d, "velocity_max_kms", name)) * 1e5)
            out[name] = CatalogueLaw(**common, velocity_range=vr, _params=p)
        else:
            raise ValueError(f"{CATALOGUE_FILE}: law {name!r} has form={form!r}; "
                             "known: eq6, interpolated, ls12, sl09, two-power")
    for name, entry in out.items():
        for m in entry.members:
            if m not in out or out[m].form != "eq6":
                raise ValueError(f"{CATALOGUE_FILE}: law {name!r}: member {m!r} is not an eq6 law of the catalogue")
        if entry.members:
            vs = sorted(out[m].velocity_range[0] for m in entry.members)
            if abs(vs[0] - entry.velocity_range[0]) > 1e-9 * vs[0] or abs(vs[-1] - entry.velocity_range[1]) > 1e-9 * vs[-1]:
                raise ValueError(f"{CATALOGUE_FILE}: law {name!r}: speed range differs from its members' speeds")
    return out


def law_names() -> tuple[str, ...]:
    """Names of the catalogue's laws, in file order."""
    return tuple(_catalogue())


def law(name: str) -> CatalogueLaw:
    """The catalogue law called ``name`` (case-insensitive); ValueError lists the names."""
    key = str(name).strip().lower()
    cat = _catalogue()
    if key not in cat:
        raise ValueError(f"law={name!r} is not in the catalogue; known laws: {', '.join(cat)}")
    return cat[key]


def resolve(law_or_material) -> CatalogueLaw:
    """A catalogue law from its name, or from a material name ("basalt" -> the paper's family "ba99-basalt")."""
    if isinstance(law_or_material, CatalogueLaw):
        return law_or_material
    key = str(law_or_material).strip().lower()
    cat = _catalogue()
    if key in cat:
        return cat[key]
    if f"ba99-{key}" in cat:
        return cat[f"ba99-{key}"]
    mats = sorted({n[len("ba99-"):] for n, e in cat.items() if e.form == "interpolated" and n.startswith("ba99-")})
    raise ValueError(f"{law_or_material!r} is neither a catalogue law ({', '.join(cat)}) nor a material with "
                     f"published laws ({', '.join(mats)})")


def threshold(law_or_material, velocity, radius, rho=None):
    """Q_D* (erg/g) of ``law_or_material`` at impact speed ``velocity`` and target ``radius``.

    ``law_or_material`` : a catalogue name (``law_names()``), a material of the paper ("basalt",
    "ice": the paper's laws interpolated in speed between its two speeds, exact at them), or any
    object with ``qdstar(radius)`` (used as is).  ``velocity`` cm/s or "4km/s"; ``radius`` cm, "1km",
    or an array in cm; ``rho`` overrides the target density (g/cm^3).  ValueError (one line) for an
    unknown name or a speed outside the law's range.  Whether the value is an interpolation:
    ``law(...).at(velocity).interpolated``.
    """
    if callable(getattr(law_or_material, "qdstar", None)) and not isinstance(law_or_material, CatalogueLaw):
        fixed = law_or_material
    else:
        fixed = resolve(law_or_material).at(velocity, rho=rho)
    return fixed.qdstar(radius_cm(radius))
