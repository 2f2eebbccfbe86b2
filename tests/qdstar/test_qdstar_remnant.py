"""Eq. 8, its slope fits, escape speed and the ejection-speed fits (Sections 4.2, 4.4)."""
import numpy as np
import pytest

from qdstar.remnant import (escape_speed, fit_ejection_speed, fit_slope, fit_slope_groups,
                            largest_remnant_fraction, q_ratio_for_fraction)


def test_eq8_values_and_clip():
    s = 0.5
    assert largest_remnant_fraction(1.0, s) == 0.5
    assert largest_remnant_fraction(1.4, s) == pytest.approx(0.3)
    assert largest_remnant_fraction(2.5, s) == 0.0        # super-catastrophic, clipped
    assert largest_remnant_fraction(0.0, 0.35) == pytest.approx(0.85)
    assert largest_remnant_fraction(0.0, 0.6) == 1.0       # 1.1 clipped to 1
    assert q_ratio_for_fraction(0.3, s) == pytest.approx(1.4)


def test_powerlaw_tail_continuous_value_and_slope():
    s, ft = 0.5, 0.1
    xt = 1 + (0.5 - ft) / s
    h = 1e-7
    left = largest_remnant_fraction(xt - h, s, "powerlaw", ft)
    right = largest_remnant_fraction(xt + h, s, "powerlaw", ft)
    assert left == pytest.approx(ft, abs=1e-6) and right == pytest.approx(ft, abs=1e-6)
    d_right = (largest_remnant_fraction(xt + 2 * h, s, "powerlaw", ft) - right) / h
    assert d_right == pytest.approx(-s, rel=1e-4)
    x = np.linspace(xt, 50, 200)
    f = largest_remnant_fraction(x, s, "powerlaw", ft)
    assert np.all(f > 0) and np.all(np.diff(f) < 0)


def test_fit_slope_exact_and_groups_unbiased():
    x = np.array([0.6, 1.0, 1.4, 0.7, 1.3])
    assert fit_slope(x, largest_remnant_fraction(x, 0.35))["s"] == pytest.approx(0.35, rel=1e-12)
    rng = np.random.default_rng(5)
    s, G = 0.5, 400
    qstar = 10 ** rng.uniform(5, 9, G)
    x = np.tile([0.6, 1.0, 1.4], G)
    Q = x * np.repeat(qstar, 3)
    groups = np.repeat(np.arange(G), 3)
    f = largest_remnant_fraction(x, s) + 0.05 * rng.standard_normal(3 * G)
    fit = fit_slope_groups(Q, f, groups)
    # unbiased: within 3 of its standard errors (sigma ~ 0.005 here)
    assert abs(fit["s"] - s) < 3 * fit["s_sigma"]
    assert 0.002 < fit["s_sigma"] < 0.01
    noiseless = fit_slope_groups(Q, largest_remnant_fraction(x, s), groups)
    assert noiseless["s"] == pytest.approx(s, rel=1e-10)


def test_escape_speed_earth():
    # Earth: M = 5.9722e27 g, mean radius 6.3710e8 cm -> 11.186 km/s (standard value)
    assert escape_speed(5.9722e27, 6.3710e8) == pytest.approx(11.186e5, rel=1e-3)


def test_fit_ejection_speed_noise_free():
    rng = np.random.default_rng(0)
    radii = np.repeat([3e4, 1e5, 1e6], 12)
    rho = 2.7
    mt = 4 / 3 * np.pi * radii**3 * rho
    f = rng.uniform(0.1, 0.9, radii.size)
    ve = escape_speed(mt, radii)
    v = (1.2 - 0.9 * f) * ve
    ds = fit_ejection_speed(radii, f, v, mt)
    ve_r = escape_speed(4 / 3 * np.pi * ds.radius.values**3 * rho, ds.radius.values)
    np.testing.assert_allclose(ds.v0.values, 1.2 * ve_r, rtol=1e-10)
    np.testing.assert_allclose(ds.v1.values, -0.9 * ve_r, rtol=1e-10)
    assert float(ds.u0) == pytest.approx(1.2, rel=1e-10)
    assert float(ds.u1) == pytest.approx(-0.9, rel=1e-10)
    inside = (f >= 0.15) & (f <= 0.8)
    assert int(ds.n_runs.sum()) == inside.sum()
    for v_ in ds.variables:
        assert "units" in ds[v_].attrs and "long_name" in ds[v_].attrs


@pytest.mark.parametrize("args,match", [((1.0, -0.5), "s=-0.5"), ((-1.0, 0.5), "non-negative"),
                                        ((1.0, 0.5, "cubic"), "tail='cubic'")])
def test_bad_input(args, match):
    with pytest.raises(ValueError, match=match):
        largest_remnant_fraction(*args)
