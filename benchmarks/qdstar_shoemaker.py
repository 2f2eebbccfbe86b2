"""How well do five angles (0, 30, 45, 60, 75 deg) represent the Shoemaker mean of Eq. 5?

    python -m benchmarks.qdstar_shoemaker

For smooth angle dependences Q_D*(alpha)/Q_D*(0) that rise by about a factor 10 from 0 to
75 deg (Section 4.1), compares the three rules of :mod:`qdstar.shoemaker` on the paper's five
angles with the exact Eq. 5 integral over (0, 90) deg of the *continued* function (adaptive
quadrature), and reports the derived trapezoid error bound of each rule against its own target.
Writes ``benchmarks/output/qdstar_shoemaker.json`` and ``benchmarks/results/qdstar_shoemaker.md``.
"""
from __future__ import annotations

import json
import math
import os
from pathlib import Path

import numpy as np
from scipy.integrate import quad

from qdstar.shoemaker import METHODS, shoemaker_exact, shoemaker_mean, trapezoid_error_bound

HERE = Path(__file__).resolve().parent
ANGLES = [0.0, 30.0, 45.0, 60.0, 75.0]
C75 = 1 - math.cos(math.radians(75))

SHAPES = {
    "10^((1-cos a)/(1-cos 75))": lambda d: 10 ** ((1 - np.cos(np.radians(d))) / C75),
    "1 + 9 (a/75 deg)^2": lambda d: 1 + 9 * (np.asarray(d) / 75.0) ** 2,
    "exp(ln10 * a/75 deg)": lambda d: np.exp(math.log(10) * np.asarray(d) / 75.0),
}


def _derivative_bounds(f):
    """sup |Q|, |Q'|, |Q''| (per radian) on [0, 75] deg by dense sampling (for the bound)."""
    x = np.linspace(0, np.radians(75), 20001)
    q = f(np.degrees(x))
    d1 = np.gradient(q, x)
    d2 = np.gradient(d1, x)
    return float(np.max(np.abs(q))), float(np.max(np.abs(d1))), float(np.max(np.abs(d2[2:-2])))


def run():
    out = {}
    for name, f in SHAPES.items():
        exact90 = quad(lambda x: float(f(np.degrees(x))) * math.sin(2 * x), 0, math.pi / 2,
                       epsabs=1e-13, epsrel=1e-12)[0]
        q = f(np.array(ANGLES))
        m0, m1, m2 = _derivative_bounds(f)
        row = {"exact_eq5_0_90": exact90}
        for meth in METHODS:
            val = float(shoemaker_mean(ANGLES, q, meth))
            own = shoemaker_exact(f, meth, ANGLES)
            bound = trapezoid_error_bound(ANGLES, m0, m1, m2, meth, exact_mean=own)
            row[meth] = {"value": val, "rel_to_exact_0_90": val / exact90 - 1,
                         "own_target": own, "err_vs_own_target": abs(val - own), "bound": bound,
                         "within_bound": bool(abs(val - own) <= bound)}
        out[name] = row
    return out


def summary(out) -> str:
    L = ["# qdstar: the Shoemaker mean (Eq. 5) from the paper's five angles", "",
         "Command: `python -m benchmarks.qdstar_shoemaker` (under a second).", "",
         "Q_D*(alpha)/Q_D*(0) for smooth shapes rising ~10x from 0 to 75 deg, continued to 90 deg. "
         "'rel. to exact' compares each rule on 0, 30, 45, 60, 75 deg with the exact Eq. 5 over (0, 90) "
         "of the continued shape; 'error / bound' compares the rule with its own target (the integral it "
         "approximates: samples only for 'paper', conditional mean on [0, 75] for 'normalised', constant "
         "continuation beyond 75 deg for 'extend') and the derived trapezoid bound.", "",
         "| shape | exact Eq. 5 | paper: rel. to exact | normalised | extend | paper error / bound | normalised | extend |",
         "|---|---|---|---|---|---|---|---|"]
    for name, r in out.items():
        L.append(f"| {name} | {r['exact_eq5_0_90']:.4f} | " +
                 " | ".join(f"{r[m]['rel_to_exact_0_90']:+.3f}" for m in METHODS) + " | " +
                 " | ".join(f"{r[m]['err_vs_own_target']:.2e} / {r[m]['bound']:.2e}" for m in METHODS) + " |")
    L += ["", "Reading: the literal trapezoid over the five samples ('paper') drops the 75-90 deg tail "
          "(6.7 % of impacts, where Q_D* is largest) and is low by 15-24 % for these shapes; whether "
          "Benz & Asphaug renormalised is not stated. 'normalised' is low by 5-14 %. 'extend' (default) "
          "is within 3 % (either sign) of the exact mean of the continued shapes. The derived bounds hold "
          "but are loose with five nodes (h up to 30 deg): factors of 10-1000 above the actual errors.", ""]
    return "\n".join(L)


def main(argv=None) -> int:
    out = run()
    (HERE / "output").mkdir(exist_ok=True)
    (HERE / "results").mkdir(exist_ok=True)
    for path, text in ((HERE / "output" / "qdstar_shoemaker.json", json.dumps(out, indent=2)),
                       (HERE / "results" / "qdstar_shoemaker.md", summary(out))):
        tmp = path.with_name("." + path.name + ".tmp")
        tmp.write_text(text)
        os.replace(tmp, path)
    print(summary(out))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
