"""Impact scenes: a spherical target and a spherical projectile, ready for the SPH solver (CGS).

:func:`build_impact` validates every parameter *before any work* (one ValueError line naming the
parameter, its value and what is allowed), then builds both bodies from a particle arrangement
(``sph.setup.arrangements``), places the projectile, assigns flaws to each body (``sph.physics.fracture.damage``, each
body with its own volume) and decides whether each body needs a lithostatic overburden.

Geometry and conventions
------------------------
* Target of radius ``R_t`` centred at the origin, at rest (``frame="target"``).
* The projectile (radius ``R_p``) flies along +x with speed ``v``; its centre lies in the z = 0
  plane at y = b, b = (R_t + R_p) sin(alpha) the impact parameter, alpha the impact angle from
  the surface normal at the first contact point (0 = head-on; 0 <= alpha <= 85 deg).
* ``aim="surface"`` (a sensitivity test of the convention; B&A99 do not state theirs): b = R_t
  sin(alpha), the projectile's centre line meets the target's surface at angle alpha from the
  normal there; the first contact is then at a smaller angle.  Everything else is as above.
* ``contact="touching"``: the spheres touch (centre distance R_t + R_p; the first contact point
  is on the line of centres, at angle alpha from -x).  ``contact="gap"`` (default): the projectile
  is moved back along its flight path until the *surface separation* (centre distance minus
  R_t + R_p) equals ``gap`` (default max(h_t, h_p), one smoothing length, so that no particle pair
  of the two bodies starts inside each other's kernel core); b stays exactly (R_t + R_p) sin
  alpha, and contact happens at ``time_to_contact = s / v`` (s the set-back distance).
* ``frame="target"``: target at rest, projectile velocity (v, 0, 0).  ``frame="com"``: positions
  and velocities shifted so that the centre of mass of both bodies is at rest at the origin.  In
  both cases ``target_com_position`` and ``target_com_velocity`` give the target's initial centre
  of mass and velocity in the scene's frame (the reference of the largest remnant's speed).
* Q = m_p v^2 / (2 M_t) with M_t = 4/3 pi R_t^3 rho0 (exact: particle masses add up to it).
* Smoothing length h = ``h_factor`` * dx per body, dx = (V/N)^(1/3) the body's volume spacing;
  the default 1.2 puts 4/3 pi (2.4)^3 = 58 particles in the kernel support 2h.
* Initial state: rho = rho0 of the body's material, u = 0, stress-free, undamaged.  With
  ``shattered=True`` the target starts fully damaged instead (D = 1, every flaw active, so the
  cap D <= n_a / n_tot holds it there): a pre-shattered target, cohesionless rubble with no shear
  and no tensile strength (``sigma_eff = -P I`` in compression, 0 in tension;
  ``sph.physics.solids``), the target state that Asphaug et al. (1998, Nature 393, 437) and Jutzi
  et al. (2010, Icarus 207, 54) compare with intact ones.  It needs the target's flaws
  (``flaws=True`` and a material with Weibull constants).

Projectile resolution (``n_impactor``)
--------------------------------------
``"paper"`` (default): Sect. 3.4, 800 particles at 3 and 5 km/s and 7000 at 0.5 km/s (the slow
impactors are much larger) for the 42,000-particle targets; speeds below the geometric mean of 0.5
and 3 km/s (1.22 km/s) take 7000, others 800; both are scaled by n_target / 42,000 (at least 1
particle) when the target resolution differs.  ``"matched"``: the projectile gets the target's
volume spacing, N_p = round(N_t (R_p/R_t)^3) (at least 1).  An integer gives the count directly.

Lithostatic overburden (rule)
-----------------------------
The overburden P_l(r) = (2 pi / 3) G rho^2 (R^2 - r^2) (Sect. 3.2) enters only the fracture
criterion, as a compression added to the local stress.  It can change fracture only if it is
comparable with the smallest tensile stress that activates any flaw of the body: the Weibull
strength of the whole body, sigma_W = E (1 / (k V))^(1/m) (the activation strain of the body's
weakest flaw, j = 1, times Young's modulus).  :func:`lithostatic_ratio` returns
P_l(0) / sigma_W; with ``lithostatic="auto"`` a body gets the overburden when this ratio is
>= ``lithostatic_threshold`` (default 1e-3, where it shifts activation strains by < 0.1 % and the
number of activated flaws, ~ eps^m, by < m * 0.1 % ~ 1 %), and is skipped below.  The ratio grows
as R^(2 + 3/m); for basalt it crosses 1e-3 at about 0.75 km (ratio 1 at about 15 km), so the
paper's 3 cm - 300 m targets skip it and its 1-100 km targets include it.  Because dynamic
fracture stresses are far above sigma_W this rule is conservative: it includes the overburden
well before it matters (the paper: negligible below a few 10's of km).
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from qdstar.tables import material as _material
from qdstar.units import parse_quantity

from sph.setup.arrangements import KINDS as ARRANGEMENTS
from sph.setup.arrangements import sphere as _sphere

__all__ = [
    "ImpactScene",
    "build_impact",
    "scene_from_spec",
    "paper_impactor_count",
    "lithostatic_ratio",
    "impactor_mass_from_Q",
    "intercepted_fraction",
    "PAPER_N_TARGET",
    "MAX_ANGLE",
]

PAPER_N_TARGET = 42000
#: Sect. 3.4 projectile particle counts for the 42,000-particle targets
PAPER_N_IMPACTOR_FAST = 800  # 3 and 5 km/s
PAPER_N_IMPACTOR_SLOW = 7000  # 0.5 km/s
#: speed (cm/s) separating the paper's slow and fast projectile resolutions: sqrt(0.5 * 3) km/s
PAPER_SLOW_FAST_SPEED = math.sqrt(0.5e5 * 3.0e5)
MAX_ANGLE = 85.0  # degrees
CONTACTS = ("gap", "touching")
AIMS = ("contact", "surface")
FRAMES = ("target", "com")


def _G():
    from sph.physics.fracture.overburden import G_CGS

    return G_CGS


@dataclass
class ImpactScene:
    """An impact scene as plain arrays plus its description (CGS, angle in degrees).

    Per-particle arrays (N = n_target + n_impactor; target particles first):
    x (N,3) cm, v (N,3) cm/s, m (N,) g, rho (N,) g/cm^3, u (N,) erg/g, h (N,) cm,
    mat (N,) int32 index into ``materials``, body (N,) int32 (0 target, 1 impactor),
    flaw_start (N+1,) int64 and flaw_eps (n_flaws,) (CSR; empty if flaws were not assigned).
    """

    x: np.ndarray
    v: np.ndarray
    m: np.ndarray
    rho: np.ndarray
    u: np.ndarray
    h: np.ndarray
    mat: np.ndarray
    body: np.ndarray
    flaw_start: np.ndarray
    flaw_eps: np.ndarray
    materials: tuple  # material names; mat indexes this
    target_material: str
    impactor_material: str
    target_radius: float
    target_mass: float
    impactor_radius: float
    impactor_mass: float
    velocity: float
    angle: float
    impact_parameter: float
    Q: float
    n_target: int
    n_impactor: int
    spacing: tuple  # (target dx, impactor dx), cm
    arrangement: str
    frame: str
    contact: str
    gap: float
    time_to_contact: float
    target_com_position: np.ndarray
    target_com_velocity: np.ndarray
    impactor_com_position: np.ndarray
    lithostatic: tuple  # (target: bool, impactor: bool)
    lithostatic_ratios: tuple  # P_l(0)/sigma_W per body (nan without Weibull constants)
    seed: int
    options: dict = field(default_factory=dict)
    shattered: bool = False  # target starts with D = 1, every flaw active (module notes)

    @property
    def n(self) -> int:
        return int(self.m.shape[0])

    def material_objects(self):
        """``qdstar.tables.Material`` objects in the order of ``materials``."""
        return [_material(name) for name in self.materials]

    def lithostatic_modules(self):
        """``sph.physics.fracture.overburden.Lithostatic`` objects for the bodies that need an overburden."""
        from sph.physics.fracture.overburden import Lithostatic

        mods = []
        centres = (self.target_com_position, self.impactor_com_position)
        radii = (self.target_radius, self.impactor_radius)
        names = (self.target_material, self.impactor_material)
        for b in (0, 1):
            if self.lithostatic[b]:
                mods.append(Lithostatic(centres[b], radii[b], _material(names[b]).rho0, body_id=b))
        return mods

    def to_particles(self, solid: bool = True):
        """A ``sph.core.particles.Particles`` set (dim 3) holding the scene's arrays (copies)."""
        from sph.core.particles import Particles

        p = Particles.from_arrays(self.x, self.v, self.m, self.rho, self.u, self.h, dim=3,
                                  mat=self.mat, body=self.body, solid=solid)
        if solid and self.flaw_eps.size:
            p.set_flaws(self.flaw_start, self.flaw_eps)
        if solid and self.shattered:
            tgt = self.body == 0
            p.damage[tgt] = 1.0
            p.n_active[tgt] = np.diff(self.flaw_start)[tgt]
        return p

    def record(self) -> dict:
        """The scene's per-run fields of ``docs/results_format.md``."""
        return {
            "material": self.target_material,
            "impactor_material": self.impactor_material,
            "velocity": float(self.velocity),
            "angle": float(self.angle),
            "target_radius": float(self.target_radius),
            "target_mass": float(self.target_mass),
            "impactor_radius": float(self.impactor_radius),
            "impactor_mass": float(self.impactor_mass),
            "Q": float(self.Q),
            "n_target_particles": int(self.n_target),
            "n_impactor_particles": int(self.n_impactor),
            "seed": int(self.seed),
        }


# ----------------------------------------------------------------------------------------------
# rules
# ----------------------------------------------------------------------------------------------
def paper_impactor_count(velocity: float, n_target: int = PAPER_N_TARGET) -> int:
    """Projectile particles by the rule of Sect. 3.4 (see the module notes); velocity in cm/s."""
    base = PAPER_N_IMPACTOR_SLOW if velocity < PAPER_SLOW_FAST_SPEED else PAPER_N_IMPACTOR_FAST
    return max(1, int(round(base * n_target / PAPER_N_TARGET)))


def impactor_mass_from_Q(Q: float, velocity: float, target_mass: float) -> float:
    """m_p = 2 M_t Q / v^2 (g), Q in erg/g, v in cm/s, M_t in g."""
    return 2.0 * target_mass * Q / velocity**2


def _check_aim(aim):
    if aim not in AIMS:
        raise ValueError(f"aim={aim!r} is not allowed; use one of {', '.join(AIMS)}")


def intercepted_fraction(target_radius: float, impactor_radius: float, angle: float,
                         aim: str = "contact") -> float:
    """Fraction of the impactor's cross-section whose straight path meets the target (0-1).

    Spheres of radii R_t and R_p (cm) with impact parameter b = (R_t + R_p) sin(angle) (angle in
    degrees from the surface normal at first contact, the convention of :func:`build_impact`;
    ``aim="surface"``: b = R_t sin(angle)):
    the area of the intersection of the two disks seen along the velocity (centres b apart)
    divided by pi R_p^2.  1 for head-on impacts of R_p <= R_t; it falls steeply at grazing angles
    when R_p is not small, e.g. 0.016 for R_p = R_t / 2 at 75 deg: most of such an impactor
    misses the target.
    """
    R, r = float(target_radius), float(impactor_radius)
    if not (R > 0 and r > 0 and math.isfinite(R) and math.isfinite(r)):
        raise ValueError(f"radii ({target_radius!r}, {impactor_radius!r}) must be positive and finite (cm)")
    a = math.radians(float(angle))
    if not (0.0 <= a < 0.5 * math.pi):
        raise ValueError(f"angle={angle!r} must satisfy 0 <= angle < 90 degrees")
    _check_aim(aim)
    d = (R + r if aim == "contact" else R) * math.sin(a)
    if d >= R + r:
        return 0.0
    if d <= abs(R - r):
        return min(R, r) ** 2 / r**2
    # circle-circle intersection area (lens)
    c1 = max(-1.0, min(1.0, (d * d + r * r - R * R) / (2.0 * d * r)))
    c2 = max(-1.0, min(1.0, (d * d + R * R - r * r) / (2.0 * d * R)))
    k = max(0.0, (-d + r + R) * (d + r - R) * (d - r + R) * (d + r + R))
    area = r * r * math.acos(c1) + R * R * math.acos(c2) - 0.5 * math.sqrt(k)
    return area / (math.pi * r * r)


def lithostatic_ratio(radius: float, material) -> float:
    """P_l(0) / sigma_W for a homogeneous sphere (see the module notes); nan without Weibull data.

    radius in cm; ``material`` a name or a ``qdstar.tables.Material``.
    sigma_W = E (1 / (k V))^(1/m), V = 4/3 pi R^3, E Young's modulus; P_l(0) = 2 pi/3 G rho0^2 R^2.
    """
    M = _material(material) if isinstance(material, str) else material
    if not M.weibull_k or not M.weibull_m:
        return float("nan")
    V = 4.0 / 3.0 * math.pi * radius**3
    sigma_w = M.young_modulus * (1.0 / (M.weibull_k * V)) ** (1.0 / M.weibull_m)
    p0 = 2.0 * math.pi / 3.0 * _G() * M.rho0**2 * radius**2
    return p0 / sigma_w


# ----------------------------------------------------------------------------------------------
# validation helpers (one line each, before any work)
# ----------------------------------------------------------------------------------------------
def _quantity(name, value, kind, positive=True):
    x = parse_quantity(value, kind, name)
    if positive and not x > 0:
        raise ValueError(f"{name}={value!r} is not allowed; {name} must be > 0")
    return x


def _material_name(param, name):
    try:
        return _material(name).name
    except ValueError as e:
        raise ValueError(str(e).replace("material=", f"{param}=", 1)) from None


def _count(param, value, allowed_words=()):
    if isinstance(value, str) and value in allowed_words:
        return value
    if isinstance(value, bool) or not isinstance(value, (int, np.integer)) or value < 1:
        extra = f" or one of {', '.join(map(repr, allowed_words))}" if allowed_words else ""
        raise ValueError(f"{param}={value!r} is not allowed; need an integer number of particles >= 1{extra}")
    return int(value)


# ----------------------------------------------------------------------------------------------
# builder
# ----------------------------------------------------------------------------------------------
def build_impact(target_radius, velocity, angle=0.0, *, Q=None, impactor_mass=None,
                 target_material="basalt", impactor_material=None, n_target=PAPER_N_TARGET,
                 n_impactor="paper", arrangement="hcp", rotate=False, contact="gap", gap=None,
                 frame="target", h_factor=1.2, seed=0, flaws=True, lithostatic="auto",
                 lithostatic_threshold=1e-3, aim="contact", shattered=False) -> ImpactScene:
    """Build an impact scene (see the module notes for geometry, resolution and overburden rules).

    target_radius : cm (number or string with a unit, e.g. "300m"); velocity : cm/s ("3km/s");
    angle : degrees from the surface normal, 0 <= angle <= 85; give exactly one of Q (erg/g) and
    impactor_mass (g).  Materials are names of ``qdstar.tables.material`` (impactor defaults to
    the target's).  n_target : int >= 1; n_impactor : "paper", "matched" or int >= 1.
    arrangement : "hcp", "fcc" or "seagen" (``sph.setup.arrangements``); rotate : random lattice
    orientation per body.  contact : "gap" (gap cm, default one smoothing length) or "touching".
    frame : "target" or "com".  aim : "contact" (b = (R_t + R_p) sin angle, docs/method.md#impact-parameter) or
    "surface" (b = R_t sin angle).  flaws : assign Weibull flaws per body (``sph.physics.fracture.damage``; bodies whose
    material has no Weibull constants get none).  lithostatic : "auto", True or False.
    shattered : bool, the target starts fully damaged (module notes; needs the target's flaws).
    seed : int >= 0 (flaws; SEAGen rotations; lattice orientation).
    """
    # ---- validation, before any work
    R_t = _quantity("target_radius", target_radius, "length")
    v = _quantity("velocity", velocity, "velocity")
    alpha = parse_quantity(angle, "angle", "angle")
    if not (0.0 <= alpha <= MAX_ANGLE):
        raise ValueError(f"angle={angle!r} is not allowed; the impact angle must satisfy 0 <= angle <= {MAX_ANGLE:g} degrees "
                         "from the surface normal")
    tname = _material_name("target_material", target_material)
    iname = tname if impactor_material is None else _material_name("impactor_material", impactor_material)
    if (Q is None) == (impactor_mass is None):
        raise ValueError(f"Q={Q!r}, impactor_mass={impactor_mass!r}: give exactly one of Q (erg/g) and impactor_mass (g)")
    n_t = _count("n_target", n_target)
    n_i = _count("n_impactor", n_impactor, ("paper", "matched"))
    if arrangement not in ARRANGEMENTS:
        raise ValueError(f"arrangement={arrangement!r} is unknown; allowed: {', '.join(ARRANGEMENTS)}")
    if contact not in CONTACTS:
        raise ValueError(f"contact={contact!r} is not allowed; use one of {', '.join(CONTACTS)}")
    _check_aim(aim)
    if frame not in FRAMES:
        raise ValueError(f"frame={frame!r} is not allowed; use one of {', '.join(FRAMES)}")
    if gap is not None:
        gap = parse_quantity(gap, "length", "gap")
        if gap < 0:
            raise ValueError(f"gap={gap!r} is not allowed; the surface separation must be >= 0 cm")
        if contact == "touching" and gap != 0:
            raise ValueError(f"gap={gap!r} contradicts contact='touching'; leave gap unset or use contact='gap'")
    if not (isinstance(h_factor, (int, float)) and math.isfinite(h_factor) and h_factor > 0):
        raise ValueError(f"h_factor={h_factor!r} is not allowed; need a finite number > 0 (h = h_factor * dx)")
    if isinstance(seed, bool) or not isinstance(seed, (int, np.integer)) or seed < 0:
        raise ValueError(f"seed={seed!r} is not allowed; need an integer >= 0")
    if lithostatic not in ("auto", True, False):
        raise ValueError(f"lithostatic={lithostatic!r} is not allowed; use 'auto', True or False")
    if not (isinstance(lithostatic_threshold, (int, float)) and lithostatic_threshold > 0):
        raise ValueError(f"lithostatic_threshold={lithostatic_threshold!r} must be a number > 0")
    if not isinstance(shattered, (bool, np.bool_)):
        raise ValueError(f"shattered={shattered!r} is not allowed; use true or false")
    Mt_mat, Mi_mat = _material(tname), _material(iname)
    if shattered and not (flaws and Mt_mat.weibull_k and Mt_mat.weibull_m):
        raise ValueError(f"shattered={shattered!r} needs the target's flaws (flaws=True and a target material with "
                         f"Weibull constants; {tname!r} with flaws={flaws!r})")
    M_t = 4.0 / 3.0 * math.pi * R_t**3 * Mt_mat.rho0
    if Q is not None:
        Qv = _quantity("Q", Q, "specific_energy")
        m_p = impactor_mass_from_Q(Qv, v, M_t)
    else:
        m_p = _quantity("impactor_mass", impactor_mass, "mass")
    R_p = (3.0 * m_p / (4.0 * math.pi * Mi_mat.rho0)) ** (1.0 / 3.0)
    if n_i == "paper":
        n_i = paper_impactor_count(v, n_t)
    elif n_i == "matched":
        n_i = max(1, int(round(n_t * (R_p / R_t) ** 3)))

    # ---- bodies
    tgt = _sphere(R_t, n_t, Mt_mat.rho0, kind=arrangement, seed=seed, rotate=rotate)
    imp = _sphere(R_p, n_i, Mi_mat.rho0, kind=arrangement, seed=seed + 1, rotate=rotate)
    h_t, h_i = h_factor * tgt.spacing, h_factor * imp.spacing
    if contact == "touching":
        gap = 0.0
    elif gap is None:
        gap = max(h_t, h_i)
    a = math.radians(alpha)
    d0 = R_t + R_p
    b = (d0 if aim == "contact" else R_t) * math.sin(a)
    xc = d0 * math.cos(a) if aim == "contact" else math.sqrt(d0**2 - b**2)   # x of the centre at contact
    setback = math.sqrt((d0 + gap) ** 2 - b**2) - xc if gap > 0 else 0.0
    c_imp = np.array([-(xc + setback), b, 0.0])

    N_t, N_i = tgt.n, imp.n
    N = N_t + N_i
    x = np.empty((N, 3))
    x[:N_t] = tgt.positions
    x[N_t:] = imp.positions + c_imp
    vel = np.zeros((N, 3))
    vel[N_t:, 0] = v
    m = np.concatenate([tgt.masses, imp.masses])
    materials = (tname,) if iname == tname else (tname, iname)
    mat = np.zeros(N, dtype=np.int32)
    mat[N_t:] = materials.index(iname)
    body = np.zeros(N, dtype=np.int32)
    body[N_t:] = 1
    rho = np.where(body == 0, Mt_mat.rho0, Mi_mat.rho0).astype(np.float64)
    h = np.where(body == 0, h_t, h_i).astype(np.float64)
    u = np.zeros(N)

    c_t = np.zeros(3)
    v_t = np.zeros(3)
    if frame == "com":
        Mtot = M_t + m_p
        x_cm = (m_p * c_imp) / Mtot
        v_cm = np.array([m_p * v / Mtot, 0.0, 0.0])
        x -= x_cm
        vel -= v_cm
        c_t = c_t - x_cm
        c_imp = c_imp - x_cm
        v_t = v_t - v_cm

    # ---- flaws, per body, each with its own volume
    fs, fe = np.zeros(N + 1, dtype=np.int64), np.zeros(0)
    mats = [_material(nm) for nm in materials]
    if flaws:
        from sph.physics.fracture.damage import assign_body_flaws

        has_weibull = np.array([bool(M.weibull_k) and bool(M.weibull_m) for M in mats])
        flawed = has_weibull[mat]
        if flawed.any():
            idx = np.flatnonzero(flawed)
            fs_sub, fe = assign_body_flaws(body[idx], m[idx], mat[idx], mats, int(seed))
            counts = np.zeros(N, dtype=np.int64)
            counts[idx] = np.diff(fs_sub)
            np.cumsum(counts, out=fs[1:])

    ratios = (lithostatic_ratio(R_t, Mt_mat), lithostatic_ratio(R_p, Mi_mat))
    if lithostatic == "auto":
        litho = tuple(bool(r >= lithostatic_threshold) if math.isfinite(r) else False for r in ratios)
    else:
        litho = (bool(lithostatic), bool(lithostatic))

    return ImpactScene(
        x=x, v=vel, m=m, rho=rho, u=u, h=h, mat=mat, body=body, flaw_start=fs, flaw_eps=fe,
        materials=materials, target_material=tname, impactor_material=iname,
        target_radius=R_t, target_mass=float(M_t), impactor_radius=float(R_p), impactor_mass=float(m_p),
        velocity=v, angle=float(alpha), impact_parameter=float(b), Q=float(m_p * v**2 / (2.0 * M_t)),
        n_target=N_t, n_impactor=N_i, spacing=(tgt.spacing, imp.spacing), arrangement=arrangement,
        frame=frame, contact=contact, gap=float(gap), time_to_contact=float(setback / v),
        target_com_position=c_t, target_com_velocity=v_t, impactor_com_position=c_imp,
        lithostatic=litho, lithostatic_ratios=ratios, seed=int(seed),
        options=dict(h_factor=h_factor, rotate=rotate, lithostatic_threshold=lithostatic_threshold, aim=aim),
        shattered=bool(shattered),
    )


def scene_from_spec(spec, **overrides) -> ImpactScene:
    """Build the scene of an ``sph.runs.run.ImpactSpec`` (its ``options`` are builder keywords)."""
    kw = dict(target_material=spec.material, impactor_material=spec.impactor_material,
              n_target=spec.n_target, n_impactor="paper" if spec.n_impactor is None else spec.n_impactor,
              seed=spec.seed)
    kw.update(dict(spec.options) if spec.options else {})
    kw.update(overrides)
    return build_impact(spec.target_radius, spec.velocity, spec.angle, impactor_mass=spec.impactor_mass, **kw)
