"""Grid geometry, particle-in-a-box coefficients and input validation."""
import numpy as np
import pytest

import evolution as ev
from evolution.rates import G_CGS, KM2_YR, collision_coefficients


def test_grid_geometry():
    g = ev.SizeGrid("1m", "1000km", 10**0.06)
    assert g.n == 101
    assert g.centres[0] == pytest.approx(100.0)
    assert g.centres[-1] == pytest.approx(1e8, rel=1e-12)
    e = g.edges
    np.testing.assert_allclose(np.sqrt(e[:-1] * e[1:]), g.centres, rtol=1e-14)
    np.testing.assert_allclose(g.masses(2.7)[0], 2.7 * np.pi / 6 * 100.0**3, rtol=1e-14)
    assert g.index_of(1e5) == 50
    np.testing.assert_array_equal(g.cumulative([1.0, 2.0, 3.0]), [6.0, 5.0, 3.0])


@pytest.mark.parametrize("kw, word", [
    (dict(d_min="1m", d_max="1km", ratio=1.0), "ratio"),
    (dict(d_min=-1, d_max="1km", ratio=2), "d_min"),
    (dict(d_min="1km", d_max="1m", ratio=2), "d_max"),
    (dict(d_min="1 parsec", d_max="1km", ratio=2), "d_min"),
])
def test_grid_bad_input(kw, word):
    with pytest.raises(ValueError, match=word):
        ev.SizeGrid(**kw)


def test_main_belt_probability_units():
    # 2.86e-18 km^-2 yr^-1 in cm^-2 s^-1
    assert ev.MAIN_BELT_P_I == pytest.approx(2.86e-18 / 1e10 / 3.15576e7, rel=1e-12)
    assert ev.intrinsic_probability(1.0) == KM2_YR
    with pytest.raises(ValueError, match="unit"):
        ev.intrinsic_probability(1.0, "m-2 s-1")


def test_coefficients_cross_section_and_focusing():
    r = np.array([1e5, 2e5])
    m = 2.7 * 4 / 3 * np.pi * r**3
    c = collision_coefficients(r, m, r, m, 1e-30, 5e5, focusing=False, same_population=True)
    assert c[0, 1] == pytest.approx(1e-30 * (3e5) ** 2, rel=1e-14)
    assert c[1, 1] == pytest.approx(0.5 * 1e-30 * (4e5) ** 2, rel=1e-14)   # pairs counted once
    cf = collision_coefficients(r, m, r, m, 1e-30, 5e5, focusing=True)
    vesc2 = 2 * G_CGS * (m[0] + m[1]) / 3e5
    assert cf[0, 1] / (1e-30 * 9e10) == pytest.approx(1 + vesc2 / 25e10, rel=1e-12)
    with pytest.raises(ValueError, match="velocity"):
        collision_coefficients(r, m, r, m, 1e-30, -1.0)
