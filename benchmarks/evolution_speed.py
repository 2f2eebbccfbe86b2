"""Speed and accuracy of the 4.5 Gyr main-belt cascade (101 bins, 1 m - 1000 km).

    python -m benchmarks.evolution_speed [--repeat 3] [--ref-rtol 1e-8]

1. Wall time of the 4.5 Gyr run at the default tolerance (rtol 1e-4), compilation excluded
   (one warm-up run first; the compile time is reported separately), median of ``--repeat``.
2. Run time against error as the tolerance varies: for rtol from 1e-2 to 1e-7, the error of
   N(>1 km), N(>10 km) and the largest relative error over the bins holding > 1 body at 4.5 Gyr,
   against a reference run at ``--ref-rtol``; plus the change of N(>1 km) when rtol is halved.

Writes benchmarks/output/evolution_speed.{json,png} and its section of benchmarks/results/evolution.md.
"""
from __future__ import annotations

import argparse
import json
import sys
import time

import numpy as np

import evolution as ev
from evolution.mainbelt import mainbelt_model

from .evolution_common import OUTPUT, update_section, write_atomic

RTOLS = (1e-2, 3e-3, 1e-3, 3e-4, 1e-4, 3e-5, 1e-5, 1e-6, 1e-7)


def _timed(model, rtol, repeat):
    walls = []
    for _ in range(repeat):
        t0 = time.perf_counter()
        ds = model.run("4.5Gyr", n_out=1, rtol=rtol)
        walls.append(time.perf_counter() - t0)
    return ds, float(np.median(walls))


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(prog="python -m benchmarks.evolution_speed", description=__doc__.splitlines()[0])
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("--ref-rtol", type=float, default=1e-8)
    args = ap.parse_args(argv)
    if args.repeat < 1 or not (0 < args.ref_rtol < 1e-6):
        print("error: --repeat must be >= 1 and --ref-rtol in (0, 1e-6)", file=sys.stderr)
        return 2
    out = {}
    for label, tail in (("sharp cut-off", None), ("power-law tail", ev.obrien_greenberg_slope(-0.36))):
        t0 = time.perf_counter()
        model = mainbelt_model(tail_slope=tail)
        setup = time.perf_counter() - t0
        t0 = time.perf_counter()
        model.run("1Myr", n_out=1)
        warm = time.perf_counter() - t0
        ref, ref_wall = _timed(model, args.ref_rtol, 1)
        nref = ref["N"].values[0, -1]
        n1, n10 = (float(ev.n_greater(ref.isel(time=-1), d)) for d in (1e5, 1e6))
        rows = []
        for rtol in RTOLS:
            ds, wall = _timed(model, rtol, args.repeat if rtol >= 1e-5 else 1)
            ds2 = model.run("4.5Gyr", n_out=1, rtol=rtol / 2)
            n = ds["N"].values[0, -1]
            a1 = float(ev.n_greater(ds.isel(time=-1), 1e5))
            rows.append(dict(
                rtol=rtol, wall=wall, steps=ds.attrs["n_steps"], rejected=ds.attrs["n_rejected"],
                err_N1km=abs(a1 / n1 - 1),
                err_N10km=abs(float(ev.n_greater(ds.isel(time=-1), 1e6)) / n10 - 1),
                err_bins=float(np.max(np.abs(n[nref > 1] / nref[nref > 1] - 1))),
                halving_N1km=abs(float(ev.n_greater(ds2.isel(time=-1), 1e5)) / a1 - 1),
                mass_err=ds.attrs["max_step_mass_error"]))
            print(f"{label}: rtol {rtol:.0e}: {wall:.3f} s, {rows[-1]['steps']} steps, "
                  f"err N(>1km) {rows[-1]['err_N1km']:.2e}", flush=True)
        out[label] = dict(setup=setup, warmup_compile=warm, ref_rtol=args.ref_rtol, ref_wall=ref_wall,
                          ref_steps=ref.attrs["n_steps"], N1km=n1, N10km=n10, bins=model.grid.n, rows=rows)
    OUTPUT.mkdir(parents=True, exist_ok=True)
    write_atomic(OUTPUT / "evolution_speed.json", json.dumps(out, indent=1))

    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from evolution.plots import save_figure

    fig, axs = plt.subplots(1, 2, figsize=(11, 4.2))
    for label, res in out.items():
        r = res["rows"]
        w = [x["wall"] for x in r]
        for ax, key, name in ((axs[0], "err_N1km", "N(>1 km)"), (axs[1], "err_bins", "max over bins")):
            e = np.maximum([x[key] for x in r], 1e-16)
            ax.loglog(w, e, "o-", label=label)
            for x, ww, ee in zip(r, w, e):
                ax.annotate(f"{x['rtol']:.0e}", (ww, ee), fontsize=6, textcoords="offset points", xytext=(3, 3))
            ax.set_xlabel("wall time of the 4.5 Gyr run (s)")
            ax.set_ylabel(f"relative error of {name} at 4.5 Gyr")
    axs[0].legend(fontsize=8)
    axs[0].set_title("labels: rtol")
    fig.tight_layout()
    save_figure(fig, OUTPUT / "evolution_speed.png")

    lines = ["## Main belt, 4.5 Gyr, 101 bins: speed and run time against error", ""]
    for label, res in out.items():
        lines += [f"### {label} (`mainbelt_model(tail_slope={'None' if label == 'sharp cut-off' else '3.66'})`)", "",
                  f"Set-up (collision tensor) {res['setup']:.2f} s; first call (JIT compilation or numba cache load) "
                  f"{res['warmup_compile']:.1f} s; reference rtol {res['ref_rtol']:.0e}: {res['ref_steps']} steps, "
                  f"{res['ref_wall']:.1f} s, N(>1 km) = {res['N1km']:.4g}, N(>10 km) = {res['N10km']:.4g}.", "",
                  "| rtol | wall (s) | steps | rejected | err N(>1 km) | err N(>10 km) | max err over bins | "
                  "N(>1 km) change when rtol halved | max mass error per step |",
                  "|---|---|---|---|---|---|---|---|---|"]
        for x in res["rows"]:
            lines.append(f"| {x['rtol']:.0e} | {x['wall']:.3f} | {x['steps']} | {x['rejected']} | {x['err_N1km']:.2e} | "
                         f"{x['err_N10km']:.2e} | {x['err_bins']:.2e} | {x['halving_N1km']:.2e} | {x['mass_err']:.1e} |")
        lines.append("")
    lines.append("Plot: `benchmarks/output/evolution_speed.png` (wall time against error, labelled by rtol).")
    path = update_section("speed", "\n".join(lines))
    print(f"wrote {path} and {OUTPUT / 'evolution_speed.png'}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
