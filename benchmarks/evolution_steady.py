"""Steady-state slopes of the cascade against Dohnanyi (1969) and O'Brien & Greenberg (2003).

    python -m benchmarks.evolution_steady

Grid 1 cm - 10 km (61 bins, ratio 10^0.1) unless stated, constant supply into the top bin,
Q_D* = Q1 (D/D1)^s with D1 the geometric centre and 2 Q1 / v^2 = (d/D)^3 for the stated ratio
d/D of the smallest disruptive projectile there; integrated to 1e16 s (steady).  For each case:
the least-squares slope over 10 cm - 1 km and the range of the local slopes between neighbouring
bins there, with a sharp cut-off at 1 cm and with the power-law tail boundary
(``Cascade(tail_slope=p)``).  Writes benchmarks/output/evolution_steady.{json,png} and its section
of benchmarks/results/evolution.md.
"""
from __future__ import annotations

import json
import time

import numpy as np

import evolution as ev
from evolution.theory import fit_slope

from .evolution_common import OUTPUT, update_section, write_atomic

CASES = [  # (s, d/D at the centre, tail, bin ratio exponent)
    (0.0, 0.3, False, 0.1), (0.0, 0.3, True, 0.1), (0.0, 0.3, False, 0.05), (0.0, 0.3, False, 0.2),
    (0.0, 0.05, False, 0.1), (0.0, 0.05, True, 0.1),
    (-0.36, 0.1, False, 0.1), (-0.36, 0.1, True, 0.1),
    (1.36, 0.03, False, 0.1), (1.36, 0.03, True, 0.1), (1.36, 0.03, True, 0.05), (1.36, 0.03, True, 0.2),
]


def steady(s_exp, d_ratio, tail, rexp):
    g = ev.SizeGrid(1.0, 1e6, 10**rexp)
    D = g.centres
    v = 5e5
    law = ev.PowerLawStrength(Q1=d_ratio**3 * v**2 / 2, exponent=s_exp, D1=np.sqrt(D[0] * D[-1]), s=0.5)
    p = ev.obrien_greenberg_slope(s_exp)
    src = np.zeros(g.n)
    src[-1] = 1.0
    pop = ev.Population("x", law, initial=1e3 * (D / D[-1]) ** (1 - p), rho=2.7, source=src)
    model = ev.Cascade(g, [pop], p_i=1e-20, velocity=v, tail_slope=p if tail else None)
    t0 = time.perf_counter()
    ds = model.run(1e16, t_out=np.array([1e15, 1e16]), rtol=1e-4, atol=1e-6)
    wall = time.perf_counter() - t0
    N = ds["N"].isel(population=0).values
    w = (D >= 10.0) & (D <= 1e5)
    local = 1 - np.diff(np.log(N[1])) / np.diff(np.log(D))
    dm = np.sqrt(D[1:] * D[:-1])
    wl = (dm >= 10.0) & (dm <= 1e5)
    wc = (dm >= 1e2) & (dm <= 1e4)
    return dict(s=s_exp, d_ratio=d_ratio, tail=tail, ratio=10**rexp, p=p, fit=fit_slope(D, N[1], 10.0, 1e5),
                local_min=float(local[wl].min()), local_max=float(local[wl].max()),
                centre_min=float(local[wc].min()), centre_max=float(local[wc].max()),
                steady=float(np.max(np.abs(N[1, w] / N[0, w] - 1))), wall=wall,
                mass_err=ds.attrs["max_step_mass_error"], D=dm.tolist(), local=local.tolist())


def main(argv=None) -> int:
    res = []
    for c in CASES:
        r = steady(*c)
        res.append(r)
        print(f"s={r['s']:+.2f} d/D={r['d_ratio']} tail={r['tail']} ratio={r['ratio']:.3f}: fit {r['fit']:.3f} "
              f"(p = {r['p']:.3f}), local {r['local_min']:.2f}..{r['local_max']:.2f}, {r['wall']:.1f} s", flush=True)
    OUTPUT.mkdir(parents=True, exist_ok=True)
    write_atomic(OUTPUT / "evolution_steady.json", json.dumps(res, indent=1))

    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from evolution.plots import save_figure

    fig, axs = plt.subplots(1, 3, figsize=(15, 4), sharey=False)
    for ax, s in zip(axs, (0.0, -0.36, 1.36)):
        for r in res:
            if r["s"] == s and abs(r["ratio"] - 10**0.1) < 1e-9 and r["d_ratio"] in (0.3, 0.1, 0.03):
                ax.semilogx(np.array(r["D"]), r["local"], label=f"{'tail' if r['tail'] else 'sharp cut-off'}")
        ax.axhline(ev.obrien_greenberg_slope(s), color="k", lw=0.8, label="(7 + s/3)/(2 + s/3)")
        ax.axvspan(10, 1e5, color="0.9", zorder=0)
        ax.set_ylim(2, 6)
        ax.set_xlabel("D (cm)")
        ax.set_ylabel("local slope p = -dlog(dN/dD)/dlog D")
        ax.set_title(f"Q_D* ~ D^{s:+.2f}")
        ax.legend(fontsize=8)
    fig.tight_layout()
    save_figure(fig, OUTPUT / "evolution_steady.png")

    lines = ["## Steady-state slopes (dN/dD ~ D^-p), 1 cm - 10 km grid, supply into the top bin", "",
             "p = (7 + s/3)/(2 + s/3) for Q_D* ~ D^s (derivation in `evolution/theory.py`). Fit: least squares "
             "over 10 cm - 1 km; local: slopes between neighbouring bins in 10 cm - 1 km and in the central 1 - 100 m. "
             "'tail': the power-law tail boundary (`Cascade(tail_slope=p)`), 'sharp': nothing below 1 cm.", "",
             "| s | d/D at centre | boundary | bin ratio | p (theory) | p (fit) | fit - theory | local, 10 cm-1 km | "
             "local, 1-100 m | steady (last decade) | wall (s) |", "|---|---|---|---|---|---|---|---|---|---|---|"]
    for r in res:
        lines.append(f"| {r['s']:+.2f} | {r['d_ratio']} | {'tail' if r['tail'] else 'sharp'} | {r['ratio']:.3f} | "
                     f"{r['p']:.3f} | {r['fit']:.3f} | {r['fit'] - r['p']:+.3f} | {r['local_min']:.2f}..{r['local_max']:.2f} | "
                     f"{r['centre_min']:.2f}..{r['centre_max']:.2f} | "
                     f"{r['steady']:.0e} | {r['wall']:.1f} |")
    lines += ["", "Plot: `benchmarks/output/evolution_steady.png` (local slopes against D)."]
    path = update_section("steady", "\n".join(lines))
    print(f"wrote {path}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
