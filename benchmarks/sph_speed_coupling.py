"""Where the impact energy goes at 3 and 5 km/s (same Q): the coupling behind the speed dependence.

Run:  nice -n 10 python -m benchmarks.sph_speed_coupling [--radius 10km] [--Q 1.18e8erg/g] [--n-target 5000]
                                                        [--eos tillotson|murnaghan] [--damage-cap clamp|rate]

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
``docs/method.md#eos-ablation``).  Summary in ``benchmarks/results/sph_speed_coupling.md``
(and ``.json``); records written before the two options existed are Tillotson runs with the earlier
damage rule at the cap.
"""
from __future__ import annotations

import argparse
import json
import math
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
SPEEDS = (3.0e5, 5.0e5)
#: both bodies' material (basalt on basalt, Benz & Asphaug 1999 Table II)
MATERIAL = "basalt"
#: speeds (in units of the target's escape speed) of the cumulative mass fractions reported
FAST_MULTIPLES = (0.5, 2.0, 4.0)


def partition(snapshot, m_p: float, v_imp: float, radius: float) -> dict:
    """Energy and momentum budget of the target material (body 0) in a final snapshot (CGS)."""
    from qdstar.tables import material as _material
    from sph.core.io import read_snapshot
    from sph.runs.spec import escape_speed

    p, meta = read_snapshot(snapshot)
    tgt = np.asarray(p.body) == 0
    m = np.asarray(p.m)[tgt]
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
           "hot_ke_cm_over_E": 0.5 * float((m[hot] * (dv[hot] * dv[hot]).sum(axis=1)).sum()) / E}
    for k in FAST_MULTIPLES:
        out[f"fraction_above_{k:g}_vesc"] = float(m[speed > k * v_esc].sum()) / M
    return out


def eos_of(record: dict) -> str:
    """The equation of state a record was made with (records before the option: the default)."""
    return record.get("eos", DEFAULT_EOS)


def _key(r):
    return (r["velocity"], r["target_radius"], r["n_target"], eos_of(r), rule_of(r))


def run_pair(R, Q, n_target, eos, damage_cap):
    from sph.runs.end_rule import EndRule
    from sph.runs.run import run_impact
    from sph.runs.spec import ImpactSpec

    rows = []
    for v in SPEEDS:
        spec = ImpactSpec.from_Q(Q, material=MATERIAL, impactor_material=MATERIAL, velocity=v, target_radius=R,
                                 angle=0.0, n_target=n_target, seed=1, end_rule=EndRule(),
                                 options=(("damage_cap", damage_cap), ("eos", eos)))
        d = OUTDIR / f"{spec.run_id}_{eos}_{damage_cap}"
        rec = run_impact(spec, snapshots=str(d))
        last = sorted(d.glob("snap_*.nc"))[-1]
        row = {"velocity": v, "target_radius": R, "Q": rec["Q"], "n_target": n_target,
               "n_target_particles": rec["n_target_particles"], "n_impactor_particles": rec["n_impactor_particles"],
               "f": rec["largest_remnant_mass"] / rec["target_mass"], "end_time": rec["end_time"],
               "end_reason": rec["end_reason"], "wall_time": rec["wall_time"], "eos": eos, "damage_cap": damage_cap,
               "solver_commit": solver_commit()}
        row.update(partition(last, rec["impactor_mass"], v, R))
        rows.append(row)
        print(json.dumps(row), flush=True)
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
         "| R (km) | Q (erg/g) | N_t + N_p | EOS | damage rule at the cap | v (km/s) | f | KE_cm/E | U/E | P/(m_p v) "
         "| fraction > 0.5 / 1 / 2 / 4 v_esc | hot (u > E_iv): fraction, fraction > v_esc, KE_cm/E | t_end (s) | end |",
         "|---|---|---|---|---|---|---|---|---|---|---|---|---|---|"]
    for r in sorted(rows, key=lambda r: (r["target_radius"], r["n_target"], eos_of(r) != DEFAULT_EOS, rule_of(r),
                                         r["velocity"])):
        L.append(f"| {r['target_radius'] / 1e5:g} | {r['Q']:.3g} | {r['n_target_particles']} + {r['n_impactor_particles']} | "
                 f"{eos_of(r)} | {rule_of(r)} | "
                 f"{r['velocity'] / 1e5:g} | {r['f']:.3f} | {r['ke_cm_over_E']:.3f} | {r['u_over_E']:.3f} | "
                 f"{r['p_over_mpv']:.3f} | {_fast_column(r)} | {_hot_column(r)} | {r['end_time']:.2f} | {r['end_reason']} |")
    return "\n".join(L) + "\n"


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--radius", default="10km")
    ap.add_argument("--Q", default="1.18e8erg/g")
    ap.add_argument("--n-target", type=int, default=5000)
    ap.add_argument("--eos", default=DEFAULT_EOS, choices=list(TABLE_EOS),
                    help=f"equation of state of both bodies (solver option eos; default {DEFAULT_EOS})")
    ap.add_argument("--report-only", action="store_true")
    add_cap_option(ap)
    args = ap.parse_args(argv)
    try:
        R = parse_quantity(args.radius, "length", "radius")
        Q = parse_quantity(args.Q, "specific_energy", "Q")
    except ValueError as e:
        ap.error(str(e))
    if not (R > 0 and Q > 0 and args.n_target >= 1):
        ap.error(f"need --radius > 0, --Q > 0 and --n-target >= 1 (got {R!r} cm, {Q!r} erg/g, {args.n_target})")
    rows = json.loads(RECORDS.read_text()) if RECORDS.is_file() else []
    if not args.report_only:
        new = run_pair(R, Q, args.n_target, args.eos, args.damage_cap)
        keep = [r for r in rows if not any(_key(r) == _key(n) for n in new)]
        rows = keep + new
        _atomic(RECORDS, json.dumps(rows, indent=1))
    _atomic(SUMMARY, report(rows))
    print(report(rows))


if __name__ == "__main__":
    main()
