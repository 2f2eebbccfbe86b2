"""benchmarks.reproduction_report on synthetic campaigns whose truth is the paper's Table III law.

The report must compute its tables from the data: a campaign made from Table III gives ratios
near 1, one made from twice Table III gives ratios near 2, and groups left out are listed as
pending (and keep their radius out of the Shoemaker means and the Eq. 6 fit).
"""
from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from benchmarks import reproduction_report as rr
from qdstar.laws import published_law
from qdstar.synthetic import PAPER_ANGLES, PAPER_RADII, per_angle_threshold, synthetic_dataset

DESIGN = rr.Design(material="basalt", velocity=3.0e5, radii=PAPER_RADII, angles=PAPER_ANGLES, n_target=5000)
PUB = published_law("basalt", 3.0e5)
# runs designed at f = 0.65, 0.5, 0.35 so that 2 % noise keeps all three in the 0.3-0.7 window
KW = dict(noise=0.02, seed=7, f_design=(0.65, 0.5, 0.35))


def _campaign(law=PUB):
    return synthetic_dataset([law], **KW)


def test_campaign_from_the_paper_law_gives_ratios_near_one():
    rep = rr.analyse(_campaign(), DESIGN)
    assert all(g.status == "done" for g in rep.groups) and len(rep.groups) == 40
    truth = per_angle_threshold(PUB, np.array(PAPER_RADII), PAPER_ANGLES)
    for g in rep.groups:
        i, j = PAPER_RADII.index(g.radius), PAPER_ANGLES.index(g.angle)
        assert g.q_dstar == pytest.approx(truth[i, j], rel=0.06)  # 2 % in f -> ~2 % in Q*, 3 sigma
        assert g.ratio == pytest.approx(g.q_dstar / PUB.qdstar(g.radius), rel=1e-12)
    assert len(rep.means) == 8
    for m in rep.means:
        assert m["n_done"] == 5
        assert m["ratio"] == pytest.approx(1.0, abs=0.05)
    law = rep.law
    assert law["n_radii"] == 8
    assert law["a"] == pytest.approx(PUB.a, abs=3 * law["a_sigma"] + 0.01)
    assert law["b"] == pytest.approx(PUB.b, abs=3 * law["b_sigma"] + 0.01)
    assert law["r_weak"] == pytest.approx(PUB.r_weak(), rel=0.15)
    assert law["s"] == pytest.approx(PUB.s, abs=0.05)


def test_ratios_follow_the_data_twice_the_law_gives_two():
    law2 = dataclasses.replace(PUB, Q0=2 * PUB.Q0, B=2 * PUB.B)
    rep = rr.analyse(_campaign(law2), DESIGN)
    ratios = [m["ratio"] for m in rep.means]
    assert np.all(np.abs(np.array(ratios) - 2.0) < 0.1), ratios
    assert rep.law["Q0"] / PUB.Q0 == pytest.approx(2.0, rel=0.25)


def test_partial_campaign_lists_pending_groups_and_keeps_them_out(tmp_path):
    ds = _campaign()
    R, a = ds.target_radius.values, ds.angle.values
    q = ds.Q.values
    drop = (np.isclose(R, 1.0e7) & (a == 75.0))  # a group not started
    g3 = np.flatnonzero(np.isclose(R, 300.0) & (a == 0.0))
    drop[g3[np.argmax(q[g3])]] = True  # a group with two runs
    part = ds.isel(run=np.flatnonzero(~drop))
    conv = tmp_path / "conv.md"
    conv.write_text("# c\n\n| R (m) | N target | angle | Q_D* (erg/g) | Q_D*/Qbar_D* | group wall (s) |\n"
                    "|---|---|---|---|---|---|\n| 3 | 1000 | 45 | 4.19e+06 | 1.05 | 300 |\n\n"
                    "| N target | Q_D* / Q_D*(finest) - 1 | group wall (s) |\n|---|---|---|\n| 1000 | +0.115 | 300 |\n")
    res = tmp_path / "results.nc"
    from qdstar.results import write_results

    write_results(part, res)
    rep, md = rr.run(res, tmp_path / "out", design=DESIGN, runs_dir=None, convergence_md=conv, qdstar_md=conv)
    status = {(g.radius, g.angle): g.status for g in rep.groups}
    assert status[(1.0e7, 75.0)] == "pending" and status[(300.0, 0.0)] == "pending"
    assert sum(s == "pending" for s in status.values()) == 2
    by_r = {m["radius"]: m for m in rep.means}
    assert not np.isfinite(by_r[1.0e7]["qbar"]) and not np.isfinite(by_r[300.0]["qbar"])
    assert by_r[3.0e4]["ratio"] == pytest.approx(1.0, abs=0.05)
    assert rep.law["n_radii"] == 6
    text = md.read_text()
    assert "38 of 40 (radius, angle) groups done, 2 pending" in text
    assert "3 m/0 deg (2 runs)" in text and "not started: 1 groups" in text
    assert "| 100 km | 4 of 5 | pending |" in text
    assert "| 1000 | 4.19e+06 | 1.05 | +0.115 | 300 |" in text  # quoted, not recomputed
    assert "SYNTHETIC" in text
    figs = tmp_path / "out" / "figures" / "reproduction"
    for name in ("fig02_qdstar_per_angle", "fig06_shoemaker_mean", "fig08_vs_paper", "fig10_largest_remnant",
                 "fig11_largest_intact", "fig13_ejection_speed"):
        assert (figs / f"{name}.png").stat().st_size > 5000, name


def test_no_runs_everything_pending(tmp_path):
    rep, md = rr.run(tmp_path / "missing.nc", tmp_path / "out", design=DESIGN, runs_dir=None)
    assert rep.n_runs == 0 and all(g.status == "pending" for g in rep.groups)
    assert "0 of 40 (radius, angle) groups done, 40 pending" in md.read_text()


def test_bad_config_is_a_clear_error(tmp_path):
    with pytest.raises(ValueError, match="config="):
        rr.design_from_toml(tmp_path / "nope.toml")
    assert rr.main(["--config", str(tmp_path / "nope.toml"), "--out", str(tmp_path)]) == 2


def test_single_angle_eq6_fit_recovers_the_exponents_and_r_weak():
    """At one angle the angle factor scales Q0 and B alike: a, b and R_weak are the law's."""
    ds = _campaign()
    rep = rr.analyse(ds.isel(run=np.flatnonzero(ds.angle.values == 45.0)), DESIGN)
    assert sum(g.status == "done" for g in rep.groups) == 8 and rep.law.get("Q0") is None
    lf = rep.angle_laws[45.0]
    assert lf.law.a == pytest.approx(PUB.a, abs=0.05)
    assert lf.law.b == pytest.approx(PUB.b, abs=0.05)
    assert lf.r_weak == pytest.approx(PUB.r_weak(), rel=0.2)
    g45 = per_angle_threshold(PUB, 1.0, PAPER_ANGLES)[PAPER_ANGLES.index(45.0)] / PUB.qdstar(1.0)
    assert lf.law.Q0 / PUB.Q0 == pytest.approx(g45, rel=0.2)  # Q0 carries the angle factor


def test_driver_check_reads_the_driver_file(tmp_path):
    """The report compares its Q_D* with <stem>_qdstar.nc (here a stand-in 1 % above ours)."""
    import xarray as xr

    from qdstar.results import write_results

    ds = _campaign()
    sub = ds.isel(run=np.flatnonzero(ds.angle.values == 45.0))
    write_results(sub, tmp_path / "results.nc")
    rep = rr.analyse(sub, DESIGN)
    done = [g for g in rep.groups if g.status == "done"]
    conv = np.ones(len(done), dtype=np.int64)
    conv[0] = 0
    xr.Dataset({"target_radius": ("group", [g.radius for g in done]), "angle": ("group", [g.angle for g in done]),
                "qdstar": ("group", [1.01 * g.q_dstar for g in done]), "converged": ("group", conv)}
               ).to_netcdf(tmp_path / "results_qdstar.nc")
    rep2, md = rr.run(tmp_path / "results.nc", tmp_path / "out", design=DESIGN, runs_dir=None)
    assert "7 groups compared, largest relative difference of Q_D* 9.9e-03; 1 groups not converged" in md.read_text()
