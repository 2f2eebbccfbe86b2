"""Calibrate and check the campaign cost model (docs/campaigns.md, "Cost estimate") on committed runs.

Run:  python -m benchmarks.campaign_cost [FOLDER ...]

FOLDER: run folders under data/reproduction (default: the calibration set, the runs of the current
solver: the two paper-resolution campaigns at 42,000 target particles and the strength-regime
growth-law campaign at 5000 with the default law, which has both speeds).  Printed per folder and
for all of them: the runs, the median and quartiles of ``n_target * steps / wall`` (target
particle-steps per second per core: each run's wall time is one worker's time), the model's steps
against each run's (a property of the solver, not of the machine's load) and its wall time against
each run's.  Then the least-squares fit of the step law,

    log steps - (1/3) log(n_target / COST_N_REF) = log S + a log(v / COST_V_REF) + c log(Q_g / COST_Q_REF)

(Q_g the driver's first guess of the group's Q_D*, ``sph.runs.campaign.step_guess_qdstar``), beside
the model's constants ``sph.runs.campaign.COST_RATE`` and ``COST_STEPS`` (S, a, c), and the fitted
law checked on runs it was not fitted to (``CHECK``: the 5000-particle reproduction campaigns,
earlier solvers).
"""
from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parent.parent
DEFAULT = ("paper_resolution", "paper_resolution_aim_surface", "growth_law_cbrt")
CHECK = ("basalt_3kms", "basalt_5kms", "basalt_5kms_0deg")


def run_records(folder: str) -> list[dict]:
    """The records of every run file of data/reproduction/FOLDER/runs."""
    from sph.runs.campaign import read_run_file

    runs = ROOT / "data" / "reproduction" / folder / "runs"
    if not runs.is_dir():
        raise SystemExit(f"folder={folder!r}: no run directory {runs}")
    return [read_run_file(p)[0] for p in sorted(runs.glob("*.nc"))]


def _spec(r: dict):
    from sph.runs.spec import ImpactSpec

    return ImpactSpec(material=r["material"], velocity=float(r["velocity"]), target_radius=float(r["target_radius"]),
                      angle=float(r["angle"]), impactor_mass=float(r["impactor_mass"]),
                      impactor_material=r["impactor_material"], n_target=int(r["n_target_particles"]))


def summary(records: list[dict]) -> dict:
    """Measured rate and steps of the runs, and the model's estimate of their steps and wall time."""
    from sph.runs.campaign import run_cost

    rate = np.array([r["n_target_particles"] * r["n_steps"] / r["wall_time"] for r in records])
    wall = np.array([r["wall_time"] for r in records])
    steps = np.array([r["n_steps"] for r in records], float)
    costs = [run_cost(_spec(r)) for r in records]
    model = np.array([c["seconds"] for c in costs])
    model_steps = np.array([c["steps"] for c in costs])
    return {"n": len(records), "rate": np.percentile(rate, [25, 50, 75]), "rate_max": float(rate.max()),
            "regimes": {g: sum(c["regime"] == g for c in costs) for g in ("strength", "gravity")},
            "steps_over_measured": np.percentile(model_steps / steps, [25, 50, 75]),
            "wall_median": float(np.median(wall)), "model_median": float(np.median(model)),
            "model_over_measured": np.percentile(model / wall, [25, 50, 75])}


def _step_rows(records: list[dict]):
    """(regressors [1, log v/v_ref, log Q_g/Q_ref], log steps - (1/3) log N/N_ref) of the runs."""
    from sph.runs.campaign import COST_N_REF, COST_Q_REF, COST_V_REF, step_guess_qdstar

    a = np.array([[1.0, np.log(r["velocity"] / COST_V_REF),
                   np.log(step_guess_qdstar(r["material"], r["velocity"], r["target_radius"], r["angle"]) / COST_Q_REF)]
                  for r in records])
    y = np.log([r["n_steps"] / (r["n_target_particles"] / COST_N_REF) ** (1.0 / 3.0) for r in records])
    return a, y


def _regimes(records: list[dict]) -> list[str]:
    from sph.runs.campaign import _regime

    return [_regime(_spec_fields(r)) for r in records]


def _spec_fields(r: dict):
    """What the regime rule reads of a run (material, speed, radius), without validating the run."""
    from types import SimpleNamespace

    return SimpleNamespace(material=r["material"], velocity=float(r["velocity"]), target_radius=float(r["target_radius"]))


def fit_step_law(records: list[dict]) -> dict:
    """Per regime, the least-squares (S, a, c) of the step law in the module docstring (N exponent
    held at 1/3), with the number of runs and the quartiles of measured / fitted steps."""
    out = {}
    regimes = _regimes(records)
    for regime in ("strength", "gravity"):
        rs = [r for r, g in zip(records, regimes) if g == regime]
        if len(rs) < 3:
            continue
        a, y = _step_rows(rs)
        coef, *_ = np.linalg.lstsq(a, y, rcond=None)
        out[regime] = {"n": len(rs), "S": float(np.exp(coef[0])), "a": float(coef[1]), "c": float(coef[2]),
                       "measured_over_fit": np.percentile(np.exp(y - a @ coef), [25, 50, 75])}
    return out


def check_step_law(records: list[dict], laws: dict) -> dict:
    """Per regime, the quartiles of measured / law steps on ``records`` (laws: {regime: {"S", "a",
    "c"}}, as :func:`fit_step_law` gives) and the number of runs."""
    out = {}
    regimes = _regimes(records)
    for regime, law in laws.items():
        rs = [r for r, g in zip(records, regimes) if g == regime]
        if rs:
            a, y = _step_rows(rs)
            out[regime] = (len(rs), np.percentile(np.exp(y - a @ np.array([np.log(law["S"]), law["a"], law["c"]])),
                                                  [25, 50, 75]))
    return out


def _print(name: str, s: dict) -> None:
    q = s["rate"]
    print(f"{name}: {s['n']} runs ({s['regimes']['strength']} strength, {s['regimes']['gravity']} gravity); "
          f"n_target*steps/wall {q[1]:.3g} (quartiles {q[0]:.3g}, {q[2]:.3g}) particle-steps/s per core")
    m = s["steps_over_measured"]
    print(f"  steps: model / measured per run {m[1]:.2f} (quartiles {m[0]:.2f}, {m[2]:.2f})")
    m = s["model_over_measured"]
    print(f"  run wall time: measured median {s['wall_median']:.0f} s, model median {s['model_median']:.0f} s; "
          f"model / measured per run {m[1]:.2f} (quartiles {m[0]:.2f}, {m[2]:.2f})")


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("folders", nargs="*", default=list(DEFAULT))
    args = ap.parse_args(argv)
    every = []
    for f in args.folders:
        recs = run_records(f)
        if not recs:
            raise SystemExit(f"folder={f!r}: no run files")
        _print(f, summary(recs))
        every += recs
    if len(args.folders) > 1:
        _print("all", summary(every))
    from sph.runs.campaign import COST_RATE, COST_STEPS

    print(f"rate: median of the runs {summary(every)['rate'][1]:.3g}, COST_RATE {COST_RATE:.3g}")
    fits = fit_step_law(every)
    for regime, f in fits.items():
        c, q = COST_STEPS[regime], f["measured_over_fit"]
        print(f"step law, {regime} ({f['n']} runs): fit S = {f['S']:.0f}, a = {f['a']:.3f}, c = {f['c']:.3f} "
              f"(measured / fit quartiles {q[0]:.2f}, {q[2]:.2f}); COST_STEPS S = {c['steps']:.0f}, "
              f"a = {c['speed']:.3f}, c = {c['qdstar']:.3f}")
    if args.folders == list(DEFAULT):
        check = [r for g in CHECK for r in run_records(g)]
        for regime, (n, q) in check_step_law(check, fits).items():
            print(f"  the fitted {regime} law on {n} runs of {', '.join(CHECK)} (not fitted): measured / law "
                  f"quartiles {q[0]:.2f}, {q[2]:.2f}")


if __name__ == "__main__":
    main()
