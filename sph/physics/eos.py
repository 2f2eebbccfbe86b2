"""Equations of state: Tillotson (all regions, closed-form sound speed), ideal gas, linear, Murnaghan.

Units: rho g cm^-3, u (= E) erg g^-1, P dyn cm^-2, c cm s^-1.

Tillotson (Tillotson 1962; Benz & Asphaug 1999 Eqs. 2-3), eta = rho/rho0, mu = eta - 1,
omega = E/(E0 eta^2) + 1, z = rho0/rho - 1:
  * compressed (rho >= rho0) or cold expanded (rho < rho0, E <= E_iv):
        P_c = (a + b/omega) rho E + A mu + B mu^2                                (Eq. 2)
  * hot expanded (rho < rho0, E >= E_cv):
        P_e = a rho E + [b rho E/omega + A mu exp(-beta z)] exp(-alpha z^2)      (Eq. 3)
  * intermediate (rho < rho0, E_iv < E < E_cv):
        P = [(E - E_iv) P_e + (E_cv - E) P_c] / (E_cv - E_iv)   (both evaluated at the current E)
Sound speed c^2 = dP/drho|_E + (P/rho^2) dP/dE|_rho, from closed-form derivatives of each form
(the intermediate region differentiates the interpolation, including its E-dependent weights).
c^2 is floored at ``cs2_floor_frac * A / rho0`` (default 1e-2, set per material) so that strongly
expanded, cold states (where c^2 of the formula can be negative) keep a positive signal speed for
the time step.  An optional pressure floor ``p_min`` (default -inf: tension allowed) clips P.

Two rules for states the formula does not describe (Benz & Asphaug 1999 are silent on both;
docs/method.md#low-density-states):
  * ``rho_limit`` (default 0 = off; impact runs 0.9): P = 0 for rho < rho_limit rho0 and E < E_cv -
    cold expanded solid that far below its reference density is fragmented and carries no
    pressure; c^2 there is dP/drho|_E of the uncut form.  0.9 is miluphcuda's default (Schaefer et
    al. 2016, A&A 590, A19); other implementations cut only the cold term below 0.8 rho0, after
    Melosh (1989).
  * ``clamp_negative_energy`` (default True): E < 0 (below the cold curve) is evaluated as E = 0, so
    P(rho, E < 0) = P(rho, 0) and dP/dE = 0; otherwise the thermal term (a + b) rho E is negative and
    grows with compression, which pulls a particle driven below E = 0 in and drains it further.

Ideal gas: P = (gamma - 1) rho u, c^2 = gamma (gamma - 1) u (0 for u <= 0).
Linear ("stiff", elastic tests): P = c0^2 (rho - rho0), c = c0, c0^2 = K / rho0.
Murnaghan: P = (K0/n) (eta^n - 1), c^2 = K0 eta^(n-1) / rho0; optional ``rho_limit``: P = 0 below
rho_limit rho0 (as Tillotson's).  No thermal pressure: the internal energy is carried but exerts none.
:func:`murnaghan_from_tillotson` gives the Murnaghan curve with the Tillotson cold compression curve
of a material to second order: P = A mu + B mu^2 + O(mu^3) needs K0 = A and K0 (n - 1)/2 = B,
i.e. n = 1 + 2B/A (n = 3 for basalt and for ice, whose Table II has B = A).  It isolates what the
thermal terms a rho E, b rho E/omega and the expanded-hot branch contribute to an outcome.

Materials are :class:`EOSMaterial` objects; a run's material list is packed by :func:`pack` into
``kind`` (n_mat,) int64 and ``par`` (n_mat, NPAR) float64 for the numba kernel :func:`eos_all`,
which the core calls for every particle before each pair loop.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field, replace

import numpy as np
from numba import njit, prange

from qdstar.tables import material as _table_material

__all__ = ["EOSMaterial", "tillotson", "ideal_gas", "linear", "murnaghan", "pack", "eos_all",
           "tillotson_pc", "ideal_pc", "linear_pc", "murnaghan_pc", "pressure_sound_speed",
           "KIND_IDEAL", "KIND_TILLOTSON", "KIND_LINEAR", "KIND_MURNAGHAN", "NPAR",
           "tillotson_region", "from_spec", "murnaghan_from_tillotson", "TABLE_EOS"]

KIND_IDEAL, KIND_TILLOTSON, KIND_LINEAR, KIND_MURNAGHAN = 0, 1, 2, 3
KIND_NAMES = {KIND_IDEAL: "ideal_gas", KIND_TILLOTSON: "tillotson", KIND_LINEAR: "linear",
              KIND_MURNAGHAN: "murnaghan"}
NPAR = 14
# Tillotson parameter slots
_T_RHO0, _T_A, _T_B, _T_E0, _T_EIV, _T_ECV, _T_a, _T_b, _T_alpha, _T_beta, _T_C2F, _T_RHOLIM = range(12)
_PMIN = 12  # pressure floor slot (all kinds)
_T_ECLAMP = 13  # 1.0: E < 0 is evaluated as E = 0 (Tillotson only)


@dataclass(frozen=True)
class EOSMaterial:
    """One material of a run: EOS kind, its parameters (CGS) and a name.

    ``params`` keys: tillotson - rho0, A, B, E0, E_iv, E_cv, a, b, alpha, beta, cs2_floor_frac,
    rho_limit, clamp_negative_energy;
    ideal_gas - gamma; linear - rho0, c0; murnaghan - rho0, K0, n, rho_limit.  All kinds accept p_min.
    ``source`` records where the constants came from (e.g. "qdstar.tables: basalt").
    """

    name: str
    kind: str
    params: dict = field(default_factory=dict)
    source: str = ""

    def packed(self) -> tuple[int, np.ndarray]:
        par = np.zeros(NPAR)
        par[_PMIN] = self.params.get("p_min", -np.inf)
        p = self.params
        if self.kind == "tillotson":
            for slot, key in enumerate(("rho0", "A", "B", "E0", "E_iv", "E_cv", "a", "b", "alpha", "beta")):
                par[slot] = p[key]
            par[_T_C2F] = p.get("cs2_floor_frac", 1e-2)
            par[_T_RHOLIM] = p.get("rho_limit", 0.0)
            par[_T_ECLAMP] = 1.0 if p.get("clamp_negative_energy", True) else 0.0
            return KIND_TILLOTSON, par
        if self.kind == "ideal_gas":
            par[0] = p["gamma"]
            return KIND_IDEAL, par
        if self.kind == "linear":
            par[0], par[1] = p["rho0"], p["c0"]
            return KIND_LINEAR, par
        if self.kind == "murnaghan":
            par[0], par[1], par[2], par[3] = p["rho0"], p["K0"], p["n"], p.get("rho_limit", 0.0)
            return KIND_MURNAGHAN, par
        raise ValueError(f"EOS kind={self.kind!r} is unknown; allowed: {', '.join(KIND_NAMES.values())}")

    @property
    def rho0(self) -> float:
        """Reference density (g/cm^3); nan for an ideal gas."""
        return float(self.params.get("rho0", np.nan))


def _positive(name, value):
    v = float(value)
    if not (np.isfinite(v) and v > 0):
        raise ValueError(f"{name}={value!r} is not allowed; it must be a finite number > 0")
    return v


def tillotson(name: str, cs2_floor_frac: float = 1e-2, p_min: float = -np.inf, rho_limit: float = 0.0,
              clamp_negative_energy: bool = True) -> EOSMaterial:
    """Tillotson material with the Table II constants of ``name`` (via qdstar.tables.material).

    rho_limit : P = 0 in cold and intermediate expanded states (E < E_cv) below rho_limit * rho0
        (0 = off, the formula as written; impact runs use 0.9, ``sph.runs.solver``).
    clamp_negative_energy : evaluate E < 0 as E = 0 (the cold curve; see the module notes).
    """
    m = _table_material(name)
    if not (0.0 <= cs2_floor_frac < 1.0):
        raise ValueError(f"cs2_floor_frac={cs2_floor_frac!r} is not allowed; it must be in [0, 1)")
    rho_limit = _check_rho_limit(rho_limit)
    if not isinstance(clamp_negative_energy, (bool, np.bool_)):
        raise ValueError(f"clamp_negative_energy={clamp_negative_energy!r} is not allowed; it must be a bool")
    params = dict(rho0=m.rho0, A=m.A, B=m.B, E0=m.E0, E_iv=m.E_iv, E_cv=m.E_cv, a=m.a, b=m.b,
                  alpha=m.alpha, beta=m.beta, cs2_floor_frac=float(cs2_floor_frac), p_min=float(p_min),
                  rho_limit=rho_limit, clamp_negative_energy=bool(clamp_negative_energy),
                  shear_modulus=m.shear_modulus)
    return EOSMaterial(m.name, "tillotson", params, source=f"qdstar.tables.material({m.name!r})")


def ideal_gas(gamma: float = 5.0 / 3.0, name: str = "ideal_gas", p_min: float = -np.inf) -> EOSMaterial:
    """Ideal gas with adiabatic index gamma > 1."""
    g = float(gamma)
    if not (np.isfinite(g) and g > 1.0):
        raise ValueError(f"gamma={gamma!r} is not allowed; it must be a finite number > 1")
    return EOSMaterial(name, "ideal_gas", dict(gamma=g, p_min=float(p_min)))


def linear(rho0: float, c0: float = None, K: float = None, name: str = "linear",
           p_min: float = -np.inf) -> EOSMaterial:
    """Linear EOS P = c0^2 (rho - rho0); give c0 (cm/s) or the bulk modulus K (dyn/cm^2)."""
    rho0 = _positive("rho0", rho0)
    if (c0 is None) == (K is None):
        raise ValueError("linear EOS: give exactly one of c0 (cm/s) or K (dyn/cm^2)")
    c0 = _positive("c0", c0) if c0 is not None else math.sqrt(_positive("K", K) / rho0)
    return EOSMaterial(name, "linear", dict(rho0=rho0, c0=c0, p_min=float(p_min)))


def _check_rho_limit(rho_limit):
    if isinstance(rho_limit, bool) or not (isinstance(rho_limit, (int, float)) and 0.0 <= rho_limit < 1.0):
        raise ValueError(f"rho_limit={rho_limit!r} is not allowed; it must be a number in [0, 1) "
                         "(a fraction of rho0; 0 = off)")
    return float(rho_limit)


def murnaghan(rho0: float, K0: float, n: float, name: str = "murnaghan",
              p_min: float = -np.inf, rho_limit: float = 0.0) -> EOSMaterial:
    """Murnaghan EOS P = (K0/n) ((rho/rho0)^n - 1); P = 0 below rho_limit rho0 (0 = off)."""
    return EOSMaterial(name, "murnaghan", dict(rho0=_positive("rho0", rho0), K0=_positive("K0", K0),
                                               n=_positive("n", n), p_min=float(p_min),
                                               rho_limit=_check_rho_limit(rho_limit)))


#: the equations of state a Table II material can be given by name (the impact solver's ``eos``)
TABLE_EOS = ("tillotson", "murnaghan")


def murnaghan_from_tillotson(name: str, rho_limit: float = 0.0, p_min: float = -np.inf) -> EOSMaterial:
    """Murnaghan material with the Tillotson cold curve of ``name`` (Table II) to second order in mu:
    K0 = A, n = 1 + 2B/A (module notes), the same rho0; no thermal pressure."""
    m = _table_material(name)
    mat = murnaghan(m.rho0, m.A, 1.0 + 2.0 * m.B / m.A, name=m.name, p_min=p_min, rho_limit=rho_limit)
    return replace(mat, source=f"qdstar.tables.material({m.name!r}), Murnaghan fit of the Tillotson cold curve")


def from_spec(spec: dict) -> EOSMaterial:
    """Material from a scene-file table, e.g. {eos="tillotson", material="basalt"} or
    {eos="ideal_gas", gamma=1.4}, {eos="linear", rho0=1, c0=1}, {eos="murnaghan", rho0=.., K0=.., n=..}."""
    spec = dict(spec)
    kind = spec.pop("eos", None)
    name = spec.pop("name", None)
    if kind == "tillotson":
        if "material" not in spec:
            raise ValueError("tillotson material needs material = \"basalt\" | \"ice\" | ...")
        mname = spec.pop("material")
        return tillotson(mname, **spec)
    if kind == "ideal_gas":
        return ideal_gas(name=name or "ideal_gas", **spec)
    if kind == "linear":
        return linear(name=name or "linear", **spec)
    if kind == "murnaghan":
        return murnaghan(name=name or "murnaghan", **spec)
    raise ValueError(f"eos={kind!r} is unknown; allowed: {', '.join(KIND_NAMES.values())}")


def pack(materials) -> tuple[np.ndarray, np.ndarray]:
    """(kind (n_mat,) int64, par (n_mat, NPAR) float64) for a list of EOSMaterial."""
    materials = list(materials)
    if not materials:
        raise ValueError("materials is empty; a run needs at least one material")
    kind = np.zeros(len(materials), np.int64)
    par = np.zeros((len(materials), NPAR))
    for k, mat in enumerate(materials):
        kind[k], par[k] = mat.packed()
    return kind, par


# ----------------------------------------------------------------------------------- kernels
@njit(cache=True)
def _till_c(rho, E, rho0, A, B, E0, a, b):
    """Compressed/cold form: (P, dP/drho|E, dP/dE|rho).

    Two guards, both inactive for E >= 0 and B <= A (basalt and ice of Table II: bit-identical):
    omega is evaluated with max(E, 0) - a state below the cold curve (E < 0) has no Tillotson
    meaning, and b / omega has a pole at E = -E0 eta^2; and in expansion (mu < 0) the cold term
    A mu + B mu^2 is capped at 0 - with B > A (the Lucite set of the ``nylon`` stand-in, B/A = 3.35)
    it turns positive below rho/rho0 = 1 - A/B and would push a cold expanded solid apart (a
    polynomial fitted to compression, Tillotson 1962).  Without them the 60-particle nylon
    projectile of the laboratory scene ran to u < 0, through the pole, and raised the total
    energy 2e4-fold in 7.5 us (tests/sph/test_eos_expansion.py).
    """
    eta = rho / rho0
    mu = eta - 1.0
    om = max(E, 0.0) / (E0 * eta * eta) + 1.0
    if mu < 0.0 and A * mu + B * mu * mu > 0.0:  # capped cold term (B > A only)
        P = (a + b / om) * rho * E
        dPdr = (a + b / om) * E + 2.0 * b * E * (om - 1.0) / (om * om)
    else:
        P = (a + b / om) * rho * E + A * mu + B * mu * mu
        dPdr = (a + b / om) * E + 2.0 * b * E * (om - 1.0) / (om * om) + (A + 2.0 * B * mu) / rho0
    dPdE = (a + b / om) * rho - b * rho * (om - 1.0) / (om * om)
    return P, dPdr, dPdE


@njit(cache=True)
def _till_e(rho, E, rho0, A, E0, a, b, alpha, beta):
    """Hot expanded form: (P, dP/drho|E, dP/dE|rho)."""
    eta = rho / rho0
    mu = eta - 1.0
    om = E / (E0 * eta * eta) + 1.0
    z = rho0 / rho - 1.0
    eb = math.exp(-beta * z)
    G = math.exp(-alpha * z * z)
    F = b * rho * E / om + A * mu * eb
    P = a * rho * E + F * G
    dzdr = -rho0 / (rho * rho)
    dFdr = b * E / om + 2.0 * b * E * (om - 1.0) / (om * om) + A * eb * (1.0 / rho0 - beta * mu * dzdr)
    dGdr = -2.0 * alpha * z * dzdr * G
    dPdr = a * E + dFdr * G + F * dGdr
    dPdE = a * rho + G * (b * rho / om - b * rho * (om - 1.0) / (om * om))
    return P, dPdr, dPdE


@njit(cache=True)
def tillotson_region(rho, E, par):
    """0 compressed (rho >= rho0), 1 cold expanded, 2 intermediate, 3 hot expanded."""
    if rho >= par[_T_RHO0]:
        return 0
    if E <= par[_T_EIV]:
        return 1
    if E >= par[_T_ECV]:
        return 3
    return 2


@njit(cache=True)
def tillotson_pc(rho, E, par):
    """Tillotson (P, c^2 unfloored, c floored) at (rho, E) for packed parameters ``par``."""
    rho0 = par[_T_RHO0]
    A = par[_T_A]
    B = par[_T_B]
    E0 = par[_T_E0]
    Eiv = par[_T_EIV]
    Ecv = par[_T_ECV]
    a = par[_T_a]
    b = par[_T_b]
    al = par[_T_alpha]
    be = par[_T_beta]
    clamped = E < 0.0 and par[_T_ECLAMP] != 0.0
    if clamped:
        E = 0.0             # below the cold curve: the cold-curve state (dP/dE = 0 there)
    reg = tillotson_region(rho, E, par)
    if reg <= 1:
        P, dPdr, dPdE = _till_c(rho, E, rho0, A, B, E0, a, b)
    elif reg == 3:
        P, dPdr, dPdE = _till_e(rho, E, rho0, A, E0, a, b, al, be)
    else:
        Pc, dcr, dcE = _till_c(rho, E, rho0, A, B, E0, a, b)
        Pe, der, deE = _till_e(rho, E, rho0, A, E0, a, b, al, be)
        w = (E - Eiv) / (Ecv - Eiv)
        P = w * Pe + (1.0 - w) * Pc
        dPdr = w * der + (1.0 - w) * dcr
        dPdE = w * deE + (1.0 - w) * dcE + (Pe - Pc) / (Ecv - Eiv)
    if clamped:
        dPdE = 0.0
    if rho < par[_T_RHOLIM] * rho0 and E < Ecv:
        P = 0.0             # fragmented cold material carries no pressure; c from the form's dP/drho
    c2 = dPdr + P / (rho * rho) * dPdE
    c2min = par[_T_C2F] * A / rho0
    cf = math.sqrt(c2 if c2 > c2min else c2min)
    return P, c2, cf


@njit(cache=True)
def ideal_pc(rho, u, par):
    g = par[0]
    P = (g - 1.0) * rho * u
    c2 = g * (g - 1.0) * u
    return P, c2, math.sqrt(c2) if c2 > 0.0 else 0.0


@njit(cache=True)
def linear_pc(rho, u, par):
    c0 = par[1]
    return c0 * c0 * (rho - par[0]), c0 * c0, c0


@njit(cache=True)
def murnaghan_pc(rho, u, par):
    rho0 = par[0]
    K0 = par[1]
    n = par[2]
    eta = rho / rho0
    P = K0 / n * (eta ** n - 1.0)
    c2 = K0 * eta ** (n - 1.0) / rho0
    if eta < par[3]:    # fragmented expanded solid (rho_limit): no pressure, c^2 of the uncut form
        P = 0.0
    return P, c2, math.sqrt(c2)


@njit(cache=True)
def pressure_sound_speed(rho, u, kind, par):
    """(P, c^2 before flooring, c) for one particle of EOS ``kind`` with parameters ``par``."""
    if kind == KIND_TILLOTSON:
        P, c2, c = tillotson_pc(rho, u, par)
    elif kind == KIND_IDEAL:
        P, c2, c = ideal_pc(rho, u, par)
    elif kind == KIND_LINEAR:
        P, c2, c = linear_pc(rho, u, par)
    else:
        P, c2, c = murnaghan_pc(rho, u, par)
    if P < par[_PMIN]:
        P = par[_PMIN]
    return P, c2, c


@njit(parallel=True, cache=True)
def eos_all(rho, u, mat, kind, par, P, cs):
    """Fill P (dyn/cm^2) and cs (cm/s) for every particle from its material id ``mat``."""
    for i in prange(rho.shape[0]):
        k = mat[i]
        p_, c2_, c_ = pressure_sound_speed(rho[i], u[i], kind[k], par[k])
        P[i] = p_
        cs[i] = c_


def evaluate(material: EOSMaterial, rho, u):
    """Vectorised (P, c^2 unfloored, c) arrays for one material (convenience for tests and plots)."""
    k, par = material.packed()
    rho, u = np.broadcast_arrays(np.asarray(rho, float), np.asarray(u, float))
    P = np.empty(rho.shape)
    c2 = np.empty(rho.shape)
    c = np.empty(rho.shape)
    for idx in np.ndindex(rho.shape):
        P[idx], c2[idx], c[idx] = pressure_sound_speed(rho[idx], u[idx], k, par)
    return P, c2, c
