"""Benz & Asphaug (1994)'s von Mises factor as an option (solver key ``yield_return = "ba94"``,
``sph.physics.strength``).

* A state past the surface at sqrt(3 J2) = k Y returns to Y radially and to Y/k with the factor
  Y^2/(3 J2); both keep the direction, and a state inside the surface is untouched by either.
* The two agree to first order in the overshoot d: Y (1 - d + O(d^2)) against Y.
* The option reaches the Strength module of an impact run, is refused when unknown (Python API,
  campaign file, command line: one line, nothing written), and its default keeps a campaign's
  fingerprint.
"""
from dataclasses import replace

import numpy as np
import pytest

from _option_helpers import check_cli_flag, check_scene_key_fingerprint
from qdstar.tables import material
from sph.physics.strength import YIELD_RETURNS, j2, von_mises_return


def _deviator(vm, seed=0):
    """A random traceless symmetric 3x3 with sqrt(3 J2) = vm."""
    S = np.random.default_rng(seed).normal(size=(3, 3))
    S = 0.5 * (S + S.T)
    S -= np.trace(S) / 3 * np.eye(3)
    return S * vm / np.sqrt(3 * j2(S[None])[0])


def _returned(vm_trial, Y0, squared, u=0.0, Em=None):
    """(returned S, trial S, yielded flag) of one basalt particle (E_melt of the table unless given)."""
    Em = material("basalt").melt_energy if Em is None else Em
    S = _deviator(vm_trial)[None].copy()
    S_in = S.copy()
    flag = np.zeros(1, np.int8)
    von_mises_return(S, np.array([u]), np.array([Y0]), np.array([Em]), np.zeros(1, np.int32), flag, squared)
    return S[0], S_in[0], int(flag[0])


@pytest.mark.parametrize("k", [1.5, 2.0, 4.0])
def test_ba94_factor_returns_a_trial_at_k_Y_to_Y_over_k(k):
    Y0 = material("basalt").yield_strength
    for squared, target in ((False, Y0), (True, Y0 / k)):
        S, S_in, flag = _returned(k * Y0, Y0, squared)
        vm = np.sqrt(3 * j2(S[None])[0])
        assert flag == 1
        assert vm == pytest.approx(target, rel=1e-13)
        np.testing.assert_allclose(S / vm, S_in / (k * Y0), rtol=1e-12, atol=1e-15)   # direction kept


def test_both_leave_an_elastic_state_alone_and_use_the_melt_softened_Y():
    bas = material("basalt")
    Y0, Em = bas.yield_strength, bas.melt_energy
    for squared in (False, True):
        S, S_in, flag = _returned(0.9 * Y0, Y0, squared, Em=Em)
        assert flag == 0 and np.array_equal(S, S_in)
        # at u = E_melt / 2 the surface is Y0 / 2: a trial at Y0 is 2x past it
        S, _, _ = _returned(Y0, Y0, squared, u=0.5 * Em, Em=Em)
        assert np.sqrt(3 * j2(S[None])[0]) == pytest.approx(0.25 * Y0 if squared else 0.5 * Y0, rel=1e-13)


def test_the_two_agree_to_first_order_in_the_overshoot():
    Y0 = material("basalt").yield_strength
    for d in (1e-2, 1e-3, 1e-4):
        ba, _, _ = _returned((1 + d) * Y0, Y0, True)
        rad, _, _ = _returned((1 + d) * Y0, Y0, False)
        gap = 1 - np.sqrt(3 * j2(ba[None])[0]) / np.sqrt(3 * j2(rad[None])[0])
        assert gap == pytest.approx(d, rel=2 * d)       # Y(1 - d + O(d^2)) against Y


def test_solver_option_reaches_strength_and_is_checked():
    from sph.physics.solids import Strength
    from sph.runs.solver import build
    from sph.runs.spec import ImpactSpec, check_options

    assert YIELD_RETURNS == ("radial", "ba94")
    spec = ImpactSpec.from_Q(1e7, material="basalt", impactor_material="basalt", velocity=3e5, target_radius=1e4,
                             angle=0.0, n_target=300, n_impactor=20, seed=1, options=(("yield_return", "ba94"),))
    _, sim, sopt = build(spec)
    strength = [m for m in sim.modules if isinstance(m, Strength)]
    assert sopt["yield_return"] == "ba94" and len(strength) == 1 and strength[0].yield_return == "ba94"
    _, sim_r, sopt_r = build(replace(spec, options=()))
    assert sopt_r["yield_return"] == "radial"
    assert [m.yield_return for m in sim_r.modules if isinstance(m, Strength)] == ["radial"]
    with pytest.raises(ValueError, match="yield_return='tresca' is not allowed; use one of radial, ba94"):
        check_options({"yield_return": "tresca"})
    with pytest.raises(ValueError, match="yield_return='tresca' is not allowed"):
        Strength(["basalt"], yield_return="tresca")


def test_campaign_fingerprint_changes_only_for_the_ablation():
    check_scene_key_fingerprint("yield_return", "radial", "ba94", "tresca")


def test_cli_flag_reaches_the_spec_and_a_bad_value_is_one_line(tmp_path):
    check_cli_flag(tmp_path, "yield_return", "ba94", "tresca", "radial, ba94")
