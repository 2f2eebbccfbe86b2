"""Speed of the sph core for 3-D hydrodynamics: pair interactions/s, particle-steps/s, time per
step against N, on 1 and 2 threads.

    python -m benchmarks.sph_core_perf [--sizes 1e4 1e5 1e6] [--threads 1 2] [--steps 2]

Set-up: a cubic lattice (jittered by 5 % of the spacing) of ideal gas at uniform density with
small random velocities, h = 1.2 dx (about 57 neighbours with r < h_i + h_j).  "Pair interactions"
are ordered neighbour pairs (i, j) with r_ij < h_i + h_j, counted once per force evaluation.
Reported: neighbour-list build time (skin 0.1), one hydro pair loop (on that list), one full
integrator step (two evaluations, EOS, updates; neighbour rebuilds as they occur).
Writes benchmarks/output/sph_core_perf.json and prints a markdown table.
"""
from __future__ import annotations

import argparse
import json
import os
import time
from pathlib import Path

import numba
import numpy as np

from sph import eos
from sph.hydro import hydro_pair_loop
from sph.integrate import Integrator
from sph.neighbours import NeighbourList
from sph.particles import Particles


def lattice_gas(n_target: int, seed: int = 0) -> Particles:
    k = int(round(n_target ** (1 / 3)))
    dx = 1.0 / k
    g = (np.arange(k) + 0.5) * dx
    X, Y, Z = np.meshgrid(g, g, g, indexing="ij")
    n = k ** 3
    rng = np.random.default_rng(seed)
    p = Particles(n, 3)
    p.x[:, 0], p.x[:, 1], p.x[:, 2] = X.ravel(), Y.ravel(), Z.ravel()
    p.x[:] += 0.05 * dx * rng.normal(size=(n, 3))
    p.v[:] = 0.01 * rng.normal(size=(n, 3))
    p.m[:] = dx ** 3
    p.rho[:] = 1.0
    p.u[:] = 1.0
    p.h[:] = 1.2 * dx
    return p


def _best(f, repeat):
    ts = []
    for _ in range(repeat):
        t0 = time.perf_counter()
        f()
        ts.append(time.perf_counter() - t0)
    return min(ts)


def bench(n_target, threads, steps, repeat):
    numba.set_num_threads(threads)
    p = lattice_gas(n_target)
    mats = [eos.ideal_gas(5 / 3)]
    kind, par = eos.pack(mats)
    eos.eos_all(p.rho, p.u, p.mat, kind, par, p.P, p.cs)
    nl = NeighbourList(p.n, 3, skin=0.1)
    nl.build(p.x, p.h)                                   # warm-up (compilation is cached)
    t_build = _best(lambda: nl.build(p.x, p.h), repeat)
    i, j = nl.pairs()
    r = np.linalg.norm(p.x[i] - p.x[j], axis=1)
    n_true = int(np.count_nonzero(r < p.h[i] + p.h[j]))
    del i, j, r
    mm = np.zeros(p.n)
    args = (nl.order, nl.start, nl.nb, p.x, p.v, p.m, p.rho, p.P, p.cs, p.h, 3, 1.0, 2.0, p.drho, p.dv, p.du, mm)
    hydro_pair_loop(*args)
    t_loop = _best(lambda: hydro_pair_loop(*args), repeat)
    integ = Integrator(p, mats, skin=0.1, threads=threads)
    t = 0.0
    t += integ.step(t)                                   # warm-up step
    b0 = integ.nl.n_builds
    t0 = time.perf_counter()
    for _ in range(steps):
        t += integ.step(t)
    t_step = (time.perf_counter() - t0) / steps
    return {"n": p.n, "threads": threads, "pairs_per_particle": n_true / p.n,
            "stored_pairs_per_particle": nl.n_pairs / p.n,
            "t_build_s": t_build, "t_pair_loop_s": t_loop, "pair_interactions_per_s": n_true / t_loop,
            "t_step_s": t_step, "particle_steps_per_s": p.n / t_step,
            "rebuilds_per_step": (integ.nl.n_builds - b0) / steps}


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--sizes", nargs="+", type=float, default=[1e4, 1e5, 1e6])
    ap.add_argument("--threads", nargs="+", type=int, default=[1, 2])
    ap.add_argument("--steps", type=int, default=2)
    ap.add_argument("--repeat", type=int, default=2)
    args = ap.parse_args(argv)
    rows = []
    load = os.getloadavg()
    for n in args.sizes:
        for th in args.threads:
            row = bench(int(n), th, args.steps, args.repeat)
            rows.append(row)
            print(json.dumps(row), flush=True)
    out = Path(__file__).resolve().parent / "output"
    out.mkdir(exist_ok=True)
    (out / "sph_core_perf.json").write_text(json.dumps({"load_average_at_start": load,
                                                        "load_average_at_end": os.getloadavg(),
                                                        "rows": rows}, indent=1))
    print(f"\nload average at start {load[0]:.1f}, at end {os.getloadavg()[0]:.1f} (2 cores, shared)\n")
    print("| N | threads | pairs/particle | build (s) | pair loop (s) | pair interactions/s | step (s) | particle-steps/s |")
    print("|---|---|---|---|---|---|---|---|")
    for r in rows:
        print(f"| {r['n']} | {r['threads']} | {r['pairs_per_particle']:.1f} | {r['t_build_s']:.3g} | "
              f"{r['t_pair_loop_s']:.3g} | {r['pair_interactions_per_s']:.3g} | {r['t_step_s']:.3g} | "
              f"{r['particle_steps_per_s']:.3g} |")


if __name__ == "__main__":
    main()
