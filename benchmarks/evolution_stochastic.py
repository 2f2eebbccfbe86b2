"""Stochastic break-ups of the largest bodies: the mean over seeds against the deterministic run.

    python -m benchmarks.evolution_stochastic [--seeds 40]

Main belt, 51 bins (ratio 10^0.12), catastrophic break-ups of targets above 50 km drawn as Poisson
events (``Cascade(stochastic_from="50km")``), 4.5 Gyr, rtol 1e-3, for two largest steps h_max
(the operator splitting is first order in h).  Reported per bin above 50 km: the mean over seeds
relative to the deterministic run and z = (mean - deterministic) / (std / sqrt(seeds)).
Writes benchmarks/output/evolution_stochastic.json and its section of benchmarks/results/evolution.md.
"""
from __future__ import annotations

import argparse
import json
import sys
import time

import numpy as np

from evolution.mainbelt import mainbelt_model

from .evolution_common import OUTPUT, update_section, write_atomic


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(prog="python -m benchmarks.evolution_stochastic")
    ap.add_argument("--seeds", type=int, default=40)
    args = ap.parse_args(argv)
    if args.seeds < 2:
        print("error: --seeds must be >= 2", file=sys.stderr)
        return 2
    res = {}
    for hm in ("50Myr", "10Myr"):
        det = mainbelt_model(ratio=10**0.12).run("4.5Gyr", n_out=1, rtol=1e-3, h_max=hm)
        model = mainbelt_model(ratio=10**0.12, stochastic_from="50km")
        k = model.grid.index_of(5e6)
        nd = det["N"].values[0, -1, k:]
        t0 = time.perf_counter()
        vals = np.array([model.run("4.5Gyr", n_out=1, rtol=1e-3, seed=s, h_max=hm)["N"].values[0, -1, k:]
                         for s in range(args.seeds)])
        wall = (time.perf_counter() - t0) / args.seeds
        mean, std = vals.mean(0), vals.std(0, ddof=1)
        res[hm] = dict(D_km=(model.grid.centres[k:] / 1e5).tolist(), det=nd.tolist(), mean=mean.tolist(),
                       std=std.tolist(), wall_per_run=wall, seeds=args.seeds)
        print(hm, "mean/det - 1 (%):", np.round((mean / nd - 1) * 100, 1), flush=True)
    OUTPUT.mkdir(parents=True, exist_ok=True)
    write_atomic(OUTPUT / "evolution_stochastic.json", json.dumps(res, indent=1))
    lines = ["## Stochastic mode: mean over seeds against the deterministic run (main belt, 51 bins, 4.5 Gyr)", "",
             f"{args.seeds} seeds per row; catastrophic break-ups of targets above 50 km as Poisson events. "
             "Cells: mean/deterministic - 1 in %, and z = (mean - det)/(std/sqrt(seeds)). In the top bins "
             "(> 500 km) a break-up is so rare that the seeds show almost no spread: z is meaningless there.", "",
             "| D (km) | " + " | ".join(f"h_max {hm}" for hm in res) + " |", "|---|" + "---|" * len(res)]
    D = res["10Myr"]["D_km"]
    for i, d in enumerate(D):
        cells = []
        for r in res.values():
            m, s, n = r["mean"][i], r["std"][i], r["det"][i]
            z = (m - n) / (s / np.sqrt(r["seeds"])) if s > 0 else float("nan")
            cells.append(f"{(m / n - 1) * 100:+.1f} % (z {z:+.1f})")
        lines.append(f"| {d:.0f} | " + " | ".join(cells) + " |")
    lines += ["", "Wall time per stochastic run: " + ", ".join(f"{hm}: {r['wall_per_run']:.2f} s" for hm, r in res.items())
              + ". The default h_max of the stochastic mode is 10 Myr."]
    path = update_section("stochastic", "\n".join(lines))
    print(f"wrote {path}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
