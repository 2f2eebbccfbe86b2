"""Shock tests with exact solutions: Sod (1-D), Noh planar (1-D), Sedov (3-D, small; the >= 32^3
version with the 5 % bound is benchmarks/sph_core_verify.py), Sedov xi0 from the energy integral."""
import numpy as np
import pytest

from sph.simulation import Simulation
from sph.testproblems import (noh_exact_density, noh_particles, sedov_particles, sedov_shock_radius,
                              sedov_xi0, sod_l1, sod_particles)


def test_sedov_xi0_from_energy_integral():
    # published values: 1.15167 (gamma 5/3), 1.03275 (gamma 1.4) (e.g. Kamm & Timmes 2007)
    assert sedov_xi0(5 / 3) == pytest.approx(1.15167, abs=2e-5)
    assert sedov_xi0(1.4) == pytest.approx(1.03275, abs=5e-5)


def test_sod_l1_decreases_with_resolution():
    """Summation density (the gas-dynamics choice; continuity density gives 0.038, 0.029, 0.020,
    see benchmarks/results/sph_core.md)."""
    l1 = []
    for n in (100, 200, 400):
        p, mats = sod_particles(n)
        sim = Simulation(p, mats, density="summation")
        sim.run(0.2, progress=False)
        l1.append(sod_l1(p.x[:, 0], p.rho, 0.2))
        h = sim.history
        assert abs(h[-1]["momentum"][0] - h[0]["momentum"][0]) < 1e-14
        assert abs(h[-1]["total_energy"] / h[0]["total_energy"] - 1) < 5e-5
    # measured 0.0174, 0.0117, 0.0068
    assert l1[0] > l1[1] > l1[2]
    assert l1[2] < 0.01 and l1[0] / l1[2] > 2.0


def test_noh_planar_post_shock_density():
    """Summation density: measured 3.978 (-0.5 %).  With continuity density the plateau sits at
    4.39 (+9.7 %) at every resolution tried (200, 400): the continuity estimate of div v across
    the shock accumulates a density error that the summation density does not have."""
    t = 0.6
    p, mats, dx = noh_particles(200, "planar")
    sim = Simulation(p, mats, density="summation")
    sim.run(t, progress=False)
    r = np.abs(p.x[:, 0])
    sel = (r > 0.05) & (r < 0.15)           # behind the shock (at 0.2), away from wall heating (< 0.05)
    assert sel.sum() > 20
    rho_ex = noh_exact_density(r[sel], t, "planar")
    assert np.all(rho_ex == 4.0)
    err = np.abs(p.rho[sel] / 4.0 - 1).max()
    assert err < 0.10, err


def test_sedov_small_3d_shock_radius_and_energy():
    """16^3 particles (CI size): shock radius within 5 %, energy to 0.5 %.  Summation density, as
    in benchmarks/sph_core_verify.py (at 32^3 the continuity density of the central particles
    runs to zero and the run stalls)."""
    p, mats, dx = sedov_particles(16)
    t = 0.04
    sim = Simulation(p, mats, density="summation")
    sim.run(t, progress=False)
    R_ex = sedov_xi0(5 / 3) * t ** 0.4
    R = sedov_shock_radius(p.x, p.v, p.m, t)
    h = sim.history
    assert abs(h[-1]["total_energy"] / h[0]["total_energy"] - 1) < 5e-3    # measured 8.1e-4
    assert abs(R / R_ex - 1) < 0.05, (R, R_ex)                              # measured -2.9 %


@pytest.mark.slow
def test_sedov_32cubed_shock_radius_within_5_percent():
    """The issue's Sedov test: 32^3 = 32768 particles, gamma 5/3, E = rho = 1, t = 0.04.
    Measured R/R_exact - 1 = -1.7 %, energy -9.5e-4; 17 s on 2 idle cores (165 s at load 8)."""
    p, mats, dx = sedov_particles(32)
    t = 0.04
    sim = Simulation(p, mats, density="summation")
    sim.run(t, progress=False)
    R_ex = sedov_xi0(5 / 3) * t ** 0.4
    R = sedov_shock_radius(p.x, p.v, p.m, t)
    h = sim.history
    assert abs(h[-1]["total_energy"] / h[0]["total_energy"] - 1) < 5e-3
    assert abs(R / R_ex - 1) < 0.05, (R, R_ex)
    mom = np.abs(h[-1]["momentum"] - h[0]["momentum"]).max()
    assert mom < 1e-13 * np.sum(p.m * np.linalg.norm(p.v, axis=1))       # round-off
