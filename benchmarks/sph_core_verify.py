"""Run time against error for the sph core: Sod L1 density error and Sedov shock-radius error
against resolution and wall time; Noh planar and spherical post-shock density.

    python -m benchmarks.sph_core_verify [--quick]

Writes benchmarks/output/sph_core_verify_<problems>.json, sph_core_verify.png (error against wall time and
resolution) and prints a markdown table (copied into benchmarks/results/sph_core.md by hand).
Pass/fail lines restate the issue's bounds: Sedov >= 32^3 within 5 % and energy to 0.5 %, Noh
within 10 % of 4 (planar) and 64 (spherical) away from the wall-heating zone.
"""
from __future__ import annotations

import argparse
import json
import os
import time
from pathlib import Path

import numpy as np

from sph.simulation import Simulation
from sph.testproblems import (noh_exact_density, noh_particles, sedov_particles, sedov_shock_radius,
                              sedov_xi0, sod_l1, sod_particles)

OUT = Path(__file__).resolve().parent / "output"


def run_sod(n, density="summation"):
    p, mats = sod_particles(max(n, 8))
    sim = Simulation(p, mats, density=density)
    t0 = time.perf_counter()
    sim.run(0.2, progress=False)
    wall = time.perf_counter() - t0
    h = sim.history
    return {"problem": "sod", "density": density, "n": n, "N": p.n, "steps": sim.steps, "wall_s": wall,
            "L1_density": sod_l1(p.x[:, 0], p.rho, 0.2),
            "energy_error": h[-1]["total_energy"] / h[0]["total_energy"] - 1}


def run_sedov(n, t=0.04):
    p, mats, dx = sedov_particles(n)
    sim = Simulation(p, mats, density="summation")
    t0 = time.perf_counter()
    sim.run(t, progress=False)
    wall = time.perf_counter() - t0
    R_ex = sedov_xi0(5 / 3) * t ** 0.4
    R = sedov_shock_radius(p.x, p.v, p.m, t)
    h = sim.history
    return {"problem": "sedov", "density": "summation", "n": n, "N": p.n, "steps": sim.steps, "wall_s": wall, "R": R, "R_exact": R_ex,
            "radius_error": R / R_ex - 1, "R_density_method": sedov_shock_radius(p.x, None, p.rho, t, method="density"),
            "energy_error": h[-1]["total_energy"] / h[0]["total_energy"] - 1}


def run_noh(n, geometry, t=0.6, density="continuity"):
    p, mats, dx = noh_particles(n, geometry)
    sim = Simulation(p, mats, density=density)
    t0 = time.perf_counter()
    sim.run(t, progress=False)
    wall = time.perf_counter() - t0
    r = np.abs(p.x[:, 0]) if geometry == "planar" else np.sqrt((p.x ** 2).sum(axis=1))
    post = 4.0 if geometry == "planar" else 64.0
    lo, hi = (0.05, 0.15) if geometry == "planar" else (0.08, 0.16)
    sel = (r > lo) & (r < hi)
    assert np.all(noh_exact_density(r[sel], t, geometry) == post)
    rho = p.rho[sel]
    edges = np.linspace(0.0, 0.3, 16)
    idx = np.digitize(r, edges) - 1
    prof = [float(p.rho[idx == k].mean()) if np.any(idx == k) else None for k in range(15)]
    return {"profile_r": (0.5 * (edges[1:] + edges[:-1])).tolist(), "profile_rho": prof,"problem": f"noh_{geometry}", "density": density, "n": n, "N": p.n, "steps": sim.steps, "wall_s": wall,
            "window": [lo, hi], "n_in_window": int(sel.sum()), "rho_mean": float(rho.mean()),
            "rho_min": float(rho.min()), "rho_max": float(rho.max()),
            "max_rel_error": float(np.abs(rho / post - 1).max()), "mean_rel_error": float(rho.mean() / post - 1)}


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="smaller sizes (smoke test)")
    ap.add_argument("--only", nargs="*", default=None, help="any of: sod sedov noh_planar noh_spherical")
    ap.add_argument("--noh-spherical-n", type=int, default=50, help="lattice points across the sphere")
    args = ap.parse_args(argv)
    only = set(args.only or ["sod", "sedov", "noh_planar", "noh_spherical"])
    OUT.mkdir(exist_ok=True)
    rows = []
    load0 = os.getloadavg()
    run_sod(20, "summation")          # warm-up: load the compiled kernels before timing anything
    run_sod(20, "continuity")
    if "sod" in only:
        for density in ("summation", "continuity"):
            for n in ((100, 200) if args.quick else (100, 200, 400, 800, 1600)):
                rows.append(run_sod(n, density))
                print(json.dumps(rows[-1]), flush=True)
    if "sedov" in only:
        for n in ((16,) if args.quick else (16, 24, 32)):
            rows.append(run_sedov(n))
            print(json.dumps(rows[-1]), flush=True)
    if "noh_planar" in only:
        for density in ("summation", "continuity"):
            for n in ((100,) if args.quick else (200, 400)):
                rows.append(run_noh(n, "planar", density=density))
                print(json.dumps(rows[-1]), flush=True)
    if "noh_spherical" in only:
        rows.append(run_noh(24 if args.quick else args.noh_spherical_n, "spherical"))
        print(json.dumps(rows[-1]), flush=True)
    tag = "_".join(sorted(only))
    (OUT / f"sph_core_verify_{tag}.json").write_text(json.dumps({"load_average": [load0, os.getloadavg()],
                                                          "rows": rows}, indent=1))
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    fig, ax = plt.subplots(1, 2, figsize=(10, 4))
    sod = [r for r in rows if r["problem"] == "sod"]
    sed = [r for r in rows if r["problem"] == "sedov"]
    for a, key in ((ax[0], "n"), (ax[1], "wall_s")):
        for dens, mk in (("summation", "o-"), ("continuity", "o--")):
            ss = [r for r in sod if r["density"] == dens]
            if ss:
                a.loglog([r[key] for r in ss], [r["L1_density"] for r in ss], mk, label=f"Sod L1(rho), {dens}")
        if sed:
            a.loglog([r[key] for r in sed], [max(abs(r["radius_error"]), 1e-4) for r in sed], "s-",
                     label="Sedov |R/R_exact - 1|")
        a.set_xlabel({"n": "particles per unit length (Sod: n_left; Sedov: n per side)", "wall_s": "wall time (s)"}[key])
        a.set_ylabel("error")
        a.grid(True, which="both", alpha=0.3)
        a.legend()
    fig.suptitle("sph core: error against resolution and wall time (2 shared cores)")
    fig.tight_layout()
    if sod or sed:
        fig.savefig(OUT / "sph_core_verify.png", dpi=120)
    print("\n| problem | density | n | N | steps | wall (s) | error | energy error | pass |")
    print("|---|---|---|---|---|---|---|---|---|")
    for r in rows:
        if r["problem"] == "sod":
            err, ok = f"L1 = {r['L1_density']:.4f}", "-"
        elif r["problem"] == "sedov":
            err = f"R/R_ex - 1 = {r['radius_error']:+.4f}"
            ok = ("yes" if abs(r["radius_error"]) < 0.05 and abs(r["energy_error"]) < 5e-3 else "no") if r["n"] >= 32 else "-"
        else:
            err = f"rho in {r['window']}: mean {r['rho_mean']:.3g}, max rel err {r['max_rel_error']:.3f}"
            ok = "yes" if r["max_rel_error"] < 0.10 else "no"
        ee = f"{r['energy_error']:+.2e}" if "energy_error" in r else ""
        print(f"| {r['problem']} | {r['density']} | {r['n']} | {r['N']} | {r['steps']} | {r['wall_s']:.1f} | {err} | {ee} | {ok} |")
    print(f"\nload average {load0[0]:.1f} -> {os.getloadavg()[0]:.1f} (2 cores shared with other jobs)")


if __name__ == "__main__":
    main()
