"""Outcome laws, fragment redistribution, exact mass bookkeeping of the collision kernel."""
import numpy as np
import pytest

import evolution as ev
from evolution.kernels import _rhs
from evolution.outcomes import fragment_fractions, remnant_fraction, supercatastrophic_onset
from evolution.rates import collision_coefficients


def test_remnant_fraction_regimes():
    s = 0.35
    x = np.array([0.0, 0.5, 1.0, 1.5, supercatastrophic_onset(s), 10.0])
    f, e = remnant_fraction(x, s)
    np.testing.assert_allclose(f + e, 1.0, rtol=0, atol=1e-15)
    assert f[0] == 1.0 and f[1] == pytest.approx(0.75)
    assert f[2] == pytest.approx(0.5, abs=1e-15)                  # Q = Q_D*: half the target
    assert f[3] == pytest.approx(0.5 - s * 0.5, rel=1e-14)         # Eq. 8
    assert f[4] == pytest.approx(0.1, rel=1e-12)
    assert f[5] == pytest.approx(0.1 * (10.0 / supercatastrophic_onset(s)) ** -1.5, rel=1e-12)
    # continuity at both joins
    for x0 in (1.0, supercatastrophic_onset(s)):
        fl, _ = remnant_fraction(x0 * (1 - 1e-9), s)
        fr, _ = remnant_fraction(x0 * (1 + 1e-9), s)
        assert abs(fl - fr) < 1e-8
    # tiny cratering: e computed without cancellation
    _, e_small = remnant_fraction(1e-20, s)
    assert e_small == pytest.approx(5e-21, rel=1e-14)
    with pytest.raises(ValueError, match="s="):
        remnant_fraction(1.0, -0.1)


def test_fragment_fractions_analytic():
    edges = 10.0 ** np.arange(0, 7.0)
    q = 3.5
    g, sink = fragment_fractions(edges, [3e4], q)
    np.testing.assert_allclose(g.sum() + sink, 1.0, rtol=1e-15)
    assert sink[0] == pytest.approx((1.0 / 3e4) ** (4 - q), rel=1e-13)
    assert g[0, 4] == pytest.approx(1.0 - (1e4 / 3e4) ** 0.5, rel=1e-13)
    assert np.all(g[0, 5:] == 0)
    with pytest.raises(ValueError, match="q="):
        fragment_fractions(edges, [1e3], 4.0)


def _small_model(**kw):
    g = ev.SizeGrid(1.0, 1e3, 10**0.2)
    D = g.centres
    law = ev.PowerLawStrength(Q1=1e7, exponent=0.0, D1=1.0, s=0.5)
    rng = np.random.default_rng(1)
    N0 = rng.uniform(1, 10, g.n) * (D / D[-1]) ** -2.5
    return ev.Cascade(g, [ev.Population("x", law, initial=N0, rho=2.7)], p_i=1e-20, velocity=5e5, **kw), N0


def test_kernel_conserves_mass_per_collision():
    model, _ = _small_model()
    T = model.tensor
    m = model.masses.ravel()
    net = T.Ts @ m + T.Ss
    scale = np.abs(T.Ts) @ m + np.abs(T.Ss)
    assert np.max(np.abs(net) / np.where(scale > 0, scale, 1.0)) < 1e-14


def test_rates_match_independent_pairwise_sum():
    """Tensor rates against a direct loop over colliding pairs with the documented outcome rules."""
    model, N0 = _small_model()
    g = model.grid
    D, nb, m = g.centres, g.n, model.masses.ravel()
    T = model.tensor
    y = model.initial_state()
    Jt = np.zeros((nb + 3, nb + 3))
    F = np.zeros(nb + 3)
    _rhs(T.Ts, T.Ss, T.k0, T.k1, np.zeros(nb), m, np.zeros(nb), y, nb, Jt, F, True)
    C = collision_coefficients(D / 2, m, D / 2, m, 1e-20, 5e5, same_population=True)
    Fn = np.zeros(nb)
    sink = 0.0
    for i in range(nb):
        for j in range(i + 1):
            R = C[i, j] * y[i] * y[j]
            f, e = remnant_fraction(m[j] * 5e5**2 / (2 * m[i]) / 1e7, 0.5)
            Mlr = f * m[i]
            Y = np.zeros(nb)
            Y[i] -= 1
            Y[j] -= 1
            k = np.searchsorted(m, Mlr, "right") - 1
            if k < 0:
                if Mlr >= 2.7 * np.pi / 6 * g.edges[0] ** 3:
                    Y[0] += Mlr / m[0]
                else:
                    sink += R * Mlr
            elif k >= nb - 1:
                Y[-1] += Mlr / m[-1]
            else:
                wl = (m[k + 1] - Mlr) / (m[k + 1] - m[k])
                Y[k] += wl
                Y[k + 1] += 1 - wl
            mf = min(Mlr, 0.5 * (e * m[i] + m[j]))
            for amount, cap in ((e * m[i], mf), (m[j], min(mf, m[j]))):
                gg, gs = fragment_fractions(g.edges, [(6 * cap / (np.pi * 2.7)) ** (1 / 3)], 3.5)
                Y += amount * gg[0] / m
                sink += R * amount * gs[0]
            Fn += R * Y
    assert np.max(np.abs(F[:nb] - Fn)) / np.abs(Fn).max() < 1e-9
    assert F[nb] == pytest.approx(sink, rel=1e-9)
    # Jacobian against finite differences
    for l in (0, nb // 2, nb - 1):
        yp = y.copy()
        yp[l] *= 1 + 1e-6
        Fp = np.zeros(nb + 3)
        _rhs(T.Ts, T.Ss, T.k0, T.k1, np.zeros(nb), m, np.zeros(nb), yp, nb, np.zeros((nb + 3, nb + 3)), Fp, False)
        fd = (Fp[:nb] - F[:nb]) / (y[l] * 1e-6)
        assert np.max(np.abs(fd - Jt[l, :nb])) <= 1e-5 * np.abs(fd).max()


def test_tail_fold_conserves_mass_for_any_slope():
    """Ghost-bin tail (outcomes.fold_tail): every collision's yield conserves mass, before and after set_tail_slope."""
    model, _ = _small_model(tail_slope=3.3)
    m = model.masses.ravel()
    T0 = model.tensor
    for p in (3.3, 2.2, 3.9):
        model.set_tail_slope(p)
        T = model.tensor
        net = T.Ts @ m + T.Ss
        scale = np.abs(T.Ts) @ m + np.abs(T.Ss)
        assert np.max(np.abs(net) / np.where(scale > 0, scale, 1.0)) < 1e-14
    assert not np.array_equal(T.Ts, T0.Ts)            # the slope really changed the fold
    with pytest.raises(ValueError, match="tail_slope"):
        model.set_tail_slope(4.5)
    with pytest.raises(ValueError, match="no tail"):
        _small_model()[0].set_tail_slope(3.0)
