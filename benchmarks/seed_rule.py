"""Q_D* of the same groups under the two seed rules of the bound aggregate (sph.analysis.aggregates).

Run:  python -m benchmarks.seed_rule

The 300 m groups of the 5000-particle reproduction were made with the earlier rule
(``remnant_seed = "fragment"``: the largest intact fragment whenever it has 10 particles) and
redone with the current one (``"largest"``: both of the paper's seeds, the heavier aggregate
kept); every other setting is the same.  The sets (:data:`SETS`): basalt 3 km/s at five angles
(``examples/reproduction_basalt_3kms.toml`` against ``examples/reproduction_seed_rule_300m.toml``),
basalt 5 km/s and ice 3 km/s at 45 deg (``examples/reproduction_basalt_5kms_45deg.toml`` and
``examples/reproduction_ice_3kms_45deg.toml`` against ``examples/reproduction_seed_rule_300m_*.toml``).
Reads the run files and writes ``benchmarks/results/seed_rule_300m.md``: per group, every run
(Q, f) and Q_D* by the paper's rule (three runs with f in 0.3-0.7 bracketing 0.5,
``qdstar.parabola.select_runs``, then ``qdstar.parabola.fit_threshold``) under each rule, beside
Table III's (``qdstar.published_law``).  No SPH is run.

    python -m benchmarks.seed_rule --end-states WORKDIR     # ~10 min on one core

reruns the two 0-deg runs on either side of the earlier rule's jump (their committed specs:
bit-identical records), keeps their end states in WORKDIR, and writes
``benchmarks/results/seed_rule_300m_nbody.json``: f of each end state under both seed rules,
KE/|PE| of the default rule's aggregate about its centre of mass (< 1: bound as a whole; the
per-unit test admits up to 2, since each unit's potential counts every pair from both ends), and
the largest body after one day of N-body reaccumulation (``sph.runs.handoff``, default
settings).  The page quotes it when present.
"""
from __future__ import annotations

import math
from pathlib import Path

from qdstar.atomic import write_text as _atomic

from benchmarks.resolution_study import qdstar_of

ROOT = Path(__file__).resolve().parent.parent
REDONE = ROOT / "data" / "reproduction" / "seed_rule_300m" / "runs"
#: (material, speed cm/s, the earlier rule's runs directory); the current rule's are all in REDONE
SETS = (("basalt", 3.0e5, ROOT / "data" / "reproduction" / "basalt_3kms" / "runs"),
        ("basalt", 5.0e5, ROOT / "data" / "reproduction" / "basalt_5kms" / "runs"),
        ("ice", 3.0e5, ROOT / "data" / "reproduction" / "ice_3kms" / "runs"))
RADIUS = 3.0e4          # cm: the 300 m groups
OUT = ROOT / "benchmarks" / "results" / "seed_rule_300m.md"
NBODY = ROOT / "benchmarks" / "results" / "seed_rule_300m_nbody.json"
#: the earlier rule's jump at 300 m, 0 deg: f = 0.82 and 0.41 for these impactor masses (g)
JUMP_RUNS = ("basalt-basalt_v300000_R30000_a0_mp9269049371.09_N5000_s1",
             "basalt-basalt_v300000_R30000_a0_mp9333540486.56_N5000_s1")


def load(runs_dir: Path, material: str = "basalt", speed: float = 3.0e5) -> dict:
    """{angle: [record, ...]} of the 300 m runs of ``material`` at ``speed`` (cm/s) in runs_dir
    (f = M_lr/M_t added)."""
    from sph.runs.campaign import read_run_file

    groups: dict = {}
    for path in sorted(runs_dir.glob("*.nc")):
        rec, _ = read_run_file(path)
        if rec["material"] != material or abs(rec["target_radius"] - RADIUS) > 1e-6 * RADIUS \
                or abs(rec["velocity"] - speed) > 1.0:
            continue
        rec["f"] = rec["largest_remnant_mass"] / rec["target_mass"]
        groups.setdefault(float(rec["angle"]), []).append(rec)
    for runs in groups.values():
        runs.sort(key=lambda r: r["Q"])
    return groups


def _qd(runs):
    fit, how = qdstar_of(runs) if runs else (None, "no runs")
    if fit is None or not math.isfinite(fit.q_dstar):
        return None, how
    return fit, how


def _crossing(runs) -> str:
    """The bracket of f = 0.5: the largest Q with f > 0.5 and the smallest with f < 0.5."""
    above = [r for r in runs if r["f"] > 0.5]
    below = [r for r in runs if r["f"] < 0.5]
    if not above or not below:
        return "-"
    a = max(above, key=lambda r: r["Q"])
    b = min(below, key=lambda r: r["Q"])
    return f"{a['Q']:.4g} (f {a['f']:.3f}) and {b['Q']:.4g} (f {b['f']:.3f}), {100 * (b['Q'] / a['Q'] - 1):.1f} % apart"


def table(by_rule: dict, material: str = "basalt", speed: float = 3.0e5) -> list[str]:
    from qdstar import published_law

    q_paper = float(published_law(material, speed).qdstar(RADIUS))
    lines = ["| angle (deg) | rule | runs: Q (erg/g) -> f | Q_D* (erg/g) | Q_D* / Table III | f crosses 0.5 between |",
             "|---|---|---|---|---|---|"]
    ratios = []
    for angle in sorted(set().union(*[g.keys() for g in by_rule.values()])):
        qd = {}
        for rule, groups in by_rule.items():
            runs = groups.get(angle, [])
            fit, how = _qd(runs)
            qd[rule] = fit.q_dstar if fit is not None else math.nan
            pts = ", ".join(f"{r['Q']:.3g} -> {r['f']:.3f}" for r in runs) or "none yet"
            val = f"{fit.q_dstar:.3g} +- {fit.q_dstar_model_sigma:.2g}" if fit is not None else f"- ({how})"
            rel = f"{fit.q_dstar / q_paper:.2f}" if fit is not None else "-"
            lines.append(f"| {angle:g} | {rule} | {pts} | {val} | {rel} | {_crossing(runs)} |")
        ratios.append((angle, qd["largest"] / qd["fragment"] if qd.get("fragment") else math.nan))
    lines += ["", f"Table III ({material}, {speed / 1e5:g} km/s) at 300 m: Q_D* = {q_paper:.3g} erg/g.", "",
              "Q_D*(largest) / Q_D*(fragment): " + ", ".join(
                  f"{a:g} deg {r:.2f}" if math.isfinite(r) else f"{a:g} deg -" for a, r in ratios) + "."]
    return lines


def end_states(workdir: Path) -> list[dict]:
    """Rerun JUMP_RUNS with their end states kept, analyse them under both rules and follow them
    with one day of N-body reaccumulation (module docstring)."""
    import json
    from dataclasses import replace

    import numpy as np
    import xarray as xr

    from sph.analysis import aggregates as agg_mod
    from sph.analysis.outcome import analyse_full
    from sph.physics.fracture.overburden import G_CGS
    from sph.runs.campaign import load_campaign, read_run_file
    from sph.runs.handoff import HANDOFF_FILE, ReaccumulateOption, impact_with_reaccumulation

    base = load_campaign(ROOT / "examples" / "reproduction_basalt_3kms.toml")
    rows = []
    for run_id in JUMP_RUNS:
        rec0, _ = read_run_file(SETS[0][2] / f"{run_id}.nc")   # the earlier rule's basalt 3 km/s run
        group = next(g for g in base.groups if g.target_radius == rec0["target_radius"] and g.angle == rec0["angle"])
        spec = replace(group, impactor_mass=float(rec0["impactor_mass"]),
                       options=tuple(sorted({**dict(group.options), "threads": 1}.items())))
        assert spec.run_id == run_id, (spec.run_id, run_id)
        rec, _ = impact_with_reaccumulation(spec, ReaccumulateOption(time=86400.0), workdir / run_id)
        d = xr.open_dataset(workdir / run_id / HANDOFF_FILE)
        st = {k: d[k].values for k in ("x", "v", "m", "h", "damage", "body")}
        tg = st["body"] == 0
        m_t = float(rec["target_mass"])
        row = {"run_id": run_id, "Q": float(rec["Q"]), "f_record": float(rec["largest_remnant_mass"]) / m_t,
               "f_committed": float(rec0["largest_remnant_mass"]) / m_t,
               "f_nbody_1day": float(rec["largest_remnant_mass_reaccumulated"]) / m_t,
               "bound_to_it_nbody_1day": float(rec["largest_remnant_bound_mass_reaccumulated"]) / m_t,
               "second_body_nbody_1day": float(rec["second_largest_mass_reaccumulated"]) / m_t}
        for rule in ("fragment", "largest"):
            full = analyse_full(st, m_t, np.zeros(3), select=tg, target=tg, seed=rule)
            row[f"f_{rule}"] = full["largest_remnant_fraction"]
            row[f"seed_{rule}"] = full["aggregate"].seed
        a, fr = full["aggregate"], full["fragments"]             # the default rule's ("largest")
        # KE/|PE| of the default rule's aggregate, its units about their centre of mass
        pf = fr["particle_fragment"].values
        unit, umass, upos, uvel, usoft, nu = agg_mod.unit_table(st["x"], st["v"], st["m"], st["h"], pf,
                                                                int(fr.sizes["fragment"]))
        mem = np.zeros(nu, bool)
        mem[unit[a.members]] = True
        phi = agg_mod._member_potential(mem, upos, umass, usoft, G_CGS, "auto", 0.5)
        mm = umass[mem]
        vc = (mm[:, None] * uvel[mem]).sum(0) / mm.sum()
        ke = 0.5 * float((mm * ((uvel[mem] - vc) ** 2).sum(1)).sum())
        row["ke_over_pe_largest"] = ke / abs(0.5 * float((mm * phi[mem]).sum()))
        row["largest_intact_fragment"] = float(rec["largest_intact_fragment_mass"]) / m_t
        rows.append(row)
        print(json.dumps(row), flush=True)
    _atomic(NBODY, json.dumps(rows, indent=1) + "\n")
    return rows


def nbody_lines() -> list[str]:
    import json

    if not NBODY.is_file():
        return []
    rows = json.loads(NBODY.read_text())
    out = ["", "## The end states at the jump, under both rules and after one day of N-body", "",
           "`python -m benchmarks.seed_rule --end-states WORKDIR` (`benchmarks/results/seed_rule_300m_nbody.json`): "
           "the two 0-deg runs on either side of the earlier rule's jump, rerun from their committed specs.", "",
           "| Q (erg/g) | f committed / rerun | f, rule fragment | f, rule largest | KE/abs(PE) of that aggregate | "
           "largest intact fragment | N-body 1 day: largest body | bound to it | second body |",
           "|---|---|---|---|---|---|---|---|---|"]
    for r in rows:
        out.append(f"| {r['Q']:.4g} | {r['f_committed']:.4f} / {r['f_record']:.4f} | {r['f_fragment']:.4f} "
                   f"({r['seed_fragment']}) | {r['f_largest']:.4f} ({r['seed_largest']}) | "
                   f"{r['ke_over_pe_largest']:.2f} | {r['largest_intact_fragment']:.3f} | {r['f_nbody_1day']:.3f} | "
                   f"{r['bound_to_it_nbody_1day']:.3f} | {r['second_body_nbody_1day']:.3f} |")
    return out


def main(argv=None) -> int:
    import argparse

    p = argparse.ArgumentParser(prog="python -m benchmarks.seed_rule", description=__doc__.split("\n")[0])
    p.add_argument("--end-states", metavar="WORKDIR", default=None,
                   help="rerun the two runs at the jump, keep their end states in WORKDIR, write the N-body JSON")
    a = p.parse_args(argv)
    if a.end_states:
        end_states(Path(a.end_states))
    body = []
    for material, speed, earlier in SETS:
        by_rule = {"fragment": load(earlier, material, speed), "largest": load(REDONE, material, speed)}
        body += [f"## {material}, {speed / 1e5:g} km/s", ""] + table(by_rule, material, speed) + [""]
    head = [
        "# The bound aggregate's seed rule: the 300 m groups of the 5000-particle reproduction",
        "",
        "Generated by `python -m benchmarks.seed_rule` from the run files of the reproduction campaigns "
        "(`examples/reproduction_basalt_3kms.toml`, `..._basalt_5kms_45deg.toml`, `..._ice_3kms_45deg.toml`: "
        "rule `fragment`, the earlier one) and of `examples/reproduction_seed_rule_300m*.toml` (rule `largest`, "
        "the current default); 5000 target particles, the same settings otherwise "
        "(sph.analysis.aggregates, docs/method.md#analysis).  "
        "f = M_lr/M_t; Q_D* by the paper's rule over all runs of a group.",
        "",
        "Reading: where the last column's bracket is narrow (basalt 3 km/s, 0 deg) f jumps across 0.5 under "
        "both rules; the driver bisects such a jump and takes its position as Q_D* (the campaign's "
        "`data/reproduction/seed_rule_300m/results_qdstar.nc`; the earlier campaign's 0-deg group predates "
        "that rule and is not converged).  The paper's parabola rule, used here, finds no window bracket there.",
        "",
    ]
    _atomic(OUT, "\n".join(head + body + nbody_lines()) + "\n")
    print(f"wrote {OUT.relative_to(ROOT)}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
