"""Outcomes of collisions between size bins: threshold, largest remnant, fragments (CGS).

Conventions
-----------
* Specific impact energy Q = m_p v^2 / (2 M_t) (erg/g), the paper's definition, with M_t the
  target (the more massive body) and m_p the projectile.
* The threshold Q_D*(R_t) comes from a *strength law*: any object with ``qdstar(radius_cm) ->
  erg/g`` and ``s`` (the slope of Eq. 8), e.g. ``qdstar.published_law("basalt", "5km/s")``
  (Eq. 6, radius R = D/2), a fitted law read from FIT.nc (``evolution.io.load_fit_law``), or
  ``PowerLawStrength`` (Q_D* = Q1 (D/D1)^exponent as a function of *diameter*).
* Largest remnant (fraction f = M_lr / M_t of the target mass) as a function of x = Q / Q_D*:

  - cratering, x <= 1:           f = 1 - x / 2   (ejected mass Q M_t / (2 Q_D*): proportional to
    the impact energy, equal to M_t / 2 at the threshold);
  - disruption, 1 < x <= x_sc:   f = 0.5 - s (x - 1)          Benz & Asphaug (1999) Eq. 8;
  - super-catastrophic, x > x_sc: f = 0.1 (x / x_sc)^(-3/2),   x_sc = 1 + 0.4 / s, the power law of
    Leinhardt & Stewart (2012, ApJ 745, 79, their Eq. 44) attached where Eq. 8 reaches f = 0.1,
    so f is continuous everywhere (for s = 0.5, x_sc = 1.8 as in Leinhardt & Stewart).

* Fragments: all mass not in the largest remnant -- the target's ejecta (1 - f) M_t and the
  whole projectile m_p (shattered) -- is spread as a power law dN/dD ~ D^-q (q < 4, default 3.5)
  below the largest-fragment diameter D_f, the diameter of mass
  m_f = min(M_lr, eta (M_t (1 - f) + m_p)), eta = 0.5 by default.  The fraction of fragment mass
  below D is then (D / D_f)^(4 - q).  Each bin receives the fragment mass between its edges (as
  bodies of the bin-centre mass); the mass below the lowest edge goes to an explicit **sink**.
  Target ejecta stay in the target's population, the projectile's fragments in the projectile's.
* The largest remnant is split between the two bin centres that bracket M_lr, conserving both
  its number (1) and its mass exactly; a remnant lighter than the lowest edge goes to the sink.

All outcome choices depend only on x and m_p / M_t, so with a size-independent Q_D* the
fragmentation is self-similar (the Dohnanyi case).
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

__all__ = [
    "PowerLawStrength",
    "remnant_fraction",
    "fragment_fractions",
    "supercatastrophic_onset",
    "CollisionTensor",
    "collision_tensor",
    "fold_tail",
]


@dataclass(frozen=True)
class PowerLawStrength:
    """Q_D*(D) = Q1 (D / D1)^exponent (erg/g), D the target *diameter* in cm.

    ``exponent`` is the s of O'Brien & Greenberg (2003): Q_D* ~ D^s.  ``s`` here (as in
    ``qdstar.ThresholdLaw``) is the slope of the largest-remnant relation, Eq. 8.
    """

    Q1: float
    exponent: float = 0.0
    D1: float = 1.0e5
    s: float = 0.5
    material: str = "power-law"

    def __post_init__(self):
        for name in ("Q1", "D1", "s"):
            v = getattr(self, name)
            if not (np.isfinite(v) and v > 0):
                raise ValueError(f"{name}={v!r} must be a positive finite number")
        if not np.isfinite(self.exponent):
            raise ValueError(f"exponent={self.exponent!r} must be finite")

    def qdstar(self, radius):
        """Q_D* (erg/g) for target radius ``radius`` (cm)."""
        r = np.asarray(radius, dtype=float)
        if np.any(~np.isfinite(r)) or np.any(r <= 0):
            raise ValueError(f"radius={radius!r} must be positive and finite (cm)")
        return self.Q1 * (2.0 * r / self.D1) ** self.exponent


def supercatastrophic_onset(s: float) -> float:
    """x_sc = 1 + 0.4 / s: Q/Q_D* at which Eq. 8 gives f = 0.1 and the super-catastrophic law starts."""
    return 1.0 + 0.4 / s


def remnant_fraction(x, s: float):
    """Largest-remnant mass fraction f(x) and ejected fraction e = 1 - f, x = Q / Q_D* >= 0.

    Returns ``(f, e)`` as arrays; e is computed directly (no cancellation for small x).
    See the module docstring for the three regimes.
    """
    x = np.asarray(x, dtype=float)
    if np.any(~np.isfinite(x)) or np.any(x < 0):
        raise ValueError("x = Q/Q_D* must be finite and >= 0")
    if not (np.isfinite(s) and s > 0):
        raise ValueError(f"s={s!r} (slope of Eq. 8) must be positive")
    xsc = supercatastrophic_onset(s)
    e = np.where(x <= 1.0, 0.5 * x, 0.5 + s * (x - 1.0))
    f_sc = 0.1 * (np.maximum(x, xsc) / xsc) ** -1.5
    e = np.where(x > xsc, 1.0 - f_sc, e)
    f = np.where(x > xsc, f_sc, 1.0 - e)
    return f, e


def fragment_fractions(edges, d_f, q: float):
    """Fractions of fragment mass per bin for fragments dN/dD ~ D^-q below ``d_f``.

    Parameters
    ----------
    edges : (n + 1,) bin edges in diameter (cm).
    d_f : (m,) largest-fragment diameters (cm).
    q : differential slope of the fragments (q < 4 so the mass converges at small sizes).

    Returns
    -------
    g : (m, n) fraction of the fragment mass in each bin;  sink : (m,) fraction below edges[0].
    ``g.sum(1) + sink == 1`` to rounding when d_f <= edges[-1].
    """
    if not (np.isfinite(q) and q < 4.0):
        raise ValueError(f"q={q!r} (fragment slope) must be < 4")
    edges = np.asarray(edges, dtype=float)
    d_f = np.atleast_1d(np.asarray(d_f, dtype=float))
    if np.any(~(d_f > 0)):
        raise ValueError("largest-fragment diameters must be positive")
    u = np.minimum(edges[None, :] / d_f[:, None], 1.0) ** (4.0 - q)
    return np.diff(u, axis=1), u[:, 0]


@dataclass
class CollisionTensor:
    """Precomputed collision kernel over the flattened bins (index = population * n + bin).

    ``Ts[l, j, k]``: symmetrised rate tensor, dN_k/dt = sum_{l,j} Ts[l,j,k] N_l N_j (s^-1);
    ``Ss[l, j]``: the same for the sink mass (g s^-1 per unit N_l N_j);
    ``k0, k1``: the non-zero range of ``Ts[l, j, :]``;
    ``st_*``: collisions handled stochastically (target, projectile, coefficient C (s^-1),
    yield per collision (bodies per bin), sink mass per collision (g)).
    """

    Ts: np.ndarray
    Ss: np.ndarray
    k0: np.ndarray
    k1: np.ndarray
    st_target: np.ndarray
    st_projectile: np.ndarray
    st_coeff: np.ndarray
    st_yield: np.ndarray
    st_sink: np.ndarray


def collision_tensor(edges, masses, rho, qstar, lr_slope, coeff, velocity, q_frag=3.5, eta=0.5,
                     stochastic_from=None) -> CollisionTensor:
    """Build the collision kernel for P populations on one diameter grid.

    Parameters
    ----------
    edges : (n + 1,) diameter edges (cm), shared by all populations.
    masses : (P, n) bin-centre masses (g).
    rho : (P,) densities (g/cm^3).
    qstar : (P, n) Q_D* of each bin as a target (erg/g).
    lr_slope : (P,) slope s of Eq. 8 for each population as a target.
    coeff : (P, P, n, n) collision coefficients C (s^-1 per pair), from
        ``rates.collision_coefficients`` (diagonal blocks with the factor 1/2 on their diagonal).
    velocity : (P, P) impact speeds (cm/s).
    q_frag, eta : fragment slope and largest-fragment factor (module docstring).
    stochastic_from : bin index (per population) from which catastrophic break-ups (Q >= Q_D*) of
        targets are taken out of the deterministic kernel and returned as ``st_*`` (None: none).
    """
    masses = np.asarray(masses, dtype=float)
    P, n = masses.shape
    nb = P * n
    if not (np.isfinite(eta) and 0 < eta <= 1):
        raise ValueError(f"eta={eta!r} must lie in (0, 1]")
    m = masses.ravel()
    pop = np.repeat(np.arange(P), n)
    ibin = np.tile(np.arange(n), P)
    # ordered pairs (I target, J projectile): the heavier body is the target (ties: lower index)
    I, J = np.meshgrid(np.arange(nb), np.arange(nb), indexing="ij")
    sel = (m[I] > m[J]) | ((m[I] == m[J]) & (I <= J))
    I, J = I[sel], J[sel]
    a, b = pop[I], pop[J]
    C = coeff[a, b, ibin[I], ibin[J]]
    v = np.asarray(velocity, dtype=float)[a, b]
    mt, mp = m[I], m[J]
    x = mp * v**2 / (2.0 * mt) / np.asarray(qstar, dtype=float).ravel()[I]
    f = np.empty_like(x)
    e = np.empty_like(x)
    for pa in range(P):
        w = a == pa
        f[w], e[w] = remnant_fraction(x[w], float(np.asarray(lr_slope)[pa]))
    npair = I.size
    Y = np.zeros((npair, nb))
    sink = np.zeros(npair)
    rows = np.arange(npair)
    np.add.at(Y, (rows, I), -1.0)
    np.add.at(Y, (rows, J), -1.0)

    # largest remnant: split between the bracketing bin centres of the target population.
    # (a) remnant inside the target's own bin interval [m_{I-1}, m_I]: bin I keeps a fraction
    #     1 - w of the body and bin I-1 gains w = e m_I / (m_I - m_{I-1}); written as the net
    #     change so that tiny cratering losses (e ~ 1e-16) are not lost to rounding.
    Mlr = f * mt
    jeq = (J == I).astype(float)
    for pa in range(P):
        w = np.nonzero(a == pa)[0]
        if w.size == 0:
            continue
        mm = masses[pa]
        off = pa * n
        it = ibin[I[w]]
        m_prev = np.where(it > 0, mm[np.maximum(it - 1, 0)], 0.0)
        own = e[w] * mt[w] <= mt[w] - m_prev
        wo = w[own & (it > 0)]
        w_own = e[wo] * mt[wo] / (mt[wo] - m_prev[own & (it > 0)])
        np.add.at(Y, (wo, I[wo] - 1), w_own)
        Y[wo, I[wo]] = -w_own - jeq[wo]
        w0 = w[own & (it == 0)]
        Y[w0, I[w0]] = -e[w0] - jeq[w0]
        # (b) remnant in a lower bin interval
        w = w[~own]
        k = np.searchsorted(mm, Mlr[w], side="right") - 1
        m_lo_edge = rho[pa] * np.pi / 6.0 * edges[0] ** 3
        below = k < 0
        ws = w[below]
        in0 = Mlr[ws] >= m_lo_edge
        Y[ws[in0], off] += Mlr[ws[in0]] / mm[0]
        sink[ws[~in0]] += Mlr[ws[~in0]]
        wm, km = w[~below], np.minimum(k[~below], n - 2)
        dm = mm[km + 1] - mm[km]
        gap = (mm[km + 1] - mt[wm]) + e[wm] * mt[wm]     # m_{k+1} - M_lr, exact if bin k+1 is I
        w_lo = gap / dm
        np.add.at(Y, (wm, off + km), w_lo)
        np.add.at(Y, (wm, off + km + 1), 1.0 - w_lo)

    # fragments
    ejecta = e * mt
    m_f = np.minimum(Mlr, eta * (ejecta + mp))
    for pa in range(P):
        off = pa * n
        mm = masses[pa]
        for who, amount, cap in (("t", ejecta, m_f), ("p", mp, np.minimum(m_f, mp))):
            w = np.nonzero((a if who == "t" else b) == pa)[0]
            if w.size == 0:
                continue
            d_f = (6.0 * cap[w] / (np.pi * rho[pa])) ** (1.0 / 3.0)
            g, gs = fragment_fractions(edges, d_f, q_frag)
            Y[w, off:off + n] += amount[w, None] * g / mm[None, :]
            sink[w] += amount[w] * gs

    stoch = np.zeros(npair, dtype=bool)
    if stochastic_from is not None:
        stoch = (ibin[I] >= int(stochastic_from)) & (x > 1.0)
    T = np.zeros((nb, nb, nb))
    S = np.zeros((nb, nb))
    d = ~stoch
    T[I[d], J[d], :] = C[d, None] * Y[d]
    S[I[d], J[d]] = C[d] * sink[d]
    Ts = 0.5 * (T + T.transpose(1, 0, 2))
    Ss = 0.5 * (S + S.T)
    k0, k1 = _k_range(Ts)
    return CollisionTensor(
        Ts=np.ascontiguousarray(Ts), Ss=np.ascontiguousarray(Ss), k0=k0, k1=k1,
        st_target=I[stoch].astype(np.int64), st_projectile=J[stoch].astype(np.int64),
        st_coeff=C[stoch].copy(), st_yield=np.ascontiguousarray(Y[stoch]), st_sink=sink[stoch].copy(),
    )


def _k_range(Ts):
    nb = Ts.shape[0]
    nz = Ts != 0.0
    anynz = nz.any(axis=2)
    k0 = np.where(anynz, nz.argmax(axis=2), 0).astype(np.int64)
    k1 = np.where(anynz, nb - nz[:, :, ::-1].argmax(axis=2), 0).astype(np.int64)
    return k0, k1


def fold_tail(tensor: CollisionTensor, n_tail: int, alpha, ghost_masses) -> CollisionTensor:
    """Fold a power-law *tail* of ghost bins below the grid into the kernel (one population).

    ``tensor`` was built on a grid extended by ``n_tail`` ghost bins below the real grid (indices
    0 .. n_tail-1).  The ghosts are not state variables: ghost bin g holds ``alpha[g] * N_0``
    bodies (N_0 the real smallest bin), i.e. a power law continuing the distribution below the grid.
    Ghosts act only as projectiles on real bins (real targets lose mass to them; the ghost
    collisions among themselves are off the grid and dropped).  Everything a collision puts into a
    ghost bin goes to the sink, and a consumed ghost projectile takes its own mass out of the sink
    again, so mass stays exactly conserved on the real grid.  This is a boundary condition that
    removes the "wave" of a sharp small-size cut-off (O'Brien & Greenberg 2003, Sect. 4).
    """
    if tensor.st_target.size:
        raise ValueError("a power-law tail cannot be combined with the stochastic mode")
    Ts, Ss = tensor.Ts, tensor.Ss
    g = int(n_tail)
    alpha = np.asarray(alpha, dtype=float)
    gm = np.asarray(ghost_masses, dtype=float)
    # ghost outputs (bodies in ghost bins) become sink mass
    S = Ss + Ts[:, :, :g] @ gm
    T = Ts[:, :, g:].copy()
    # one ghost partner: pair (ghost h, real j) -> (real 0, real j) with weight alpha_h
    A = np.tensordot(alpha, T[:g, g:, :], axes=(0, 0))          # (n, n): projectile j, output k
    As = alpha @ S[:g, g:]
    T = T[g:, g:, :]
    S = S[g:, g:].copy()
    T[0, :, :] += A
    T[:, 0, :] += A
    S[0, :] += As
    S[:, 0] += As
    k0, k1 = _k_range(T)
    return CollisionTensor(Ts=np.ascontiguousarray(T), Ss=np.ascontiguousarray(S), k0=k0, k1=k1,
                           st_target=tensor.st_target, st_projectile=tensor.st_projectile,
                           st_coeff=tensor.st_coeff, st_yield=tensor.st_yield, st_sink=tensor.st_sink)
