"""The qdstar command line: recovery of a known law through `qdstar fit`, tables, malformed inputs.

Each malformed input must exit non-zero with exactly one line on stderr and no traceback.
"""
import json
import math
import os
import subprocess
import sys

import numpy as np
import pytest
import xarray as xr

from qdstar.laws import published_law
from qdstar.results import results_dataset, write_results
from qdstar.synthetic import synthetic_campaign
from qdstar.tables import data_path

ENV = {**os.environ, "MPLBACKEND": "Agg"}


def qdstar(*args, cwd=None):
    return subprocess.run([sys.executable, "-m", "qdstar.cli", *map(str, args)], capture_output=True,
                          text=True, env=ENV, cwd=cwd, timeout=300)


@pytest.fixture(scope="module")
def fitted(tmp_path_factory):
    """`qdstar fit` on the shipped SYNTHETIC example (seed 1999, 10 % noise, three Table III laws)."""
    d = tmp_path_factory.mktemp("fit")
    r = qdstar("fit", data_path("example_campaign_synthetic.nc"), "-o", d / "fit.nc", "--plots", d / "figs")
    assert r.returncode == 0, r.stderr
    return r, xr.open_dataset(d / "fit.nc").load(), d


def test_fit_recovers_the_law_within_reported_errors(fitted):
    r, fit, _ = fitted
    assert "SYNTHETIC" in r.stderr
    assert "Table III (fitted)" in r.stdout and "Table IV (fitted)" in r.stdout
    assert fit.sizes["law"] == 3
    for i in range(fit.sizes["law"]):
        law = published_law(str(fit.law_material.values[i]), float(fit.law_velocity.values[i]))
        # 2 reported sigma: the benchmark (benchmarks/results/qdstar_coverage.md) measures ~0.9-1.0
        # coverage at 2 sigma for the default error scale over 100 seeds
        k = 2.0
        assert abs(math.log(float(fit.Q0[i]) / law.Q0)) < k * float(fit.ln_Q0_sigma[i])
        assert abs(math.log(float(fit.B[i]) / law.B)) < k * float(fit.ln_B_sigma[i])
        assert abs(float(fit.a[i]) - law.a) < k * float(fit.a_sigma[i])
        assert abs(float(fit.b[i]) - law.b) < k * float(fit.b_sigma[i])
        # R_weak within 10 % (with the density of the runs: Table II's)
        assert abs(float(fit.r_weak[i]) / law.r_weak() - 1) < 0.10
        assert abs(float(fit.s[i]) - law.s) < 3 * float(fit.s_sigma[i])


def test_fit_nc_has_units_and_long_names(fitted):
    _, fit, _ = fitted
    for v in fit.variables:
        assert "units" in fit[v].attrs, v
        assert "long_name" in fit[v].attrs, v


def test_plots_written(fitted):
    _, fit, d = fitted
    pngs = sorted(p.name for p in (d / "figs").glob("*.png"))
    assert len(pngs) == 4 * fit.sizes["law"]
    assert all((d / "figs" / p).stat().st_size > 10_000 for p in pngs)
    assert (d / "figs" / "qdstar_vs_radius_basalt_3kms.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_table_json_and_text():
    r = qdstar("table", "--json")
    assert r.returncode == 0
    rows = json.loads(r.stdout)
    keys = {"material", "velocity_kms", "Q0", "B", "a", "b", "rho", "r_weak_m"}
    assert all(keys <= set(x) for x in rows)
    t = qdstar("table")
    assert "rho=1.0" in t.stdout and "reproduced" in t.stdout


def test_threshold_json():
    r = qdstar("threshold", "--material", "basalt", "--velocity", "3km/s", "--radius", "1km", "--json")
    assert r.returncode == 0, r.stderr
    d = json.loads(r.stdout)
    law = published_law("basalt", 3e5)
    assert d["qdstar_erg_g"] == pytest.approx(law.qdstar(1e5), rel=1e-12)
    assert d["radius_cm"] == 1e5


def _one_line_error(r):
    assert r.returncode != 0
    lines = [ln for ln in r.stderr.splitlines() if ln.strip()]
    assert len(lines) == 1, r.stderr
    assert lines[0].startswith("qdstar: error: ")
    assert "Traceback" not in r.stderr
    return lines[0]


@pytest.fixture(scope="module")
def good_records():
    return synthetic_campaign(published_law("basalt", "3km/s"), radii=(3.0, 3e2, 3e4, 1e5, 1e6), seed=5)


def _write(records, path, mutate=None):
    ds = results_dataset(records)
    if mutate:
        ds = mutate(ds)
    write_results(ds, path)
    return path


def _set(var, i, val):
    def f(ds):
        ds[var].values[i] = val
        return ds
    return f


FILE_BAD = {  # the file as a whole is unusable: refused (exit 2, one line, nothing written)
    "missing_variable": (lambda ds: ds.drop_vars("largest_remnant_mass"), "missing variables: largest_remnant_mass"),
    "wrong_units": (lambda ds: ds["target_radius"].attrs.update(units="m") or ds,
                    "variable target_radius has units 'm', expected 'cm'"),
}


@pytest.mark.parametrize("case", list(FILE_BAD))
def test_fit_refuses_a_malformed_file(case, good_records, tmp_path):
    mutate, text = FILE_BAD[case]
    p = _write(good_records, tmp_path / f"{case}.nc", mutate)
    line = _one_line_error(qdstar("fit", p, "-o", tmp_path / "fit.nc"))
    assert text in line
    assert not (tmp_path / "fit.nc").exists()


RUN_BAD = {  # one run cannot be: excluded by default (one line naming it), refused with --strict
    "negative_radius": (_set("target_radius", 0, -3.0), 0, "target_radius = -3 is not > 0"),
    "unknown_material": (_set("material", 4, "granite"), 4, "unknown material 'granite'"),
    "nan_Q": (_set("Q", 7, np.nan), 7, "Q is nan"),
    "remnant_above_target_plus_impactor": (
        lambda ds: _set("largest_remnant_mass", 5, 1.001 * float(ds.target_mass[5] + ds.impactor_mass[5]))(ds),
        5, "exceeds target_mass + impactor_mass"),
}


@pytest.mark.parametrize("case", list(RUN_BAD))
def test_fit_excludes_impossible_runs_and_strict_refuses(case, good_records, tmp_path):
    mutate, i, text = RUN_BAD[case]
    p = _write(good_records, tmp_path / f"{case}.nc", mutate)
    n = len(good_records)
    r = qdstar("fit", p, "-o", tmp_path / "fit.nc", "--plots", tmp_path / "figs")
    assert r.returncode == 0, r.stderr
    assert len(list((tmp_path / "figs").glob("*.png"))) == 4       # figures drawn from the runs kept
    run_id = str(xr.open_dataset(p).run_id.values[i])
    lines = [ln for ln in r.stderr.splitlines() if ln.startswith("qdstar: excluded")]
    assert len(lines) == 1 and lines[0].startswith(f"qdstar: excluded run {i} ({run_id}): ") and text in lines[0]
    assert f"runs: {n} in {p}, 1 excluded (failing validation), {n - 1} fitted" in r.stdout
    fit = xr.open_dataset(tmp_path / "fit.nc")
    assert (fit.attrs["n_runs_input"], fit.attrs["n_runs_excluded"], fit.attrs["n_runs_fitted"]) == (n, 1, n - 1)
    assert fit.attrs["excluded_runs"].startswith(f"run {i} ({run_id}): ")
    # the group that lost a run has two left: skipped with a message, not an error
    assert "a Q_D* parabola needs 3: group skipped" in r.stderr
    out = tmp_path / "strict.nc"
    line = _one_line_error(qdstar("fit", p, "-o", out, "--strict"))
    assert "--strict" in line and not out.exists()
    assert _one_line_error(qdstar("validate", p)).endswith(f"1 of {n} runs affected")


def test_small_group_is_skipped_not_refused(good_records, tmp_path):
    p = _write(good_records, tmp_path / "small.nc", lambda ds: ds.isel(run=list(range(ds.sizes["run"] - 2))))
    r = qdstar("fit", p)
    assert r.returncode == 0, r.stderr
    assert "basalt 3 km/s R=10000 m angle=75 deg N_t=0: 1 run(s), a Q_D* parabola needs 3: group skipped" in r.stderr


BASALT_3KMS = data_path("reproduction/basalt_3kms/results.nc")


def test_fit_the_basalt_3kms_reproduction_campaign(tmp_path):
    """The documented command on the committed campaign: every run fitted, none excluded.  Runs with
    M_lr > M_t (remnants holding impactor mass, M_lr <= M_t + m_p) would be physical and kept."""
    with xr.open_dataset(BASALT_3KMS) as ds:
        n = ds.sizes["run"]
        n_above = int((ds.largest_remnant_mass > ds.target_mass).sum())
    r = qdstar("fit", BASALT_3KMS, "-o", tmp_path / "fit.nc")
    assert r.returncode == 0, r.stderr
    assert "qdstar: excluded" not in r.stderr
    line = f"runs: {n} in {BASALT_3KMS}, 0 excluded (failing validation), {n} fitted"
    assert (line + (f"; {n_above} of them with M_lr > M_t" if n_above else "\n")) in r.stdout
    assert "method paper" in r.stdout
    fit = xr.open_dataset(tmp_path / "fit.nc")
    assert fit.attrs["n_runs_excluded"] == 0 and fit.attrs["n_runs_remnant_above_target"] == n_above
    assert fit.attrs["shoemaker_method"] == "paper"
    for v in ("Q0", "B", "a", "b", "Q0_sigma", "B_sigma", "a_sigma", "b_sigma", "r_weak"):
        assert np.isfinite(float(fit[v][0])), v
    assert fit.attrs["eq6_determination"] == "basalt 3 km/s: 4 degrees of freedom"
    strict = qdstar("fit", BASALT_3KMS, "--strict", "--json")       # nothing to refuse
    assert strict.returncode == 0, strict.stderr
    assert json.loads(strict.stdout)[0]["Q0"] == pytest.approx(float(fit.Q0[0]), rel=1e-12)


def test_the_shoemaker_rule_is_named_in_the_output(tmp_path):
    r = qdstar("fit", BASALT_3KMS, "--method", "extend", "-o", tmp_path / "fit.nc")
    assert r.returncode == 0, r.stderr
    assert "method extend" in r.stdout
    assert xr.open_dataset(tmp_path / "fit.nc").attrs["shoemaker_method"] == "extend"


RESULTS_FILES = sorted(p for p in data_path("reproduction").rglob("*.nc")
                       if "runs" not in p.relative_to(data_path("reproduction")).parts
                       and not p.name.endswith("_qdstar.nc")) + [data_path("example_campaign_synthetic.nc")]


@pytest.mark.parametrize("path", RESULTS_FILES, ids=lambda p: f"{p.parent.name}/{p.name}")
def test_fit_takes_every_committed_results_file(path, tmp_path, capsys):
    """In process (cli.main): exit 0, a FIT.nc, no run excluded; Eq. 6 fitted where there are >= 4 radii
    on each side of R_weak, refused with one branch's slope when one side has fewer than two."""
    from qdstar import cli

    out = tmp_path / "fit.nc"
    assert cli.main(["fit", str(path), "-o", str(out)]) == 0
    fit = xr.open_dataset(out)
    assert fit.attrs["n_runs_excluded"] == 0
    assert fit.attrs["n_runs_fitted"] == xr.open_dataset(path).sizes["run"]
    in_law = fit.mean_in_law.values == 1
    err = capsys.readouterr().err
    for mat, vel in {(m, float(v)) for m, v in zip(fit.mean_material.values[in_law], fit.mean_velocity.values[in_law])}:
        sel = in_law & (fit.mean_material.values == mat) & (fit.mean_velocity.values == vel)
        radii = fit.mean_radius.values[sel]
        law = (fit.law_material.values == mat) & (fit.law_velocity.values == vel)
        # Table IV's R_weak is 100-200 m for both materials: radii below 100 m are on the strength side
        n_strength, n_gravity = int(np.sum(radii < 1e4)), int(np.sum(radii >= 1e5))
        if radii.size >= 4 and min(n_strength, n_gravity) >= 2:
            assert np.all(np.isfinite(fit.Q0.values[law])) and np.all(np.isfinite(fit.a_sigma.values[law]))
            assert np.all(np.isnan(fit.branch_k.values[law]))
        elif radii.size >= 4:   # one branch only: refused, with that branch's slope in FIT.nc
            assert np.all(np.isnan(fit.Q0.values[law]))
            assert np.all(np.isfinite(fit.branch_k.values[law])) and np.all(fit.branch_k_sigma.values[law] > 0)
            assert f"{mat} {vel / 1e5:g} km/s: Eq. 6 not fitted (Eq. 6 is not constrained" in err and "k = " in err
    if fit.sizes["law"] == 0:   # fixed-Q studies: no group has the three runs of a parabola
        assert "a Q_D* parabola needs 3: group skipped" in err
    elif len({float(x) for x in fit.mean_radius.values[in_law]}) < 4:
        assert np.all(np.isnan(fit.Q0.values)) and "Eq. 6 needs >= 4" in err


def test_exactly_determined_fit_prints_propagated_errors(tmp_path):
    """Four radii, two on each side of R_weak (as the sph demo): 0 degrees of freedom; the errors are the
    propagated ones, not nan."""
    recs = synthetic_campaign(published_law("basalt", "3km/s"), radii=(3.0, 300.0, 1e6, 1e7), seed=4)
    p = _write(recs, tmp_path / "four.nc")
    r = qdstar("fit", p, "-o", tmp_path / "fit.nc")
    assert r.returncode == 0, r.stderr
    assert "basalt 3 km/s: Eq. 6 fit exactly determined (0 degrees of freedom)" in r.stdout
    assert "propagated errors (s^2 = 1)" in r.stdout
    table = r.stdout[r.stdout.index("Table III (fitted)"):]
    assert "nan" not in table
    fit = xr.open_dataset(tmp_path / "fit.nc")
    assert fit.attrs["eq6_determination"] == "basalt 3 km/s: exactly determined (0 degrees of freedom)"
    assert float(fit.dof[0]) == 0 and float(fit.error_scale_factor[0]) == 1.0
    for v in ("Q0_sigma", "B_sigma", "a_sigma", "b_sigma", "r_weak_sigma"):
        assert np.isfinite(float(fit[v][0])) and float(fit[v][0]) > 0, v
    js = json.loads(qdstar("fit", p, "--json").stdout)
    assert js[0]["determination"] == "exactly determined (0 degrees of freedom)" and js[0]["dof"] == 0


def test_fit_missing_file(tmp_path):
    assert "does not exist" in _one_line_error(qdstar("fit", tmp_path / "nope.nc"))


@pytest.mark.parametrize("args,text", [
    (["threshold", "--material", "granite", "--velocity", "3km/s", "--radius", "1km"], "nor a material with published laws (basalt, ice)"),
    (["threshold", "--material", "basalt", "--velocity", "3km/s", "--radius=-1km"], "must be positive"),
    (["threshold", "--material", "basalt", "--velocity", "3parsec", "--radius", "1km"], "not a velocity unit"),
    (["threshold", "--material", "basalt", "--velocity", "3km/s"], "--radius"),
    (["fit", "x.nc", "--method", "simpson"], "--method='simpson' is unknown"),
])
def test_bad_arguments(args, text, tmp_path):
    assert text in _one_line_error(qdstar(*args, cwd=tmp_path))


def test_validate_command(good_records, tmp_path):
    p = _write(good_records, tmp_path / "ok.nc")
    r = qdstar("validate", p)
    assert r.returncode == 0 and "valid" in r.stdout
