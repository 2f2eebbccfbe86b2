"""The ceiling of individual time steps (``benchmarks.sph_speed_block_steps``) measures what it says.

* Its per-particle limits (``Integrator.particle_timesteps``) are the integrator's three limits:
  their minimum is the integrator's own step (``Integrator.timestep``) on an impact scene, before and
  after the contact, to round-off.
* The work fraction of power-of-two levels and of exact steps on hand-made limits.
"""
import numpy as np
import pytest

from benchmarks.sph_speed_block_steps import work_fractions


def test_work_fractions_of_known_limits():
    w_blk, w_ex = work_fractions(np.array([1.0, 2.0, 4.0, 8.0]), levels=6)
    assert w_blk == pytest.approx((1 + 1 / 2 + 1 / 4 + 1 / 8) / 4, rel=1e-15)
    assert w_ex == pytest.approx(w_blk, rel=1e-15)
    w_blk, w_ex = work_fractions(np.array([1.0, 3.9, 100.0]), levels=2)     # floor(log2) and the cap
    assert w_blk == pytest.approx((1 + 1 / 2 + 1 / 4) / 3, rel=1e-15)
    assert w_ex == pytest.approx((1 + 1 / 3.9 + 1 / 100) / 3, rel=1e-15)
    assert work_fractions(np.full(5, 7.0), levels=6) == (1.0, 1.0)


def test_particle_timesteps_reproduce_the_integrators_step():
    from sph.runs.solver import build
    from sph.runs.spec import ImpactSpec

    spec = ImpactSpec.from_Q(1e8, material="basalt", impactor_material="basalt", velocity=3e5, target_radius=1e6,
                             angle=0.0, n_target=400, n_impactor=30, seed=1, options=(("threads", 1),))
    _, sim, _ = build(spec)
    integ = sim.integrator
    seen = set()
    for _ in range(4):
        sim.run(1e9, progress=False, max_steps=15)
        integ.evaluate(sim.t)
        dt = integ.timestep()
        core = min(v for k, v in integ.dt_parts.items() if k in ("courant", "acceleration", "density"))
        lim = integ.particle_timesteps()
        assert lim.shape == (sim.p.n,) and np.all(lim > 0)
        assert lim.min() == pytest.approx(core, rel=1e-12)
        assert dt <= core
        seen.add(min(integ.dt_parts, key=integ.dt_parts.get))
    assert "courant" in seen
