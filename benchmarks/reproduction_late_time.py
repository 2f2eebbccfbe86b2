"""Does the largest remnant change if a run is followed longer? (hypothesis 2 of docs/reproduction.md)

    python -m benchmarks.reproduction_late_time [--radius 10km] [--angle 45] [--Q 2.72e8erg/g]
                                                [--n-target 5000] [--crossings 2 4 8 16]
                                                [--velocity 3km/s] [--scheme midpoint] [--damage-cap clamp]

Benz & Asphaug (1999, Sect. 3.3) ran their gravity-regime cases "to sufficiently late times"
(purely hydrodynamic continuation) before the bound-aggregate analysis; the reproduction
campaign stops with the end-of-run rule (``sph.runs.run.EndRule``: mean damage and the largest
fragment's speed steady for two checks after >= 2 crossing times 2R/c_l), i.e. at ~2.5 crossings
at 10 km.  This benchmark runs one impact of the campaign's settings to the largest of
``--crossings`` (end rule disabled: t_min = t_cap), takes a snapshot at each listed time after
contact and applies the campaign's analysis (``sph.analysis.outcome.analyse``) to each, so f = M_lr/M_t,
the largest-remnant speed and the mean damage are seen against analysis time in one run.

The same question in the strength regime (``--radius 3m``, the largest intact fragment is the
remnant there) asks whether the end rule stops a run while f still changes; ``--scheme block``
(``sph.core.block_steps``) makes the long follow-up affordable there.

Writes benchmarks/output/reproduction_late_time.json and benchmarks/results/reproduction_late_time.md
(table; figure benchmarks/results/reproduction_late_time.png) for the default scene, else the same
names with ``_<radius>_<speed>_<angle>deg_<n-target>`` appended.  CGS inside.
"""
from __future__ import annotations

import argparse
import os
import time
from dataclasses import replace
from pathlib import Path

import numpy as np

from qdstar.atomic import write_figure
from qdstar.plots import radius_label
from qdstar.tables import material as _material
from qdstar.units import parse_quantity

from ._sections import publish

HERE = Path(__file__).resolve().parent
OUT = HERE / "output" / "reproduction_late_time.json"
SUMMARY = HERE / "results" / "reproduction_late_time.md"
FIGURE = HERE / "results" / "reproduction_late_time.png"


def run(radius: float, angle: float, Q: float, n_target: int, crossings: list[float], seed: int = 1,
        velocity: float = 3.0e5, options: tuple = ()) -> dict:
    """One impact followed to max(crossings) crossing times after contact, analysed at each."""
    from sph.runs import solver as solver
    from sph.analysis.outcome import analyse_full
    from sph.runs.run import EndRule, ImpactSpec

    crossings = sorted(float(c) for c in crossings)
    spec = ImpactSpec.from_Q(Q, material="basalt", velocity=velocity, target_radius=radius, angle=angle,
                             n_target=n_target, seed=seed, options=tuple(options))
    spec = replace(spec, end_rule=EndRule(t_min_crossings=crossings[-1], t_cap_crossings=crossings[-1]))
    scene, sim, sopt = solver.build(spec)
    p = sim.p
    target = np.asarray(p.body == 0)
    m_t = float(scene.target_mass)
    v0 = np.asarray(scene.target_com_velocity, dtype=float)
    c_l = _material(scene.target_material).longitudinal_sound_speed
    tc = 2.0 * scene.target_radius / c_l
    t0 = float(scene.time_to_contact)
    rows, wall0 = [], time.perf_counter()
    for c in crossings:
        sim.run(t0 + c * tc, progress=False)
        ta = time.perf_counter()
        out = analyse_full(p, m_t, v0, select=target, gravity=bool(sopt["gravity_analysis"]))["outcome"]
        d = p.damage[target]
        rows.append({"crossings": c, "time": float(sim.t - t0), "steps": int(sim.steps),
                     "f": out["largest_remnant_mass"] / m_t,
                     "f_lif": out["largest_intact_fragment_mass"] / m_t,
                     "v_lr": out["largest_remnant_speed"],
                     "mean_damage": float(np.sum(p.m[target] * d) / np.sum(p.m[target])),
                     "wall": time.perf_counter() - wall0, "analysis_wall": time.perf_counter() - ta})
        print(rows[-1], flush=True)
    return {"radius": radius, "angle": angle, "Q": Q, "velocity": velocity, "options": dict(options),
            "n_target_requested": int(n_target),
            "n_target": int(scene.n_target),
            "n_impactor": int(scene.n_impactor), "crossing_time": tc, "seed": seed, "rows": rows,
            "threads": os.environ.get("NUMBA_NUM_THREADS", "default"),
            "load": list(os.getloadavg())}


def summary(rep: dict, figure_name: str = FIGURE.name) -> str:
    R, rows = rep["radius"], rep["rows"]
    v = rep.get("velocity", 3.0e5)
    opts = rep.get("options", {})
    extra = (f" --velocity {v / 1e5:g}km/s" if v != 3.0e5 else "") + "".join(
        f" --{k.replace('_', '-')} {val}" for k, val in opts.items())
    L = ["# Largest remnant against analysis time", "",
         f"`python -m benchmarks.reproduction_late_time --radius {_length(R)} --angle {rep['angle']:g} "
         f"--Q {rep['Q']:.3g}erg/g --n-target {rep['n_target_requested']} --crossings "
         + " ".join(f"{r['crossings']:g}" for r in rows) + extra + "`", "",
         f"Basalt, {v / 1e5:g} km/s, R = {_length(R)}, {rep['angle']:g} deg, Q = {rep['Q']:.3g} erg/g, "
         f"{rep['n_target']} + {rep['n_impactor']} particles (the reproduction campaign's settings), "
         f"crossing time 2R/c_l = {rep['crossing_time']:.3g} s; one run followed to "
         f"{rows[-1]['crossings']:g} crossings with the end rule disabled"
         + (f" ({', '.join(f'{k} = {val}' for k, val in opts.items())})" if opts else "")
         + ", the campaign's analysis "
         f"(`sph.analysis.outcome.analyse`: intact fragments D < 0.9, iterative bound aggregate) applied at each "
         f"time.  Load average at the start {rep['load'][0]:.1f} (2 cores, shared).", "",
         "| t after contact (crossings) | t (s) | steps | f = M_lr/M_t | M_lif/M_t | v_lr (m/s) | mean target damage | wall so far (s) |",
         "|---|---|---|---|---|---|---|---|"]
    for r in rows:
        L.append(f"| {r['crossings']:g} | {r['time']:.3g} | {r['steps']} | {r['f']:.3f} | {r['f_lif']:.2g} | "
                 f"{r['v_lr'] / 100:.3g} | {r['mean_damage']:.3f} | {r['wall']:.0f} |")
    f = np.array([r["f"] for r in rows])
    L += ["", f"f changes by {f[-1] - f[0]:+.3f} between {rows[0]['crossings']:g} and {rows[-1]['crossings']:g} "
          f"crossings ({(f[-1] / f[0] - 1) * 100:+.1f} %).", "", f"![f against analysis time]({figure_name})", ""]
    return "\n".join(L)


def figure(rep: dict, path: Path) -> None:
    import matplotlib.pyplot as plt

    rows = rep["rows"]
    c = [r["crossings"] for r in rows]
    fig, ax = plt.subplots(figsize=(5.5, 4))
    ax.plot(c, [r["f"] for r in rows], "o-", label="largest remnant M_lr/M_t")
    ax.plot(c, [r["mean_damage"] for r in rows], "s--", label="mean target damage")
    ax.axhline(0.5, color="0.6", lw=0.8)
    ax.set_xscale("log")
    ax.set_xlabel("analysis time after contact (crossing times 2R/c_l)")
    ax.set_ylabel("fraction")
    ax.set_title(f"basalt R = {_length(rep['radius'])}, {rep.get('velocity', 3e5) / 1e5:g} km/s, {rep['angle']:g} deg, "
                 f"Q = {rep['Q']:.3g} erg/g", fontsize=9)
    ax.legend(fontsize=8)
    ax.grid(alpha=0.3)
    write_figure(fig, path, dpi=120)
    plt.close(fig)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--radius", default="10km")
    ap.add_argument("--angle", type=float, default=45.0)
    ap.add_argument("--Q", default="2.72e8erg/g", help="specific impact energy (default: the 10 km, 45 deg "
                    "campaign run nearest f = 0.5)")
    ap.add_argument("--n-target", type=int, default=5000)
    ap.add_argument("--crossings", type=float, nargs="+", default=[2.0, 4.0, 8.0, 16.0])
    ap.add_argument("--velocity", default="3km/s")
    ap.add_argument("--scheme", default=None, help="time integration (sph.core.options.SCHEMES; default the solver's)")
    ap.add_argument("--damage-cap", default=None, help="the damage rule at the cap (default the solver's)")
    a = ap.parse_args(argv)
    R = float(parse_quantity(a.radius, "length", "radius"))
    Q = float(parse_quantity(a.Q, "specific_energy", "Q"))
    v = float(parse_quantity(a.velocity, "velocity", "velocity"))
    if any(c <= 0 for c in a.crossings):
        ap.error(f"--crossings={a.crossings} must all be > 0")
    options = tuple((k, val) for k, val in (("scheme", a.scheme), ("damage_cap", a.damage_cap)) if val is not None)
    try:
        from sph.runs.spec import check_options

        check_options(options)
    except ValueError as exc:
        ap.error(str(exc))
    rep = run(R, a.angle, Q, a.n_target, a.crossings, velocity=v, options=options)
    default = (R, a.angle, v, a.n_target) == (1e6, 45.0, 3e5, 5000) and not options
    tag = "" if default else f"_{_length(R)}_{v / 1e5:g}kms_{a.angle:g}deg_{a.n_target}"
    out, summ, fig = (OUT.with_name(OUT.stem + tag + OUT.suffix), SUMMARY.with_name(SUMMARY.stem + tag + SUMMARY.suffix),
                      FIGURE.with_name(FIGURE.stem + tag + FIGURE.suffix))
    figure(rep, fig)
    publish(rep, out, summ, lambda r: summary(r, fig.name))
    return 0


def _length(cm: float) -> str:
    """A radius for names and the command line: 3cm, 3m, 10km."""
    return radius_label(cm).replace(" ", "")


if __name__ == "__main__":
    raise SystemExit(main())
