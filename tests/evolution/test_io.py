"""Dataset conventions, atomic writes, the observed main belt."""
import os

import numpy as np
import pytest
import xarray as xr

import evolution as ev
from evolution.mainbelt import initial_distribution, observed_cumulative


def _ds():
    g = ev.SizeGrid("1km", "100km", 10**0.25)
    pop = ev.Population("x", ev.PowerLawStrength(1e8), initial=np.ones(g.n), rho=2.0)
    return ev.Cascade(g, [pop]).run("100Myr", n_out=2)


def test_every_variable_has_units_and_long_name():
    ds = _ds()
    for name in list(ds.data_vars) + list(ds.coords):
        assert "units" in ds[name].attrs, name
        assert "long_name" in ds[name].attrs, name
    assert ds["time"].attrs["units"] == "s" and ds["diameter"].attrs["units"] == "cm"
    for da in (ev.cumulative(ds), ev.differential(ds), ev.n_greater(ds, 1e6)):
        assert da.attrs["units"] and da.attrs["long_name"]


def test_save_atomic_roundtrip(tmp_path):
    ds = _ds()
    path = ev.save_dataset(ds, tmp_path / "run.nc")
    assert sorted(os.listdir(tmp_path)) == ["run.nc"]          # no temporary file left
    back = xr.open_dataset(path)
    np.testing.assert_array_equal(back["N"].values, ds["N"].values)
    assert back["N"].attrs["units"] == "1"
    back.close()


def test_observed_mainbelt_reader():
    obs = ev.read_observed_mainbelt()
    assert obs["diameter"].attrs["units"] == "cm"
    d = obs["diameter"].values
    assert np.all(np.diff(d) > 0)
    # the file's own header: N(>1 km) ~ 1.4e6, N(>10 km) ~ 1.2e4, N(>100 km) ~ 220
    assert observed_cumulative(1e5) == pytest.approx(1.4e6, rel=0.05)
    assert observed_cumulative(1e6) == pytest.approx(1.2e4, rel=0.05)
    assert observed_cumulative(1e7) == pytest.approx(220, rel=0.05)


def test_initial_distribution_matches_observed_above_break():
    g = ev.SizeGrid("1m", "1000km", 10**0.06)
    n = initial_distribution(g)
    cum = g.cumulative(n)
    e = g.edges[:-1]
    w = (e >= 1e7) & (e < 5e7)
    np.testing.assert_allclose(cum[w], observed_cumulative(e[w]), rtol=1e-10)
    k = g.index_of(1e5)
    assert cum[k] == pytest.approx(observed_cumulative(1e7) * (g.edges[k] / 1e7) ** -1.2, rel=1e-10)
