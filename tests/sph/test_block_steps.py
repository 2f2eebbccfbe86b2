"""scheme="block": the midpoint rule with a power-of-two step per particle (sph.core.block_steps).

Asserted: with one level a block is one step of the midpoint scheme, bit for bit, on an impact
scene with every solid module (strength, plasticity, fracture, density floor, ballistic particles);
with six levels the Sedov blast (cold gas around a hot centre: the case that needs the wake-up)
keeps its shock radius and energy within the global scheme's bounds, with fewer evaluations, and
momentum to a stated bound (a block scheme does not conserve it to round-off); the Sod tube's L1
error equals the global scheme's to 2 %; a strength-regime impact gives the global scheme's
largest remnant within 0.01; a checkpoint restart repeats the run bit for bit; the bin rules
(nesting, limiter and wake-up on neighbours within the support) on hand-made states; lists built
with the small particles' h raised (``small_h_reach``) miss no pair, are rebuilt less often and
change the state by round-off only; the campaign key and the ``--scheme`` flag; bad options are
refused.
"""
import numpy as np
import pytest

from sph.core.block_steps import (MAX_BIN, TICKS_PER_BLOCK, _END, _IDLE, _limit_bins, _next_event, _own_bins,
                                  _predict, _roles, _wake)
from sph.core.integrate import Integrator
from sph.core.options import SolverOptions
from sph.core.simulation import Simulation
from sph.setup.testproblems import sedov_particles, sedov_shock_radius, sedov_xi0, sod_l1, sod_particles

from _option_helpers import check_cli_flag, check_scene_key_fingerprint
from _solids_helpers import single_thread


def _impact(options, n_target=600, n_impactor=40):
    from sph.runs.solver import build
    from sph.runs.spec import ImpactSpec

    spec = ImpactSpec.from_Q(1e8, material="basalt", impactor_material="basalt", velocity=5e5, target_radius=1e5,
                             angle=30.0, n_target=n_target, n_impactor=n_impactor, seed=1,
                             options=(("threads", 1),) + tuple(options))
    return build(spec)[1]


def test_one_level_is_the_midpoint_scheme_bit_for_bit():
    a = _impact((("scheme", "midpoint"), ("symmetric", False)))
    b = _impact((("scheme", "block"), ("block_levels", 1), ("small_h_reach", 0.0)))
    for sim in (a, b):
        sim.run(1e9, progress=False, max_steps=80)
    assert a.t == b.t and a.integrator.n_evaluations == b.integrator.n_evaluations
    for name in ("x", "v", "rho", "u", "h", "S", "dcube", "damage", "n_active"):
        assert np.array_equal(getattr(a.p, name), getattr(b.p, name)), name
    assert np.abs(a.p.S).max() > 0 and a.p.damage.max() > 0       # the waves and the damage started
    assert b.integrator._blocks.particle_evaluations == 160 * b.p.n


def test_small_particle_reach_changes_rebuilds_not_results():
    """Lists built with the projectile's h doubled (small_h_reach = 1) are rebuilt less often; the
    sums add the same terms, so the states agree to round-off (the rebuilds fall at other steps,
    which reorders them)."""
    a = _impact((("small_h_reach", 0.0),))
    b = _impact((("small_h_reach", 1.0),))
    for sim in (a, b):
        sim.run(1e9, progress=False, max_steps=80)
    assert b.integrator.nl.n_builds < 0.7 * a.integrator.nl.n_builds
    assert a.t == pytest.approx(b.t, rel=1e-12)
    for name in ("x", "v", "rho", "u", "S", "dcube"):
        va, vb = getattr(a.p, name), getattr(b.p, name)
        assert np.allclose(va, vb, rtol=1e-9, atol=1e-12 * np.abs(va).max()), name


def test_no_pair_within_the_support_is_missed_with_the_small_particle_reach():
    """At every evaluation of a block-scheme impact through the contact (the projectile's fast
    small particles built with twice their h), every pair with r < h_i + h_j is in the list."""
    from test_ballistic import _CheckList

    sim = _impact((("scheme", "block"), ("small_h_reach", 1.0)))
    chk = _CheckList()
    chk.setup(sim.p, sim.integrator)
    sim.integrator.modules.append(chk)
    sim.run(1e9, progress=False, max_steps=12)
    assert sim.integrator.small_h_reach == 1.0 and chk.n_checked > 50
    assert np.abs(sim.p.S).max() > 0


def _sedov(**kw):
    p, mats, dx = sedov_particles(16)
    t = 0.04
    with single_thread():
        sim = Simulation(p, mats, density="summation", **kw)
        sim.run(t, progress=False)
    R = sedov_shock_radius(p.x, p.v, p.m, t) / (sedov_xi0(5 / 3) * t ** 0.4) - 1
    h = sim.history
    dE = h[-1]["total_energy"] / h[0]["total_energy"] - 1
    dP = np.abs(h[-1]["momentum"] - h[0]["momentum"]).max() / np.sum(p.m * np.linalg.norm(p.v, axis=1))
    return sim, R, dE, dP


def test_sedov_blast_with_six_levels():
    glob, R0, dE0, _ = _sedov()
    sim, R, dE, dP = _sedov(scheme="block", block_levels=6)
    b = sim.integrator._blocks
    # measured: R -2.91 % (global -2.91 %), energy +4.9e-5 (global -8.1e-4)
    assert abs(R) < 0.05 and abs(R - R0) < 0.005, (R, R0)
    assert abs(dE) < 5e-3
    # momentum: each particle is updated with its own step (measured 3.0e-6 of sum m|v|)
    assert dP < 1e-4
    assert b.deepest_bin >= 3 and b.n_woken > 0
    # measured: 25.4 evaluations per particle against the global scheme's 92
    assert b.particle_evaluations < 0.5 * glob.integrator.n_evaluations * sim.p.n


def test_sod_tube_with_six_levels():
    for n in (100, 400):
        res = []
        for kw in ({}, {"scheme": "block", "block_levels": 6}):
            p, mats = sod_particles(n)
            sim = Simulation(p, mats, density="summation", **kw)
            sim.run(0.2, progress=False)
            res.append(sod_l1(p.x[:, 0], p.rho, 0.2))
            h = sim.history
            assert abs(h[-1]["total_energy"] / h[0]["total_energy"] - 1) < 1e-4     # measured 2.5e-5
        assert res[1] == pytest.approx(res[0], rel=0.02), res                         # measured 0.0174, 0.0068


def test_strength_regime_impact_keeps_the_largest_remnant():
    """3 m basalt target, 5 km/s head-on at Q = 2.7e6 erg/g (near Q_D*: the projectile's particles
    hold the global step), 2000 target particles: measured f = 0.8074 (midpoint) and 0.8079
    (block, six levels), 2340 steps against 173 blocks, 20.1 s against 10.4 s."""
    from sph.runs.solver import simulate
    from sph.runs.spec import ImpactSpec

    f = []
    for opts in ((), (("scheme", "block"), ("block_levels", 6))):
        spec = ImpactSpec.from_Q(2.7e6, material="basalt", velocity=5e5, target_radius=300.0, angle=0.0,
                                 n_target=2000, seed=1, options=(("threads", 1),) + opts)
        r = simulate(spec)
        f.append(r["largest_remnant_mass"] / r["target_mass"])
    assert 0.3 < f[0] < 0.95
    assert abs(f[1] - f[0]) < 0.01, f


def test_checkpoint_restart_repeats_the_run(tmp_path):
    """Blocks end on synchronised states, so a checkpoint holds everything: the run restarted
    from it repeats the uninterrupted one bit for bit (bins are recomputed at each block)."""
    from sph.physics import eos
    from test_core_hydro import _blob

    p = _blob(800, seed=3)
    kw = dict(skin=0.2, scheme="block", block_levels=4)
    a = Simulation(p.copy(), [eos.ideal_gas(5 / 3)], **kw)
    a.run(0.01, checkpoint_dt=0.005, output_dir=tmp_path / "a", progress=False)
    b = Simulation(p.copy(), [eos.ideal_gas(5 / 3)], **kw)
    b.run(0.005, checkpoint_dt=0.005, output_dir=tmp_path / "b", progress=False)
    c = Simulation.from_checkpoint(tmp_path / "b" / "checkpoint.nc")
    assert c.integrator.scheme == "block" and c.integrator._blocks.levels == 4
    c.run(0.01, progress=False)
    assert c.steps == a.steps and a.integrator._blocks.deepest_bin >= 1
    for name in ("x", "v", "rho", "u", "h"):
        assert np.array_equal(getattr(a.p, name), getattr(c.p, name)), name


def test_bins_nest_limit_and_wake():
    n = 4
    T = np.int64(0)
    dt_top = 1.0
    dt_own = np.array([1.0, 0.3, 0.126, 2.0])
    role = np.full(n, _END, np.uint8)
    bins = np.zeros(n, np.int64)
    length = np.zeros(n, np.int64)
    t0 = np.zeros(n, np.int64)
    phase = np.zeros(n, np.uint8)
    woken = np.zeros(n, np.int64)
    _own_bins(T, dt_own, dt_top, role, True, bins, length, t0, phase, woken)
    # the smallest k with 2^-k <= dt_i
    assert bins.tolist() == [0, 2, 3, 0]
    assert length.tolist() == [TICKS_PER_BLOCK, TICKS_PER_BLOCK >> 2, TICKS_PER_BLOCK >> 3, TICKS_PER_BLOCK]
    # limiter: particle 0's neighbour 2 is in bin 3, so 0 goes to bin 2; 3's neighbour 0 (now 2): bin 1;
    # particle 1 (bin 2) is in 0's list but beyond h_0 + h_1: a list entry, not a neighbour
    x = np.array([[0.0, 0, 0], [5.0, 0, 0], [0.5, 0, 0], [1.0, 0, 0]])
    h = np.ones(n)
    order = np.array([0, 3], np.int64)
    start = np.array([0, 2, 3], np.int64)
    nb = np.array([2, 1, 0], np.int32)
    assert _limit_bins(order, start, nb, x, h, T, role, True, bins, length) == 2
    assert bins.tolist() == [2, 2, 3, 1]
    bins[1] = 9
    assert _limit_bins(order, start, nb, x, h, T, role, True, bins, length) == 0 and bins[0] == 2
    bins[1] = 2
    # nesting: at the middle of a bin-1 step a particle can only start in bin >= 2
    role[:] = _IDLE
    role[3] = _END
    bins[3] = 0
    Tm = TICKS_PER_BLOCK >> 2       # a quarter of the block
    _own_bins(Tm, np.array([9.0, 9.0, 9.0, 9.0]), dt_top, role, False, bins, length, t0, phase, woken)
    assert bins[3] == 2 and t0[3] == Tm
    # wake-up: particle 1 starts in bin 5 beside particle 0 in bin 0: 0 ends at the next tick on
    # the grid of bin 4
    bins[:] = [0, 5, 0, 0]
    length[:] = [TICKS_PER_BLOCK, TICKS_PER_BLOCK >> 5, TICKS_PER_BLOCK, TICKS_PER_BLOCK]
    t0[:] = 0
    role[:] = _IDLE
    role[1] = _END
    woken[:] = 0
    Tw = 3 * (TICKS_PER_BLOCK >> 6)
    order = np.array([1], np.int64)
    start = np.array([0, 2], np.int64)
    nb = np.array([0, 3], np.int32)
    x[1] = [0.3, 0, 0]              # 0 is within support of 1, 3 (at 1.0, h 0.1) is not
    h[3] = 0.1
    h[1] = 0.5
    assert _wake(order, start, nb, x, h, Tw, role, bins, t0, length, woken) == 1 and woken[3] == 0
    g = TICKS_PER_BLOCK >> 4
    assert woken[0] == g and woken[0] > Tw
    # ... and that is the next event, at which particle 0's step ends
    phase[:] = 1
    t0[1], phase[1] = Tw, 0         # particle 1's middle is at g too
    assert _next_event(t0, length, phase, woken) == g
    r = np.zeros(n, np.uint8)
    n_mid, n_end = _roles(np.int64(g), t0, length, phase, woken, r)
    assert r[0] == 3 and r[1] == 1 and (n_mid, n_end) == (1, 1)
    # the woken particle is predicted over its g ticks along fh (past its middle), particle 1 over
    # g - Tw along f0 (before its middle: its predictor state)
    y0, f0, fh, y = np.array([1.0, 2.0, 3.0, 4.0]), np.full(n, 5.0), np.full(n, 7.0), np.zeros(n)
    tick = 1e-12
    _predict((y,), (y0,), (f0,), (fh,), np.int64(g), t0, phase, tick)
    assert y[0] == 1.0 + float(g) * tick * 7.0 and y[1] == 2.0 + float(g - Tw) * tick * 5.0
    assert MAX_BIN == 40


def test_bad_block_options_are_refused():
    for bad in (0, 31, 2.5, True):
        with pytest.raises(ValueError, match="block_levels"):
            SolverOptions(block_levels=bad)
    p, mats = sod_particles(20)
    with pytest.raises(ValueError, match="symmetric=True is not allowed with scheme='block'"):
        Integrator(p, mats, scheme="block", symmetric=True)


def test_campaign_key_and_cli_flag(tmp_path):
    """``[scene] scheme = "block"`` gives campaign runs of their own (the default keeps the
    fingerprint of the committed runs); ``--scheme`` of impact/qdstar reaches the spec and a bad
    value is one error line."""
    check_scene_key_fingerprint("scheme", "midpoint", "block", "rk4")
    check_cli_flag(tmp_path, "scheme", "block", "rk4", "midpoint, leapfrog, block")
