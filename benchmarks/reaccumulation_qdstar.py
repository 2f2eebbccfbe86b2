"""Largest remnant near Q_D* before and after N-body reaccumulation, and how far Q_D* moves.

    python -m benchmarks.reaccumulation_qdstar [--radii 1km 10km 100km] [--ratios 0.5 0.7 1 1.4 2]
        [--n-target 5000] [--time 1day] [--extend 10day] [--report-only] [--tag NAME]

Basalt targets at 3 km/s and 45 deg, impacts at Q = x Q_D* with Q_D* from the committed campaign
at the same resolution (data/reproduction/basalt_3kms/results_45deg_qdstar.nc: 5,000 target
particles, 45 deg, the Sect. 4.1 parabola of three bracketing runs).  Every run is
``sph.runs.handoff.impact_with_reaccumulation`` (what ``sph impact --reaccumulate`` does): the
impact phase with the project's solver until its end-of-run rule, then REBOUND with the default
N-body settings (``sph.analysis.reaccumulation``) for ``--time``, then continued from its
checkpoint to ``--extend`` to check that the largest remnant has stopped changing.  f = M_lr/M_t
at the end of the SPH phase (the paper's energy criterion, the run record) is set against f after
reaccumulation at every output time (the largest body, the N-body trace).  Q_D* before and after:
where the piecewise-linear interpolation of f against log Q crosses 0.5 (the first crossing
from below Q_D*; none when f stays on one side).

Writes benchmarks/output/reaccumulation_qdstar/<run>/ (the hand-off work directories),
benchmarks/output/reaccumulation_qdstar.json, benchmarks/results/reaccumulation_qdstar.md and
benchmarks/results/reaccumulation_qdstar.png.  CGS inside.
"""
from __future__ import annotations

import argparse
import json
import math
import os
import time
from pathlib import Path

import numpy as np

from qdstar.atomic import write_figure, write_text
from qdstar.units import parse_quantity

HERE = Path(__file__).resolve().parent
ROOT = HERE.parent
WORK = HERE / "output" / "reaccumulation_qdstar"
OUT = HERE / "output" / "reaccumulation_qdstar.json"
SUMMARY = HERE / "results" / "reaccumulation_qdstar.md"
FIGURE = HERE / "results" / "reaccumulation_qdstar.png"
QDSTAR_FILE = ROOT / "data" / "reproduction" / "basalt_3kms" / "results_45deg_qdstar.nc"
MATERIAL, VELOCITY, ANGLE = "basalt", 3e5, 45.0
#: times (s) at which f after reaccumulation is read from the N-body trace
CHECK_TIMES = (3600.0, 3 * 3600.0, 6 * 3600.0, 12 * 3600.0, 86400.0, 2 * 86400.0, 3 * 86400.0, 5 * 86400.0,
               10 * 86400.0)


def _use_tag(tag: str) -> None:
    """Point the work directories, the JSON, the page and the figure at the study ``tag``."""
    global WORK, OUT, SUMMARY, FIGURE
    if not tag.replace("_", "").replace("-", "").isalnum():
        raise SystemExit(f"--tag={tag!r} is not allowed; use letters, digits, '-' and '_'")
    stem = f"reaccumulation_qdstar_{tag}"
    WORK, OUT = HERE / "output" / stem, HERE / "output" / f"{stem}.json"
    SUMMARY, FIGURE = HERE / "results" / f"{stem}.md", HERE / "results" / f"{stem}.png"


def committed_qdstar(radius: float) -> float:
    import xarray as xr

    with xr.open_dataset(QDSTAR_FILE) as ds:
        r = ds["target_radius"].values
        a = ds["angle"].values
        k = np.flatnonzero(np.isclose(r, radius, rtol=1e-9) & np.isclose(a, ANGLE))
        if k.size != 1:
            raise ValueError(f"no committed Q_D* for R = {radius:g} cm at {ANGLE:g} deg in {QDSTAR_FILE}")
        return float(ds["qdstar"].values[k[0]])


def run_name(radius: float, ratio: float) -> str:
    return f"R{radius / 1e5:g}km_x{ratio:g}"


def one_run(radius: float, ratio: float, n_target: int, times: list[float], previous: dict | None = None) -> dict:
    from sph.runs.handoff import ReaccumulateOption, impact_with_reaccumulation
    from sph.runs.run import ImpactSpec

    qd = committed_qdstar(radius)
    spec = ImpactSpec.from_Q(ratio * qd, material=MATERIAL, velocity=VELOCITY, target_radius=radius, angle=ANGLE,
                             n_target=n_target, seed=0)
    work = WORK / run_name(radius, ratio)
    stages = list(previous["stages"]) if previous else []
    ds = None
    import xarray as xr

    done_to = 0.0
    if (work / "reaccumulation.nc").exists():
        with xr.open_dataset(work / "reaccumulation.nc") as prev:
            done_to = float(prev["nbody_time"])
    for t in sorted(times):
        if t < done_to * (1 - 1e-9):
            continue  # the N-body phase went further already (f at t is read from its trace)
        w0 = time.perf_counter()
        rec, ds = impact_with_reaccumulation(spec, ReaccumulateOption(time=t), work,
                                             log=lambda s: print(f"  {s}", flush=True))
        stages = [st for st in stages if st["time"] != t]
        stages.append({"time": t, "wall": time.perf_counter() - w0, "record": rec, "load": list(os.getloadavg())})
        print(f"{run_name(radius, ratio)} to {t:g} s: f {rec['largest_remnant_mass'] / rec['target_mass']:.4f} -> "
              f"{rec['largest_remnant_mass_reaccumulated'] / rec['target_mass']:.4f} "
              f"(wall {stages[-1]['wall']:.0f} s)", flush=True)
    if ds is None:  # nothing to run: the finished result at the longest time
        rec, ds = impact_with_reaccumulation(spec, ReaccumulateOption(time=done_to), work)
    stages.sort(key=lambda st: st["time"])
    tr_t = ds["trace_time"].values - float(ds["handoff_time"])
    tr_m = ds["trace_largest_mass"].values
    m_t = float(ds["target_mass"])
    f_at = {}
    for tc in CHECK_TIMES:
        if tr_t.size and tc <= tr_t[-1] * (1 + 1e-9):
            f_at[f"{tc:g}"] = float(tr_m[np.searchsorted(tr_t, tc * (1 - 1e-9))] / m_t)
    return {"radius": radius, "ratio": ratio, "qdstar_committed": qd, "spec": spec.to_dict(), "Q": spec.Q,
            "stages": stages, "f_trace": f_at, "final": rec,
            "trace": {"t": tr_t[:: max(1, tr_t.size // 400)].tolist(),
                      "f": (tr_m[:: max(1, tr_t.size // 400)] / m_t).tolist()},
            "n_handoff_bodies": int(ds["n_handoff_bodies"]), "n_handoff_fragments": int(ds["n_handoff_fragments"]),
            "clumping_time": float(ds["clumping_time"]), "dt": float(ds["dt"]),
            "counters": {k: int(ds[k]) for k in ("n_merges", "n_bounces", "n_spin_rejections", "n_left_escaping",
                                                 "n_left_bound")}}


def crossing(q, f, level=0.5):
    """Q where f(log Q), piecewise linear through the points sorted by Q, first falls through ``level``."""
    o = np.argsort(q)
    lq, ff = np.log(np.asarray(q, float)[o]), np.asarray(f, float)[o]
    for k in range(len(ff) - 1):
        if ff[k] >= level > ff[k + 1]:
            return float(np.exp(lq[k] + (ff[k] - level) / (ff[k] - ff[k + 1]) * (lq[k + 1] - lq[k])))
    return math.nan


def _fmt(x, f=".3f"):
    return "-" if x is None or (isinstance(x, float) and not math.isfinite(x)) else format(x, f)


def size_table(rep: dict) -> dict:
    """Per radius: rows sorted by Q/Q_D* and the f = 0.5 crossings before and after."""
    out = {}
    for row in rep["runs"].values():
        out.setdefault(row["radius"], []).append(row)
    res = {}
    for radius, rows in sorted(out.items()):
        rows.sort(key=lambda r: r["ratio"])
        q = [r["Q"] for r in rows]
        f_sph = [r["final"]["largest_remnant_mass"] / r["final"]["target_mass"] for r in rows]
        cross = {"sph": crossing(q, f_sph)}
        for key in sorted({k for r in rows for k in r["f_trace"]}, key=float):
            if all(key in r["f_trace"] for r in rows):
                cross[key] = crossing(q, [r["f_trace"][key] for r in rows])
        bound = [r["final"]["largest_remnant_bound_mass_reaccumulated"] / r["final"]["target_mass"] for r in rows]
        cross["bound_final"] = crossing(q, bound)
        res[radius] = {"rows": rows, "f_sph": f_sph, "cross": cross}
    return res


def _trace(row: dict, n: int = 300):
    """(time after hand-off s, largest body / M_t) on log-spaced times, from the run's N-body result
    file when it is there (every step), else from the saved report (every k-th step)."""
    import xarray as xr

    path = WORK / run_name(row["radius"], row["ratio"]) / "reaccumulation.nc"
    if not path.exists():
        return np.asarray(row["trace"]["t"]), np.asarray(row["trace"]["f"])
    with xr.open_dataset(path) as ds:
        t = ds["trace_time"].values - float(ds["handoff_time"])
        f = ds["trace_largest_mass"].values / float(ds["target_mass"])
    k = np.unique(np.searchsorted(t, np.geomspace(t[0], t[-1], n)).clip(0, t.size - 1))
    return t[k], f[k]


def findings(tab: dict) -> list[str]:
    """The summary paragraph, its numbers from the tables."""
    L = ["## Findings", ""]
    last = {}
    for radius, t in tab.items():
        keys = [k for k in ("864000", "259200", "86400") if k in t["cross"]]
        last[radius] = keys[0] if keys else None
    parts = []
    for radius, t in tab.items():
        c, k = t["cross"], last[radius]
        at1 = [r for r in t["rows"] if r["ratio"] == 1.0]
        if k is None or not at1:
            continue
        r1 = at1[0]
        parts.append(f"R = {radius / 1e5:g} km: f at Q_D* {r1['final']['largest_remnant_mass'] / r1['final']['target_mass']:.3f} "
                     f"(SPH end) against {r1['f_trace'].get('86400', math.nan):.3f} after 1 day and "
                     f"{r1['f_trace'][k]:.3f} after {float(k) / 86400:g} days; Q_D* x "
                     f"{c['86400'] / c['sph']:.3f} after 1 day, x {c[k] / c['sph']:.3f} after {float(k) / 86400:g} days")
    L.append("Measured: " + "; ".join(parts) + ".")
    day1 = [t["cross"]["86400"] / t["cross"]["sph"] for t in tab.values() if "86400" in t["cross"]]
    end_gap = [r["final"]["largest_remnant_mass"] / r["final"]["target_mass"] - r["f_trace"][last[rad]]
               for rad, t in tab.items() if last[rad] for r in t["rows"] if r["ratio"] <= 1.0]
    lastr = [t["cross"][last[rad]] / t["cross"]["sph"] for rad, t in tab.items() if last[rad]]
    last_days = sorted({float(last[rad]) / 86400 for rad in tab if last[rad]})
    scatter = [abs(t["cross"]["sph"] / t["rows"][0]["qdstar_committed"] - 1) for t in tab.values()]
    hi = []
    for rad, t in tab.items():
        for r in t["rows"]:
            if r["ratio"] == max(x["ratio"] for x in t["rows"]) and last[rad]:
                fin = r["final"]
                hi.append(f"{fin['largest_remnant_mass_reaccumulated'] / fin['target_mass']:.3f} (bound "
                          f"{fin['largest_remnant_bound_mass_reaccumulated'] / fin['target_mass']:.3f}) against "
                          f"{fin['largest_remnant_mass'] / fin['target_mass']:.3f} at {rad / 1e5:g} km")
    top = max(x["ratio"] for t in tab.values() for x in t["rows"])
    errs = [abs(r["final"]["reaccumulation_energy_error"]) for t in tab.values() for r in t["rows"]]
    mp = max(2 * r["Q"] / VELOCITY**2 for t in tab.values() for r in t["rows"])
    L += ["",
          "* The largest body only gains mass (mergers), most of it within a day (the traces above), and approaches "
          "the energy criterion's f from below: at and below Q_D* it ends "
          f"{min(end_gap):.3f} to {max(end_gap):.3f} M_t below it at the last time.  Q_D* read where f falls "
          f"through 0.5 therefore moves down while the debris is still falling back ({min(day1):.2f} to "
          f"{max(day1):.2f} times the end-of-impact value after one day) and comes back towards it as the "
          f"reaccumulation completes ({min(lastr):.3f} to {max(lastr):.3f} after "
          f"{' / '.join(f'{d:g}' for d in last_days)} days).  Near Q_D* the paper's decoupling assumption "
          "(the remnant judged by the energy criterion at the end of the impact) agrees with the N-body "
          f"outcome to within {100 * (1 - min(lastr)):.0f} % in Q_D*, provided the reaccumulation is followed "
          "to completion: one day is not enough.",
          "* The residual shifts compare with the method's own scatter: the Q_D* these runs give at the SPH end "
          "differs from the committed campaign's (a parabola through other runs of the same scenes) by "
          f"{min(scatter) * 100:.1f} to {max(scatter) * 100:.1f} %; one seed per point, Q points a factor "
          "1.4 apart.",
          f"* At the highest Q ({top:g} Q_D*) the reaccumulated remnant (with the bodies still bound to it) "
          "against the criterion's: " + "; ".join(hi) + ".",
          f"* Escaping mass includes the projectile's (m_p / M_t = 2 Q / v^2, up to {mp:.2f} here), hence values "
          f"above 1 M_t.  N-body energy error at the end: at most {max(errs):.1e} (the tables per run).",
          "* Not run: other angles, speeds, materials and seeds, higher resolution, other N-body settings "
          "(the OpenSPH-scene study, benchmarks/results/reaccumulation.md, gives their spread there).", ""]
    return L


def write_report(rep: dict) -> None:
    import matplotlib.pyplot as plt

    tab = size_table(rep)
    L = ["# Largest remnant near Q_D* before and after N-body reaccumulation", "",
         "Commands, in this order (each skips the runs the saved report has to the requested time, and "
         "continues the others from their files; run at low priority beside other jobs):", ""]
    L += [f"    {c}" for c in rep.get("commands", [])]
    L += ["", f"Basalt targets, 3 km/s, 45 deg, {rep.get('n_target', 5000)} target particles requested (seed 0); "
         "Q = x Q_D* with Q_D* of the committed 45-deg campaign at the same resolution "
         "(`data/reproduction/basalt_3kms/results_45deg_qdstar.nc`).  Each run is "
         "`sph.runs.handoff.impact_with_reaccumulation`, i.e. what `sph impact ... --reaccumulate` does: the "
         "impact phase until the end-of-run rule, then REBOUND with the default N-body settings "
         "(theta 0.5, merge or bounce, dt = tau/40) for one day, then continued from the checkpoint to "
         "the time in the tables (convergence).  f = M_lr / M_t: at the end of the SPH phase the energy criterion "
         "(the run record, the paper's definition); after reaccumulation the most massive body (the N-body "
         "trace at the times given).  Q_D* from these runs: where f, linear in log Q between the runs, "
         "falls through 0.5.  Shared 2-core machine, other jobs running (load average in the JSON).", ""]
    for radius, t in tab.items():
        rows = t["rows"]
        L += [f"## R = {radius / 1e5:g} km (Q_D* committed = {rows[0]['qdstar_committed']:.4g} erg/g)", "",
              "| Q/Q_D* | Q (erg/g) | f SPH end | f 1 h | f 6 h | f 1 day | f 2 days | f 3 days | f 5 days | "
              "f 10 days | end (days) | bound / M_t (end) | escaping / M_t (end) | bodies at hand-off (fragments) | "
              "bodies (end) | mergers | bounces | energy error (end) | SPH wall (s) | N-body wall (s) |",
              "|" + "---|" * 20]
        for r, fs in zip(rows, t["f_sph"]):
            fin, m_t = r["final"], r["final"]["target_mass"]
            ft = r["f_trace"]
            L.append(f"| {r['ratio']:g} | {r['Q']:.4g} | {fs:.3f} | " + " | ".join(
                _fmt(ft.get(k)) for k in ("3600", "21600", "86400", "172800", "259200", "432000", "864000")) +
                f" | {fin['reaccumulation_time'] / 86400:g}"
                f" | {fin['largest_remnant_bound_mass_reaccumulated'] / m_t:.3f} | "
                f"{fin['escaping_mass_reaccumulated'] / m_t:.3f} | {r['n_handoff_bodies']} ({r['n_handoff_fragments']}) | "
                f"{int(fin['n_bodies_reaccumulated'])} | {r['counters']['n_merges']} | {r['counters']['n_bounces']} | "
                f"{fin['reaccumulation_energy_error']:.1e} | "
                f"{fin['wall_time']:.0f} | {fin['reaccumulation_wall_time']:.0f} |")
        c = t["cross"]
        before = c["sph"]
        L += ["", "| Q_D* from | Q_D* (erg/g) | / SPH-end Q_D* |", "|---|---|---|",
              f"| f at the SPH end (energy criterion) | {_fmt(before, '.4g')} | 1 |"]
        for key, label in (("21600", "largest body after 6 h"), ("86400", "largest body after 1 day"),
                           ("259200", "largest body after 3 days"), ("864000", "largest body after 10 days"),
                           ("bound_final", "largest body + bodies bound to it, end")):
            if key in c:
                L.append(f"| {label} | {_fmt(c[key], '.4g')} | "
                         f"{_fmt(c[key] / before if math.isfinite(before) and math.isfinite(c[key]) else math.nan, '.3f')} |")
        L.append("")
    L += [f"![f against Q/Q_D* before and after reaccumulation, and f against time]({FIGURE.name})", ""]
    L += findings(tab)
    write_text(SUMMARY, "\n".join(L) + "\n")
    n = len(tab)
    fig, axes = plt.subplots(2, max(n, 1), figsize=(4.2 * max(n, 1), 7.0), squeeze=False)
    for j, (radius, t) in enumerate(tab.items()):
        ax = axes[0, j]
        x = [r["ratio"] for r in t["rows"]]
        ax.plot(x, t["f_sph"], "o-", label="SPH end (energy criterion)")
        for key, mk, lab in (("86400", "s--", "after 1 day"), ("259200", "^:", "after 3 days"),
                             ("864000", "v-.", "after 10 days")):
            y = [r["f_trace"].get(key, math.nan) for r in t["rows"]]
            if np.isfinite(y).any():
                ax.plot(x, y, mk, label=lab)
        ax.axhline(0.5, color="0.6", lw=0.8)
        ax.set_xscale("log")
        ax.set_xlabel("Q / Q_D* (committed)")
        ax.set_ylabel("f = M_lr / M_t")
        ax.set_title(f"R = {radius / 1e5:g} km")
        ax.set_ylim(0, 1)
        ax.legend(fontsize=7)
        ax.set_xticks(x)
        ax.set_xticklabels([f"{v:g}" for v in x])
        ax.minorticks_off()
        ax = axes[1, j]
        for r in t["rows"]:
            tt, ff = _trace(r)
            ax.plot(tt / 3600.0, ff, label=f"Q/Q_D* = {r['ratio']:g}")
            ax.axhline(r["final"]["largest_remnant_mass"] / r["final"]["target_mass"], ls=":", lw=0.8,
                       color=ax.lines[-1].get_color())
        ax.set_xlabel("time after hand-off (h)")
        ax.set_ylabel("largest body / M_t (dotted: SPH end)")
        ax.set_xscale("log")
        ax.legend(fontsize=7)
    fig.tight_layout()
    write_figure(fig, FIGURE)
    plt.close(fig)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--radii", nargs="+", default=["1km", "10km", "100km"])
    ap.add_argument("--ratios", nargs="+", type=float, default=[1.0, 0.5, 2.0, 0.7, 1.4])
    ap.add_argument("--n-target", type=int, default=5000)
    ap.add_argument("--time", default="1day")
    ap.add_argument("--extend", default="10day", help="continue each N-body phase to this time (convergence)")
    ap.add_argument("--report-only", action="store_true", help="rebuild the report from the saved JSON")
    ap.add_argument("--no-report", action="store_true", help="run only (no markdown, no figure)")
    ap.add_argument("--tag", default=None,
                    help="a separate study: its work directories, JSON, page and figure are named "
                         "reaccumulation_qdstar_TAG (default: the committed study's)")
    args = ap.parse_args(argv)
    if args.tag:
        _use_tag(args.tag)
    rep = json.loads(OUT.read_text()) if OUT.exists() else {"runs": {}}
    if not args.report_only:
        import sys

        rep.setdefault("commands", []).append(
            "python -m benchmarks.reaccumulation_qdstar " + " ".join(sys.argv[1:] if argv is None else argv))
        times = [parse_quantity(args.time, "time", "--time")]
        if args.extend:
            times.append(parse_quantity(args.extend, "time", "--extend"))
        for rtext in args.radii:
            radius = parse_quantity(rtext, "length", "--radii")
            for x in args.ratios:
                done = rep["runs"].get(run_name(radius, x))
                if done and max(st["time"] for st in done["stages"]) >= max(times) * (1 - 1e-9) \
                        and done["spec"]["n_target"] == args.n_target:
                    continue  # in the saved report already
                row = one_run(radius, x, args.n_target, times, done)
                rep["runs"][run_name(radius, x)] = row
                rep["n_target"] = args.n_target
                rep["times"] = times
                write_text(OUT, json.dumps(rep, indent=1, default=str))
    if not args.no_report:
        if not rep["runs"]:
            raise SystemExit(f"{OUT} holds no runs: run the study first (without --report-only)")
        write_report(rep)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
