"""Where the impact energy goes at 3 and 5 km/s (same Q): the coupling behind the speed dependence.

Run:  nice -n 10 python -m benchmarks.sph_speed_coupling [--radius 10km] [--Q 1.18e8erg/g] [--n-target 5000]
                                                        [--eos tillotson|murnaghan] [--damage-cap clamp|rate]
                                                        [--shattered] [--history 25] [--reaccumulate 10day]

Benz & Asphaug (1999, Sect. 4.1) explain why faster impacts of the same energy are less disruptive
in the gravity regime by "the greater efficiency of momentum coupling for slower impacts".  For
point-source coupling Q_D* ~ R^(3 mu) v^(2 - 3 mu) (Housen & Holsapple 1990, Icarus 84, 226), so
their Q_D*(5)/Q_D*(3) = 1.67 at 10 km means 2 - 3 mu = ln 1.67 / ln(5/3) = 1.0, mu = 0.33 (pure
momentum coupling), while a ratio of 1.05 means mu = 0.64 (close to pure energy coupling, 2/3).

This benchmark runs the head-on basalt impact at both speeds with the same Q (default: our 3 km/s
Q_D* at 5000 particles), writes the final state (``benchmarks/output/sph_speed_coupling/``), and
reports, for the target material at the end of the run: its kinetic energy in its own
centre-of-mass frame and its internal-energy gain, both over the impact energy E = m_p v^2/2; the
target's momentum over the projectile's m_p v; the mass fraction moving faster than the target's
surface escape speed relative to the target's centre of mass (and faster than 0.5, 2 and 4 times
it); the "hot" mass, whose specific internal energy exceeds Tillotson's incipient-vaporisation energy
E_iv, with its share faster than escape and its kinetic energy over E (the material whose thermal
pressure the ``eos`` ablation removes); and f = M_lr/M_t (the analysis of the run record).
``--eos murnaghan`` runs the same pair without Tillotson's thermal pressure (solver option ``eos``,
``docs/method.md#eos-ablation``); ``--shattered`` with a pre-shattered target (scene option
``shattered``: D = 1 from the start, no shear or tensile strength).  ``--history N`` writes a
snapshot every N steps and records, at each, the time in units of the crossing time R/c_b
(c_b = sqrt(A/rho0), the paper's wave speed, Sect. 3.1), the target's mass-weighted damage, its
fraction with D >= 0.99, its mass fraction faster than escape and its KE_cm/E: when the target's
velocity field is set against when it is fractured (table and ``sph_speed_coupling_history.png``).
``--reaccumulate TIME`` hands each final state to the N-body phase (``sph.analysis.reaccumulation``,
``docs/reaccumulation.md``: REBOUND, merge or bounce) and follows it for TIME (10 days is where that
document finds the largest body within 0.03 M_t of its final value near Q_D*); it records the
largest body and its bound mass beside the energy criterion's f.  The pair's SPH runs are reused
when their records and final snapshots are there; the N-body state is kept beside the snapshots, so
a longer TIME continues it.
Summary in ``benchmarks/results/sph_speed_coupling.md`` (and ``.json``); records written before the
options existed are Tillotson runs of intact targets with the earlier damage rule at the cap.
"""
from __future__ import annotations

import argparse
import json
from pathlib import Path

import numpy as np

from qdstar.atomic import write_text as _atomic
from qdstar.units import parse_quantity

from benchmarks._cap_rule import add_option as add_cap_option, rule_of
from benchmarks._provenance import solver_commit
from sph.physics.eos import TABLE_EOS
from sph.runs.solver import SOLVER_OPTIONS

#: the impact solver's equation of state, that of the records made before the option
DEFAULT_EOS = SOLVER_OPTIONS["eos"]

HERE = Path(__file__).resolve().parent
OUTDIR = HERE / "output" / "sph_speed_coupling"
RECORDS = HERE / "results" / "sph_speed_coupling.json"
SUMMARY = HERE / "results" / "sph_speed_coupling.md"
FIGURE = HERE / "results" / "sph_speed_coupling_history.png"
SPEEDS = (3.0e5, 5.0e5)
#: both bodies' material (basalt on basalt, Benz & Asphaug 1999 Table II)
MATERIAL = "basalt"
#: speeds (in units of the target's escape speed) of the cumulative mass fractions reported
FAST_MULTIPLES = (0.5, 2.0, 4.0)
#: times (in crossing times R/c_b) of the history table
HISTORY_TIMES = (0.5, 1.0, 1.5, 2.0)
#: mass-weighted damage that marks the onset of fracture in the history table
ONSET_DAMAGE = 0.05


def partition(snapshot, m_p: float, v_imp: float, radius: float) -> dict:
    """Energy and momentum budget of the target material (body 0) in a final snapshot (CGS)."""
    from qdstar.tables import material as _material
    from sph.core.io import read_snapshot
    from sph.runs.spec import escape_speed

    p, meta = read_snapshot(snapshot)
    tgt = np.asarray(p.body) == 0
    m = np.asarray(p.m)[tgt]
    D = np.asarray(p.damage)[tgt]
    v = np.asarray(p.v)[tgt]
    u = np.asarray(p.u)[tgt]
    M = float(m.sum())
    vcm = (m[:, None] * v).sum(axis=0) / M
    dv = v - vcm
    ke_cm = 0.5 * float((m * (dv * dv).sum(axis=1)).sum())
    E = 0.5 * m_p * v_imp ** 2
    v_esc = escape_speed(M, radius)
    speed = np.sqrt((dv * dv).sum(axis=1))
    fast = speed > v_esc
    hot = u > _material(MATERIAL).E_iv
    out = {"t": float(meta["time"]), "ke_cm_over_E": ke_cm / E, "u_over_E": float((m * u).sum()) / E,
           "p_over_mpv": float(np.linalg.norm(M * vcm)) / (m_p * v_imp),
           "fast_fraction": float(m[fast].sum()) / M, "v_esc": v_esc,
           "hot_fraction": float(m[hot].sum()) / M, "hot_fast_fraction": float(m[hot & fast].sum()) / M,
           "hot_ke_cm_over_E": 0.5 * float((m[hot] * (dv[hot] * dv[hot]).sum(axis=1)).sum()) / E,
           "damage_mean": float((m * D).sum()) / M, "damage_099_fraction": float(m[D >= 0.99].sum()) / M}
    for k in FAST_MULTIPLES:
        out[f"fraction_above_{k:g}_vesc"] = float(m[speed > k * v_esc].sum()) / M
    return out


def eos_of(record: dict) -> str:
    """The equation of state a record was made with (records before the option: the default)."""
    return record.get("eos", DEFAULT_EOS)


def shattered_of(record: dict) -> bool:
    """Whether a record's target was pre-shattered (records before the option: intact)."""
    return bool(record.get("shattered", False))


def _q3(r) -> float:
    """A record's Q to 3 digits: the two speeds of a pair differ in the last digits (the particles'
    masses), and a pair at another Q is another record."""
    return float(f"{r['Q']:.3g}")


def _key_of(v, R, Q, n_target, eos, damage_cap, shattered):
    """The key of the record of one run (Q to 3 digits, as :func:`_q3`)."""
    return (v, R, float(f"{Q:.3g}"), n_target, eos, damage_cap, bool(shattered))


def _key(r):
    return _key_of(r["velocity"], r["target_radius"], r["Q"], r["n_target"], eos_of(r), rule_of(r), shattered_of(r))


def crossing_time(radius: float) -> float:
    """R / c_b (s), c_b = sqrt(A/rho0) of the material (Benz & Asphaug 1999 Sect. 3.1)."""
    from qdstar.tables import material as _material

    return radius / _material(MATERIAL).bulk_sound_speed


def _spec_and_dir(R, Q, n_target, eos, damage_cap, shattered, v):
    """The ImpactSpec of one run of a pair and the directory of its snapshots."""
    from sph.runs.end_rule import EndRule
    from sph.runs.spec import ImpactSpec

    options = (("damage_cap", damage_cap), ("eos", eos)) + ((("shattered", True),) if shattered else ())
    spec = ImpactSpec.from_Q(Q, material=MATERIAL, impactor_material=MATERIAL, velocity=v, target_radius=R,
                             angle=0.0, n_target=n_target, seed=1, end_rule=EndRule(), options=options)
    return spec, OUTDIR / f"{spec.run_id}_{eos}_{damage_cap}{'_shattered' if shattered else ''}"


def reaccumulated(snapdir: Path, t_end: float) -> dict:
    """The N-body phase after the final snapshot of ``snapdir``, followed for ``t_end`` s: the
    largest body and its bound mass over the target's mass, and the energy criterion's f as the
    hand-off computes it.  Its state is kept in ``snapdir`` (a longer ``t_end`` continues it)."""
    from sph.analysis.reaccumulation import reaccumulate

    final = sorted(snapdir.glob("snap_*.nc"))[-1]
    ds = reaccumulate(final, t_end=t_end, checkpoint=snapdir / "reaccumulation.checkpoint.nc")
    M = float(ds["target_mass"])
    methods = [str(x) for x in ds["method"].values]
    crit, nb = (ds.isel(method=methods.index(k)) for k in ("energy_criterion", "reaccumulation"))
    return {"reaccumulation_time": float(t_end), "f_handoff": float(crit["largest_remnant_fraction"]),
            "f_reaccumulated": float(nb["largest_remnant_fraction"]),
            "bound_reaccumulated": float(nb["largest_remnant_bound_mass"]) / M,
            "n_bodies_reaccumulated": int(ds.sizes["body"])}


def run_pair(R, Q, n_target, eos, damage_cap, shattered=False, history=0):
    from sph.runs.run import run_impact

    rows = []
    for v in SPEEDS:
        spec, d = _spec_and_dir(R, Q, n_target, eos, damage_cap, shattered, v)
        for old in d.glob("snap_*.nc"):      # a rerun with another --history leaves no stale snapshots
            old.unlink()
        (d / "reaccumulation.checkpoint.nc").unlink(missing_ok=True)   # nor an N-body state of the old end
        rec = run_impact(spec, snapshots=str(d), snapshot_every=history)
        snaps = sorted(d.glob("snap_*.nc"))
        row = {"velocity": v, "target_radius": R, "Q": rec["Q"], "n_target": n_target,
               "n_target_particles": rec["n_target_particles"], "n_impactor_particles": rec["n_impactor_particles"],
               "f": rec["largest_remnant_mass"] / rec["target_mass"], "end_time": rec["end_time"],
               "end_reason": rec["end_reason"], "wall_time": rec["wall_time"], "eos": eos, "damage_cap": damage_cap,
               "shattered": bool(shattered), "solver_commit": solver_commit()}
        # the final snapshot's budget, and with --history every snapshot's (each read once)
        parts = [partition(s, rec["impactor_mass"], v, R) for s in (snaps if history else snaps[-1:])]
        row.update(parts[-1])
        if history:
            tc = crossing_time(R)
            row["history"] = [{"t_over_crossing": b["t"] / tc, **{k: b[k] for k in (
                "damage_mean", "damage_099_fraction", "fast_fraction", "ke_cm_over_E")}} for b in parts]
        rows.append(row)
        print(json.dumps({k: x for k, x in row.items() if k != "history"}), flush=True)
    return rows


def _fast_column(r) -> str:
    """Cumulative mass fractions above multiples of v_esc ('-' where a record predates them)."""
    vals = [r.get(f"fraction_above_{k:g}_vesc") for k in FAST_MULTIPLES]
    vals.insert(1, r["fast_fraction"])
    return " / ".join("-" if v is None else f"{v:.3f}" for v in vals)


def _hot_column(r) -> str:
    if "hot_fraction" not in r:
        return "-"
    return f"{r['hot_fraction']:.4f}, {r['hot_fast_fraction']:.4f}, {r['hot_ke_cm_over_E']:.3f}"


def report(rows) -> str:
    L = ["# Where the impact energy goes at 3 and 5 km/s (same Q)", "",
         "Generated by `python -m benchmarks.sph_speed_coupling` (records in `sph_speed_coupling.json`).  "
         "Head-on basalt on basalt; target material at the end of the run: KE in its centre-of-mass frame and "
         "internal energy over the impact energy E = m_p v^2/2, momentum over m_p v, mass fraction faster "
         "than the surface escape speed (relative to the target's centre of mass); f = M_lr/M_t.", "",
         "| R (km) | Q (erg/g) | N_t + N_p | target | EOS | damage rule at the cap | v (km/s) | f | KE_cm/E | U/E "
         "| P/(m_p v) | fraction > 0.5 / 1 / 2 / 4 v_esc | hot (u > E_iv): fraction, fraction > v_esc, KE_cm/E "
         "| t_end (s) | end |",
         "|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|"]
    for r in sorted(rows, key=_order):
        L.append(f"| {r['target_radius'] / 1e5:g} | {r['Q']:.3g} | {r['n_target_particles']} + {r['n_impactor_particles']} | "
                 f"{_target(r)} | {eos_of(r)} | {rule_of(r)} | "
                 f"{r['velocity'] / 1e5:g} | {r['f']:.3f} | {r['ke_cm_over_E']:.3f} | {r['u_over_E']:.3f} | "
                 f"{r['p_over_mpv']:.3f} | {_fast_column(r)} | {_hot_column(r)} | {r['end_time']:.2f} | {r['end_reason']} |")
    L += history_table(rows)
    L += reaccumulation_table(rows)
    return "\n".join(L) + "\n"


def reaccumulation_table(rows) -> list:
    """Lines of the N-body phase of the records made with --reaccumulate, or none."""
    done = sorted((r for r in rows if "f_reaccumulated" in r), key=_order)
    if not done:
        return []
    L = ["", "## After the N-body phase", "",
         "Runs with `--reaccumulate TIME`: the final state handed to REBOUND (`sph.analysis.reaccumulation`, "
         "default settings: merge when bound at contact, else bounce) and followed for TIME.  f: the energy "
         "criterion at the end of the SPH run (the campaigns' f); largest body and its bound mass (the bodies "
         "bound to it included) after the N-body phase, over M_t.", "",
         "| R (km) | Q (erg/g) | N_t + N_p | target | EOS | v (km/s) | t_end SPH (s) | N-body time (d) | f | "
         "largest body | bound mass | bodies |",
         "|---|---|---|---|---|---|---|---|---|---|---|---|"]
    for r in done:
        L.append(f"| {r['target_radius'] / 1e5:g} | {r['Q']:.3g} | {r['n_target_particles']} + {r['n_impactor_particles']} | "
                 f"{_target(r)} | {eos_of(r)} | {r['velocity'] / 1e5:g} | {r['end_time']:.1f} | "
                 f"{r['reaccumulation_time'] / 86400:g} | {r['f']:.3f} | {r['f_reaccumulated']:.3f} | "
                 f"{r['bound_reaccumulated']:.3f} | {r['n_bodies_reaccumulated']} |")
    return L


def _order(r):
    return (r["target_radius"], r["n_target"], shattered_of(r), eos_of(r) != DEFAULT_EOS, rule_of(r), _q3(r),
            r["velocity"])


def _target(r) -> str:
    return "pre-shattered" if shattered_of(r) else "intact"


def _at(history, x):
    """The history entry of the last snapshot at or before x crossing times (None before the first)."""
    before = [b for b in history if b["t_over_crossing"] <= x]
    return before[-1] if before else None


def onset(history):
    """The first time (t_c) at which the target's mass-weighted damage exceeds ONSET_DAMAGE, or None."""
    return next((b["t_over_crossing"] for b in history if b["damage_mean"] > ONSET_DAMAGE), None)


def history_table(rows) -> list:
    """Lines of the damage and escaping-mass history of the records made with --history, or none."""
    hist = sorted((r for r in rows if r.get("history")), key=_order)
    if not hist:
        return []
    cols = " | ".join(f"t = {x:g} t_c" for x in HISTORY_TIMES)
    L = ["", "## When the velocity field is set and when the target is fractured", "",
         "Runs made with `--history N` (a snapshot every N steps).  t_c = R/c_b, c_b = sqrt(A/rho0) "
         "(Benz & Asphaug 1999 Sect. 3.1).  Each cell: the target's mass-weighted damage D / its mass fraction "
         "faster than escape, at the last snapshot at or before that time; the end column gives the final "
         f"state; 'fracture from' is the first snapshot with mass-weighted D > {ONSET_DAMAGE:g}.", "",
         f"| R (km) | Q (erg/g) | N_t + N_p | m_p/M_t | target | EOS | v (km/s) | fracture from (t_c) | {cols} | end | f |",
         "|---|---|---|---|---|---|---|---|" + "---|" * len(HISTORY_TIMES) + "---|---|"]
    for r in hist:
        cells = []
        for x in HISTORY_TIMES:
            b = _at(r["history"], x)
            cells.append("-" if b is None else f"{b['damage_mean']:.3f} / {b['fast_fraction']:.3f}")
        e = r["history"][-1]
        t0 = onset(r["history"])
        L.append(f"| {r['target_radius'] / 1e5:g} | {r['Q']:.3g} | {r['n_target_particles']} + {r['n_impactor_particles']} | "
                 f"{2 * r['Q'] / r['velocity'] ** 2:.2g} | {_target(r)} | "
                 f"{eos_of(r)} | {r['velocity'] / 1e5:g} | {'-' if t0 is None or shattered_of(r) else format(t0, '.2f')} | "
                 f"{' | '.join(cells)} | {e['damage_mean']:.3f} / {e['fast_fraction']:.3f} "
                 f"({e['t_over_crossing']:.1f} t_c) | {r['f']:.3f} |")
    return L


def history_figure(rows, path=FIGURE):
    """Damage and escaping mass against t/t_c, one column per (R, N_t, target, EOS, Q), both speeds."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    groups = {}
    for r in sorted((r for r in rows if r.get("history")), key=_order):
        groups.setdefault((r["target_radius"], r["n_target"], _target(r), eos_of(r), _q3(r)), []).append(r)
    if not groups:
        return None
    fig, axes = plt.subplots(2, len(groups), figsize=(2.7 * len(groups), 5.4), sharex=True, sharey="row", squeeze=False)
    for c, ((R, n_target, target, eos, Q), rs) in enumerate(groups.items()):
        for r in rs:
            t = [b["t_over_crossing"] for b in r["history"]]
            style = dict(color="C0" if r["velocity"] == SPEEDS[0] else "C3", label=f"{r['velocity'] / 1e5:g} km/s")
            axes[0, c].plot(t, [b["damage_mean"] for b in r["history"]], **style)
            axes[1, c].plot(t, [b["fast_fraction"] for b in r["history"]], **style)
        axes[0, c].set_title(f"{R / 1e5:g} km, {target}, N_t = {n_target}\n{eos}, Q = {Q:.3g} erg/g", fontsize=8)
        axes[1, c].set_xlabel("t / (R / c_b)")
        axes[1, c].set_xlim(0, 3)
    axes[0, 0].set_ylabel("mass-weighted damage D")
    axes[1, 0].set_ylabel("mass fraction faster than escape")
    axes[0, 0].legend(fontsize=8)
    fig.suptitle("Head-on basalt impacts at one Q per column: when the target is fractured and when its speeds are set",
                 fontsize=10)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--radius", default="10km")
    ap.add_argument("--Q", default="1.18e8erg/g")
    ap.add_argument("--n-target", type=int, default=5000)
    ap.add_argument("--eos", default=DEFAULT_EOS, choices=list(TABLE_EOS),
                    help=f"equation of state of both bodies (solver option eos; default {DEFAULT_EOS})")
    ap.add_argument("--shattered", action="store_true",
                    help="a pre-shattered target (scene option shattered: D = 1 from the start)")
    ap.add_argument("--history", type=int, default=0, metavar="N",
                    help="a snapshot every N steps and the damage / escaping-mass history (default 0: none)")
    ap.add_argument("--reaccumulate", metavar="TIME", default=None,
                    help="follow each final state's N-body phase for TIME (e.g. 10day; the pair's SPH runs "
                         "are reused when their records and final snapshots are there)")
    ap.add_argument("--report-only", action="store_true")
    add_cap_option(ap)
    args = ap.parse_args(argv)
    try:
        R = parse_quantity(args.radius, "length", "radius")
        Q = parse_quantity(args.Q, "specific_energy", "Q")
        t_nbody = None if args.reaccumulate is None else parse_quantity(args.reaccumulate, "time", "reaccumulate")
    except ValueError as e:
        ap.error(str(e))
    if t_nbody is not None and not t_nbody > 0:
        ap.error(f"--reaccumulate={args.reaccumulate} is not allowed; it must be a time > 0 (e.g. 10day)")
    if t_nbody is not None and args.report_only:
        ap.error("--reaccumulate runs the N-body phase; it cannot go with --report-only")
    if not (R > 0 and Q > 0 and args.n_target >= 1):
        ap.error(f"need --radius > 0, --Q > 0 and --n-target >= 1 (got {R!r} cm, {Q!r} erg/g, {args.n_target})")
    if args.history < 0:
        ap.error(f"--history={args.history} is not allowed; it must be >= 0 (0: no history)")
    rows = json.loads(RECORDS.read_text()) if RECORDS.is_file() else []
    if not args.report_only:
        pair = (R, Q, args.n_target, args.eos, args.damage_cap, args.shattered)
        snapdir = {v: _spec_and_dir(*pair, v)[1] for v in SPEEDS}
        made = [next((r for r in rows if _key(r) == _key_of(v, *pair)), None) for v in SPEEDS]
        if t_nbody is not None and all(made) and all(any(d.glob("snap_*.nc")) for d in snapdir.values()):
            new = [dict(r) for r in made]          # reuse the pair's SPH runs
        else:
            new = run_pair(*pair, args.history)
        if t_nbody is not None:
            for r in new:
                r.update(reaccumulated(snapdir[r["velocity"]], t_nbody))
                print(json.dumps({k: r[k] for k in ("velocity", "f", "f_handoff", "f_reaccumulated",
                                                   "bound_reaccumulated")}), flush=True)
        keep = [r for r in rows if not any(_key(r) == _key(n) for n in new)]
        rows = keep + new
        _atomic(RECORDS, json.dumps(rows, indent=1))
    _atomic(SUMMARY, report(rows))
    history_figure(rows)
    print(report(rows))


if __name__ == "__main__":
    main()
