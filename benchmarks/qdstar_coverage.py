"""Coverage of the qdstar fit uncertainties over many synthetic campaigns.

    python -m benchmarks.qdstar_coverage [--seeds 100] [--noise 0.1]

For each seed, a synthetic campaign (paper design: 8 radii x 5 angles x 3 runs per law, the
three Table III laws that have an Eq. 8 slope) is generated with ``noise`` and analysed with
:func:`qdstar.campaign.fit_campaign`; the Eq. 6 fit is repeated with the three error scales of
:mod:`qdstar.fitting`.  Reported: the fraction of seeds where each true parameter lies within
1, 2, 3 reported sigma (Gaussian expectation 68/95/99.7 %, Student-t with 4 dof 63/88/96 %),
the fraction with R_weak within 10 %, and the mean of the Eq. 8 slope estimators relative to the
truth (per-group intercepts vs the pooled regression on Q/Q_D*).

Writes ``benchmarks/output/qdstar_coverage.json`` and the summary
``benchmarks/results/qdstar_coverage.md``.
"""
from __future__ import annotations

import argparse
import json
import math
import os
import time
from pathlib import Path

import numpy as np

from qdstar.campaign import fit_campaign
from qdstar.fitting import ERROR_SCALES, fit_threshold_law
from qdstar.laws import published_laws
from qdstar.synthetic import synthetic_dataset

HERE = Path(__file__).resolve().parent


def run(seeds: int, noise: float):
    laws = [law for law in published_laws() if law.s is not None]
    z = {sc: {(l.material, l.velocity): [] for l in laws} for sc in ERROR_SCALES}
    rw = {(l.material, l.velocity): [] for l in laws}
    s_grp = {(l.material, l.velocity): [] for l in laws}
    s_pool = {(l.material, l.velocity): [] for l in laws}
    s_z = {(l.material, l.velocity): [] for l in laws}
    n_flagged = 0
    t0 = time.perf_counter()
    for seed in range(seeds):
        ds = synthetic_dataset(laws, seed=seed, noise=noise)
        cf = fit_campaign(ds, f_sigma=0.05)
        n_flagged += sum(1 for _, f in cf.thresholds if not f.ok)
        fd = cf.dataset
        for law in laws:
            key = (law.material, law.velocity)
            m = (fd.mean_material.values.astype(str) == law.material) & np.isclose(fd.mean_velocity.values, law.velocity)
            r, q, sq = fd.mean_radius.values[m], fd.qbar_dstar.values[m], fd.qbar_dstar_sigma.values[m]
            for sc in ERROR_SCALES:
                lf = fit_threshold_law(r, q, rho=law.rho, sigma=sq, error_scale=sc)
                U = lf.law.uncertainties
                z[sc][key].append([
                    math.log(lf.law.Q0 / law.Q0) / U["ln_Q0"],
                    math.log(lf.law.B / law.B) / U["ln_B"],
                    (lf.law.a - law.a) / U["a"],
                    (lf.law.b - law.b) / U["b"],
                    (lf.r_weak - law.r_weak()) / lf.r_weak_sigma,
                ])
            lf = cf.laws[key]
            rw[key].append(lf.r_weak / law.r_weak() - 1)
            s_grp[key].append(cf.slopes[key]["s"] / law.s)
            s_pool[key].append(cf.slopes[key]["s_pooled"] / law.s)
            s_z[key].append((cf.slopes[key]["s"] - law.s) / cf.slopes[key]["s_sigma"])
    elapsed = time.perf_counter() - t0
    out = {"seeds": seeds, "noise": noise, "elapsed_s": elapsed, "flagged_groups": n_flagged,
           "coverage": {}, "r_weak": {}, "slope": {}}
    names = ["ln_Q0", "ln_B", "a", "b", "r_weak"]
    for sc in ERROR_SCALES:
        out["coverage"][sc] = {}
        for key, zz in z[sc].items():
            zz = np.abs(np.array(zz))
            out["coverage"][sc][f"{key[0]} {key[1] / 1e5:g} km/s"] = {
                n: [float(np.mean(zz[:, i] <= k)) for k in (1, 2, 3)] for i, n in enumerate(names)}
    for key in rw:
        lab = f"{key[0]} {key[1] / 1e5:g} km/s"
        e = np.abs(np.array(rw[key]))
        out["r_weak"][lab] = {"within_10pct": float(np.mean(e <= 0.10)), "median_abs_rel_err": float(np.median(e)),
                              "p95_abs_rel_err": float(np.quantile(e, 0.95))}
        sz = np.abs(np.array(s_z[key]))
        out["slope"][lab] = {"groups_mean_ratio": float(np.mean(s_grp[key])),
                             "groups_ratio_std": float(np.std(s_grp[key], ddof=1)),
                             "pooled_mean_ratio": float(np.mean(s_pool[key])),
                             "groups_coverage_1_2_3sigma": [float(np.mean(sz <= k)) for k in (1, 2, 3)]}
    return out


def summary(out) -> str:
    L = [f"# qdstar: coverage of the reported uncertainties ({out['seeds']} synthetic campaigns)", "",
         f"Command: `python -m benchmarks.qdstar_coverage --seeds {out['seeds']} --noise {out['noise']}` "
         f"({out['elapsed_s']:.0f} s on a shared 2-core machine under load).", "",
         f"Each campaign: the three Table III laws with an Eq. 8 slope, 8 radii x 5 angles x 3 runs, "
         f"relative noise {out['noise']:g} on every measured outcome (M_lr, M_lif, speed); "
         f"`qdstar fit` defaults (Shoemaker 'extend', f_sigma = 0.05). "
         f"Parabola fits flagged (not bracketed / root out of range): {out['flagged_groups']} of "
         f"{out['seeds'] * 120}.", "",
         "Fraction of seeds with |fit - truth| <= 1, 2, 3 reported sigma "
         "(Gaussian 0.68/0.95/0.997; Student-t, 4 dof: 0.63/0.88/0.96):", ""]
    for sc, d in out["coverage"].items():
        L.append(f"## error_scale = {sc}")
        L.append("")
        L.append("| law | ln Q0 | ln B | a | b | R_weak |")
        L.append("|---|---|---|---|---|---|")
        for lab, c in d.items():
            L.append(f"| {lab} | " + " | ".join("/".join(f"{x:.2f}" for x in c[n]) for n in
                                              ["ln_Q0", "ln_B", "a", "b", "r_weak"]) + " |")
        L.append("")
    L.append("## R_weak (Eq. 7) from the default fit")
    L.append("")
    L.append("| law | fraction within 10 % | median abs. rel. error | 95th percentile |")
    L.append("|---|---|---|---|")
    for lab, d in out["r_weak"].items():
        L.append(f"| {lab} | {d['within_10pct']:.2f} | {d['median_abs_rel_err']:.3f} | {d['p95_abs_rel_err']:.3f} |")
    L.append("")
    L.append("## Eq. 8 slope s: mean of estimate / truth")
    L.append("")
    L.append("| law | per-group intercepts (default) | std | pooled f vs Q/Q_D* | intercept-estimator coverage 1/2/3 sigma |")
    L.append("|---|---|---|---|---|")
    for lab, d in out["slope"].items():
        L.append(f"| {lab} | {d['groups_mean_ratio']:.3f} | {d['groups_ratio_std']:.3f} | {d['pooled_mean_ratio']:.3f} | "
                 + "/".join(f"{x:.2f}" for x in d["groups_coverage_1_2_3sigma"]) + " |")
    L.append("")
    return "\n".join(L)


def main(argv=None) -> int:
    p = argparse.ArgumentParser(prog="python -m benchmarks.qdstar_coverage")
    p.add_argument("--seeds", type=int, default=100)
    p.add_argument("--noise", type=float, default=0.1)
    args = p.parse_args(argv)
    out = run(args.seeds, args.noise)
    (HERE / "output").mkdir(exist_ok=True)
    (HERE / "results").mkdir(exist_ok=True)
    tmp = HERE / "output" / ".qdstar_coverage.json.tmp"
    tmp.write_text(json.dumps(out, indent=2))
    os.replace(tmp, HERE / "output" / "qdstar_coverage.json")
    text = summary(out)
    tmp = HERE / "results" / ".qdstar_coverage.md.tmp"
    tmp.write_text(text)
    os.replace(tmp, HERE / "results" / "qdstar_coverage.md")
    print(text)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
