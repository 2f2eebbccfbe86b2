"""Steady-state slopes: the analytic relation and the cascade's steady states (Dohnanyi, O'Brien & Greenberg)."""
import numpy as np
import pytest

import evolution as ev
from evolution.theory import fit_slope


def test_analytic_values():
    assert ev.dohnanyi_slope() == 3.5
    assert ev.obrien_greenberg_slope(-0.36) == pytest.approx(6.88 / 1.88, rel=1e-14)
    assert ev.obrien_greenberg_slope(1.36) == pytest.approx((7 + 1.36 / 3) / (2 + 1.36 / 3), rel=1e-14)
    with pytest.raises(ValueError, match="s="):
        ev.obrien_greenberg_slope(-7.0)


def _steady(s_exp, d_ratio, tail):
    """Steady state on 1 cm - 10 km (61 bins), constant supply into the top bin.

    Q_D* = Q1 (D/D1)^s with D1 the geometric centre of the grid, chosen so that the smallest
    disruptive projectile there is ``d_ratio`` times the target: 2 Q1 / v^2 = d_ratio^3.
    """
    g = ev.SizeGrid(1.0, 1e6, 10**0.1)
    D = g.centres
    v = 5e5
    law = ev.PowerLawStrength(Q1=d_ratio**3 * v**2 / 2, exponent=s_exp, D1=np.sqrt(D[0] * D[-1]), s=0.5)
    p = ev.obrien_greenberg_slope(s_exp)
    src = np.zeros(g.n)
    src[-1] = 1.0
    pop = ev.Population("x", law, initial=1e3 * (D / D[-1]) ** (1 - p), rho=2.7, source=src)
    model = ev.Cascade(g, [pop], p_i=1e-20, velocity=v, tail_slope=p if tail else None)
    ds = model.run(1e16, t_out=np.array([1e15, 1e16]), rtol=1e-4, atol=1e-6)
    N = ds["N"].isel(population=0).values
    assert ds.attrs["max_step_mass_error"] < 1e-10
    # steady: the last decade of time changed nothing in the fit range
    w = (D >= 10.0) & (D <= 1e5)
    assert np.max(np.abs(N[1, w] / N[0, w] - 1)) < 1e-6
    return fit_slope(D, N[1], 10.0, 1e5), p


def test_dohnanyi_steady_state_sharp_cutoff():
    slope, p = _steady(0.0, 0.3, tail=False)
    assert p == 3.5
    assert abs(slope - p) < 0.05


@pytest.mark.parametrize("s_exp, d_ratio", [(-0.36, 0.1), (1.36, 0.03)])
def test_obrien_greenberg_steady_state(s_exp, d_ratio):
    slope, p = _steady(s_exp, d_ratio, tail=True)
    assert abs(slope - p) < 0.05
