"""Benchmark: wall time of the end-of-run analysis (fragments + bound aggregate) at 1e4 and 1e5 particles.

Run:  python -m benchmarks.sph_analysis_timing [--sizes 10000 100000]

The state is synthetic but shaped like a gravity-regime outcome: a 10 km basalt sphere (hcp
lattice) cut into ~N/50 Voronoi cells by fully damaged cell walls (particles within 0.6 dx of
a wall have D = 1), a random half of the cells shattered (D = 1), and an expansion velocity field
v = 0.8 v_esc (r/R) r_hat plus a random rigid kick of 0.3 v_esc per cell, so that part of the mass
is bound and part escapes.  Timings: fragments (FoF + moments), bound aggregate (potential method
"auto": exact direct sum up to 20,000 units, pytreegrav tree above), and, at the smallest size,
the tree-vs-direct difference of the aggregate mass.  Numba compilation is timed separately (the
first call on a small state).  Writes benchmarks/output/sph_analysis_timing.json and the summary
benchmarks/results/sph_analysis_timing.md.
"""
from __future__ import annotations

import argparse
import json
import math
import os
import platform
import tempfile
import time
from pathlib import Path

import numpy as np
from scipy.spatial import cKDTree

from sph.aggregates import find_bound_aggregate
from sph.arrangements import sphere
from sph.fragments import find_fragments
from sph.lithostatic import G_CGS

HERE = Path(__file__).resolve().parent
OUT = HERE / "output" / "sph_analysis_timing.json"
SUMMARY = HERE / "results" / "sph_analysis_timing.md"


def _atomic(path: Path, text: str):
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(prefix=path.name + ".", suffix=".tmp", dir=path.parent)
    with os.fdopen(fd, "w") as fh:
        fh.write(text)
    os.replace(tmp, path)


def synthetic_state(n: int, radius: float = 1e6, seed: int = 0):
    """(x, v, m, h, damage) of the synthetic shattered target described in the module notes."""
    rng = np.random.default_rng(seed)
    a = sphere(radius, n, 2.7, kind="hcp")
    x, m = a.positions, a.masses
    h = np.full(a.n, 1.2 * a.spacing)
    k = max(4, a.n // 50)
    seeds = rng.uniform(-radius, radius, (4 * k, 3))
    seeds = seeds[np.linalg.norm(seeds, axis=1) < radius][:k]
    d, cell = cKDTree(seeds).query(x, k=2)
    wall = (d[:, 1] - d[:, 0]) < 0.6 * a.spacing
    shattered = rng.random(seeds.shape[0]) < 0.5
    D = np.where(wall | shattered[cell[:, 0]], 1.0, 0.0)
    v_esc = math.sqrt(2 * G_CGS * a.mass / radius)
    r = np.linalg.norm(x, axis=1)
    v = 0.8 * v_esc * x / radius
    kick = rng.standard_normal((seeds.shape[0], 3)) * 0.3 * v_esc / math.sqrt(3)
    v += kick[cell[:, 0]]
    return x, v, m, h, D, r


def _time(f, *a, **k):
    t0 = time.perf_counter()
    out = f(*a, **k)
    return out, time.perf_counter() - t0


def run(sizes):
    report = {"machine": platform.platform(), "cpus": os.cpu_count(), "sizes": []}
    # compile (first calls), on a tiny state
    x, v, m, h, D, _ = synthetic_state(500)
    _, t_c1 = _time(find_fragments, x, v, m, D, h)
    fr = find_fragments(x, v, m, D, h)
    _, t_c2 = _time(find_bound_aggregate, x, v, m, h, fr, method="direct")
    report["compile_s"] = {"fragments": t_c1, "aggregate_direct": t_c2}
    tree_compiled = False
    for n in sizes:
        x, v, m, h, D, _ = synthetic_state(n)
        fr, t_fr = _time(find_fragments, x, v, m, D, h)
        n_units = int(fr.sizes["fragment"] + (fr.particle_fragment.values < 0).sum())
        row = {"n": int(m.size), "n_fragments": int(fr.sizes["fragment"]), "n_units": n_units,
               "largest_fragment_fraction": float(fr.mass.values[0] / m.sum()), "fragments_s": t_fr}
        method = "direct" if n_units <= 20000 else "tree"
        if method == "tree" and not tree_compiled:
            xs, vs, ms, hs, Ds, _ = synthetic_state(500)
            _, t_tc = _time(find_bound_aggregate, xs, vs, ms, hs, damage=Ds, method="tree")
            report["compile_s"]["aggregate_tree_first_call"] = t_tc
            tree_compiled = True
        agg, t_ag = _time(find_bound_aggregate, x, v, m, h, fr, method=method)
        row.update(method=method, aggregate_s=t_ag, total_s=t_fr + t_ag, n_iterations=agg.n_iterations,
                   converged=agg.converged, aggregate_fraction=float(agg.mass / m.sum()),
                   aggregate_fragments=agg.n_fragments, history=[hh / m.sum() for hh in agg.history])
        if method == "direct":
            if not tree_compiled:
                xs, vs, ms, hs, Ds, _ = synthetic_state(500)
                _, t_tc = _time(find_bound_aggregate, xs, vs, ms, hs, damage=Ds, method="tree")
                report["compile_s"]["aggregate_tree_first_call"] = t_tc
                tree_compiled = True
            agt, t_tr = _time(find_bound_aggregate, x, v, m, h, fr, method="tree")
            row.update(tree_s=t_tr, tree_vs_direct_mass=float(agt.mass / agg.mass - 1),
                       tree_vs_direct_members_differ=int((agt.members != agg.members).sum()))
        report["sizes"].append(row)
        print(json.dumps(row))
    return report


def summary(rep) -> str:
    lines = [
        "# sph analysis timing (fragments + bound aggregate)",
        "",
        "Generated by `python -m benchmarks.sph_analysis_timing`; full report in",
        "`benchmarks/output/sph_analysis_timing.json`.  Synthetic shattered 10 km basalt target",
        "(module docstring).  Timings on the shared 2-core development machine **under load** from",
        "other engineers' jobs: treat them as upper bounds.",
        "",
        f"Compilation (first call, s): " + ", ".join(f"{k} {v:.1f}" for k, v in rep["compile_s"].items()),
        "",
        "| N | fragments | units | potential | fragments (s) | aggregate (s) | total (s) | iterations | aggregate M/M_t | tree vs direct |",
        "|---|---|---|---|---|---|---|---|---|---|",
    ]
    for r in rep["sizes"]:
        tv = (f"dM/M = {r['tree_vs_direct_mass']:.1e}, {r['tree_vs_direct_members_differ']} members differ, "
              f"tree {r['tree_s']:.2f} s") if "tree_s" in r else "-"
        lines.append(f"| {r['n']} | {r['n_fragments']} | {r['n_units']} | {r['method']} | {r['fragments_s']:.2f} | "
                     f"{r['aggregate_s']:.2f} | {r['total_s']:.2f} | {r['n_iterations']}"
                     f"{'' if r['converged'] else ' (not converged)'} | {r['aggregate_fraction']:.3f} | {tv} |")
    return "\n".join(lines) + "\n"


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--sizes", type=int, nargs="+", default=[10000, 100000])
    args = ap.parse_args(argv)
    rep = run(args.sizes)
    _atomic(OUT, json.dumps(rep, indent=1))
    _atomic(SUMMARY, summary(rep))
    print(summary(rep))


if __name__ == "__main__":
    main()
