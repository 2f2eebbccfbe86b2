"""results.nc: constructor, atomic write, netCDF round trip with units, merge, validator."""
import os

import numpy as np
import pytest
import xarray as xr

from qdstar.laws import published_law
from qdstar.results import (VARIABLES, merge_results, read_results, results_dataset, validate,
                            write_results)
from qdstar.synthetic import synthetic_campaign


@pytest.fixture(scope="module")
def records():
    return synthetic_campaign(published_law("basalt", "3km/s"), radii=(3.0, 3e4, 1e6, 1e7), seed=2)


def test_round_trip_units_and_strings(records, tmp_path):
    ds = results_dataset(records, attrs={"title": "t"})
    assert validate(ds) == []
    p = write_results(ds, tmp_path / "r.nc")
    assert [f.name for f in tmp_path.iterdir()] == ["r.nc"]   # no temp file left behind
    back = read_results(p)
    assert back.sizes["run"] == len(records)
    for name, (dtype, units, long_name) in VARIABLES.items():
        assert back[name].attrs["units"] == units
        assert back[name].attrs["long_name"] == long_name
        if dtype == "str":
            assert list(back[name].values.astype(str)) == list(ds[name].values.astype(str))
        else:
            np.testing.assert_array_equal(back[name].values, ds[name].values)
    assert back.attrs["Conventions"] == "CF-1.10"
    assert validate(back) == []


def test_q_computed_when_absent(records):
    r = {k: v for k, v in records[0].items() if k != "Q"}
    ds = results_dataset([r])
    assert ds.Q.values[0] == pytest.approx(0.5 * r["impactor_mass"] * r["velocity"] ** 2 / r["target_mass"])


def test_constructor_rejects_typos_and_missing(records):
    with pytest.raises(ValueError, match="unknown keys"):
        results_dataset([{**records[0], "targt_radius": 1.0}])
    r = dict(records[0])
    del r["largest_remnant_mass"]
    with pytest.raises(ValueError, match="largest_remnant_mass"):
        results_dataset([r])


def test_merge_drops_exact_duplicates_only(records):
    a = results_dataset(records[:30])
    b = results_dataset(records[20:])
    m = merge_results(a, b)
    assert m.sizes["run"] == len(records)
    assert validate(m) == []
    changed = [dict(r) for r in records[:3]]
    changed[0]["largest_remnant_mass"] *= 1.01      # same key, different outcome: kept, reported
    m2 = merge_results(results_dataset(records), results_dataset(changed))
    assert m2.sizes["run"] == len(records) + 1
    assert any("duplicate run keys" in p for p in validate(m2))


def _bad(records, **changes):
    ds = results_dataset(records)
    for (var, i), val in changes.items():
        ds[var].values[i] = val
    return ds


def test_validator_reports_each_problem_on_one_line(records):
    ds = results_dataset(records)
    cases = {
        "NaN or infinite Q": lambda d: d["Q"].values.__setitem__(3, np.nan),
        "non-positive target_radius": lambda d: d["target_radius"].values.__setitem__(0, -1.0),
        "unknown material 'granite'": lambda d: d["material"].values.__setitem__(5, "granite"),
        "has units 'm'": lambda d: d["target_radius"].attrs.__setitem__("units", "m"),
        "largest_remnant_mass exceeds target_mass": lambda d: d["largest_remnant_mass"].values.__setitem__(
            1, d["target_mass"].values[1] * 2),
        "Q differs": lambda d: d["Q"].values.__setitem__(2, d["Q"].values[2] * 1.1),
        "angle outside": lambda d: d["angle"].values.__setitem__(4, 95.0),
    }
    for text, mutate in cases.items():
        d = ds.copy(deep=True)
        mutate(d)
        probs = validate(d)
        assert any(text in p for p in probs), (text, probs)
        assert all("\n" not in p for p in probs)
    assert any("missing variables: Q" in p for p in validate(ds.drop_vars("Q")))
    small = ds.isel(run=list(range(ds.sizes["run"] - 1)))     # last group has 2 runs
    assert any("fewer than 3 runs" in p for p in validate(small))


def test_read_errors(tmp_path):
    with pytest.raises(FileNotFoundError, match="does not exist"):
        read_results(tmp_path / "nope.nc")
    junk = tmp_path / "junk.nc"
    junk.write_text("not netcdf")
    with pytest.raises(ValueError, match="not a readable netCDF4"):
        read_results(junk)
    xr.Dataset({"x": ("y", [1.0])}).to_netcdf(tmp_path / "norun.nc")
    with pytest.raises(ValueError, match="no 'run' dimension"):
        read_results(tmp_path / "norun.nc")


def test_written_file_permissions(records, tmp_path):
    p = write_results(results_dataset(records[:3]), tmp_path / "p.nc")
    mask = os.umask(0)
    os.umask(mask)
    assert (p.stat().st_mode & 0o777) == (0o666 & ~mask)
