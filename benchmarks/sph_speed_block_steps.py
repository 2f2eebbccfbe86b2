"""How much individual (block) time steps could save on the paper-resolution impact: a ceiling.

Run:  python -m benchmarks.sph_speed_block_steps [--n-target 42000] [--n-impactor 800] [--t-end 9s]
                                                 [--levels 6] [--radius 10km --velocity 3km/s --Q 1.2e8erg/g]

The scene (default that of ``benchmarks.sph_speed_steps``, ``sph impact --material basalt --velocity
3km/s --radius 10km --angle 0 --Q 1.2e8erg/g``; basalt, head-on, seed 1) is run to ``--t-end`` with
the global step of the solver.  After every step each particle's own limit is taken from the rates of the last
evaluation, with the integrator's three limits (``Integrator.particle_timesteps``):

    dt_i = min(C h_i / (c_i + 1.2 (alpha c_i + beta maxmu_i)),  C_a sqrt(h_i / |a_i|),  C_rho rho_i / |drho_i/dt|)

and the global step is dt = min_i dt_i.  With power-of-two block steps (each particle on the
largest dt 2^k <= dt_i, k <= ``--levels``) particle i is evaluated dt / (dt 2^k_i) times as often
as now, so the pair-loop work per unit of simulated time falls to

    W = mean_i 2^-k_i      (per step; averaged over the steps of the run),

and 1/W is the speed-up of the force evaluations if inactive particles cost nothing and no
synchronisation, neighbour search or drift of inactive particles is paid.  ``1/W_exact`` (dt_i
itself, no power-of-two rounding) is the ceiling of fully individual steps.  Both are upper
bounds: the fracture module's limit (global here, never binding in this run) could only lower a
particle's own dt, and a real scheme pays for the particles it does not advance.  Also printed:
the share of the steps in which a projectile particle holds the smallest dt_i.  Prints one JSON
line and writes ``benchmarks/results/sph_speed_block_steps.md`` (the default scene) or
``sph_speed_block_steps_<radius>_<speed>_<n-target>.md``.
"""
from __future__ import annotations

import argparse
import json
import math
import time
from pathlib import Path

import numpy as np

from qdstar.atomic import write_text

RESULTS = Path(__file__).resolve().parent / "results"
DEFAULT_SCENE = {"radius": "10km", "velocity": "3km/s", "Q": "1.2e8erg/g"}


def work_fractions(dti: np.ndarray, levels: int) -> tuple[float, float]:
    """(W of power-of-two levels <= ``levels``, W of exact individual steps) of one step."""
    r = dti / dti.min()
    k = np.minimum(np.floor(np.log2(r)), levels)
    return float(np.mean(2.0 ** -k)), float(np.mean(1.0 / r))


def main(argv=None):
    from qdstar.units import parse_quantity

    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--n-target", type=int, default=42000)
    ap.add_argument("--n-impactor", type=int, default=800)
    ap.add_argument("--t-end", default="9s", help="simulated time (the measured run ends at 8.99-9.03 s)")
    ap.add_argument("--levels", type=int, default=6, help="number of power-of-two levels above the smallest")
    for k, v in DEFAULT_SCENE.items():
        ap.add_argument(f"--{k}", default=v, help=f"scene {k} (default {v})")
    args = ap.parse_args(argv)
    try:
        t_end = parse_quantity(args.t_end, "time", "t-end")
        radius = parse_quantity(args.radius, "length", "radius")
        velocity = parse_quantity(args.velocity, "velocity", "velocity")
        q = parse_quantity(args.Q, "specific_energy", "Q")
    except ValueError as e:
        ap.error(str(e))
    if args.n_target < 200 or args.n_impactor < 1 or not (t_end > 0) or not (0 <= args.levels <= 30):
        ap.error(f"--n-target {args.n_target}, --n-impactor {args.n_impactor}, --t-end {args.t_end}, "
                 f"--levels {args.levels}: need >= 200, >= 1, > 0 s, 0-30")
    from sph.runs.solver import build
    from sph.runs.spec import ImpactSpec

    try:
        spec = ImpactSpec.from_Q(q, material="basalt", impactor_material="basalt", velocity=velocity,
                                 target_radius=radius, angle=0.0, n_target=args.n_target,
                                 n_impactor=args.n_impactor, seed=1)
    except ValueError as e:
        ap.error(str(e))
    default = all(getattr(args, k) == v for k, v in DEFAULT_SCENE.items())
    out_path = RESULTS / ("sph_speed_block_steps.md" if default else
                          f"sph_speed_block_steps_{args.radius}_{args.velocity.replace('/', '')}_{args.n_target}.md")
    _, sim, _ = build(spec)
    projectile = np.asarray(sim.p.body) == 1
    rows = []

    def record(s):
        dti = s.integrator.particle_timesteps()
        rows.append((s.t,) + work_fractions(dti, args.levels) + (float(projectile[int(np.argmin(dti))]),))

    t0 = time.perf_counter()
    sim.run(t_end, progress=True, callback=record)
    wall = time.perf_counter() - t0
    a = np.array(rows)
    w_blk, w_ex = float(a[:, 1].mean()), float(a[:, 2].mean())
    n = len(a)
    proj = float(a[:, 3].mean())
    out = {"n": sim.p.n, "steps": n, "t_end": sim.t, "W_block": w_blk, "W_exact": w_ex,
           "ceiling_block": 1 / w_blk, "ceiling_exact": 1 / w_ex, "levels": args.levels,
           "projectile_sets_dt": proj, "wall_s": wall}
    print(json.dumps(out), flush=True)
    scene = "" if default else f" --radius {args.radius} --velocity {args.velocity} --Q {args.Q}"
    L = ["# Individual time steps: the ceiling of their saving on the paper-resolution impact", "",
         f"Generated by `python -m benchmarks.sph_speed_block_steps --n-target {args.n_target} --n-impactor "
         f"{args.n_impactor} --t-end {args.t_end} --levels {args.levels}{scene}` (definitions in its docstring).", "",
         f"Scene: basalt, {args.radius}, {args.velocity}, head-on, Q = {args.Q}, seed 1.  {sim.p.n} particles, "
         f"{n} steps of the global step to t = {sim.t:.3g} s.  W = force evaluations per particle per unit of "
         "simulated time relative to the global step (mean over the steps); projectile = share of the steps "
         "in which a projectile particle has the smallest own step.", "",
         "| steps | t (s) | W, block steps (<= %d levels) | W, exact individual steps | projectile |" % args.levels,
         "|---|---|---|---|---|"]
    for lo in range(0, n, max(1, math.ceil(n / 10))):
        seg = a[lo:lo + max(1, math.ceil(n / 10))]
        L.append(f"| {lo}-{lo + len(seg) - 1} | {seg[0, 0]:.3g}-{seg[-1, 0]:.3g} | {seg[:, 1].mean():.3f} | "
                 f"{seg[:, 2].mean():.3f} | {seg[:, 3].mean():.2f} |")
    L += [f"| all | 0-{sim.t:.3g} | **{w_blk:.3f}** (ceiling {1 / w_blk:.2f}x) | **{w_ex:.3f}** "
          f"(ceiling {1 / w_ex:.2f}x) | {proj:.2f} |", ""]
    write_text(out_path, "\n".join(L) + "\n")


if __name__ == "__main__":
    main()
