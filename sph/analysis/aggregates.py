"""The largest gravitationally bound aggregate and the largest remnant (Sect. 3.3), CGS.

Units of the binding test
    Every intact fragment (``sph.analysis.fragments``) is one rigid *unit* - held together by strength, its
    own self-gravity and spin do not enter its binding to the aggregate - and every particle in no
    fragment (damaged, or outside the fragment search) is a unit of its own.  A unit has its mass
    M_u, centre of mass X_u, velocity V_u and a softening radius: for a fragment its
    equivalent-sphere radius sqrt(tr I / (1.2 M)) (exact for a uniform sphere), for a particle
    ``particle_softening * h`` (default 0.5 h, about the radius (3 m / 4 pi rho)^(1/3) = 0.62 dx
    of the particle's own volume when h = 1.2 dx).  Potentials use the M4-spline softened
    potential with these radii as the compact support, so two units further apart than their radii
    interact as point masses (exact for spheres).

Iteration (the "well-known iterative procedure" of Sect. 3.3)
    seed: taken from the *target* (``target``, a particle mask; default every particle).  The
    candidates are the largest intact fragment of the target (of more than half target mass) if
    it has at least ``min_seed_particles`` particles, and the target unit at the minimum of the
    target's own potential (the potential of the target units at the target units; impactor
    units neither seed nor shape the seed's potential).  The paper's words are "the largest
    fragment, or if too small, the particle closest to the potential minimum"; it says neither
    what "too small" is nor whose.
    ``seed="largest"`` (default) grows the aggregate from each candidate and keeps the heavier
    (a tie keeps the fragment's): the fragment is "too small" exactly when the aggregate it seeds
    is lighter than the potential minimum's, and the result is the largest bound aggregate the
    procedure can find, which is what it is for.  ``seed="fragment"`` is the rule taken before
    (the fragment whenever it has ``min_seed_particles`` particles).  Why it had to change: a
    fragment of 10 particles is 2e-3 of a 5000-particle target but 2.4e-4 of a 42,000-particle
    one, so at the paper's resolution chips of spalled material qualify.  In a 1 km basalt
    target hit head-on at 3 km/s (42,000 + 800 particles, Q = 4.46e6 erg/g) the largest intact
    fragment was a 25-particle chip (6e-4 M_t) on the far side, moving at 1.8 m/s against an
    escape speed of 1.2 m/s; seeded there the aggregate was the fast rim around it, 0.045 M_t,
    while seeded at the potential minimum the same end state holds a bound remnant of 0.60 M_t
    (20,000 particles: 0.62), and one day of N-body reaccumulation of it leaves a largest body of
    0.59 (``benchmarks/results/resolution_study.md``).  The rule made f jump with the seed
    fragment's place, not with the physics.  What neither seed mends: where the debris is barely
    bound as a whole the criterion is not the reaccumulated outcome.  At 300 m (5000 particles,
    3 km/s, head-on, Q = 1.37e6 erg/g) both seeds give 0.82, the aggregate's KE/|PE| about its
    centre of mass is 0.85, and a day of N-body leaves 0.43 with a second body of 0.33 that is
    not bound to it (``benchmarks/results/seed_rule_300m.md``): the per-unit test counts each
    pair's potential from both ends, so it admits clouds with KE up to 2 |PE|.
    Taking the candidates over all material makes a
    projectile heavier than the target the seed whenever it outweighs the target's largest
    piece: in grazing gravity-regime runs with m_p ~ 2 M_t (100 km, 75 deg at 3 km/s) the
    escaping projectile became "the largest remnant" with M_lr/M_t = 1.4-2.4 moving at the impact
    speed.  Seeded from the target, the aggregate is the target's remnant (impactor material it
    has captured is a member and is reported as ``impactor_mass``), so
    M_lr - impactor_mass <= M_t and M_lr <= M_t + m_p by construction.  Start with all units as
    members and the seed's velocity as the reference velocity.  Each iteration computes, for every unit u, the
    potential Phi_u of the current *members* (u itself excluded) and its energy
    E_u = 1/2 M_u |V_u - V_agg|^2 + M_u Phi_u, with V_agg the members' centre-of-mass velocity (the
    seed's at the first iteration); the new members are the units with E_u < 0 (and the seed).
    After the first pass the potential is updated by the units that joined or left since the
    previous one (equal to round-off to the sum over all members; a few units change per pass).
    Units can leave and rejoin; the iteration stops when the member set no longer changes
    (``converged``) or after ``max_iter`` iterations.  ``n_iterations`` is reported (the paper:
    5-10, with very few particles lost after the first 2-3).
Connectedness
    Finally friends-of-friends over the member particles with ``connect_length`` (default the
    kernel support 2 median(h) over the members) gives ``n_connected_groups`` and ``connected_mass_fraction`` (mass in the largest connected
    group / aggregate mass).  With ``require_connected=True`` the aggregate is cut to that group.
    The default only reports it: a bound cloud that has not re-collapsed yet at the end of the
    impact phase is still the future rubble pile.

A cheap approximation for monitoring a run (:func:`spherical_bound_aggregate`)
    The same units, seed set (the target's units) and energy test, with the members' potential
    replaced by its spherical average about their centre of mass X (shell theorem, exact for a
    spherically symmetric aggregate): Phi(r) = -G [M(<r)/r + sum_{r_j > r} m_j/r_j], with r
    floored at the unit's softening radius.  One sort per iteration, O(N log N); warm-started
    from the members of an earlier call it converges in a few iterations.  The end-of-run rule
    (``sph.runs.end_rule``, ``probe="aggregate"``) follows its mass and speed; the record uses
    :func:`find_bound_aggregate`.

Potentials (G = ``sph.physics.fracture.overburden.G_CGS``, erg/g, negative)
    ``method="direct"``: exact direct sum, a cached parallel numba kernel (:func:`potential_direct`)
    with the cubic-spline (M4) softened potential of Price & Monaghan (2007, MNRAS 374, 1347),
    support radius max(s_i, s_j) of the two units.  ``method="tree"``: ``pytreegrav.Potential`` /
    ``PotentialTarget`` (Barnes-Hut, opening angle ``theta`` = 0.5, same softening kernel).
    ``method="auto"`` (default) uses the direct sum for a pass of at most ``direct_max``^2 pair
    terms (``direct_max`` = 60,000: the first pass over 60,000 units, or a later, incremental pass
    of few changed units over many more) and the tree above.  Reason: pytreegrav's tree code is a
    numba jitclass that cannot be cached on disk, so its first call in every process compiles for
    ~70 s (measured on the 2-core build machine under load); the direct kernel compiles once into
    the numba cache, and its first pass over the 42,830 units of a paper-resolution impact costs
    a few seconds (``benchmarks/results/sph_speed.md``); the later passes only add the units that
    changed.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numba import njit, prange

from sph.analysis.fragments import find_fragments, friends_of_friends, group_moments
from sph.physics.fracture.overburden import G_CGS

__all__ = ["BoundAggregate", "find_bound_aggregate", "largest_remnant", "unit_table", "potential_direct",
           "spline_potential", "spherical_bound_aggregate", "DIRECT_MAX", "SEED_RULES"]

DIRECT_MAX = 60000
#: the seed rules of :func:`find_bound_aggregate` (module notes)
SEED_RULES = ("largest", "fragment")


@dataclass
class BoundAggregate:
    """The largest gravitationally bound aggregate (CGS).

    members (N,) bool particle mask; mass g; impactor_mass g (members outside the target mask);
    position (3,) cm; velocity (3,) cm/s; spin (3,) g cm^2/s and inertia (3,3) g cm^2 about its
    centre of mass; n_particles;
    n_iterations, converged; seed ("fragment" or "potential_minimum") and seed_unit; candidates:
    (seed kind, aggregate mass g) of every seed tried (the chosen one is the heaviest);
    n_fragments: intact fragments among the members; largest_fragment: its index in the
    fragments Dataset (-1 if none) and largest_fragment_mass g; n_connected_groups,
    connected_mass_fraction, connect_length cm; history: member mass (g) after each iteration.
    """

    members: np.ndarray
    mass: float
    impactor_mass: float
    position: np.ndarray
    velocity: np.ndarray
    spin: np.ndarray
    inertia: np.ndarray
    n_particles: int
    n_iterations: int
    converged: bool
    seed: str
    seed_unit: int
    n_fragments: int
    largest_fragment: int
    largest_fragment_mass: float
    n_connected_groups: int
    connected_mass_fraction: float
    connect_length: float
    history: list
    candidates: tuple = ()


def unit_table(x, v, m, h, particle_fragment, n_fragments, particle_softening=0.5):
    """Units of the binding test (see the module notes).

    Returns (unit (N,) int64 particle -> unit; mass, pos, vel, soft per unit; n_units).  Units
    0..n_fragments-1 are the fragments (in the fragments Dataset's order), then one per loose
    particle.
    """
    pf = np.asarray(particle_fragment, dtype=np.int64)
    unit = pf.copy()
    loose = np.flatnonzero(pf < 0)
    unit[loose] = n_fragments + np.arange(loose.size)
    n_units = int(n_fragments + loose.size)
    count, mass, pos, vel, _, inertia = group_moments(unit, n_units, m, x, v)
    soft = np.zeros(n_units)
    np.maximum.at(soft, unit, particle_softening * np.asarray(h, dtype=np.float64))
    tr = np.trace(inertia, axis1=1, axis2=2)
    with np.errstate(invalid="ignore", divide="ignore"):
        r_eq = np.sqrt(np.where(mass > 0, tr / (1.2 * mass), 0.0))
    soft = np.maximum(soft, r_eq)
    return unit, mass, pos, vel, soft, n_units


@njit(cache=True, inline="always")
def spline_potential(r, eps2):
    """-1/r softened by a cubic-spline (M4) mass distribution of support radius eps2 (cm^-1).

    Price & Monaghan (2007): with e = eps2 / 2 and q = r / e,
    phi = [2/3 q^2 - 3/10 q^4 + 1/10 q^5 - 7/5] / e            (q < 1),
    phi = [4/3 q^2 - q^3 + 3/10 q^4 - 1/30 q^5 - 8/5 + 1/(15 q)] / e   (1 <= q < 2),
    phi = -1/r beyond.
    """
    if r >= eps2:
        return -1.0 / r
    e = 0.5 * eps2
    q = r / e
    q2 = q * q
    if q < 1.0:
        return (q2 * (2.0 / 3.0 - 0.3 * q2 + 0.1 * q2 * q) - 1.4) / e
    return (q2 * (4.0 / 3.0 - q + 0.3 * q2 - q2 * q / 30.0) - 1.6 + 1.0 / (15.0 * q)) / e


@njit(cache=True, parallel=True)
def potential_direct(xt, st, it, xs, ms, ss, js, G):
    """Exact potential (erg/g) at targets from sources, softened with the M4 spline.

    xt (T,3) cm, st (T,) softening radii cm, it (T,) int64 target ids; xs (S,3), ms (S,) g, ss (S,),
    js (S,) int64 source ids; a source with the same id as the target is skipped (self).
    Support radius of a pair: max(st_i, ss_j).
    """
    nt = xt.shape[0]
    ns = xs.shape[0]
    phi = np.zeros(nt)
    for i in prange(nt):
        acc = 0.0
        for j in range(ns):
            if js[j] == it[i]:
                continue
            d0 = xt[i, 0] - xs[j, 0]
            d1 = xt[i, 1] - xs[j, 1]
            d2 = xt[i, 2] - xs[j, 2]
            r = math.sqrt(d0 * d0 + d1 * d1 + d2 * d2)
            eps2 = max(st[i], ss[j])
            if r == 0.0 and eps2 == 0.0:
                continue
            acc += ms[j] * spline_potential(r, eps2)
        phi[i] = G * acc
    return phi


def _member_potential(members, pos, mass, soft, G, method, theta, direct_max=DIRECT_MAX):
    """Potential (erg/g) at every unit from the member units (self excluded)."""
    n = mass.shape[0]
    mi = np.flatnonzero(members)
    if method == "direct" or (method == "auto" and n * int(members.sum()) <= direct_max * direct_max):
        ids = np.arange(n, dtype=np.int64)
        return potential_direct(pos, soft, ids, pos[mi], mass[mi], soft[mi], ids[mi], G)
    import pytreegrav

    phi = np.zeros(n)
    ni = np.flatnonzero(~members)
    if mi.size > 1:
        phi[mi] = pytreegrav.Potential(pos[mi], mass[mi], softening=soft[mi], G=G, theta=theta, method="tree")
    if ni.size and mi.size:
        phi[ni] = pytreegrav.PotentialTarget(pos[ni], pos[mi], mass[mi], softening_target=soft[ni],
                                             softening_source=soft[mi], G=G, theta=theta, method="tree")
    return phi


def _update_potential(phi, phi_of, members, pos, mass, soft, G, method, theta, direct_max):
    """The members' potential at every unit: from scratch, or (``phi`` of the member set ``phi_of``)
    by adding the units that joined and subtracting those that left, when fewer changed than stay.

    The iteration changes a few units after the first 2-3 passes, so this costs O(N x changed)
    instead of O(N x members) per pass: the same terms summed in another order (equal to
    round-off).  With ``method="auto"`` the changed units' sum is direct while it has at most
    direct_max^2 pair terms."""
    if phi is None:
        return _member_potential(members, pos, mass, soft, G, method, theta, direct_max)
    joined = members & ~phi_of
    left = phi_of & ~members
    nchg = int(joined.sum() + left.sum())
    if nchg == 0:
        return phi
    if nchg >= int(members.sum()):
        return _member_potential(members, pos, mass, soft, G, method, theta, direct_max)
    n = mass.shape[0]
    sub = method
    if method == "auto":
        sub = "direct" if n * nchg <= direct_max * direct_max else "tree"
    out = phi.copy()
    for mask, sign in ((joined, 1.0), (left, -1.0)):
        if mask.any():
            if sub == "direct":
                ids = np.arange(n, dtype=np.int64)
                out += sign * potential_direct(pos, soft, ids, pos[mask], mass[mask], soft[mask], ids[mask], G)
            else:
                out += sign * _member_potential(mask, pos, mass, soft, G, "tree", theta, direct_max)
    return out


def _grow_aggregate(seed_unit, phi_all, uvel, upos, umass, usoft, G, method, theta, direct_max, max_iter):
    """The iteration of the module notes from ``seed_unit``, every unit a member at the start
    (``phi_all``: their potential).  Returns (members (n_units,) bool, iterations, converged,
    member mass after each iteration)."""
    members = np.ones(umass.shape[0], dtype=bool)
    v_ref = uvel[seed_unit].copy()
    history = []
    converged = False
    it = 0
    phi, phi_of = phi_all, members
    for it in range(1, max_iter + 1):
        if it > 1:
            phi = _update_potential(phi, phi_of, members, upos, umass, usoft, G, method, theta, direct_max)
            phi_of = members
        dv = uvel - v_ref
        e = 0.5 * np.einsum("ij,ij->i", dv, dv) + phi  # per unit mass
        new = e < 0.0
        new[seed_unit] = True
        changed = not np.array_equal(new, members)
        members = new
        mm = umass[members]
        v_ref = (mm[:, None] * uvel[members]).sum(axis=0) / mm.sum()
        history.append(float(mm.sum()))
        if not changed:
            converged = True
            break
    return members, it, converged, history


def find_bound_aggregate(x, v, m, h, fragments=None, damage=None, *, G: float = G_CGS,
                         seed: str = "largest", min_seed_particles: int = 10, max_iter: int = 50,
                         particle_softening: float = 0.5, method: str = "auto", theta: float = 0.5,
                         direct_max: int = DIRECT_MAX,
                         connect_length: float | None = None, require_connected: bool = False,
                         target=None, **fragment_kw) -> BoundAggregate:
    """The largest gravitationally bound aggregate of the target (see the module notes).

    x, v (N, 3) cm, cm/s; m (N,) g; h (N,) cm.  ``target`` (N,) bool: the target's particles, the
    only ones that can seed the aggregate (default: every particle).  ``fragments``: a Dataset of
    :func:`sph.analysis.fragments.find_fragments` for these particles, or None to compute it from
    ``damage`` (N,) (``fragment_kw`` go to find_fragments); with neither, every particle is a unit.
    ``connect_length`` (cm) for the connectedness check defaults to 2 * median(h) over the members.
    """
    x = np.ascontiguousarray(x, dtype=np.float64)
    v = np.ascontiguousarray(v, dtype=np.float64)
    m = np.ascontiguousarray(m, dtype=np.float64)
    h = np.ascontiguousarray(h, dtype=np.float64)
    n = m.shape[0]
    if n < 1 or x.shape != (n, 3) or v.shape != (n, 3) or h.shape != (n,):
        raise ValueError(f"x, v, m, h have shapes {x.shape}, {v.shape}, {m.shape}, {h.shape}; expected (N,3), (N,3), (N,), (N,) with N >= 1")
    if not (math.isfinite(G) and G > 0):
        raise ValueError(f"G={G!r} must be a finite number > 0 (cm^3 g^-1 s^-2)")
    if not (isinstance(max_iter, int) and max_iter >= 1):
        raise ValueError(f"max_iter={max_iter!r} must be an integer >= 1")
    if method not in ("auto", "tree", "direct"):
        raise ValueError(f"method={method!r} is not allowed; use 'auto', 'direct' or 'tree'")
    if seed not in SEED_RULES:
        raise ValueError(f"seed={seed!r} is not allowed; use one of {', '.join(SEED_RULES)}")
    if fragments is None and damage is not None:
        fragments = find_fragments(x, v, m, damage, h, **fragment_kw)
    if fragments is None:
        pf, n_frag, frag_count = np.full(n, -1, dtype=np.int64), 0, np.zeros(0, dtype=np.int64)
    else:
        pf = fragments["particle_fragment"].values
        if pf.shape != (n,):
            raise ValueError(f"fragments describe {pf.shape[0]} particles, but {n} were given")
        n_frag = int(fragments.sizes["fragment"])
        frag_count = fragments["n_particles"].values

    if target is None:
        tmask = np.ones(n, dtype=bool)
    else:
        tmask = np.asarray(target, dtype=bool)
        if tmask.shape != (n,):
            raise ValueError(f"target has shape {tmask.shape}; expected ({n},), a mask of the target's particles")
        if not tmask.any():
            raise ValueError("target selects no particle; the aggregate is seeded from the target's particles")

    unit, umass, upos, uvel, usoft, n_units = unit_table(x, v, m, h, pf, n_frag, particle_softening)
    # the seed candidates: units of mostly target mass (all of it, unless the fragment search ran
    # over every particle and glued captured impactor particles to a target fragment)
    utarget = _target_units(unit, n_units, m, umass, tmask)

    # ---- seed: from the target, never from impactor material (module notes)
    target_frags = np.flatnonzero(utarget[:n_frag])  # fragments are sorted by mass
    seeds = []
    if target_frags.size and frag_count[target_frags[0]] >= min_seed_particles:
        seeds.append(("fragment", int(target_frags[0])))
    if seed == "largest" or not seeds:
        phi_t = _member_potential(utarget, upos, umass, usoft, G, method, theta, direct_max)
        seeds.append(("potential_minimum", int(np.flatnonzero(utarget)[np.argmin(phi_t[utarget])])))

    # the first pass (every unit a member) is the same for every seed
    all_units = np.ones(n_units, dtype=bool)
    phi_all = _update_potential(None, None, all_units, upos, umass, usoft, G, method, theta, direct_max)
    best = None
    candidates = []
    for kind, unit_s in seeds:
        grown = _grow_aggregate(unit_s, phi_all, uvel, upos, umass, usoft, G, method, theta, direct_max, max_iter)
        candidates.append((kind, float(umass[grown[0]].sum())))
        if best is None or candidates[-1][1] > candidates[best][1]:   # a tie keeps the fragment's
            best, chosen = len(candidates) - 1, (kind, unit_s) + grown
    seed_kind, seed_unit, members, it, converged, history = chosen

    pmask = members[unit]
    # ---- connectedness
    if connect_length is None:
        connect_length = 2.0 * float(np.median(h[pmask]))  # median: a few expanded h must not blow up the pair count
    labels, ng = friends_of_friends(x, float(connect_length), pmask)
    if ng:
        cmass = np.bincount(labels[pmask], weights=m[pmask], minlength=ng)
        big = int(np.argmax(cmass))
        frac = float(cmass[big] / cmass.sum())
        if require_connected and ng > 1:
            pmask = labels == big
    else:
        frac = 1.0
    lab = np.where(pmask, 0, -1).astype(np.int64)
    _, mass, com, vcom, spin, inertia = group_moments(lab, 1, m, x, v)
    in_frags = np.unique(pf[pmask & (pf >= 0)])
    lf = int(in_frags.min()) if in_frags.size else -1  # fragments are sorted by mass
    lf_mass = float(fragments["mass"].values[lf]) if lf >= 0 else 0.0
    return BoundAggregate(
        members=pmask, mass=float(mass[0]), impactor_mass=float(m[pmask & ~tmask].sum()), position=com[0], velocity=vcom[0], spin=spin[0],
        inertia=inertia[0], n_particles=int(pmask.sum()), n_iterations=it, converged=converged,
        seed=seed_kind, seed_unit=seed_unit, n_fragments=int(in_frags.size), largest_fragment=lf,
        largest_fragment_mass=lf_mass, n_connected_groups=int(ng), connected_mass_fraction=frac,
        connect_length=float(connect_length), history=history, candidates=tuple(candidates),
    )


def _target_units(unit, n_units, m, umass, tmask):
    """Units of more than half target mass (or, if none, with any target mass): the seed candidates."""
    m_tgt = np.bincount(unit, weights=np.where(tmask, m, 0.0), minlength=n_units)
    ut = m_tgt > 0.5 * umass
    return ut if ut.any() else m_tgt > 0.0


def spherical_bound_aggregate(x, v, m, h, particle_fragment=None, n_fragments: int = 0, *, target=None,
                              members=None, G: float = G_CGS, max_iter: int = 30,
                              particle_softening: float = 0.5) -> dict:
    """The target's bound aggregate with the members' potential averaged over spheres (module notes).

    x, v (N,3) cm, cm/s; m, h (N,) g, cm; particle_fragment (N,) int64 (fragment index or -1) and
    n_fragments from :func:`sph.analysis.fragments.find_fragments` (None: every particle loose);
    target (N,) bool (default all); members (N,) bool, the members of an earlier call (warm
    start; default: the target's units).  Returns mass g, velocity (3,) cm/s, members (N,) bool,
    impactor_mass g, n_iterations, converged.
    """
    m = np.asarray(m, dtype=np.float64)
    n = m.shape[0]
    pf = np.full(n, -1, dtype=np.int64) if particle_fragment is None else np.asarray(particle_fragment, np.int64)
    tmask = np.ones(n, bool) if target is None else np.asarray(target, dtype=bool)
    unit, umass, upos, uvel, usoft, n_units = unit_table(x, v, m, h, pf, int(n_fragments), particle_softening)
    ut = _target_units(unit, n_units, m, umass, tmask)
    mem = ut.copy()
    if members is not None:
        warm = np.bincount(unit, weights=np.where(np.asarray(members, bool), m, 0.0), minlength=n_units) > 0.5 * umass
        if warm.any():
            mem = warm
    converged, it = False, 0
    for it in range(1, max_iter + 1):
        mm = umass[mem]
        M = mm.sum()
        X = (mm[:, None] * upos[mem]).sum(axis=0) / M
        V = (mm[:, None] * uvel[mem]).sum(axis=0) / M
        r = np.sqrt(((upos - X) ** 2).sum(axis=1))
        rm = np.maximum(r[mem], usoft[mem])
        order = np.argsort(rm)
        rs, ms = rm[order], mm[order]
        inner = np.concatenate([[0.0], np.cumsum(ms)])             # mass with r_j <= rs[k-1]
        outer = np.concatenate([np.cumsum((ms / rs)[::-1])[::-1], [0.0]])  # sum_{j >= k} m_j / r_j
        reff = np.maximum(r, usoft)
        k = np.searchsorted(rs, reff, side="right")
        m_in = inner[k] - np.where(mem, umass, 0.0)                # a member excludes itself
        phi = -G * (m_in / reff + outer[k])
        dv = uvel - V
        e = 0.5 * np.einsum("ij,ij->i", dv, dv) + phi
        new = e < 0.0
        if not new.any():
            new = np.zeros(n_units, bool)
            new[int(np.argmin(np.where(ut, e, np.inf)))] = True
        if np.array_equal(new, mem):
            converged = True
            break
        mem = new
    pmask = mem[unit]
    mass = float(m[pmask].sum())
    vel = (m[pmask, None] * np.asarray(v, dtype=np.float64)[pmask]).sum(axis=0) / mass
    return {"mass": mass, "velocity": vel, "members": pmask, "impactor_mass": float(m[pmask & ~tmask].sum()),
            "n_iterations": it, "converged": converged}


def largest_remnant(fragments, aggregate: BoundAggregate | None, target_com_velocity, *, target=None,
                    m=None) -> dict:
    """Largest remnant = the bound aggregate or the largest intact fragment, whichever is heavier.

    Both are the target's: the aggregate is seeded from the target (:func:`find_bound_aggregate`)
    and the fragments are those of the target when ``find_fragments`` ran with ``select`` = the
    target's particles (as :func:`sph.analysis.outcome.analyse_full` does).  Returns kind
    ("aggregate", "fragment" or "none"), mass g, impactor_mass g (impactor material in the
    remnant: the aggregate's ``impactor_mass``; for a fragment the mass of its particles outside
    ``target`` when ``target`` (N,) bool and ``m`` (N,) g are given, else 0), velocity (3,) cm/s,
    speed cm/s relative to ``target_com_velocity`` (the target's initial centre-of-mass
    velocity, cm/s), and largest_intact_fragment_mass g (of all fragments).
    """
    v0 = np.asarray(target_com_velocity, dtype=np.float64).reshape(3)
    lif = float(fragments["mass"].values[0]) if fragments is not None and fragments.sizes["fragment"] else 0.0
    imp = 0.0
    if aggregate is not None and aggregate.mass >= lif and aggregate.mass > 0:
        kind, mass, vel = "aggregate", aggregate.mass, np.asarray(aggregate.velocity)
        imp = float(aggregate.impactor_mass)
    elif lif > 0:
        kind, mass, vel = "fragment", lif, fragments["velocity"].values[0]
        if target is not None and m is not None:
            in_lif = fragments["particle_fragment"].values == 0
            imp = float(np.asarray(m, dtype=np.float64)[in_lif & ~np.asarray(target, dtype=bool)].sum())
    else:
        kind, mass, vel = "none", 0.0, v0
    return {"kind": kind, "mass": float(mass), "impactor_mass": imp, "velocity": vel.copy(),
            "speed": float(np.linalg.norm(vel - v0)), "largest_intact_fragment_mass": lif}
