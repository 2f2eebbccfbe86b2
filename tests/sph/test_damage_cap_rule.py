"""Damage growth up to the cap under both time-integration schemes (``FractureParams.cap_rule``).

The analytic problem: an isolated basalt particle (no neighbours: no pair terms, ``skip_isolated``)
at rho0 and u = 0 (P = 0) holds a frozen deviatoric tension S (no strength module, so dS/dt = 0).
Its local strain eps = S_max / E is constant, so a constant number n of its flaws is exceeded and

    D^(1/3)(t) = min(cap, r t),   r = n^(1/3) c_g / (2h),  c_g = 0.4 c_l,  cap = (n / n_tot)^(1/3)

(``sph.physics.fracture.damage``).  Between activations the rate is constant, so both schemes must
follow this line to round-off and then sit exactly at the cap.  Under the earlier rule ("rate":
zero rate at any state at or past the cap) the midpoint predictor passes the cap within half a step
of it, the corrector then adds dt * 0, and the particle stalls below its cap for good: the control
that shows the check can fail.
"""
from __future__ import annotations

import numpy as np
import pytest

from qdstar.tables import material
from sph.core.integrate import Integrator
from sph.core.particles import Particles
from sph.physics import eos
from sph.physics.fracture.damage import FractureParams
from sph.physics.solids import Fracture, SolidMaterial

from _solids_helpers import single_thread

H = 10.0                    # cm
N_TOT = 4                   # flaws per particle
STRAIN = 1e-3               # S_xx / E of the frozen tension


def _setup(scheme, rule):
    """Two isolated particles, 1 km apart: all 4 flaws exceeded (cap 1) and 2 of 4 (cap 0.79)."""
    M = material("basalt")
    x = np.array([[0.0, 0.0, 0.0], [1e5, 0.0, 0.0]])
    p = Particles.from_arrays(x, np.zeros((2, 3)), M.rho0 * (H / 1.2) ** 3, M.rho0, 0.0, H, dim=3, solid=True)
    p.enable_solid()
    p.set_flaws(np.array([0, N_TOT, 2 * N_TOT]), np.array([0.1, 0.2, 0.3, 0.5, 0.2, 0.4, 2.0, 3.0]) * STRAIN)
    p.S[:] = 0.0
    # deviatoric uniaxial-like tension: S = diag(2s, -s, -s), largest principal value 2s = E eps
    s = 0.5 * M.young_modulus * STRAIN
    p.S[:, 0, 0], p.S[:, 1, 1], p.S[:, 2, 2] = 2 * s, -s, -s
    cl = M.longitudinal_sound_speed
    n_exceeded = np.array([N_TOT, 2])
    rate = n_exceeded ** (1 / 3) * 0.4 * cl / (2 * H)
    cap = (n_exceeded / N_TOT) ** (1 / 3)
    # a step below the damage limit (0.1 / r), as when the Courant condition sets it in an impact:
    # D^(1/3) advances by 0.055 (0.044) per step, and the 18th step ends within half a step of the cap
    frac = Fracture([SolidMaterial.from_table("basalt")], FractureParams(cap_rule=rule))
    integ = Integrator(p, [eos.tillotson("basalt")], [frac], scheme=scheme, skip_isolated=True, threads=1,
                       dt_max=0.055 / rate[0])
    return p, integ, rate, cap


def _history(scheme, rule, n_steps=60):
    p, integ, rate, cap = _setup(scheme, rule)
    t, rows = 0.0, []
    with single_thread():
        for _ in range(n_steps):
            t += integ.step(t)
            rows.append((t, p.dcube.copy()))
    return rows, rate, cap, p, integ


@pytest.mark.parametrize("scheme", ["midpoint", "leapfrog"])
def test_damage_follows_the_analytic_line_and_stops_exactly_at_the_cap(scheme):
    rows, rate, cap, p, integ = _history(scheme, "clamp")
    assert np.array_equal(p.n_active, [4, 2])
    for t, dc in rows:
        np.testing.assert_allclose(dc, np.minimum(cap, rate * t), rtol=1e-9, atol=0)
    assert rows[-1][0] > 2.0 * (cap / rate).max()          # well past the time the cap is reached
    assert np.array_equal(rows[-1][1], cap)                  # exactly at the cap, as the clamp leaves it
    assert p.damage[0] == 1.0
    # at the cap nothing grows: no rate (the leapfrog reuses the last one) and no damage step limit
    assert np.all(p.ddcube == 0.0) and integ.dt_parts["Fracture"] == np.inf


def test_the_earlier_rule_stalls_the_midpoint_scheme_below_the_cap():
    """The control: with cap_rule "rate" the midpoint particle never reaches its cap."""
    rows, rate, cap, _, _ = _history("midpoint", "rate")
    assert rows[-1][0] > 2.0 * (cap / rate).max()
    gap = cap - rows[-1][1]
    assert np.all(gap > 1e-3), gap                           # measured: 0.010 and 0.008
    for t, dc in rows:                                       # the same line as "clamp" up to the stall
        if np.all(rate * t < cap - 0.06):
            np.testing.assert_allclose(dc, rate * t, rtol=1e-9, atol=0)


def test_bad_cap_rule_is_refused_in_one_line():
    with pytest.raises(ValueError) as e:
        FractureParams(cap_rule="zero")
    assert str(e.value) == "cap_rule='zero' is not allowed; use one of clamp, rate"
    from sph.runs.spec import check_options

    with pytest.raises(ValueError) as e:
        check_options({"damage_cap": "none"})
    assert str(e.value) == "damage_cap='none' is not allowed; use one of clamp, rate"
