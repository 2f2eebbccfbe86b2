"""Oscillating cantilever plate (Gray, Monaghan & Swift 2001): period within 5 % of the thin-plate
value and total energy (kinetic + internal, which holds the elastic work) drifting < 2 % over
two periods.  6 particle rows across the plate (378 particles), linear-consistency corrected
velocity gradient, artificial stress eps = 0.3, Courant 0.45 - the cheapest configuration that
passes; the benchmark benchmarks/sph_solids_plate.py runs the finer ones."""
import numpy as np
import pytest

from sph.integrate import Integrator
from sph.solids import solid_modules
from sph.testproblems.solid_problems import crossing_period, oscillating_plate

from _solids_helpers import run, single_thread


@pytest.mark.slow
def test_oscillating_plate_period_and_energy():
    p, eos, sm, info = oscillating_plate(ny=6)
    mods = solid_modules(sm, fracture=False, plastic=False, artificial_stress=0.3)
    integ = Integrator(p, eos, mods, artificial_stress=True, dp=info["dp"], correction=True,
                       alpha=1.0, beta=1.0, courant=0.45)
    T = info["period"]
    assert T == pytest.approx(0.254, abs=0.001)

    def energy():
        return 0.5 * np.sum(p.m * np.sum(p.v ** 2, axis=1)) + np.sum(p.m * p.u)

    e0 = energy()
    y0 = p.x[info["tip"], 1]  # tip displacement relative to its start (even ny: y0 = -dx/2)
    ts, ys, es = [0.0], [0.0], [e0]

    def record(t):
        ts.append(t)
        ys.append(p.x[info["tip"], 1] - y0)
        es.append(energy())

    with single_thread():
        run(integ, 2.0 * T, every=10, callback=record)
    Tm, zc = crossing_period(ts, ys)
    assert zc.size >= 3  # crossings at T/2, T, 3T/2
    assert abs(Tm / T - 1) < 0.05, (Tm, T)
    drift = (max(es) - min(es)) / e0
    assert drift < 0.02, drift
    # the tip really oscillates with the imposed amplitude ~ V_f c0 / omega
    amp = np.max(np.abs(ys))
    assert 0.5 < amp / (info["tip_speed"] * T / (2 * np.pi)) < 1.5
