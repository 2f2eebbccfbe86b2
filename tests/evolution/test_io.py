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


def test_fitted_law_from_fit_nc(tmp_path):
    """A law fitted by qdstar (synthetic campaign from the 3 km/s basalt law) drives the cascade."""
    import qdstar
    from qdstar.campaign import fit_campaign
    from qdstar.synthetic import synthetic_dataset

    true = qdstar.published_law("basalt", "3km/s")
    fit = fit_campaign(synthetic_dataset([true], seed=1, noise=0.02)).dataset
    path = tmp_path / "FIT.nc"
    fit.to_netcdf(path)
    law = ev.load_fit_law(path)
    assert law.material == "basalt" and law.velocity == pytest.approx(3e5)
    # the fit recovers the generating law to the synthetic noise level over the fitted range
    r = np.geomspace(law.r_min, law.r_max, 7)
    np.testing.assert_allclose(law.qdstar(r), true.qdstar(r), rtol=0.1)
    assert law.s == pytest.approx(true.s, abs=0.05)
    with pytest.raises(ValueError, match="holds: basalt at 3 km/s"):
        ev.load_fit_law(path, material="ice")
    g = ev.SizeGrid("100m", "100km", 10**0.2)
    model = ev.Cascade(g, [ev.Population("fit", law, initial=1e5 * (g.centres / 1e5) ** -2.5)])
    np.testing.assert_allclose(model.qstar[0], law.qdstar(g.centres / 2), rtol=1e-14)
    assert model.run("100Myr", n_out=2).attrs["max_step_mass_error"] < 1e-10
