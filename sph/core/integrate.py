"""Time integration: three second-order schemes with an adaptive step.

State y = (x, v, rho, u, h and every field the modules declare in ``evolved``), rates f evaluated
by :meth:`Integrator.evaluate` (f_x = v, f_v = a = dv/dt, ...).

scheme="midpoint" (default; explicit midpoint predictor-corrector, 2 evaluations per step):

    f0     = f(y0, t)                        (also sets dt)
    y_half = y0 + dt/2 f0                    (predictor)
    y1     = y0 + dt f(y_half, t + dt/2)     (corrector)

The position rate is the velocity at the evaluation point.

scheme="leapfrog" (kick-drift-kick with a predicted velocity, Phantom: Price et al. 2018, PASA 35,
e031, Sect. 2.3.4; 1 evaluation per step):

    v_half = v0 + dt/2 a0,   x1 = x0 + dt v_half,   y_half = y0 + dt/2 f0 (every other field)
    y1*    = y_half + dt/2 f0,  v1* = v_half + dt/2 a0          (prediction)
    f1     = f(x1, y1*, t + dt)
    y1     = y_half + dt/2 f1,  v1 = v_half + dt/2 a1

f1 is the next step's f0 (and sets the next dt), so a step costs one evaluation.  For x, v alone
this is the symplectic velocity Verlet; for a field whose rate depends only on itself it is
Heun's rule: both second order (``tests/sph/test_integrate_leapfrog.py``).  The reused rates are
those of the predicted state: anything that changes the state between the evaluation and the
next step's first kick makes them stale, and then they are recomputed at the current state
(``fresh`` = False): :meth:`Integrator.invalidate` (call it after changing the particles from
outside: scripts, restarts, modules that reset fields between steps), every checkpoint written by
:class:`sph.core.simulation.Simulation` (it invalidates, so the uninterrupted run and the run restarted
from the checkpoint both re-evaluate there: bit-for-bit restarts without storing rates), and an h
clip that changed some h.  The modules' ``finish_step`` projections (von Mises return, damage cap)
are part of the step, as in the midpoint scheme, whose rates also come from an unprojected
predicted state: both schemes evaluate the stress at a predicted state that may exceed the yield
surface by O(dt dS/dt) and project after the step.  Clamped particles keep their velocity in
both schemes (dv = 0).  With h_mode="density" h is recomputed from rho after the prediction and
after the final kick.

scheme="block": the midpoint rule with a power-of-two step per particle; only the particles at
an event are evaluated, the others are predicted along their current slope
(:mod:`sph.core.block_steps`, which states its rules).  With one level it is scheme="midpoint"
bit for bit (with the gather pair loop, which it always uses).

Time step:

    dt = min( C min_i h_i / (c_i + 1.2 (alpha c_i + beta max_j |mu_ij|)),
              C_a min_i sqrt(h_i / |a_i|),  C_rho min_i rho_i / |drho_i/dt|,
              min over modules of max_dt(p),  dt_max )

(C = ``courant`` ~ 0.3, C_a = ``accel_courant`` 0.3, C_rho = ``density_courant`` 0.1: the
continuity density must not change by more than 10 % in a step - without it the density at the
centre of a Sedov blast, which tends to 0, overshoots to negative values), clipped so that the step lands on the
requested end time.  Evaluation order (each evaluation):

    1. neighbour list update (Verlet skin, :class:`sph.core.neighbours.NeighbourList`);
       density="summation": rho_i = sum_j m_j W_ij;
    2. EOS: P, cs for every particle (:func:`sph.physics.eos.eos_all`);
    3. solid runs: sigma_eff = -P I + S (modules may overwrite it in prepare);
    4. ``module.prepare(p, t)`` for each module;
    5. pair loop: the variant of :func:`sph.core.pair_loops.make_pair_loop` for (solid, artificial stress,
       correction, dim), chosen once at construction (disabled terms are not compiled in);
    6. dh/dt = -(h / (dim rho)) drho/dt  (h_mode="evolve", i.e. dh/dt = (h/dim) div v), or
       h = eta (m/rho)^(1/dim) after each update (h_mode="density");
    7. ``module.rates(p, t)`` for each module;
    8. clamped particles (``fixed``): dv = 0 (velocity held).

Ballistic particles (``skip_isolated=True``).  A particle whose stored neighbour list is empty
(no j with |x_i - x_j| < (1 + skin)(h_i + h_j); the relation is symmetric, so it is also in no
other particle's list) gets exactly the rates the pair loop gives an empty sum: drho = dv = du =
gradv = maxmu = 0, hence dh = 0 and, from gradv = 0, dS = 0 (``sph.physics.strength``).  At each neighbour
rebuild the CSR list is compacted (preallocated buffers) to the active particles, which alone enter
the pair loops and the EOS; an isolated particle's P, cs are recomputed only if its (rho, u)
changed bitwise since its last EOS call, so they are those eos_all would give.  Everything else
(sigma_eff, the modules' prepare/rates/finish_step, the time-step limits, the updates) still runs
on every particle: the damage rate of an isolated particle under a frozen tensile stress is not
zero in the Benz & Asphaug model, so skipping the modules would change the answer.  Its velocity
is constant, so both schemes move it on a straight line, x1 = x0 + dt v0.

Why no pair is missed.  Each particle k spends c_k = |x_k - x_k(build)| + h_k - h_k(build) (its
displacement plus the growth of its h, which may be negative) of a share L_k before the list is
rebuilt (s = skin; h, r and H = max h at the build): L_k = s h_k for an active particle (the
criterion of :mod:`sph.core.neighbours`), and for an isolated one with nearest particle at
distance d_k (scipy cKDTree at the build) L_k = max(s h_k, B_k), B_k = (d_k - (1 + s)(h_k + H))/2.
A pair (i, j) absent from the list has r >= (1 + s)(h_i + h_j), and r >= d_i; it is now at least
r - |dx_i| - |dx_j| apart, so it stays out of the support h_i(now) + h_j(now) while
c_i + c_j <= r - h_i - h_j.  Both shares s h: the Verlet argument, s (h_i + h_j) <= r - h_i - h_j.
B_i with s h_j: B_i <= (r - (1 + s)(h_i + H))/2, so r - h_i - h_j - B_i - s h_j >= s h_i +
(1 + s)(H - h_j)/2 >= 0.  B_i and B_j: B_i + B_j <= r - (1 + s)(h_i + h_j)/2 - (1 + s) H
<= r - h_i - h_j as H >= (h_i + h_j)/2.
So a ballistic particle triggers no rebuild until it could reach someone, and at that rebuild it
is compacted back in (the test suite checks at every evaluation that no pair within the support
is missing).  With no isolated particle the criterion is the usual one and the results are
bit-identical to skip_isolated=False; with isolated ones the rebuilds fall at other steps, the
lists are sorted differently and the sums add the same terms in another order: equal to
round-off (relative differences <= ~1e-15 measured), not bitwise.  Far-flung particles do
not inflate the cell grid: cell keys are sparse (sorted int64 keys of the occupied cells only,
memory O(N) whatever the extent, :mod:`sph.core.neighbours`).

After each full step ``module.finish_step(p, t, dt)`` runs, h is clipped to [h_min, h_max] and
the evolved fields are checked: a non-finite value raises :class:`NonFiniteError` naming the
particle, the quantity and the time.  Nothing is allocated per step (buffers are made once; the
neighbour list only re-allocates when it must grow, and sorts when it rebuilds).  Per-step Python
work is kept small for small scenes (the 1386-particle plate takes ~1e5 steps): the updates of all
evolved fields are one numba call on tuples of flat views (cached, rebuilt only if an array of the
particles is replaced), the non-finite checks one call per evaluation and per step (the slow
search for the culprit runs only when something is bad).  The
memory-bound per-particle helpers (axpy, copies, checks) are serial on purpose: on 2 cores they
gain nothing from threads, and every parallel region is a synchronisation point that stalls
when the machine is loaded; the EOS and the pair loops are parallel.
"""
from __future__ import annotations

import math
import operator

import numba
import numpy as np
from numba import njit, prange

from sph.physics.eos import eos_all, pack, pressure_sound_speed
from sph.core.block_steps import BlockStepper, needed_particles, sub_lists
from sph.core.errors import NonFiniteError
from sph.core.pair_loops import density_summation, pair_loop, zero_rates
from sph.core.neighbours import NeighbourList, needs_rebuild_shares
from sph.core.options import SCHEMES, SolverOptions
from sph.core.reconstruction import velocity_gradient

__all__ = ["Integrator", "NonFiniteError", "Module", "SCHEMES"]

#: time-integration schemes of :class:`Integrator` (see the module docstring)


class Module:
    """No-op physics module (base class / documentation of the plug-in API).

    ``evolved``: dict field -> rate (attributes of the Particles object; the rate array is
    allocated by the integrator if missing).  Hooks receive the Particles object ``p``.  In
    ``rates`` a module may compute only the particles of ``integrator.rate_subset`` (an int64 index
    array, or None for all): under scheme="block" the rates of the others are not used.
    """

    evolved: dict = {}

    def setup(self, p, integrator) -> None:  # optional: allocate arrays, check materials
        pass

    def prepare(self, p, t) -> None:
        pass

    def rates(self, p, t) -> None:
        pass

    def max_dt(self, p) -> float:
        return math.inf

    def finish_step(self, p, t, dt) -> None:
        pass


# ------------------------------------------------------------------------------ numba helpers
@njit(cache=True)
def _axpy(out, y0, rate, a):
    """out = y0 + a * rate (flat float64 arrays)."""
    for k in range(out.shape[0]):
        out[k] = y0[k] + a * rate[k]


@njit(cache=True)
def _copy(dst, src):
    for k in range(dst.shape[0]):
        dst[k] = src[k]


@njit(cache=True)
def _dh_evolve(h, rho, drho, dim, dh):
    for i in range(h.shape[0]):
        dh[i] = -h[i] * drho[i] / (dim * rho[i])


@njit(cache=True)
def _h_from_density(h, m, rho, eta, dim):
    for i in range(h.shape[0]):
        h[i] = eta * (m[i] / rho[i]) ** (1.0 / dim)


@njit(cache=True)
def _raise_small_h(h, reach, out):
    """out_i = (1 + reach) h_i where h_i < max(h) / 2, else h_i (cm)."""
    hmax = 0.0
    for i in range(h.shape[0]):
        hmax = max(hmax, h[i])
    for i in range(h.shape[0]):
        out[i] = (1.0 + reach) * h[i] if h[i] < 0.5 * hmax else h[i]


@njit(cache=True)
def _clip(a, lo, hi):
    """Clip a to [lo, hi] in place; returns the number of values changed."""
    nc = 0
    for i in range(a.shape[0]):
        if a[i] < lo:
            a[i] = lo
            nc += 1
        elif a[i] > hi:
            a[i] = hi
            nc += 1
    return nc


# Fused updates over all evolved fields: ys, y0s, rates are tuples of flat float64 views (one
# entry per evolved field, in Integrator.evolved order: ys[0] = x with rates[0] = v, ys[1] = v).
@njit(cache=True)
def _copy_all(dsts, srcs):
    for q in range(len(dsts)):
        d = dsts[q]
        s = srcs[q]
        for k in range(d.shape[0]):
            d[k] = s[k]


@njit(cache=True)
def _axpy_all(ys, y0s, rates, a):
    """ys[q] = y0s[q] + a rates[q] for every field, in order (x first, with the current v)."""
    for q in range(len(ys)):
        y = ys[q]
        y0 = y0s[q]
        r = rates[q]
        for k in range(y.shape[0]):
            y[k] = y0[k] + a * r[k]


@njit(cache=True)
def _leapfrog_drift(ys, halves, rates, dt):
    """Kick-drift and prediction of the leapfrog step (rates = f0):
    halves[q] = y + dt/2 f0 (v_half, y_half), y <- halves[q] + dt/2 f0 (predicted) for q >= 1,
    and x <- x + dt v_half."""
    hdt = 0.5 * dt
    for q in range(1, len(ys)):
        y = ys[q]
        yh = halves[q]
        r = rates[q]
        for k in range(y.shape[0]):
            yh[k] = y[k] + hdt * r[k]
            y[k] = yh[k] + hdt * r[k]
    x = ys[0]
    vh = halves[1]
    for k in range(x.shape[0]):
        x[k] = x[k] + dt * vh[k]


#: the threaded symmetric pair loop is the default up to this many particles (memory of its per-thread rates)
SYMMETRIC_THREADED_MAX = 100_000

#: particles below this multiple of the density floor do not limit the time step
DENSITY_FLOOR_EXEMPT = 10.0


@njit(cache=True)
def _hold_density_floor(rho, drho, dh, floor, exempt):
    """drho_i = 0 where rho_i <= floor_i and drho_i < 0 (g/cm^3, g/cm^3/s): a particle that has
    expanded to the floor stops expanding; dh_i = 0 where rho_i <= exempt_i and dh_i > 0: below
    10x the floor h stops growing (its continuity rate, hence dh/h, is inflated by the ratio of
    its neighbours' density to its own)."""
    for i in range(rho.shape[0]):
        if rho[i] <= floor[i] and drho[i] < 0.0:
            drho[i] = 0.0
        if rho[i] <= exempt[i] and dh[i] > 0.0:
            dh[i] = 0.0


@njit(cache=True)
def _free_thin_particles(rho, exempt, P, sig, R):
    """P_i = 0 and sigma_i = R_i = 0 (dyn/cm^2) where rho_i <= exempt_i (10x the density floor):
    a particle thinned that far below its material's rho0 exerts no stress, so it neither pushes
    its neighbours nor does work on itself - free expansion into the debris, u unchanged but for
    the viscous heating, and kinetic + internal energy conserved, because the same stress enters
    the force and the energy equation.  (The earlier rule took its pressure work out of du but
    kept its pressure force; that created energy: the laboratory scene's projectile particles at
    the floor gained 1e20 erg/g/s and the run's energy ran away, docs/method.md#low-density-states.)
    Arrays of size 0 (sig of a hydro run, R without artificial stress) are skipped.  Returns the
    number of particles freed."""
    solid = sig.shape[0] > 0
    art = R.shape[0] > 0
    n = 0
    for i in range(rho.shape[0]):
        if rho[i] <= exempt[i]:
            n += 1
            P[i] = 0.0
            if solid:
                for a in range(3):
                    for b in range(3):
                        sig[i, a, b] = 0.0
            if art:
                for a in range(3):
                    for b in range(3):
                        R[i, a, b] = 0.0
    return n


@njit(cache=True)
def _clamp_density_floor(rho, floor):
    """rho_i = max(rho_i, floor_i) (g/cm^3) after an update that overshot within one step."""
    for i in range(rho.shape[0]):
        if rho[i] < floor[i]:
            rho[i] = floor[i]


_EXP_MASK = np.uint64(0x7FF0000000000000)


@njit(cache=True)
def _first_bad_array(arrs):
    """Index of the first array of the tuple with a non-finite value, or -1.

    arrs are uint64 views of float64 arrays: a value is non-finite iff its exponent bits are all
    set, so the test is an integer max-reduction of (bits & exponent mask), which vectorises
    (a branch per value on np.isfinite does not)."""
    for q in range(len(arrs)):
        a = arrs[q]
        mx = np.uint64(0)
        for k in range(a.shape[0]):
            e = a[k] & _EXP_MASK
            mx = max(mx, e)
        if mx == _EXP_MASK:
            return q
    return -1


@njit(cache=True)
def _zero_rows(a, idx):
    for k in range(idx.shape[0]):
        for c in range(a.shape[1]):
            a[idx[k], c] = 0.0


@njit(cache=True)
def _sigma_from_p_s(P, S, sig):
    for i in range(P.shape[0]):
        for a in range(3):
            for b in range(3):
                sig[i, a, b] = S[i, a, b]
            sig[i, a, a] -= P[i]


@njit(cache=True)
def _compact_active(order, start, deg, act_order, act_start, act_idx, iso_idx, rho_e):
    """Split the CSR neighbour list (rank space) into the particles with neighbours (active) and
    the isolated ("ballistic") ones.

    act_order[:n_a], act_start[:n_a+1] is again a valid CSR list for the pair loops (a rank with
    an empty list owns an empty range, so start[k_q + 1] == start[k_{q+1}] for consecutive
    active ranks k_q, k_{q+1}, and act_start[n_a] = start[N]); deg[k] is the number of
    neighbours of rank k (with a half list an active rank may own an empty range, which is then
    kept as such); act_idx[:n_a] = the same
    particles, iso_idx[:N-n_a] the isolated ones, whose rho_e (the density at which their P, cs
    were last computed) is reset to NaN so that their EOS is recomputed once.  Returns n_a.
    """
    n = order.shape[0]
    na = 0
    ni = 0
    for k in range(n):
        i = order[k]
        if deg[k] > 0:
            act_order[na] = i
            act_start[na] = start[k]
            act_idx[na] = i
            na += 1
        else:
            iso_idx[ni] = i
            rho_e[i] = np.nan
            ni += 1
    act_start[na] = start[n]
    return na


@njit(cache=True)
def _quiet_flags(sig, quiet):
    """quiet[i] = 1 where sigma_eff_i is exactly zero (the pair loop's quiet pairs), else 0."""
    for i in range(sig.shape[0]):
        z = True
        for a in range(3):
            for b in range(3):
                if sig[i, a, b] != 0.0:
                    z = False
        quiet[i] = 1 if z else 0


@njit(cache=True)
def _isolated_limits(h_build, skin, iso, dnn, hmax, lim):
    """lim_i = skin h_i, every particle's share of the skin; an isolated particle i with nearest
    neighbour at dnn (cm) gets max(skin h_i, (dnn - (1 + skin)(h_i + hmax))/2) (see the module docstring)."""
    for i in range(h_build.shape[0]):
        lim[i] = skin * h_build[i]
    for q in range(iso.shape[0]):
        i = iso[q]
        b = 0.5 * (dnn[q] - (1.0 + skin) * (h_build[i] + hmax))
        if b > lim[i]:
            lim[i] = b


@njit(parallel=True, cache=True)
def _eos_skip(act, iso, rho, u, mat, kind, par, P, cs, rho_e, u_e):
    """:func:`sph.physics.eos.eos_all` for the active particles act; an isolated particle (iso) is only
    re-evaluated when its (rho, u) differ (bitwise) from those of its last evaluation (rho_e, u_e),
    so P, cs are exactly those eos_all would give."""
    for q in prange(act.shape[0]):
        i = act[q]
        k = mat[i]
        p_, c2_, c_ = pressure_sound_speed(rho[i], u[i], kind[k], par[k])
        P[i] = p_
        cs[i] = c_
    for q in range(iso.shape[0]):
        i = iso[q]
        if rho[i] != rho_e[i] or u[i] != u_e[i]:
            k = mat[i]
            p_, c2_, c_ = pressure_sound_speed(rho[i], u[i], kind[k], par[k])
            P[i] = p_
            cs[i] = c_
            rho_e[i] = rho[i]
            u_e[i] = u[i]


@njit(cache=True, inline="always")
def _own_limits(i, h, cs, maxmu, dv, rho, drho, alpha, beta, rho_exempt):
    """Particle i's (h/(c + 1.2(alpha c + beta maxmu)), sqrt(h/|a|), rho/|drho/dt|) in s, before the
    Courant factors; see :func:`_dt_limits` for ``rho_exempt``."""
    sig = cs[i] + 1.2 * (alpha * cs[i] + beta * maxmu[i])
    t1 = h[i] / sig if sig > 0.0 else np.inf
    a = math.sqrt(dv[i, 0] ** 2 + dv[i, 1] ** 2 + dv[i, 2] ** 2)
    t2 = math.sqrt(h[i] / a) if a > 0.0 else np.inf
    t3 = rho[i] / abs(drho[i]) if drho[i] != 0.0 else np.inf
    if rho_exempt.shape[0] > 0 and rho[i] <= rho_exempt[i] and drho[i] < 0.0:
        t3 = np.inf
    return t1, t2, t3


@njit(cache=True)
def _dt_limits(h, cs, maxmu, dv, rho, drho, alpha, beta, rho_exempt):
    """(min_i h/(c + 1.2(alpha c + beta maxmu)), min_i sqrt(h/|a|), min_i rho/|drho/dt|) in s.

    rho_exempt (N,) g/cm^3 or size 0: expanding particles with rho_i <= rho_exempt_i are left out
    of the density limit (those near the density floor, which protects their density instead); a
    compressed one stays in it, which bounds every particle's relative change of rho (and of h,
    dh/h = -drho/(dim rho)) per step by the density limit."""
    dtc = np.inf
    dta = np.inf
    dtr = np.inf
    for i in range(h.shape[0]):
        t1, t2, t3 = _own_limits(i, h, cs, maxmu, dv, rho, drho, alpha, beta, rho_exempt)
        dtc = min(dtc, t1)
        dta = min(dta, t2)
        dtr = min(dtr, t3)
    return dtc, dta, dtr


@njit(cache=True)
def _particle_dt(h, cs, maxmu, dv, rho, drho, alpha, beta, rho_exempt, c_c, c_a, c_r, out, idx=None):
    """out[i] = min(c_c t1, c_a t2, c_r t3) of particle i's own limits (:func:`_own_limits`), s;
    for the particles idx only (None: all)."""
    n = h.shape[0] if idx is None else idx.shape[0]
    for q in range(n):
        i = q
        if idx is not None:
            i = idx[q]
        t1, t2, t3 = _own_limits(i, h, cs, maxmu, dv, rho, drho, alpha, beta, rho_exempt)
        out[i] = min(c_c * t1, min(c_a * t2, c_r * t3))


@njit(cache=True)
def first_nonfinite(a, ncomp):
    """Index of the first particle with a non-finite component in flat array a, or -1."""
    n = a.shape[0] // ncomp if ncomp > 0 else 0
    for i in range(n):
        for c in range(ncomp):
            if not np.isfinite(a[i * ncomp + c]):
                return i
    return -1


@njit(cache=True)
def _all_finite(a):
    bad = 0
    for k in range(a.shape[0]):
        if not np.isfinite(a[k]):
            bad += 1
    return bad == 0


def _flat(a):
    f = a.reshape(-1)
    if not np.shares_memory(f, a):
        raise ValueError("evolved arrays must be C-contiguous")
    return f


class Integrator:
    """Evaluates SPH rates and advances a :class:`sph.core.particles.Particles` set in time.

    Parameters (CGS)
    ----------------
    p : Particles (validated on construction).
    materials : list of :class:`sph.physics.eos.EOSMaterial`; ``p.mat`` indexes it.
    modules : physics modules (see :class:`Module`).
    options : a :class:`sph.core.options.SolverOptions`; keywords replace its fields (the one
        definition of names, defaults and units).  The notes below give the reasons.
    solid : use the solid pair loop (stress sigma_eff, gradv); default ``p.solid``.
    artificial_stress : compile-time variant of the solid loop with f^4 (R_i + R_j); needs ``dp``.
    dp : initial particle spacing (cm) for the artificial stress.
    correction : multiply gradv by the linear-consistency matrix L_i (solid loop only).
    alpha, beta : artificial viscosity (1, 2).
    courant, accel_courant, density_courant : C, C_a, C_rho of the time step (0.3, 0.3, 0.1).
    skin : relative Verlet skin of the neighbour list (0.1; 0 = rebuild every evaluation).
    h_mode : "evolve" (dh/dt = (h/dim) div v) or "density" (h = eta_h (m/rho)^(1/dim)).
    eta_h : factor of h_mode="density" (1.2 default); h_min, h_max : clip of h (cm).
    dt_max : upper bound of the step (s).
    density : "continuity" (default; d rho/dt integrated - right for solids with free surfaces) or
        "summation" (rho_i = sum_j m_j W_ij each evaluation - for gas dynamics: a particle at the
        centre of a Sedov blast keeps a positive density).
    skip_isolated : ballistic particles (see the module docstring) leave the pair loops and the EOS;
        an exact optimisation (bit-identical to skip_isolated=False when no particle is isolated,
        else equal to round-off), off by default here, on by default in impact runs
        (``sph.runs.solver``).
    scheme : "midpoint" (default, 2 evaluations per step) or "leapfrog" (kick-drift-kick with a
        predicted velocity, 1 evaluation per step); both second order (module docstring).
    av_reconstruction : limited linear velocity reconstruction in the artificial viscosity (hydro
        only; :mod:`sph.core.pair_loops`): no viscosity in smooth (linear) compression; costs one more pass
        over the neighbours per evaluation (:func:`sph.core.reconstruction.velocity_gradient`).  Off by default.
    conductivity : alpha_u of the Price (2008) artificial conductivity (hydro only; 0 = off, the
        default; 1 is Price's value), a compile-time variant of the pair loop.
    density_floor : fraction of each particle's material rho0 below which its density is held
        (0 = off, the default).  With the continuity equation drho_i = sum_j m_j v_ij . grad W
        the rate of a particle much thinner than its neighbours scales with their density, not
        with its own, so a particle left behind in an expanding debris cloud runs to rho -> 0 and
        the density limit of the step (density_courant rho/|drho|) collapses (seen: an impactor
        particle at 3.5e-4 rho0 forcing dt ~ 1e-7 s, 20x below Courant, in a 3 m basalt impact).
        At the floor drho (hence dh) is set to 0 while it is negative, and rho is clamped after
        every update; particles below ``DENSITY_FLOOR_EXEMPT`` (10) x the floor are left out of
        the density limit of the step (the floor protects them), their h stops growing, and
        they carry no stress (P = sigma = 0 before the pair loop: free expansion, energy
        conserved; ``_free_thin_particles``).  A run in which no particle gets below 10x the
        floor is bit-identical to one without it.
    threads : numba threads for this integrator's kernels; None = 1 below ``serial_below``
        particles (parallel regions cost more than they save there, badly so on a loaded machine),
        else the caller's current numba.get_num_threads().
    symmetric : pair loop that computes each pair once and adds its share to both particles
        (:mod:`sph.core.pair_loops`; serial on one thread, else one private set of rates per thread, summed
        after), or False for the gather loop (each pair twice, parallel, no writes to j).
        None (default): symmetric on one thread, and with threads up to ``SYMMETRIC_THREADED_MAX``
        (1e5) particles (its per-thread rates take 192 bytes per particle and thread; measured
        1.10-1.11x over the gather loop on 2 threads at 1386 and 5110 particles).  They agree to
        round-off (~1e-15).  With density="continuity" and no viscosity reconstruction (no gather
        loop left) the symmetric loop reads a half neighbour list (each pair stored once,
        :class:`sph.core.neighbours.NeighbourList` ``half=True``): half the build's distance tests
        and half the list to read; the same sums in another order, equal to round-off.
    """

    def __init__(self, p, materials, modules=(), options: SolverOptions | None = None, **kw):
        o = SolverOptions.of(options, **kw)
        self.options = o
        self.scheme = o.scheme
        p.validate()
        self.p = p
        self.materials = list(materials)
        self.kind, self.par = pack(self.materials)
        if p.mat.min() < 0 or p.mat.max() >= len(self.materials):
            bad = int(np.flatnonzero((p.mat < 0) | (p.mat >= len(self.materials)))[0])
            raise ValueError(f"Particles.mat[{bad}]={int(p.mat[bad])} is not a valid index into "
                             f"{len(self.materials)} materials")
        self.modules = list(modules)
        self.solid = bool(p.solid if o.solid is None else o.solid)
        if self.solid and not p.solid:
            p.enable_solid()
        self.artificial_stress = bool(o.artificial_stress)
        if self.artificial_stress:
            if not self.solid:
                raise ValueError("artificial_stress=True needs solid=True (it acts in the solid pair loop)")
            if o.dp is None or not (float(o.dp) > 0 and math.isfinite(o.dp)):
                raise ValueError(f"dp={o.dp!r} is not allowed; artificial stress needs the initial spacing dp > 0 (cm)")
        self.dp = float(o.dp) if o.dp is not None else 0.0
        self.correction = bool(o.correction)
        if self.solid and (o.av_reconstruction or o.conductivity > 0):
            raise ValueError(f"av_reconstruction={o.av_reconstruction!r}, conductivity={o.conductivity!r}: both are "
                             "hydro-only terms; they need solid=False")
        self.av_reconstruction = bool(o.av_reconstruction)
        self.alpha_u = float(o.conductivity)
        density_floor = o.density_floor
        self._rho_floor = None
        self._rho_exempt = np.zeros(0)
        if density_floor > 0:
            rho0 = np.array([getattr(m, "rho0", np.nan) for m in self.materials], dtype=float)
            if not np.all(np.isfinite(rho0) & (rho0 > 0)):
                bad = [getattr(m, "name", repr(m)) for m, r in zip(self.materials, rho0) if not (r > 0)]
                raise ValueError(f"density_floor={density_floor!r} needs a reference density rho0 for every "
                                 f"material; {', '.join(bad)} has none")
            self._rho_floor = density_floor * rho0[p.mat]       # g/cm^3 per particle
            self._rho_exempt = DENSITY_FLOOR_EXEMPT * self._rho_floor
        self.density_floor = float(density_floor)
        self.n_free = 0           # particles without stress below 10x the floor (last evaluation)
        self._gradr = np.zeros((p.n if self.av_reconstruction else 0, 3, 3))   # velocity gradient, 1/s
        self._dissipation = self.av_reconstruction or self.alpha_u > 0
        self.threads = o.threads if o.threads is not None else (1 if p.n < o.serial_below else None)
        # serial runs compute each pair once (sph.core.pair_loops, symmetric=True); threads gather
        self.symmetric = ((self.threads == 1 or p.n <= SYMMETRIC_THREADED_MAX) if o.symmetric is None
                          else bool(o.symmetric))
        if self.scheme == "block":      # the active particles' rates only: the gather loop over their lists
            if o.symmetric:
                raise ValueError("symmetric=True is not allowed with scheme='block' (it evaluates the active "
                                 "particles only, with the gather loop); use symmetric=None or False")
            self.symmetric = False
        # scratch of the symmetric loop: the correction matrix sums M (N,3,3)
        self._mbuf = np.zeros((p.n if (self.symmetric and self.solid and self.correction) else 0, 3, 3))
        # with threads, the symmetric loop keeps one private set of rates per thread (summed after)
        self._pbuf = None
        if self.symmetric and self.threads != 1:
            nt = self.threads or numba.get_num_threads()
            ns = p.n if self.solid else 0
            self._pbuf = (np.zeros((nt, p.n)), np.zeros((nt, p.n)), np.zeros((nt, p.n)), np.zeros((nt, p.n, 3)),
                          np.zeros((nt, ns, 3, 3)), np.zeros((nt, p.n if self._mbuf.shape[0] else 0, 3, 3)))
        # quiet flags (sigma_eff exactly 0) for the solid loop's skip of pairs that add exactly zero
        self._quiet = (np.zeros(p.n, np.uint8) if self.solid and not self.artificial_stress
                       and not (self.correction and self.solid) else None)
        # the compiled pair loop of this run (flags and dim are compile-time constants of the kernel)
        # the symmetric loop reads half lists (each pair once) unless a gather loop needs full ones
        self.half_list = self.symmetric and o.density == "continuity" and not self.av_reconstruction
        self._pair = pair_loop(self.solid, self.artificial_stress, self.correction and self.solid, p.dim,
                               av_reconstruction=self.av_reconstruction, conductivity=self.alpha_u > 0,
                               symmetric=self.symmetric, parallel=self._pbuf is not None or not self.symmetric,
                               half_list=self.half_list)
        self.density = o.density
        self.alpha, self.beta = float(o.alpha), float(o.beta)
        self.courant, self.accel_courant = float(o.courant), float(o.accel_courant)
        self.density_courant = float(o.density_courant)
        self.h_mode, self.eta_h = o.h_mode, float(o.eta_h)
        self.h_min, self.h_max, self.dt_max = float(o.h_min), float(o.h_max), float(o.dt_max)
        self.nl = NeighbourList(p.n, p.dim, skin=o.skin, half=self.half_list)
        # the list's reach of small particles (h below half the largest): they trigger the rebuilds
        # when they move fast (a strength-regime projectile), and a wider reach spaces them out
        self.small_h_reach = float(o.small_h_reach if o.small_h_reach is not None
                                   else (1.0 if self.scheme == "block" else 0.0))
        self._h_list = np.zeros(p.n if self.small_h_reach > 0 else 0)
        self.maxmu = np.zeros(p.n)
        self.fixed_idx = np.flatnonzero(p.fixed).astype(np.int64)
        self.skip_isolated = bool(o.skip_isolated)
        # compacted CSR list of the particles with neighbours (rebuilt with the neighbour list)
        self._act_order = np.zeros(p.n, np.int64)
        self._act_start = np.zeros(p.n + 1, np.int64)
        self._act_idx = np.zeros(p.n, np.int64)
        self._iso_idx = np.zeros(p.n, np.int64)
        self._rho_e = np.full(p.n, np.nan)      # (rho, u) of the last EOS call of an isolated particle
        self._u_e = np.full(p.n, np.nan)
        self._lim = np.zeros(p.n)        # allowed displacement (cm) of each particle since the build
        self._act = (self._act_order, self._act_start, self._act_idx, self._iso_idx[:0])
        self.n_ballistic = 0      # isolated particles since the last neighbour rebuild
        for mod in self.modules:
            if hasattr(mod, "setup"):
                mod.setup(p, self)
        # evolved fields: core first (x before v so that x uses the velocity of the evaluation point)
        self.evolved = [("x", "v"), ("v", "dv"), ("u", "du")]
        if self.density == "continuity":
            self.evolved.insert(2, ("rho", "drho"))
        if self.h_mode == "evolve":
            self.evolved.append(("h", "dh"))
        for mod in self.modules:
            for field, rate in getattr(mod, "evolved", {}).items():
                arr = getattr(p, field, None)
                if arr is None or arr.shape[0] != p.n or arr.dtype != np.float64:
                    raise ValueError(f"module {type(mod).__name__} evolves {field!r}, which is not an "
                                     f"(N, ...) float64 array of the particles")
                if getattr(p, rate, None) is None or getattr(p, rate).shape != arr.shape:
                    spec = p.specs.get(field)
                    p.add_array(rate, arr.shape[1:], "f8", f"({spec.units if spec else '1'}) s-1",
                                f"rate of {field}", kind="rate")
                self.evolved.append((field, rate))
        # y0 (midpoint) or y_half (leapfrog) of every evolved field
        self._y0 = {f: np.empty_like(getattr(p, f)) for f, _ in self.evolved}
        # checked after every evaluation (names the first bad EOS output or rate, i.e. the origin)
        self._checked_after_eval = ["P", "cs"] + [r for f, r in self.evolved if r != "v"]
        self._checked_after_step = [f for f, _ in self.evolved]
        self._view_key = None     # identity of the arrays behind the cached flat views
        self._view_get = operator.attrgetter(*([f for f, _ in self.evolved] + [r for _, r in self.evolved]
                                               + ["P", "cs"]))
        # scheme="block": the particles evaluated at an event (1) and their lists (sph.core.block_steps)
        self._active_mask = np.ones(p.n, np.uint8)
        self.rate_subset = None       # the particles whose rates are used (None: all), see Module
        self._need_mark = np.zeros(p.n, np.int64)     # event stamp of the particles whose EOS is needed
        self._need_idx = np.zeros(p.n, np.int64)
        self._stamp = 0
        self._sub = (np.zeros(p.n, np.int64), np.zeros(p.n + 1, np.int64), np.zeros(0, np.int32))
        self._last_lists = None
        self._blocks = BlockStepper(self, o.block_levels) if self.scheme == "block" else None
        self.fresh = False        # rates are those of the current state (or, leapfrog, of the last evaluation)
        self.n_evaluations = 0
        self.last_dt = 0.0
        # steps of the global scheme the last step stands for (scheme="block": its block's length in
        # its smallest step, 2^m; else 1): what a cadence counted in steps follows
        self.last_substeps = 1
        self.dt_parts = {}
        self._dt_names = [(mod, type(mod).__name__) for mod in self.modules if hasattr(mod, "max_dt")]

    def _views(self):
        """Tuples of flat views (ys, y0s, rates, checked-after-evaluation, checked-after-step),
        rebuilt only when an array of the particles was replaced (identity check)."""
        p = self.p
        key = tuple(map(id, self._view_get(p)))
        if key != self._view_key:
            ys = tuple(_flat(getattr(p, f)) for f, _ in self.evolved)
            y0s = tuple(_flat(self._y0[f]) for f, _ in self.evolved)
            rates = tuple(_flat(getattr(p, r)) for _, r in self.evolved)
            ev = tuple(_flat(getattr(p, f)).view(np.uint64) for f in self._checked_after_eval)
            st = tuple(y.view(np.uint64) for y in ys)
            # (ys, y0s, rates) without x: the fields the leapfrog's second half kick updates
            self._v = (ys, y0s, rates, ev, st, (ys[1:], y0s[1:], rates[1:]))
            self._view_key = key
        return self._v

    # --------------------------------------------------------------------------- evaluation
    def evaluate(self, t: float) -> None:
        """Compute all rates of the current state at time t (s)."""
        p = self.p
        nl = self.nl
        if self.skip_isolated:
            rebuilt = (not nl.valid) or bool(needs_rebuild_shares(p.x, p.h, nl.x_build, nl.h_build, self._lim))
            if rebuilt:
                nl.build(p.x, self._list_h())
        else:
            rebuilt = nl.update(p.x, p.h, self._list_h() if self.small_h_reach > 0 else None)
        order, start = nl.order, nl.start
        if self.skip_isolated:
            if rebuilt:
                na = int(_compact_active(nl.order, nl.start, nl.degree, self._act_order, self._act_start,
                                         self._act_idx, self._iso_idx, self._rho_e))
                iso = self._iso_idx[:p.n - na]
                self._act = (self._act_order[:na], self._act_start[:na + 1], self._act_idx[:na], iso)
                self.n_ballistic = p.n - na
                if iso.shape[0] and p.n > 1:
                    from scipy.spatial import cKDTree

                    dnn = cKDTree(p.x).query(p.x[iso], k=2)[0][:, 1]
                else:
                    dnn = self._lim[:0]
                _isolated_limits(nl.h_build, nl.skin, iso, dnn, float(nl.h_build.max()), self._lim)
            order, start = self._act[0], self._act[1]
        full_order, full_start, nb = order, start, nl.nb
        needed = None
        if self.rate_subset is not None:
            # the active particles' lists, and the EOS of them and their neighbours only
            s_order, s_start, s_nb = self._sub
            if s_nb.shape[0] < nb.shape[0]:
                s_nb = np.zeros(nb.shape[0], nb.dtype)
                self._sub = (s_order, s_start, s_nb)
            na = int(sub_lists(order, start, nb, self._active_mask, s_order, s_start, s_nb))
            order, start, nb = s_order[:na], s_start[:na + 1], s_nb
            self._stamp += 1
            nn = int(needed_particles(order, start, nb, self.rate_subset, self._stamp, self._need_mark,
                                      self._need_idx))
            needed = self._need_idx[:nn]
        self._last_lists = (order, start, nb)
        if self.density == "summation":     # an isolated particle's own term depends on its h
            density_summation(nl.order, nl.start, nl.nb, p.x, p.m, p.h, p.dim, p.rho)
        if needed is not None:
            _eos_skip(needed, needed[:0], p.rho, p.u, p.mat, self.kind, self.par, p.P, p.cs,
                      self._rho_e, self._u_e)
        elif self.skip_isolated:
            _eos_skip(self._act[2], self._act[3], p.rho, p.u, p.mat, self.kind, self.par, p.P, p.cs,
                      self._rho_e, self._u_e)
        else:
            eos_all(p.rho, p.u, p.mat, self.kind, self.par, p.P, p.cs)
        if self.skip_isolated:
            zero_rates(self._act[3], p.drho, p.dv, p.du, self.maxmu, p.gradv if self.solid else p.gradv[:0])
        if self.solid:
            _sigma_from_p_s(p.P, p.S, p.sigma_eff)
        for mod in self.modules:
            mod.prepare(p, t)
        if self._rho_floor is not None:
            self.n_free = int(_free_thin_particles(p.rho, self._rho_exempt, p.P,
                                                   p.sigma_eff if self.solid else p.sigma_eff[:0],
                                                   p.R if self.artificial_stress else p.R[:0]))
        quiet = None
        if self._quiet is not None:
            _quiet_flags(p.sigma_eff, self._quiet)
            quiet = self._quiet
        if self.av_reconstruction:      # every particle's gradient: the pairs read both ends
            velocity_gradient(full_order, full_start, nl.nb, p.x, p.v, p.m, p.rho, p.h, p.dim, self._gradr)
        if self._dissipation:
            self._pair(order, start, nb, p.x, p.v, p.m, p.rho, p.P, p.cs, p.h, p.sigma_eff, p.R, self.dp,
                       self.alpha, self.beta, p.drho, p.dv, p.du, p.gradv, self.maxmu, p.u, self._gradr,
                       self.alpha_u, self._mbuf, self._pbuf, quiet)
        else:
            self._pair(order, start, nb, p.x, p.v, p.m, p.rho, p.P, p.cs, p.h, p.sigma_eff, p.R, self.dp,
                       self.alpha, self.beta, p.drho, p.dv, p.du, p.gradv, self.maxmu, mbuf=self._mbuf,
                       pbuf=self._pbuf, quiet=quiet)
        if self.h_mode == "evolve":
            _dh_evolve(p.h, p.rho, p.drho, p.dim, p.dh)
        else:
            p.dh[:] = 0.0
        if self._rho_floor is not None:
            _hold_density_floor(p.rho, p.drho, p.dh, self._rho_floor, self._rho_exempt)
        for mod in self.modules:
            mod.rates(p, t)
        if self.fixed_idx.size:
            _zero_rows(p.dv, self.fixed_idx)
        self.n_evaluations += 1
        if _first_bad_array(self._views()[3]) >= 0:
            self._check(self._checked_after_eval, t)

    def _list_h(self):
        """The h the neighbour list is built with: p.h, or with ``small_h_reach`` the h of the
        particles below half the largest h raised by that fraction (sph.core.neighbours,
        NeighbourList.update: a list so built stays valid for a longer displacement of them)."""
        if self.small_h_reach <= 0:
            return self.p.h
        _raise_small_h(self.p.h, self.small_h_reach, self._h_list)
        return self._h_list

    def timestep(self) -> float:
        """dt (s) from the current rates (call after :meth:`evaluate`)."""
        p = self.p
        dtc, dta, dtr = _dt_limits(p.h, p.cs, self.maxmu, p.dv, p.rho, p.drho, self.alpha, self.beta,
                                   self._rho_exempt)
        parts = {"courant": self.courant * dtc, "acceleration": self.accel_courant * dta,
                 "density": self.density_courant * dtr, "dt_max": self.dt_max}
        for mod, name in self._dt_names:
            parts[name] = float(mod.max_dt(p))
        self.dt_parts = parts
        return min(parts.values())

    def particle_timesteps(self, out: np.ndarray | None = None, idx: np.ndarray | None = None) -> np.ndarray:
        """(N,) s: every particle's own step from the current rates, by the three limits of
        :meth:`timestep` (the modules' limits are global); their minimum is those limits' part of it.
        ``out``: an (N,) float64 array to fill (nothing allocated); ``idx``: only these particles."""
        p = self.p
        out = np.empty(p.n) if out is None else out
        _particle_dt(p.h, p.cs, self.maxmu, p.dv, p.rho, p.drho, self.alpha, self.beta, self._rho_exempt,
                     self.courant, self.accel_courant, self.density_courant, out, idx)
        return out

    def invalidate(self) -> None:
        """The state was changed from outside: re-evaluate and rebuild neighbours next step.

        Call it after any change of the particles' state between steps (a restart, a module or
        script that resets fields, new clamped particles, ...); with scheme="leapfrog" the rates
        of the last evaluation would otherwise be reused for the first half kick."""
        self.fresh = False
        self.nl.invalidate()

    # --------------------------------------------------------------------------- stepping
    def _update(self, a):
        ys, y0s, rates = self._views()[:3]
        _axpy_all(ys, y0s, rates, a)
        self._after_update()

    def _after_update(self):
        """The rules that follow every update of the evolved fields: density floor, h from rho."""
        if self._rho_floor is not None:
            _clamp_density_floor(self.p.rho, self._rho_floor)
        if self.h_mode == "density":
            _h_from_density(self.p.h, self.p.m, self.p.rho, self.eta_h, self.p.dim)

    def step(self, t: float, t_end: float = math.inf) -> float:
        """Advance the particles by one step from time t (s); return the dt taken (s)."""
        prev = numba.get_num_threads()
        change = self.threads is not None and prev != self.threads
        if change:
            numba.set_num_threads(self.threads)
        try:
            return self._step(t, t_end)
        finally:
            if change:
                numba.set_num_threads(prev)

    def _step(self, t, t_end):
        p = self.p
        if self._blocks is not None:
            dt = self._blocks.step(t, t_end)
            self.fresh = False
            self.last_dt = dt
            return dt
        if not self.fresh:
            self.evaluate(t)
        dt = self.timestep()
        if not (dt > 0 and math.isfinite(dt)):
            raise NonFiniteError(-1, f"time step ({self.dt_parts})", t)
        if t + dt > t_end:
            dt = t_end - t
        elif t + 1.5 * dt > t_end:     # avoid a tiny last step
            dt = 0.5 * (t_end - t)
        ys, y0s, rates = self._views()[:3]
        if self.scheme == "midpoint":
            _copy_all(y0s, ys)
            self._update(0.5 * dt)                 # predictor to t + dt/2
            self.evaluate(t + 0.5 * dt)
            self._update(dt)                       # corrector
        else:
            _leapfrog_drift(ys, y0s, rates, dt)    # y0s <- y_half, v_half; x1; predicted y1*
            if self._rho_floor is not None:
                _clamp_density_floor(p.rho, self._rho_floor)
            if self.h_mode == "density":
                _h_from_density(p.h, p.m, p.rho, self.eta_h, p.dim)
            self.evaluate(t + dt)                  # f1 at (x1, y1*)
            _axpy_all(*self._v[5], 0.5 * dt)       # y1 = y_half + dt/2 f1 (every field but x)
            if self._rho_floor is not None:
                _clamp_density_floor(p.rho, self._rho_floor)
            if self.h_mode == "density":
                _h_from_density(p.h, p.m, p.rho, self.eta_h, p.dim)
        # leapfrog: f1 serves as the next step's f0 unless the state is changed below
        clipped = self.end_of_step(t + dt, dt)
        self.fresh = self.scheme == "leapfrog" and not clipped
        self.last_dt = dt
        return dt

    def end_of_step(self, t: float, dt: float) -> bool:
        """What follows a completed step at time t (s) of length dt (s): the clip of h, the
        modules' ``finish_step`` projections and the check of the evolved fields.  Returns whether
        the clip changed some h."""
        p = self.p
        clipped = False
        if self.h_min > 0 or self.h_max < math.inf:
            clipped = bool(_clip(p.h, self.h_min, self.h_max))
        for mod in self.modules:
            mod.finish_step(p, t, dt)
        if _first_bad_array(self._v[4]) >= 0:
            self.check_finite(t)
        return clipped

    def check_finite(self, t: float) -> None:
        """Raise NonFiniteError for the first non-finite evolved value."""
        self._check(self._checked_after_step, t)

    def _check(self, names, t):
        p = self.p
        for f in names:
            a = getattr(p, f)
            flat = _flat(a)
            if not _all_finite(flat):
                ncomp = int(np.prod(a.shape[1:])) if a.ndim > 1 else 1
                i = int(first_nonfinite(flat, ncomp))
                raise NonFiniteError(i, f, t, a[i].tolist() if a.ndim > 1 else float(a[i]))
