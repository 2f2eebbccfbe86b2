"""The Murnaghan stand-in for a Tillotson material (``sph.physics.eos.murnaghan_from_tillotson``,
solver key ``eos = "murnaghan"``; docs/method.md#eos-ablation).

* K0 = A, n = 1 + 2B/A: P equals Tillotson's cold curve A mu + B mu^2 to second order in mu, so the
  difference at E = 0 is O(mu^3) (checked by its scaling with mu), and P does not depend on E.
* rho_limit: P = 0 below rho_limit rho0, the uncut c^2 there; elsewhere the plain formula.
* The impact solver builds it for every material of the scene and refuses an unknown ``eos``.
"""
from dataclasses import replace

import numpy as np
import pytest

from _option_helpers import check_cli_flag, check_scene_key_fingerprint
from qdstar.tables import material
from sph.physics import eos


@pytest.mark.parametrize("name", ["basalt", "ice"])
def test_cold_curve_to_second_order(name):
    m = material(name)
    mur = eos.murnaghan_from_tillotson(name)
    till = eos.tillotson(name)
    assert mur.params["K0"] == m.A and mur.params["n"] == pytest.approx(1 + 2 * m.B / m.A, rel=1e-15)
    assert mur.params["rho0"] == m.rho0
    mus = np.array([1e-3, 2e-3, 4e-3, -1e-3, -2e-3, -4e-3])
    dP = eos.evaluate(mur, (1 + mus) * m.rho0, 0.0 * mus)[0] - eos.evaluate(till, (1 + mus) * m.rho0, 0.0 * mus)[0]
    # third order: doubling mu multiplies the difference by 8 (to 1 %), and it is tiny against A mu
    for s in (1, -1):
        d1, d2, d4 = (dP[mus == s * k][0] for k in (1e-3, 2e-3, 4e-3))
        assert d2 / d1 == pytest.approx(8.0, rel=0.01) and d4 / d2 == pytest.approx(8.0, rel=0.01)
        assert abs(d4) < 1e-5 * m.A * 4e-3
    # no thermal pressure: P and c at fixed rho do not depend on E
    for eta in (0.95, 1.0, 1.2, 1.6):
        P, c2, c = eos.evaluate(mur, np.full(4, eta * m.rho0), np.array([0.0, 1e9, m.E_iv, 10 * m.E_cv]))
        assert np.all(P == P[0]) and np.all(c2 == c2[0])
    # while Tillotson's does: the ablation removes something
    Pt = eos.evaluate(till, np.full(2, 1.2 * m.rho0), np.array([0.0, m.E_cv]))[0]
    assert Pt[1] > 1.5 * Pt[0]


def test_rho_limit_cut_and_refusals():
    m = material("basalt")
    cut = eos.murnaghan_from_tillotson("basalt", rho_limit=0.9)
    full = eos.murnaghan_from_tillotson("basalt")
    eta = np.concatenate([np.linspace(0.2, 0.8999, 20), np.linspace(0.9, 1.5, 20)])
    P, c2, _ = eos.evaluate(cut, eta * m.rho0, 0.0 * eta)
    Pf, c2f, _ = eos.evaluate(full, eta * m.rho0, 0.0 * eta)
    below = eta < 0.9
    assert np.all(P[below] == 0.0) and np.all(Pf[below] < 0.0)
    assert np.array_equal(P[~below], Pf[~below]) and np.array_equal(c2, c2f)
    for bad in (1.0, -0.1, float("nan"), "0.9", True):
        with pytest.raises(ValueError, match="rho_limit"):
            eos.murnaghan_from_tillotson("basalt", rho_limit=bad)


def test_impact_solver_option():
    from sph.runs.solver import build
    from sph.runs.spec import ImpactSpec, check_options

    spec = ImpactSpec.from_Q(1e7, material="basalt", impactor_material="ice", velocity=3e5, target_radius=1e4,
                             angle=0.0, n_target=300, n_impactor=20, seed=1, options=(("eos", "murnaghan"),))
    _, sim, sopt = build(spec)
    mats = sim.integrator.materials
    assert sopt["eos"] == "murnaghan"
    assert sorted(mt.name for mt in mats) == ["basalt", "ice"]
    assert all(mt.kind == "murnaghan" and mt.params["rho_limit"] == 0.9 for mt in mats)
    _, sim_t, _ = build(replace(spec, options=()))
    assert all(mt.kind == "tillotson" for mt in sim_t.integrator.materials)
    with pytest.raises(ValueError, match="eos='anéos' is not allowed"):
        check_options({"eos": "anéos"})


def test_campaign_fingerprint_changes_only_for_the_ablation():
    check_scene_key_fingerprint("eos", "tillotson", "murnaghan", "vdw")


def test_cli_flag_reaches_the_spec_and_a_bad_value_is_one_line(tmp_path):
    check_cli_flag(tmp_path, "eos", "murnaghan", "aneos", "tillotson, murnaghan")
