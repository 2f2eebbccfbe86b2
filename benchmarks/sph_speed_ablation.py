"""What makes the gravity-regime Q_D* (in)sensitive to the impact speed: short ablations at fixed Q.

Run:  nice -n 10 python -m benchmarks.sph_speed_ablation [--radius 10km] [--Q 1.18e8erg/g]
                                                         [--n-target 5000] [--variants base linear ...]
                                                         [--speeds 3km/s 5km/s] [--seeds 1 2 ...]

Benz & Asphaug (1999, Table III, Sect. 4.1): in the gravity regime faster impacts of the same
energy are less disruptive; at R = 10 km, Q_D*(5 km/s) / Q_D*(3 km/s) = 1.67 for basalt.  A Q_D*
search per speed and variant costs ~6 runs; this benchmark instead runs both speeds at one fixed
Q (default: our 3 km/s Q_D* of the head-on 10 km target at 5000 particles) and compares
f = M_lr / M_t.  With the local slope s = -df/dlnQ of the 3 km/s search (about 0.9 there), a
ratio Q_D*(5)/Q_D*(3) = r shows as f(5) - f(3) ~ s ln r: +0.46 for the paper's 1.67, ~0 for 1.

Variants (one change each from the campaign's settings: basalt on basalt, 0 deg, the paper's
projectile rule, default solver options and end rule):
  base       the campaign's settings
  linear     solver option growth_law = "linear" (``sph.runs.solver``; default "cbrt")
  av_low     artificial viscosity alpha = 0.5, beta = 1.0 (default 1, 2)
  late_end   end of run no earlier than 8 crossing times (EndRule.t_min_crossings = 8; default 2)
  proj400    400 projectile particles (the rule gives ~95 at 5000 target particles)
  rho_limit0 solver option rho_limit = 0 (default 0.9): expanded cold states below 0.9 rho0 keep
             their Tillotson pressure and deviatoric stress (the equation of state's expanded branch)
  touching   the bodies touch at the start (scene option contact = "touching"; default: a gap of one
             smoothing length), the impact-site geometry
  seagen     SEAGen shells instead of the hcp lattice (scene option arrangement = "seagen"): the
             lattice's orientation and terraced surface at the impact site
  shattered  a pre-shattered target (scene option shattered = true, ``sph.setup.impact``): D = 1 from
             the start, no shear or tensile strength; it asks whether fracture sets the speed
             dependence at all, or the hydrodynamic coupling alone
  no_overburden  no lithostatic overburden in the fracture criterion (scene option lithostatic =
             false; default "auto" gives it to targets from ~0.74 km, ``sph.setup.impact``): at
             100 km the central overburden is ~90 times the weakest flaw's stress and shields the centre
             from fracture; it asks whether that shielding sets the speed dependence at large sizes
  ba94_return  solver option yield_return = "ba94" (``sph.physics.strength``): a stress past the von
             Mises surface is scaled by Benz & Asphaug (1994)'s factor Y^2/(3 J2), below the surface,
             instead of onto it; it asks whether the strength of the shocked, still intact material
             sets the speed dependence (a pre-shattered target has the paper's sign at 100 km)
  murnaghan  solver option eos = "murnaghan" (``sph.physics.eos.murnaghan_from_tillotson``): Tillotson's
             cold compression curve to second order, without its thermal pressure (no a rho E,
             b rho E/omega, no hot expanded branch); it asks whether the shocked material's
             thermal pressure, which grows with the impact speed, sets the speed dependence
  earlier_defaults  the solver settings of the 5000-particle reproduction and of the resolution
             study's runs (``sph.runs.solver.EARLIER_DEFAULTS``: no low-density rules, the bound
             aggregate seeded at the largest fragment): the 5000-particle row beside those runs
  base_45, murnaghan_45  base and murnaghan at 45 deg (projectile aimed at the contact point, the
             campaigns' rule): Table III's ratio is one of angle averages, which 45 deg dominates
  cap_clamp  solver option damage_cap = "clamp" (``sph.physics.fracture.damage``): a predicted state
             past a particle's damage cap keeps the step's rate.  Every other variant runs with
             damage_cap = "rate", the rule of the campaigns and of the runs recorded before the
             default changed, so that their records stay reproducible (``COMMON``)

Every run is appended at once to ``benchmarks/results/sph_speed_ablation.json`` (atomic); a rerun
skips what is there.  Each record names the commit that made it (``solver_commit``; for records made
before that field, ``first_committed``, the commit that first held it): a record is reproducible by
the solver that made it, and records of different solvers are not compared (the 10 km pairs made
before the low-density rules and the seed rule were made again with today's solver).  ``--seeds``
repeats the pairs with other flaws and lattices (a seed-scatter table); the Q_D* searches are seed
1's.  ``--speeds 3km/s`` (or ``5km/s``) runs one speed, so that two processes can share the work;
the records are rewritten under a file lock.  The summary ``benchmarks/results/sph_speed_ablation.md``
is rewritten after every run; ``sph_speed_ablation.png`` shows Q_D*(5 km/s)/Q_D*(3 km/s) against R
for the variants with Q_D* at two or more radii (Table III's ratio beside them).  Wall times on the
shared 2-core machine under load.
"""
from __future__ import annotations

import argparse
import itertools
import json
import math
import time
import traceback
from contextlib import contextmanager
from dataclasses import replace
from pathlib import Path

import numpy as np

from qdstar.atomic import write_text as _atomic
from qdstar.units import parse_quantity

from benchmarks._cap_rule import EARLIER as EARLIER_CAP_RULE
from benchmarks._provenance import solver_commit
from sph.runs.solver import EARLIER_DEFAULTS

HERE = Path(__file__).resolve().parent
RECORDS = HERE / "results" / "sph_speed_ablation.json"
SUMMARY = HERE / "results" / "sph_speed_ablation.md"
FIGURE = HERE / "results" / "sph_speed_ablation.png"

#: variant name -> (solver/scene options, EndRule changes, n_impactor or None)
VARIANTS = {
    "base": ({}, {}, None),
    "linear": ({"growth_law": "linear"}, {}, None),
    "av_low": ({"alpha": 0.5, "beta": 1.0}, {}, None),
    "late_end": ({}, {"t_min_crossings": 8.0}, None),
    "proj400": ({}, {}, 400),
    "rho_limit0": ({"rho_limit": 0.0}, {}, None),
    "touching": ({"contact": "touching"}, {}, None),
    "seagen": ({"arrangement": "seagen"}, {}, None),
    "shattered": ({"shattered": True}, {}, None),
    "no_overburden": ({"lithostatic": False}, {}, None),
    "cap_clamp": ({"damage_cap": "clamp"}, {}, None),
    "murnaghan": ({"eos": "murnaghan"}, {}, None),
    "ba94_return": ({"yield_return": "ba94"}, {}, None),
    "earlier_defaults": (dict(EARLIER_DEFAULTS), {}, None),
    "base_45": ({}, {}, None),
    "murnaghan_45": ({"eos": "murnaghan"}, {}, None),
}
#: legend of a variant in the figure (its name otherwise)
LABELS = {"base": "Tillotson (the campaigns' settings)", "murnaghan": "no thermal pressure (eos = murnaghan)",
          "base_45": "Tillotson, 45 deg", "murnaghan_45": "no thermal pressure, 45 deg",
          "shattered": "pre-shattered target", "no_overburden": "no overburden",
          "ba94_return": "von Mises factor Y^2/(3 J2)",
          "linear": "linear growth law"}
#: impact angle (deg) of a variant; 0 (head-on) for the others
ANGLES = {"base_45": 45.0, "murnaghan_45": 45.0}
#: options of every variant unless it sets them: the campaigns' damage rule at the cap
COMMON = {"damage_cap": EARLIER_CAP_RULE}
SPEEDS = (3.0e5, 5.0e5)  # cm/s


@contextmanager
def _records_lock():
    """Exclusive lock around a read-modify-write of the records (two processes may run at once)."""
    import fcntl

    with open(RECORDS.with_suffix(".lock"), "w") as fh:
        fcntl.flock(fh, fcntl.LOCK_EX)
        try:
            yield
        finally:
            fcntl.flock(fh, fcntl.LOCK_UN)


def _load():
    return json.loads(RECORDS.read_text()) if RECORDS.is_file() else []


def seed_of(r) -> int:
    """The random seed of a record (flaws, lattice); records made before seeds were varied: 1."""
    return int(r.get("seed", 1))


def _key(r):
    return (r["variant"], float(r["velocity"]), float(r["target_radius"]), float(r["Q_nominal"]),
            int(r["n_target"]), seed_of(r))


def run_one(variant, v, R, Q, n_target, seed=1):
    from sph.runs.end_rule import EndRule
    from sph.runs.run import run_impact
    from sph.runs.spec import ImpactSpec

    opts, er, n_imp = VARIANTS[variant]
    spec = ImpactSpec.from_Q(Q, material="basalt", impactor_material="basalt", velocity=v,
                             target_radius=R, angle=ANGLES.get(variant, 0.0), n_target=n_target, n_impactor=n_imp,
                             seed=seed,
                             end_rule=replace(EndRule(), **er), options=tuple(sorted({**COMMON, **opts}.items())))
    row = {"variant": variant, "velocity": v, "target_radius": R, "Q_nominal": Q, "n_target": n_target,
           "angle": ANGLES.get(variant, 0.0), "seed": seed}
    t0 = time.perf_counter()
    try:
        rec = run_impact(spec)
        row.update({k: rec[k] for k in ("Q", "target_mass", "largest_remnant_mass", "largest_intact_fragment_mass",
                                         "largest_remnant_speed", "n_target_particles", "n_impactor_particles",
                                         "end_time", "n_steps", "end_reason", "wall_time")})
        row["f"] = rec["largest_remnant_mass"] / rec["target_mass"]
        row["error"] = None
    except Exception as e:
        row["error"] = f"{type(e).__name__}: {e}"
        row["traceback"] = traceback.format_exc(limit=3)
    row["wall_total_s"] = time.perf_counter() - t0
    row["solver_commit"] = solver_commit()
    return row


def report(rows, slope):
    L = ["# Speed dependence of the gravity-regime outcome: ablations at fixed Q", "",
         "Generated by `python -m benchmarks.sph_speed_ablation` from `benchmarks/results/sph_speed_ablation.json`.",
         "Basalt on basalt, head-on (the `_45` variants at 45 deg), one Q for both speeds; f = M_lr/M_t (bound aggregate, "
         "`sph.analysis.outcome`).  Benz & Asphaug (1999) Table III: Q_D*(5)/Q_D*(3) = 1.67 at 10 km, "
         f"which at the local slope s = -df/dlnQ = {slope:g} means f(5) - f(3) = +{slope * math.log(1.67):.2f}.  "
         "'implied ratio' = exp((f5 - f3)/s); it assumes the base slope, so for a variant run at several Q "
         "the Q_D* table below is the measure.", "",
         "| variant | R (km) | Q (erg/g) | N_t | seed | N_p (3 / 5 km/s) | f (3 km/s) | f (5 km/s) | f5 - f3 | implied Q_D*(5)/Q_D*(3) | end (3 / 5) | wall (s) |",
         "|---|---|---|---|---|---|---|---|---|---|---|---|"]
    groups = {}
    for r in rows:
        groups.setdefault((r["variant"], r["target_radius"], r["Q_nominal"], r["n_target"], seed_of(r)), {})[r["velocity"]] = r
    order = list(VARIANTS)
    for (var, R, Q, n, seed), by_v in sorted(groups.items(),
                                             key=lambda kv: (kv[0][1], kv[0][2], kv[0][3], order.index(kv[0][0]), kv[0][4])):
        a, b = by_v.get(SPEEDS[0]), by_v.get(SPEEDS[1])

        def cell(r, k, fmt):
            if r is None:
                return "running" if k == "f" else ""
            if r.get("error"):
                return f"failed ({r['error'][:60]})" if k == "f" else ""
            return format(r[k], fmt)
        ok = a is not None and b is not None and not a.get("error") and not b.get("error")
        d = (b["f"] - a["f"]) if ok else None
        L.append(f"| {var} | {R / 1e5:g} | {Q:.3g} | {n} | {seed} | {cell(a, 'n_impactor_particles', 'd')} / "
                 f"{cell(b, 'n_impactor_particles', 'd')} | {cell(a, 'f', '.3f')} | {cell(b, 'f', '.3f')} | "
                 f"{'' if d is None else format(d, '+.3f')} | {'' if d is None else format(math.exp(d / slope), '.2f')} | "
                 f"{cell(a, 'end_reason', 's')} / {cell(b, 'end_reason', 's')} | "
                 f"{sum(r['wall_total_s'] for r in by_v.values()):.0f} |")
    L += seed_table(groups, slope)
    L += scan_table(rows)
    return "\n".join(L) + "\n"


def seed_table(groups, slope):
    """Lines of the seed scatter of the fixed-Q pairs run at two or more seeds, or none: mean and
    sample standard deviation over seeds of f at each speed and of f5 - f3."""
    by = {}
    for (var, R, Q, n, seed), by_v in groups.items():
        a, b = by_v.get(SPEEDS[0]), by_v.get(SPEEDS[1])
        if a is not None and b is not None and not a.get("error") and not b.get("error"):
            by.setdefault((var, R, Q, n), []).append((a["f"], b["f"]))
    multi = {k: v for k, v in by.items() if len(v) >= 2}
    if not multi:
        return []
    L = ["", "Seed scatter of the pairs run at two or more seeds (flaws and lattice drawn anew; mean +- sample "
         "standard deviation over the seeds; the implied ratio of the mean f5 - f3):", "",
         "| variant | R (km) | Q (erg/g) | N_t | seeds | f (3 km/s) | f (5 km/s) | f5 - f3 | implied Q_D*(5)/Q_D*(3) |",
         "|---|---|---|---|---|---|---|---|---|"]
    order = list(VARIANTS)
    for (var, R, Q, n), fs in sorted(multi.items(), key=lambda kv: (kv[0][1], kv[0][2], kv[0][3], order.index(kv[0][0]))):
        f3, f5 = (np.array(x) for x in zip(*fs))
        d = f5 - f3
        L.append(f"| {var} | {R / 1e5:g} | {Q:.3g} | {n} | {len(fs)} | {_mean_sd(f3, '.3f')} | {_mean_sd(f5, '.3f')} | "
                 f"{_mean_sd(d, '+.3f')} | {math.exp(d.mean() / slope):.2f} |")
    return L


def _mean_sd(xs, fmt) -> str:
    """'mean +- sample standard deviation' of ``xs``."""
    return f"{xs.mean():{fmt}} +- {xs.std(ddof=1):.3f}"


def scan_qdstar(rows, scans=None) -> dict:
    """{(variant, R, N_t): {speed: (ThresholdFit or None, how)}} of the variants run at >= 3 Q per
    speed (the paper's rule: ``benchmarks.resolution_study.qdstar_of``); ``scans`` from :func:`_scans`."""
    from benchmarks.resolution_study import qdstar_of

    scans = _scans(rows) if scans is None else scans
    return {k: {v: qdstar_of(by_v[v]) for v in SPEEDS} for k, by_v in scans.items()}


def _scans(rows) -> dict:
    """The Q_D* searches: seed 1's records per (variant, R, N_t) with >= 3 Q at both speeds."""
    scans = {}
    for r in rows:
        if not r.get("error") and seed_of(r) == 1:
            scans.setdefault((r["variant"], r["target_radius"], r["n_target"]), {}).setdefault(r["velocity"], []).append(r)
    return {k: by_v for k, by_v in scans.items() if all(len({x["Q"] for x in by_v.get(v, [])}) >= 3 for v in SPEEDS)}


def scan_table(rows):
    """Lines of the Q_D* table of the variants run at >= 3 Q per speed, or none."""
    scans = _scans(rows)
    if not scans:
        return []
    fitted = scan_qdstar(rows, scans)
    L = ["", "Q_D* of the variants run at three or more Q per speed (Benz & Asphaug 1999 Sect. 4.1: three runs "
         "with f in 0.3-0.7 bracketing 0.5, then the parabola; `qdstar.parabola`):", "",
         "| variant | R (km) | N_t | Q (erg/g): f at 3 km/s / 5 km/s | Q_D* 3 km/s (erg/g) | Q_D* 5 km/s (erg/g) | Q_D*(5)/Q_D*(3) |",
         "|---|---|---|---|---|---|---|"]
    for (var, R, n), by_v in sorted(scans.items(), key=lambda kv: (kv[0][1], kv[0][2], list(VARIANTS).index(kv[0][0]))):
        fits = [fitted[(var, R, n)][v] for v in SPEEDS]
        # one column per nominal Q (both speeds' runs of it; their Q differ in the last digits)
        qs = sorted({x["Q_nominal"] for v in SPEEDS for x in by_v[v]})
        f_at = {v: {x["Q_nominal"]: x["f"] for x in by_v[v]} for v in SPEEDS}
        cells = "; ".join(f"{q:.2g}: " + " / ".join(f"{f_at[v][q]:.3f}" if q in f_at[v] else "-" for v in SPEEDS)
                          for q in qs)
        vals = [(fit.q_dstar, format(fit.q_dstar, ".3g")) if fit is not None else (None, f"not converged ({how})")
                for fit, how in fits]
        ratio = format(vals[1][0] / vals[0][0], ".2f") if vals[0][0] and vals[1][0] else ""
        L.append(f"| {var} | {R / 1e5:g} | {n} | {cells} | {vals[0][1]} | {vals[1][1]} | {ratio} |")
    return L


def ratio_figure(rows, path=FIGURE) -> bool:
    """Q_D*(5 km/s)/Q_D*(3 km/s) against R for every variant with Q_D* at both speeds at two or more
    radii, beside Table III's ratio; False (nothing written) if there is none."""
    from qdstar.atomic import write_figure
    from qdstar.laws import published_law

    series = {}
    for (var, R, n), by_v in scan_qdstar(rows).items():
        (f3, _), (f5, _) = by_v[SPEEDS[0]], by_v[SPEEDS[1]]
        if f3 is not None and f5 is not None:
            series.setdefault((var, n), []).append((R, f5.q_dstar / f3.q_dstar))
    series = {k: sorted(v) for k, v in series.items() if len(v) >= 2}
    if not series:
        return False
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(7.0, 5.4))
    radii = np.geomspace(min(R for v in series.values() for R, _ in v) / 1.5,
                         max(R for v in series.values() for R, _ in v) * 1.5, 60)
    paper = published_law("basalt", SPEEDS[1]).qdstar(radii) / published_law("basalt", SPEEDS[0]).qdstar(radii)
    ax.plot(radii / 1e5, paper, "k--", label="Table III laws (Shoemaker means)")
    for (var, n), pts in sorted(series.items()):
        R, r = np.array(pts).T
        oblique = ANGLES.get(var, 0.0) != 0.0      # oblique impacts: open markers, dashed
        ax.plot(R / 1e5, r, "o--" if oblique else "o-", mfc="white" if oblique else None,
                label=f"{LABELS.get(var, var)}, {n} target particles")
    ax.axhline(1.0, color="0.7", lw=0.8)
    ax.set_xscale("log")
    ax.set_xlabel("target radius R (km)")
    ax.set_ylabel("Q_D*(5 km/s) / Q_D*(3 km/s)")
    ax.set_title("Speed dependence of Q_D*, basalt, head-on unless marked (benchmarks.sph_speed_ablation)", fontsize=9)
    # below the axes, so that no legend covers a point
    ax.legend(fontsize=8, loc="upper center", bbox_to_anchor=(0.5, -0.14), ncol=2, frameon=False)
    fig.tight_layout()
    write_figure(fig, path)
    plt.close(fig)
    return True


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--radius", default="10km")
    ap.add_argument("--Q", default="1.18e8erg/g", help="specific energy of every run")
    ap.add_argument("--n-target", type=int, default=5000)
    ap.add_argument("--slope", type=float, default=0.9, help="-df/dlnQ near f = 0.5 at 3 km/s (from the Q_D* search)")
    ap.add_argument("--variants", nargs="+", default=list(VARIANTS), choices=list(VARIANTS))
    ap.add_argument("--speeds", nargs="+", default=["3km/s", "5km/s"],
                    help="impact speeds to run (of 3 and 5 km/s; two processes may run one each at once)")
    ap.add_argument("--seeds", nargs="+", type=int, default=[1],
                    help="random seeds (flaws, lattice) of each pair; the Q_D* searches use seed 1")
    ap.add_argument("--report-only", action="store_true")
    args = ap.parse_args(argv)
    try:
        R = parse_quantity(args.radius, "length", "radius")
        Q = parse_quantity(args.Q, "specific_energy", "Q")
    except ValueError as e:
        ap.error(str(e))
    if not (R > 0 and Q > 0):
        ap.error(f"--radius and --Q must be > 0 (got {R!r} cm, {Q!r} erg/g)")
    if args.n_target < 1:
        ap.error(f"--n-target {args.n_target} is not allowed; need >= 1")
    if any(sd < 0 for sd in args.seeds):
        ap.error(f"--seeds {args.seeds} is not allowed; need integers >= 0")
    try:
        speeds = [parse_quantity(x, "velocity", "speed") for x in args.speeds]
    except ValueError as e:
        ap.error(str(e))
    if any(min(abs(v - w) for w in SPEEDS) > 1e-6 * v for v in speeds):
        ap.error(f"--speeds {' '.join(args.speeds)} is not allowed; use 3km/s and/or 5km/s")
    speeds = [min(SPEEDS, key=lambda w: abs(w - v)) for v in speeds]
    if not (math.isfinite(args.slope) and args.slope > 0):
        ap.error(f"--slope {args.slope} is not allowed; need a finite number > 0")
    rows = _load()
    if not args.report_only:
        for var, seed, v in itertools.product(args.variants, args.seeds, speeds):
            probe = {"variant": var, "velocity": v, "target_radius": R, "Q_nominal": Q, "n_target": args.n_target,
                     "seed": seed}
            if any(_key(r) == _key(probe) for r in rows):
                continue
            row = run_one(var, v, R, Q, args.n_target, seed)
            print(json.dumps({k: x for k, x in row.items() if k != "traceback"}), flush=True)
            with _records_lock():
                rows = [r for r in _load() if _key(r) != _key(row)] + [row]
                _atomic(RECORDS, json.dumps(rows, indent=1))
                _atomic(SUMMARY, report(rows, args.slope))
    _atomic(SUMMARY, report(rows, args.slope))
    ratio_figure(rows)
    print(report(rows, args.slope))


if __name__ == "__main__":
    main()
