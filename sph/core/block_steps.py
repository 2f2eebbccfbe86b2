"""Individual (block) time steps: the midpoint rule with a power-of-two step per particle.

Why.  In a strength-regime impact the projectile's particles are ~10x smaller than the target's
and hold the global step for the whole run, 20-40x below the target's own Courant step
(``benchmarks/results/sph_speed.md``).  Here each particle takes its own step and only the
particles at an event are evaluated.

Bins.  A block starts with every particle synchronised at time t and lasts Delta_top; particle i
takes steps Delta_i = Delta_top / 2^k_i (bin k_i >= 0).  Times inside the block are integer
ticks, Delta_top = 2^41 ticks, so the bins' events nest exactly.  Particle i's step from t0_i has
two events, like the global midpoint scheme (:mod:`sph.core.integrate`):

    start  (t0):            f0_i = f(y(t0))                       (also sets its bin)
    middle (t0 + Delta/2):  y_i = y0_i + Delta/2 f0_i,  fh_i = f(y(t0 + Delta/2))
    end    (t0 + Delta):    y1_i = y0_i + Delta fh_i, then the modules' projections

and the end is the next step's start.  At an event time T the particles at an event are
evaluated: the gather pair loop over their lists only, the EOS of them and of their list
neighbours, the modules' rates of them (``Integrator.rate_subset``; the modules' prepare runs on
every particle); every other particle j is predicted along its
current slope, y_j = y0_j + (T - t0_j) f_j with f_j = f0_j before its middle and fh_j after it
(second order at its own events, exact at its end), so the active particles see their
neighbours at the event time.

Bin of a particle at its start (Saitoh & Makino 2009, ApJ 697, L99, for the limiter):

    k_i = the smallest k with Delta_top / 2^k <= dt_i   (dt_i: its own limits, see below)
    k_i >= k_prev - 1                                   (the step grows at most 2x per step)
    k_i >= max_j k_j - 1 over j with r_ij < h_i + h_j    (limiter: at most 2x a neighbour's step)
    T a multiple of 2^-k_i Delta_top                      (the bins nest)

dt_i is the minimum of the integrator's three limits of particle i (Courant with its own
max |mu_ij|, acceleration, density: ``_particle_dt``), of the per-particle limits of the modules
that give them (``particle_max_dt(p, out)``, e.g. the damage growth) and of the global limits of
those that do not, and of ``dt_max``.  Delta_top = dt_min 2^m with dt_min = min_i dt_i (the
global scheme's step) and m = min(levels - 1, floor(log2(max_i dt_i / dt_min))), clipped so that
the block lands on the requested end time like a global step.

Wake-up (Saitoh & Makino 2009).  A particle in a long step does not see a shock that reaches its
neighbours until its next event.  When a particle starts a step in bin k, each neighbour in a bin
below k - 2 (a step more than 4x longer) is woken: its step ends at the first time after the
event on the grid of bin k - 1 (unless it ends before that anyway), at its predicted state
y0 + (T - t0) f (first order over that one shortened step), and it starts a new step there, in a
bin the rules above allow.

Synchronisation.  Every particle's step ends at the block's end (the bins nest), so the
integrator's step is a block: outputs, checkpoints and the end rule fall on synchronised states,
and a restart from a checkpoint recomputes the bins (exact restarts, nothing per-particle stored).

With ``levels = 1`` every particle is in bin 0 and a block is one step of the global midpoint
scheme: the same arithmetic (y0 + dt/2 f0, y0 + dt fh; tick counts are powers of two, so the
fractions are exact) - bit for bit equal to scheme="midpoint" with the gather pair loop and
``small_h_reach = 0`` (``tests/sph/test_block_steps.py``; with the block scheme's default wider
lists for small particles, ``sph.core.integrate``, equal to round-off).  The modules' projections (von Mises return, damage cap) run
after every event at which some step ends, on every particle: an inactive particle's predicted
state is projected too, which changes only what its neighbours see, as its y0 is kept.
"""
from __future__ import annotations

import math

import numpy as np
from numba import njit

from sph.core.errors import NonFiniteError

__all__ = ["BlockStepper", "needed_particles", "sub_lists", "TICKS_PER_BLOCK", "MAX_BIN"]

#: ticks in a block (2^41: bins down to Delta_top / 2^40 keep integer events)
TICKS_PER_BLOCK = np.int64(1) << np.int64(41)
#: deepest bin (its half step is one tick)
MAX_BIN = 40

# roles of a particle at an event
_IDLE, _MIDDLE, _END, _WOKEN = 0, 1, 2, 3


@njit(cache=True)
def _roles(T, t0, length, phase, woken, role):
    """Each particle's role at event tick T (_IDLE, _MIDDLE, _END, _WOKEN).
    Returns (number at their middle, number whose step ends: end or woken)."""
    n_mid = 0
    n_end = 0
    for i in range(t0.shape[0]):
        d = T - t0[i]
        if phase[i] == 1 and d == length[i]:
            role[i] = _END
            n_end += 1
        elif woken[i] == T:
            role[i] = _WOKEN
            n_end += 1
        elif phase[i] == 0 and 2 * d == length[i]:
            role[i] = _MIDDLE
            n_mid += 1
        else:
            role[i] = _IDLE
    return n_mid, n_end


@njit(cache=True)
def _predict(ys, y0s, f0s, fhs, T, t0, phase, tick):
    """ys[q] = y0s[q] + ((T - t0_i) tick) f_i for every field, f = fhs past the particle's middle
    (phase 1), else f0s."""
    n = t0.shape[0]
    for q in range(len(ys)):
        y = ys[q]
        y0 = y0s[q]
        a0 = f0s[q]
        ah = fhs[q]
        nc = y.shape[0] // n
        for i in range(n):
            a = float(T - t0[i]) * tick
            base = i * nc
            if phase[i]:
                for c in range(nc):
                    y[base + c] = y0[base + c] + a * ah[base + c]
            else:
                for c in range(nc):
                    y[base + c] = y0[base + c] + a * a0[base + c]


@njit(cache=True)
def _store(ys, y0s, rates, f0s, fhs, role, phase, all_start):
    """After the evaluation: f0 <- rates and y0 <- y of the particles starting a step (role END or
    WOKEN, or every particle with ``all_start``), fh <- rates of those at their middle, whose
    phase becomes 1 (past the middle)."""
    n = role.shape[0]
    if not all_start:
        for i in range(n):
            if role[i] == _MIDDLE:
                phase[i] = 1
    for q in range(len(ys)):
        y = ys[q]
        y0 = y0s[q]
        r = rates[q]
        a0 = f0s[q]
        ah = fhs[q]
        nc = y.shape[0] // n
        for i in range(n):
            base = i * nc
            if all_start or role[i] >= _END:
                for c in range(nc):
                    a0[base + c] = r[base + c]
                    y0[base + c] = y[base + c]
            elif role[i] == _MIDDLE:
                for c in range(nc):
                    ah[base + c] = r[base + c]


@njit(cache=True)
def _mark_active(role, active, idx):
    """active_i = 1 for the particles evaluated at this event (middle, end, woken), their indices
    in idx[:n]; returns n."""
    n = 0
    for i in range(role.shape[0]):
        if role[i] != _IDLE:
            active[i] = 1
            idx[n] = i
            n += 1
        else:
            active[i] = 0
    return n


@njit(cache=True)
def _own_bins(T, dt_own, dt_top, role, all_start, bins, length, t0, phase, woken):
    """Bin of every particle starting a step at tick T from its own limit, the growth rule and
    the nesting rule (MAX_BIN + 1 where one beyond MAX_BIN would be needed)."""
    tick = dt_top / TICKS_PER_BLOCK
    for i in range(dt_own.shape[0]):
        if not (all_start or role[i] >= _END):
            continue
        k = 0
        while k <= MAX_BIN and (TICKS_PER_BLOCK >> k) * tick > dt_own[i]:
            k += 1
        if not all_start and k < bins[i] - 1:
            k = bins[i] - 1
        while k <= MAX_BIN and T % (TICKS_PER_BLOCK >> k) != 0:
            k += 1
        bins[i] = k
        if k <= MAX_BIN:
            length[i] = TICKS_PER_BLOCK >> k
        t0[i] = T
        phase[i] = 0
        woken[i] = 0


@njit(cache=True, inline="always")
def _within_support(x, h, i, j):
    """|x_i - x_j| < h_i + h_j: j is a neighbour of i (a list may hold more, sph.core.neighbours)."""
    r2 = 0.0
    for d in range(x.shape[1]):
        r2 += (x[i, d] - x[j, d]) ** 2
    s = h[i] + h[j]
    return r2 < s * s


@njit(cache=True)
def _limit_bins(order, start, nb, x, h, T, role, all_start, bins, length):
    """Limiter over the neighbours of the particles starting a step: k_i >= max_j k_j - 1 (the
    nesting rule holds for any deeper bin).  Returns the number of bins changed."""
    changed = 0
    for kk in range(order.shape[0]):
        i = order[kk]
        if not (all_start or role[i] >= _END):
            continue
        need = bins[i]
        for idx in range(start[kk], start[kk + 1]):
            j = nb[idx]
            if bins[j] - 1 > need and _within_support(x, h, i, j):
                need = bins[j] - 1
        if need > bins[i]:
            bins[i] = need
            if need <= MAX_BIN:
                length[i] = TICKS_PER_BLOCK >> need
            changed += 1
    return changed


@njit(cache=True)
def _wake(order, start, nb, x, h, T, role, bins, t0, length, woken):
    """Neighbours j of a particle i starting a step at tick T whose bin is more than 2 above k_i
    (a step more than 4x longer) are woken: their step ends at the first tick after T on the grid
    of bin k_i - 1 (so that they can start a step there in a bin the limiter allows), unless it
    ends before that anyway.  Returns how many were marked."""
    n = 0
    for kk in range(order.shape[0]):
        i = order[kk]
        if role[i] < _END:
            continue
        for idx in range(start[kk], start[kk + 1]):
            j = nb[idx]
            if role[j] < _END and bins[j] < bins[i] - 2 and _within_support(x, h, i, j):
                g = TICKS_PER_BLOCK >> (bins[i] - 1)
                at = (T // g + 1) * g
                if at < t0[j] + length[j] and (woken[j] == 0 or at < woken[j]):
                    woken[j] = at
                    n += 1
    return n


@njit(cache=True)
def _next_event(t0, length, phase, woken):
    """The next event tick: the earliest middle or end of any particle's step or wake-up."""
    nxt = TICKS_PER_BLOCK
    for i in range(t0.shape[0]):
        e = t0[i] + (length[i] // 2 if phase[i] == 0 else length[i])
        if woken[i] > 0 and woken[i] < e:
            e = woken[i]
        if e < nxt:
            nxt = e
    return nxt


@njit(cache=True)
def sub_lists(order, start, nb, active, s_order, s_start, s_nb):
    """The CSR lists (order, start, nb) of the particles with active_i = 1, copied into s_order,
    s_start, s_nb (capacity: the full lists'); returns their number."""
    n = 0
    e = 0
    for k in range(order.shape[0]):
        i = order[k]
        if active[i]:
            s_order[n] = i
            s_start[n] = e
            for idx in range(start[k], start[k + 1]):
                s_nb[e] = nb[idx]
                e += 1
            n += 1
    s_start[n] = e
    return n


@njit(cache=True)
def needed_particles(order, start, nb, idx, stamp, mark, out):
    """The particles idx and every entry of the lists (order, start, nb) once, into out[:n]
    (mark_i = stamp once taken; stamp is new for every call); returns n."""
    n = 0
    for q in range(idx.shape[0]):
        i = idx[q]
        if mark[i] != stamp:
            mark[i] = stamp
            out[n] = i
            n += 1
    for kk in range(order.shape[0]):
        for e in range(start[kk], start[kk + 1]):
            j = nb[e]
            if mark[j] != stamp:
                mark[j] = stamp
                out[n] = j
                n += 1
    return n


class BlockStepper:
    """The block scheme of one :class:`sph.core.integrate.Integrator` (scheme="block").

    ``levels`` : bins of the top step at a block's start (1 = the global midpoint scheme).
    Counters: ``n_blocks``, ``n_events``, ``particle_evaluations`` (sum over evaluations of the
    particles evaluated), ``n_woken``, ``deepest_bin`` (of the last block).
    """

    def __init__(self, integrator, levels: int):
        p = integrator.p
        n = p.n
        self.integ = integrator
        self.levels = int(levels)
        self.t0 = np.zeros(n, np.int64)
        self.length = np.zeros(n, np.int64)
        self.bins = np.zeros(n, np.int64)
        self.phase = np.zeros(n, np.uint8)
        self.woken = np.zeros(n, np.int64)    # tick of a wake-up (0: none)
        self.role = np.zeros(n, np.uint8)
        self.dt_own = np.zeros(n)
        self._lim = np.zeros(n)
        self.active = integrator._active_mask
        self._idx = np.zeros(n, np.int64)
        self._f0 = {r: np.empty_like(getattr(p, r)) for _, r in integrator.evolved}
        self._fh = {r: np.empty_like(getattr(p, r)) for _, r in integrator.evolved}
        self._key = None
        self.n_blocks = 0
        self.n_events = 0
        self.particle_evaluations = 0
        self.n_woken = 0
        self.deepest_bin = 0

    def _slopes(self):
        integ = self.integ
        ys, y0s, rates = integ._views()[:3]
        key = integ._view_key
        if key != self._key:
            self._s = (tuple(self._f0[r].reshape(-1) for _, r in integ.evolved),
                       tuple(self._fh[r].reshape(-1) for _, r in integ.evolved))
            self._key = key
        return ys, y0s, rates, self._s[0], self._s[1]

    def own_timesteps(self, idx=None) -> np.ndarray:
        """dt_i (s) from the current rates of every particle (or of idx): the integrator's three
        limits, the modules' per-particle limits (their global ones where they have none), dt_max."""
        integ = self.integ
        p = integ.p
        out = integ.particle_timesteps(self.dt_own, idx)
        cap = integ.dt_max
        for mod, _ in integ._dt_names:
            if hasattr(mod, "particle_max_dt"):
                mod.particle_max_dt(p, self._lim)
                np.minimum(out, self._lim, out=out)
            else:
                cap = min(cap, float(mod.max_dt(p)))
        if cap < math.inf:
            np.minimum(out, cap, out=out)
        return out

    def _evaluate(self, t, all_active):
        """Evaluate every particle, or those with a role at this event; returns those evaluated
        (None: all)."""
        integ = self.integ
        if all_active:
            subset = None
            self.particle_evaluations += self.active.shape[0]
        else:
            subset = self._idx[:int(_mark_active(self.role, self.active, self._idx))]
            self.particle_evaluations += subset.shape[0]
        integ.rate_subset = subset
        integ.evaluate(t)
        integ.rate_subset = None
        return subset

    def step(self, t: float, t_end: float) -> float:
        """One block from the synchronised time t (s); returns its length Delta_top (s)."""
        integ = self.integ
        p = integ.p
        ys, y0s, rates, f0s, fhs = self._slopes()
        # block start: every particle starts a step
        self._evaluate(t, True)
        dt_min = integ.timestep()
        if not (dt_min > 0 and math.isfinite(dt_min)):
            raise NonFiniteError(-1, f"time step ({integ.dt_parts})", t)
        own = self.own_timesteps()
        m = 0
        top = float(own.max())
        while m < self.levels - 1 and dt_min * 2.0 ** (m + 1) <= top:
            m += 1
        dt_top = dt_min * 2.0 ** m
        if t + dt_top > t_end:
            dt_top = t_end - t
        elif t + 1.5 * dt_top > t_end:
            dt_top = 0.5 * (t_end - t)
        # the block in steps of its smallest own step: what cadences counted in steps follow
        integ.last_substeps = max(1, int(dt_top / dt_min))
        tick = dt_top / float(TICKS_PER_BLOCK)
        _store(ys, y0s, rates, f0s, fhs, self.role, self.phase, True)
        T = np.int64(0)
        self.woken[:] = 0
        _own_bins(T, own, dt_top, self.role, True, self.bins, self.length, self.t0, self.phase, self.woken)
        order, start, nb = integ._last_lists
        for _ in range(self.levels + 1):
            if not _limit_bins(order, start, nb, p.x, p.h, T, self.role, True, self.bins, self.length):
                break
        self.deepest_bin = self._check_depth(t)
        self.n_blocks += 1
        while True:
            T = _next_event(self.t0, self.length, self.phase, self.woken)
            n_mid, n_end = _roles(T, self.t0, self.length, self.phase, self.woken, self.role)
            _predict(ys, y0s, f0s, fhs, T, self.t0, self.phase, tick)
            integ._after_update()
            t_ev = t + dt_top if T == TICKS_PER_BLOCK else t + float(T) * tick
            self.n_events += 1
            if n_end:
                integ.end_of_step(t_ev, float(T) * tick)
            if T == TICKS_PER_BLOCK:
                break
            subset = self._evaluate(t_ev, False)
            _store(ys, y0s, rates, f0s, fhs, self.role, self.phase, False)
            if n_end:
                own = self.own_timesteps(subset)
                _own_bins(T, own, dt_top, self.role, False, self.bins, self.length, self.t0, self.phase, self.woken)
                order, start, nb = integ._last_lists
                _limit_bins(order, start, nb, p.x, p.h, T, self.role, False, self.bins, self.length)
                self.deepest_bin = max(self.deepest_bin, self._check_depth(t_ev))
                self.n_woken += int(_wake(order, start, nb, p.x, p.h, T, self.role, self.bins, self.t0, self.length, self.woken))
        return dt_top

    def _check_depth(self, t) -> int:
        """The deepest bin now; an error if a particle needed one beyond MAX_BIN."""
        deepest = int(self.bins.max())
        if deepest > MAX_BIN:
            raise NonFiniteError(-1, f"time step (a particle's own step fell below 2^-{MAX_BIN} of the block's)", t)
        return deepest
