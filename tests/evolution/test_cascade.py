"""Integrator: mass budget per step, analytic linear solutions, determinism, stochastic mode, convergence."""
import numpy as np
import pytest

import evolution as ev
from evolution.mainbelt import mainbelt_model
from evolution.removal import depletion_rate, yarkovsky_rate

GYR = 3.15576e16


@pytest.fixture(scope="module")
def belt_runs():
    """The 4.5 Gyr main-belt run (101 bins) at rtol 1e-4 and at half that tolerance."""
    model = mainbelt_model()
    return model, model.run("4.5Gyr", n_out=9, rtol=1e-4), model.run("4.5Gyr", n_out=9, rtol=5e-5)


def test_mass_conserved_every_step_with_sink(belt_runs):
    model, ds, _ = belt_runs
    assert ds.attrs["max_step_mass_error"] < 1e-10
    tot = ds["total_mass"].values
    assert np.max(np.abs(tot / tot[0] - 1)) < 1e-10
    sink = ds["sink_mass"].values
    assert sink[0] == 0 and np.all(np.diff(sink) > 0)          # the sink really receives mass
    assert ds["mass_in_bins"].values[-1] < ds["mass_in_bins"].values[0]


def test_convergence_halving_tolerance(belt_runs):
    _, a, b = belt_runs
    na = float(ev.n_greater(a.isel(time=-1), 1e5))
    nb = float(ev.n_greater(b.isel(time=-1), 1e5))
    assert abs(na / nb - 1) < 0.01
    assert b.attrs["n_steps"] > a.attrs["n_steps"]


def test_steps_much_longer_than_stiff_time_scales(belt_runs):
    """The smallest bins live ~1 Myr; the L-stable method steps over them (an explicit method could not)."""
    from evolution.kernels import _rhs

    model, ds, _ = belt_runs
    T, nb = model.tensor, model.grid.n
    y = np.zeros(nb + 3)
    y[:nb] = ds["N"].values[0, -1]
    Jt = np.zeros((nb + 3, nb + 3))
    _rhs(T.Ts, T.Ss, T.k0, T.k1, np.zeros(nb), model.masses.ravel(), np.zeros(nb), y, nb, Jt, np.zeros(nb + 3), True)
    fastest = np.abs(np.diag(Jt)[:nb]).max()                       # 1 / shortest collisional lifetime, s^-1
    assert 4.5 * GYR * fastest > 10 * ds.attrs["n_steps"]
    assert np.all(np.isfinite(ds["N"].values)) and ds["N"].values.min() > -1e-6


def test_deterministic(belt_runs):
    model, ds, _ = belt_runs
    again = model.run("4.5Gyr", n_out=9, rtol=1e-4)
    np.testing.assert_array_equal(again["N"].values, ds["N"].values)


def test_linear_removal_and_source_analytic():
    """No collisions (P_i = 0): dN/dt = S - lambda N, N = S/lambda + (N0 - S/lambda) exp(-lambda t).

    The method is second order with local error control on an O(h^3) estimate, so the global
    error should scale as rtol^(2/3): check the order and that the error stays below rtol^(2/3).
    """
    g = ev.SizeGrid("1km", "100km", 10**0.5)
    lam = yarkovsky_rate(g.centres, "1Gyr", d_max="1000km") + depletion_rate(g.centres, "3Gyr")
    src = np.full(g.n, 1e-13)
    n0 = np.full(g.n, 1e4)
    pop = ev.Population("x", ev.PowerLawStrength(1e8), initial=n0, rho=2.0, removal=lam, source=src)
    t = np.linspace(0, 4.5 * GYR, 10)
    exact = src / lam + (n0 - src / lam) * np.exp(-lam * t[:, None])
    model = ev.Cascade(g, [pop], p_i=0.0)
    err = {}
    for rtol in (1e-4, 1e-6):
        ds = model.run(t[-1], t_out=t, rtol=rtol, atol=1e-9)
        err[rtol] = np.max(np.abs(ds["N"].values[0] / exact - 1))
        assert err[rtol] < rtol ** (2 / 3)
        tot = ds["total_mass"].values
        assert np.max(np.abs(tot / tot[0] - 1)) < 1e-12
        assert ds["removed_mass"].values[-1] > 0 and ds["supplied_mass"].values[-1] > 0
    order = np.log(err[1e-4] / err[1e-6]) / np.log(100.0)
    assert 0.55 < order < 0.8


def test_stochastic_mode_seeded():
    model = mainbelt_model(ratio=10**0.12, stochastic_from="50km")
    assert model.tensor.st_target.size > 0
    a = model.run("4.5Gyr", n_out=3, rtol=1e-3, seed=7)
    b = model.run("4.5Gyr", n_out=3, rtol=1e-3, seed=7)
    c = model.run("4.5Gyr", n_out=3, rtol=1e-3, seed=8)
    np.testing.assert_array_equal(a["N"].values, b["N"].values)
    assert not np.array_equal(a["N"].values, c["N"].values)
    for ds in (a, c):
        assert ds.attrs["max_step_mass_error"] < 1e-10
        assert ds["N"].values.min() > -1e-6                   # events never overdraw a bin
        tot = ds["total_mass"].values
        assert np.max(np.abs(tot / tot[0] - 1)) < 1e-10
    with pytest.raises(ValueError, match="seed"):
        model.run("1Gyr")


def test_bad_input_messages():
    g = ev.SizeGrid("1km", "100km", 2.0)
    law = ev.PowerLawStrength(1e8)
    with pytest.raises(ValueError, match="initial"):
        ev.Cascade(g, [ev.Population("x", law, initial=np.ones(3), rho=2.0)])
    with pytest.raises(ValueError, match="rho"):
        ev.Cascade(g, [ev.Population("x", law, initial=np.ones(g.n))])
    with pytest.raises(ValueError, match="velocity"):
        ev.Cascade(g, [ev.Population("x", law, initial=np.ones(g.n), rho=2.0)], velocity="-3km/s")
    model = ev.Cascade(g, [ev.Population("x", law, initial=np.ones(g.n), rho=2.0)])
    with pytest.raises(ValueError, match="rtol"):
        model.run("1Gyr", rtol=2.0)
    with pytest.raises(ValueError, match="t_end"):
        model.run("1 fortnight")


def test_two_populations_conserve_mass():
    import qdstar

    g = ev.SizeGrid("10m", "300km", 10**0.15)
    D = g.centres
    rock = ev.Population("basalt", qdstar.published_law("basalt", "5km/s"), initial=1e6 * (D / 1e5) ** -2.5)
    ice = ev.Population("ice", qdstar.published_law("ice", "3km/s"), initial=3e5 * (D / 1e5) ** -2.5)
    model = ev.Cascade(g, [rock, ice], p_i=ev.MAIN_BELT_P_I * np.array([[1.0, 0.5], [0.5, 1.0]]),
                       velocity=np.array([[5e5, 4e5], [4e5, 3e5]]), focusing=True)
    ds = model.run("1Gyr", n_out=4, rtol=1e-4)
    assert ds.attrs["max_step_mass_error"] < 1e-10
    tot = ds["total_mass"].values
    assert np.max(np.abs(tot / tot[0] - 1)) < 1e-10
    # each population loses mass to collisions
    mb = (ds["N"] * ds["mass"]).sum("diameter").values
    assert np.all(mb[:, -1] < mb[:, 0])
