"""Synthetic campaigns: the angle normalisation, exact recovery without noise, recovery with noise."""
import json

import numpy as np
import pytest

from qdstar.campaign import fit_campaign
from qdstar.laws import published_law
from qdstar.remnant import escape_speed
from qdstar.shoemaker import shoemaker_mean
from qdstar.synthetic import PAPER_ANGLES, PAPER_RADII, per_angle_threshold, synthetic_dataset


@pytest.mark.parametrize("method", ["paper", "normalised", "extend"])
def test_per_angle_threshold_has_the_law_as_shoemaker_mean(method):
    law = published_law("ice", "3km/s")
    q = per_angle_threshold(law, PAPER_RADII, PAPER_ANGLES, method=method)
    np.testing.assert_allclose(shoemaker_mean(PAPER_ANGLES, q, method), law.qdstar(np.array(PAPER_RADII)),
                               rtol=1e-13)
    assert q[0, -1] / q[0, 0] == pytest.approx(10.0)   # factor 10 between 0 and 75 deg


def test_noise_free_campaign_recovers_everything():
    law = published_law("basalt", "5km/s")
    ds = synthetic_dataset([law], noise=0.0, seed=0)
    assert ds.attrs["synthetic"] == "yes" and json.loads(ds.attrs["synthetic_law"])[0]["Q0"] == law.Q0
    cf = fit_campaign(ds)
    lf = cf.laws[("basalt", law.velocity)]
    assert lf.law.Q0 == pytest.approx(law.Q0, rel=1e-6)
    assert lf.law.B == pytest.approx(law.B, rel=1e-6)
    assert lf.law.a == pytest.approx(law.a, abs=1e-7)
    assert lf.law.b == pytest.approx(law.b, abs=1e-7)
    assert lf.r_weak == pytest.approx(law.r_weak(), rel=1e-6)
    assert cf.slopes[("basalt", law.velocity)]["s"] == pytest.approx(law.s, rel=1e-9)
    ej = cf.ejection[("basalt", law.velocity)]
    # truth: v = (1 - f) sqrt(v_esc^2 + (1 m/s)^2) per radius
    r = ej.radius.values
    ve = escape_speed(4 / 3 * np.pi * r**3 * 2.7, r)
    np.testing.assert_allclose(ej.v0.values, np.hypot(ve, 100.0), rtol=1e-9)
    np.testing.assert_allclose(ej.v1.values, -np.hypot(ve, 100.0), rtol=1e-9)
    assert all(f.ok for _, f in cf.thresholds)


def test_seeded_and_noisy():
    law = published_law("basalt", "3km/s")
    a = synthetic_dataset([law], seed=4, noise=0.1)
    b = synthetic_dataset([law], seed=4, noise=0.1)
    np.testing.assert_array_equal(a.largest_remnant_mass.values, b.largest_remnant_mass.values)
    f = a.largest_remnant_mass.values / a.target_mass.values
    f0 = synthetic_dataset([law], seed=4, noise=0.0).largest_remnant_mass.values / a.target_mass.values
    rel = f / f0 - 1
    assert 0.08 < np.std(rel) < 0.12      # 10 % relative noise on 120 runs (std error of std ~ 6.5 %)


def test_bad_arguments():
    law = published_law("ice", "0.5km/s")
    with pytest.raises(ValueError, match="no Eq. 8 slope"):
        synthetic_dataset([law])
    with pytest.raises(ValueError, match="noise=1.5"):
        synthetic_dataset([published_law("ice", "3km/s")], noise=1.5)


def test_flagged_groups_reported_and_droppable():
    law = published_law("basalt", "3km/s")
    # aim every run too low in Q: f_design all above 0.5, so no group brackets f = 0.5
    ds = synthetic_dataset([law], noise=0.0, seed=0, f_design=(0.9, 0.8, 0.7), radii=PAPER_RADII[:5])
    cf = fit_campaign(ds)
    assert all("not_bracketed" in f.status for _, f in cf.thresholds)
    assert len([m for m in cf.messages if "do not bracket" in m]) == len(cf.thresholds)
    # the straight-line law is extrapolated exactly, so Q_D* is still right
    q = per_angle_threshold(law, PAPER_RADII[:5], PAPER_ANGLES)
    np.testing.assert_allclose(sorted(f.q_dstar for _, f in cf.thresholds), np.sort(q.ravel()), rtol=1e-9)
    cf2 = fit_campaign(ds, drop_flagged=True)
    assert cf2.dataset.sizes["mean"] == 0 and not cf2.laws


def test_failed_eq6_fit_is_a_message_not_fatal(monkeypatch):
    import qdstar.campaign as qc

    def boom(*a, **k):
        raise ValueError("no start found")

    monkeypatch.setattr(qc, "fit_threshold_law", boom)
    ds = synthetic_dataset([published_law("basalt", "3km/s")], noise=0.0, seed=0)
    cf = qc.fit_campaign(ds)
    assert not cf.laws
    assert any("Eq. 6 not fitted (no start found)" in m for m in cf.messages)
    assert np.isnan(cf.dataset.Q0.values).all() and cf.dataset.sizes["mean"] == 8
