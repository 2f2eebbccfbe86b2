"""The ``qdstar`` command line.

    qdstar fit RESULTS.nc [-o FIT.nc] [--plots DIR] [--method paper] [--f-sigma 0.05] [--bootstrap N]
               [--runs bracket|all] [--f-window 0.3,0.7] [--strict]
    qdstar threshold (--law NAME | --material basalt) --velocity 4km/s --radius 1km [--rho 2.7] [--json]
    qdstar laws [--json] [--plot laws.png] [--velocity 3km/s] [--unit m|km]
    qdstar table [--json]
    qdstar validate RESULTS.nc

Quantities accept units (``300m``, ``3km/s``); bare numbers are CGS.  Thresholds between the
paper's two speeds of a material are interpolated (``qdstar.catalogue``) and say INTERPOLATED.  Every error exits with
status 2 and one line ``qdstar: error: ...`` on stderr, without a traceback.
"""
from __future__ import annotations

import argparse
import json
import math
import sys
import warnings

__all__ = ["main", "table_rows"]


class _Parser(argparse.ArgumentParser):
    """ArgumentParser whose usage errors are one line."""

    def error(self, message):  # noqa: D401
        raise _CLIError(f"{message} (see qdstar {self.prog.split()[-1]} --help)"
                        if " " in self.prog else f"{message} (see qdstar --help)")


class _CLIError(Exception):
    pass


def _parser() -> argparse.ArgumentParser:
    p = _Parser(prog="qdstar", description="Benz & Asphaug (1999) disruption thresholds: laws, tables, fits.")
    from . import __version__

    p.add_argument("--version", action="version", version=f"qdstar {__version__}", help="print the version and exit")
    sub = p.add_subparsers(dest="command", required=True, parser_class=_Parser, metavar="COMMAND")

    f = sub.add_parser("fit", help="fit Q_D*, Eq. 6, R_weak, Eq. 8 and ejection speeds to a campaign results.nc")
    f.add_argument("results", help="results.nc (docs/results_format.md)")
    f.add_argument("-o", "--output", help="FIT.nc to write")
    f.add_argument("--plots", metavar="DIR", help="write figures (PNG) into DIR")
    from .shoemaker import DEFAULT_METHOD, METHODS

    f.add_argument("--method", default=DEFAULT_METHOD,
                   help=f"Shoemaker rule: {', '.join(METHODS)} (default {DEFAULT_METHOD}: trapezoid over the simulated "
                        "angles, not renormalised, Benz & Asphaug 1999 Sect. 4.1)")
    f.add_argument("--f-sigma", default="0.05",
                   help="1-sigma error of M_lr/M_pb per run for the Q_D* errors (default 0.05; 'estimate')")
    f.add_argument("--bootstrap", type=int, default=0, help="residual-bootstrap refits of Eq. 6 (default 0)")
    f.add_argument("--seed", type=int, default=0, help="seed of the bootstrap")
    f.add_argument("--quiet", action="store_true", help="no progress bar (none either when stderr is no terminal)")
    f.add_argument("--error-scale", default=None,
                   help="Eq. 6 error scale: max (default with propagated errors), chi2, absolute")
    f.add_argument("--drop-flagged", action="store_true",
                   help="leave flagged parabola fits (not bracketed, root out of range) out of the means")
    f.add_argument("--runs", default="bracket",
                   help="runs per parabola: bracket (default: the three with f in the window bracketing 0.5, "
                        "Section 4.1) or all (least squares through every run of a group)")
    f.add_argument("--f-window", default="0.3,0.7", metavar="LO,HI",
                   help="M_lr/M_pb window of --runs bracket (default 0.3,0.7)")
    f.add_argument("--json", action="store_true", help="print the fitted laws as JSON instead of tables")
    f.add_argument("--strict", action="store_true",
                   help="refuse a file with any run failing validation (default: exclude those runs, one line each)")

    t = sub.add_parser("threshold", help="Q_D* of a catalogue law (or a material of the paper) at given radii")
    which = t.add_mutually_exclusive_group(required=True)
    which.add_argument("--law", help="catalogue name (see `qdstar laws`), e.g. ba99-basalt-3kms, ls12-small-bodies")
    which.add_argument("--material",
                       help="a target material of the paper: its Table III laws at --velocity, interpolated in "
                            "speed between the paper's two speeds (basalt 3-5 km/s, ice 0.5-3 km/s) and flagged "
                            "INTERPOLATED there; for a law by name use --law")
    t.add_argument("--velocity", default=None,
                   help="impact speed, e.g. 4km/s (required for speed-dependent laws and --material)")
    t.add_argument("--radius", required=True, nargs="+", metavar="RADIUS",
                   help="target radius, e.g. 1km (several allowed; bare numbers in cm)")
    t.add_argument("--rho", default=None, help="override the target density, e.g. 2.7 or 2700kg/m3 (g/cm3 if bare)")
    t.add_argument("--json", action="store_true", help="print the result as JSON")

    lw = sub.add_parser("laws", help="list the catalogue of published laws (data/laws.toml) with citations")
    lw.add_argument("--json", action="store_true", help="print the catalogue as JSON")
    lw.add_argument("--plot", metavar="FILE", help="write the comparison figure Q_D*(R) (PNG, PDF or SVG) to FILE")
    lw.add_argument("--velocity", default="3km/s",
                    help="speed of the speed-dependent laws in the figure (default 3km/s, as Fig. 8)")
    lw.add_argument("--unit", default="m", help="radius unit of the figure: m (default) or km (the text output "
                                                 "gives radii in m)")

    tb = sub.add_parser("table", help="Tables III and IV as computed from data/")
    tb.add_argument("--json", action="store_true", help="print the tables as JSON")

    v = sub.add_parser("validate", help="list what cannot be in a results.nc (per-run checks, file layout), "
                                        "one problem per line")
    v.add_argument("results", help="results.nc (docs/results_format.md)")
    return p


def table_rows() -> list[dict]:
    """Tables III and IV as computed: one dict per law (keys of ``qdstar table --json``).

    ``rho`` is the Table II density and ``r_weak_m`` Eq. 7 with it; ``rho_reproducing`` is the
    density that reproduces the paper's Table IV value ``r_weak_paper_m`` (data/table4_r_weak.csv),
    and ``r_weak_m_rho_reproducing`` Eq. 7 with that density.
    """
    from .laws import published_laws
    from .tables import read_table

    t4 = {(r["material"], r["velocity"]): r for r in read_table("table4_r_weak.csv")}
    rows = []
    for law in published_laws():
        p = t4.get((law.material, law.velocity), {})
        rho_rep = p.get("rho_reproducing")
        rows.append({
            "material": law.material,
            "velocity_kms": law.velocity / 1e5,
            "Q0": law.Q0, "B": law.B, "a": law.a, "b": law.b,
            "rho": law.rho,
            "r_weak_m": law.r_weak() / 100.0,
            "s": law.s,
            "r_weak_paper_m": p.get("r_weak"),
            "rho_reproducing": rho_rep,
            "r_weak_m_rho_reproducing": law.r_weak(rho_rep) / 100.0 if rho_rep else None,
        })
    return rows


def _cmd_table(args) -> int:
    rows = table_rows()
    if args.json:
        print(json.dumps(rows, indent=2))
        return 0
    print("Table III (Benz & Asphaug 1999): Qbar_D* = Q0 (R/1 cm)^a + B rho (R/1 cm)^b  [erg/g]")
    print(f"{'material':<8} {'v (km/s)':>8} {'Q0 (erg/g)':>11} {'B (erg cm3/g2)':>15} {'a':>6} {'b':>5} {'s':>5}")
    for r in rows:
        s = "-" if r["s"] is None else f"{r['s']:.2f}"
        print(f"{r['material']:<8} {r['velocity_kms']:>8g} {r['Q0']:>11.2e} {r['B']:>15g} {r['a']:>6.2f} "
              f"{r['b']:>5.2f} {s:>5}")
    print()
    print("Table IV: R_weak = (-B rho b / (a Q0))^(1/(a-b)) (Eq. 7), in m, with two densities")
    print(f"{'material':<8} {'v (km/s)':>8} {'paper':>6} {'rho_II':>7} {'R(rho_II)':>10} {'rho=1.0':>8} "
          f"{'R(1.0)':>7}  reproduced (within 1 m) by")
    for r in rows:
        from .laws import published_law

        law = published_law(r["material"], r["velocity_kms"] * 1e5)
        r1 = law.r_weak(1.0) / 100
        paper = r["r_weak_paper_m"]
        match = []  # the paper prints whole metres: "reproduced" = within 1 m
        if paper is not None and abs(r["r_weak_m"] - paper) < 1.0:
            match.append(f"rho={r['rho']:g} (Table II)")
        if paper is not None and abs(r1 - paper) < 1.0 and r["rho"] != 1.0:
            match.append("rho=1.0")
        print(f"{r['material']:<8} {r['velocity_kms']:>8g} {paper if paper is not None else '-':>6} "
              f"{r['rho']:>7g} {r['r_weak_m']:>10.1f} {1.0:>8g} {r1:>7.1f}  {' and '.join(match) or 'neither'}")
    print("Basalt rows follow from rho = 2.7 g/cm3 (Table II); the ice rows of the paper (102 m, 213 m) come out "
          "only with rho = 1.0 g/cm3, Table II's 0.917 g/cm3 gives 108 m and 225 m.")
    return 0


def _cmd_threshold(args) -> int:
    from .catalogue import law, resolve
    from .units import parse_quantity

    entry = law(args.law) if args.law is not None else resolve(args.material)
    if args.material is not None and entry.name != f"ba99-{args.material.strip().lower()}":
        raise ValueError(f"--material={args.material!r} names a law, not a material; use --law {entry.name}")
    if args.velocity is None and entry.speed_dependent:
        raise ValueError(f"--velocity is required: {entry.name} depends on speed ({entry.speeds_text()})")
    rho = None
    if args.rho is not None:
        rho = parse_quantity(args.rho, "density", "--rho")
        if not rho > 0:
            raise ValueError(f"--rho={args.rho!r} must be positive (g/cm3)")
    fixed = entry.at(args.velocity, rho=rho)
    radii = [parse_quantity(r, "length", "--radius") for r in args.radius]
    for r, text in zip(radii, args.radius):
        if not r > 0:
            raise ValueError(f"--radius={text!r} must be positive")
    eq6 = hasattr(fixed, "Q0")
    out = []
    for r in radii:
        q = fixed.qdstar(r)
        o = {"law": fixed.name or entry.name, "material": fixed.material, "velocity_kms": fixed.velocity / 1e5,
             "interpolated": bool(fixed.interpolated), "radius_cm": r, "qdstar_erg_g": q, "qdstar_J_kg": q / 1e4,
             "rho": fixed.rho, "in_fitted_range": bool(fixed.in_range(r)), "angle": entry.angle,
             "citation": fixed.citation}
        if eq6:
            o.update(strength_term_erg_g=float(fixed.strength_term(r)), gravity_term_erg_g=float(fixed.gravity_term(r)),
                     r_weak_m=fixed.r_weak() / 100, Q0=fixed.Q0, B=fixed.B, a=fixed.a, b=fixed.b, s=fixed.s)
        else:
            o.update(mass_ratio=float(fixed.mass_ratio(r)))
        out.append(o)
    if args.json:
        print(json.dumps(out if len(out) > 1 else out[0], indent=2))
        return 0
    tag = " INTERPOLATED" if fixed.interpolated else ""
    lo, hi = fixed.r_min / 1e2, fixed.r_max / 1e2
    for o in out:
        rng = "" if o["in_fitted_range"] else f"  [outside the range {lo:g} m - {hi:g} m: extrapolated]"
        extra = (f"(strength {o['strength_term_erg_g']:.3g}, gravity {o['gravity_term_erg_g']:.3g} erg/g)" if eq6
                 else f"(projectile/target mass {o['mass_ratio']:.3g}, {entry.angle})")
        print(f"Q_D*({o['law']}, {o['velocity_kms']:g} km/s{tag}, R = {o['radius_cm'] / 1e2:g} m) = "
              f"{o['qdstar_erg_g']:.4g} erg/g = {o['qdstar_J_kg']:.4g} J/kg {extra}{rng}")
    if eq6:
        print(f"R_weak = {out[0]['r_weak_m']:.1f} m (rho = {fixed.rho:g} g/cm3); "
              f"Q0 = {fixed.Q0:.4g} erg/g, B = {fixed.B:.4g}, a = {fixed.a:.4g}, b = {fixed.b:.4g}")
    if fixed.interpolated:
        print(f"INTERPOLATED in speed between the paper's laws ({entry.speeds_text()}; docs/laws.md): "
              f"not a published law at {fixed.velocity / 1e5:g} km/s")
    print(fixed.citation)
    return 0


def _cmd_laws(args) -> int:
    from .catalogue import law, law_names
    from .plots import RADIUS_UNITS
    from .units import parse_quantity

    v = parse_quantity(args.velocity, "velocity", "--velocity")
    if not v > 0:
        raise ValueError(f"--velocity={args.velocity!r} must be positive")
    if args.unit not in RADIUS_UNITS:
        raise ValueError(f"--unit={args.unit!r} is not allowed; allowed: {', '.join(RADIUS_UNITS)}")
    if args.plot is not None:
        from .checks import check_output_file

        check_output_file(args.plot, "--plot", estimate_bytes=2**20, suffixes=(".png", ".pdf", ".svg"))
    entries = [law(n) for n in law_names()]
    if args.json:
        print(json.dumps([e.to_dict() for e in entries], indent=2))
    else:
        print(f"{'law':<18} {'form':<12} {'speeds':<14} {'angle':<14} citation")
        for e in entries:
            print(f"{e.name:<18} {e.form:<12} {e.speeds_text():<14} {e.angle:<14} {e.citation}")
        print("speeds: where the law answers; interpolated laws are flagged INTERPOLATED strictly between "
              "the paper's speeds (docs/laws.md)")
    if args.plot is not None:
        from .plots import laws_figure

        path, skipped = laws_figure(args.plot, velocity=v, unit=args.unit)
        for line in skipped:
            print(f"qdstar: note: not drawn: {line}", file=sys.stderr)
        print(f"wrote {path}", file=sys.stderr)
    return 0


def _cmd_validate(args) -> int:
    from .results import read_results, run_problems, validate

    ds = read_results(args.results)
    problems = validate(ds)
    for p in problems:
        print(p)
    if problems:
        n_bad = len(run_problems(ds))
        raise _CLIError(f"{args.results}: {len(problems)} problem(s)"
                        + (f", {n_bad} of {ds.sizes['run']} runs affected" if n_bad else ""))
    print(f"{args.results}: valid ({ds.sizes['run']} runs)")
    return 0


def _cmd_fit(args) -> int:
    from .campaign import fit_campaign, format_tables
    from .results import file_problems, read_results, validate, write_atomic

    if args.f_sigma.strip().lower() in ("estimate", "none"):
        f_sigma = None
    else:
        try:
            f_sigma = float(args.f_sigma)
        except ValueError:
            raise ValueError(f"--f-sigma={args.f_sigma!r} must be a number >= 0 or 'estimate'") from None
        if not (math.isfinite(f_sigma) and f_sigma >= 0):
            raise ValueError(f"--f-sigma={args.f_sigma!r} must be a number >= 0 or 'estimate'")
    from .shoemaker import METHODS

    if args.method not in METHODS:
        raise ValueError(f"--method={args.method!r} is unknown; allowed: {', '.join(METHODS)}")
    if args.bootstrap < 0:
        raise ValueError(f"--bootstrap={args.bootstrap} must be >= 0")
    from .fitting import ERROR_SCALES

    if args.error_scale is not None and args.error_scale not in ERROR_SCALES:
        raise ValueError(f"--error-scale={args.error_scale!r} is unknown; allowed: {', '.join(ERROR_SCALES)}")
    from .campaign import RUNS

    if args.runs not in RUNS:
        raise ValueError(f"--runs={args.runs!r} is unknown; allowed: {', '.join(RUNS)}")
    try:
        f_window = tuple(float(x) for x in args.f_window.split(","))
        ok = len(f_window) == 2 and 0 <= f_window[0] < 0.5 < f_window[1] <= 1
    except ValueError:
        ok = False
    if not ok:
        raise ValueError(f"--f-window={args.f_window!r} must be LO,HI with 0 <= LO < 0.5 < HI <= 1")
    from .checks import check_output_dir, check_output_file, quiet_progress, remove_stale_temporaries

    if args.output:
        check_output_file(args.output, "-o", estimate_bytes=2**20, suffixes=(".nc",))
    if args.plots:
        check_output_dir(args.plots, "--plots", estimate_bytes=8 * 2**20)
    ds = read_results(args.results)
    problems = validate(ds) if args.strict else file_problems(ds)
    if problems:
        raise ValueError(f"{args.results}: {'--strict: ' if args.strict else ''}" + "; ".join(problems))
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)
        cf = fit_campaign(ds, method=args.method, f_sigma=f_sigma, bootstrap=args.bootstrap, seed=args.seed,
                          error_scale=args.error_scale, check=True, drop_flagged=args.drop_flagged,
                          runs=args.runs, f_window=f_window, progress=not quiet_progress(args.quiet))
    for i, run_id, why in cf.excluded:
        print(f"qdstar: excluded run {i} ({run_id}): {why}", file=sys.stderr)
    for m in cf.messages:
        print(f"qdstar: warning: {m}", file=sys.stderr)
    a = cf.dataset.attrs
    summary = (f"runs: {a['n_runs_input']} in {args.results}, {a['n_runs_excluded']} excluded (failing validation), "
               f"{a['n_runs_fitted']} fitted")
    if a["n_runs_remnant_above_target"]:
        summary += (f"; {a['n_runs_remnant_above_target']} of them with M_lr > M_t (remnant holding impactor "
                    "mass, allowed up to M_t + m_p)")
    print(summary, file=sys.stderr if args.json else sys.stdout)
    if ds.attrs.get("synthetic") == "yes":
        print("qdstar: note: this campaign is SYNTHETIC (generated from a known law), not simulation results",
              file=sys.stderr)
    if args.json:
        out = []
        for (m, v), lf in cf.laws.items():
            d = {"material": m, "velocity_kms": v / 1e5, "Q0": lf.law.Q0, "B": lf.law.B, "a": lf.law.a,
                 "b": lf.law.b, "rho": lf.law.rho, "r_weak_m": lf.r_weak / 100,
                 "r_weak_sigma_m": lf.r_weak_sigma / 100, "s": cf.slopes[(m, v)]["s"],
                 "dof": lf.dof, "determination": lf.determination, "shoemaker_method": args.method,
                 "sigma": {k: float(x) for k, x in lf.law.uncertainties.items()}}
            out.append(d)
        for (m, v), (k, k_sig) in cf.branches.items():
            out.append({"material": m, "velocity_kms": v / 1e5, "Q0": None, "branch_k": k, "branch_k_sigma": k_sig,
                        "determination": "one branch only (radii on one side of R_weak)",
                        "shoemaker_method": args.method})
        print(json.dumps(out, indent=2))
    else:
        _print_thresholds(cf)
        print(format_tables(cf))
    # figures go to a staging directory and the fit file is written last: a failure on the way
    # leaves neither (no partial output)
    from contextlib import nullcontext
    from pathlib import Path

    from .checks import staged_files

    written, files = None, []
    try:
        with (staged_files(args.plots) if args.plots else nullcontext()) as stage:
            if stage is not None:
                from .plots import campaign_figures

                files = campaign_figures(cf.results, cf, stage)
            if args.output:
                remove_stale_temporaries(Path(args.output).parent, Path(args.output).name)
                write_atomic(cf.dataset, args.output)
                written = Path(args.output)
    except BaseException:
        if written is not None:
            written.unlink(missing_ok=True)
        raise
    if written is not None:
        print(f"wrote {args.output}", file=sys.stderr)
    if args.plots:
        print(f"wrote {len(files)} figures to {args.plots}", file=sys.stderr)
    return 0


def _print_thresholds(cf) -> None:
    ds = cf.dataset
    print("Shoemaker-mean thresholds per radius (erg/g, 1-sigma), method", ds.attrs["shoemaker_method"],
          "; runs per parabola:", ds.attrs["run_selection"], "; * = in the Eq. 6 fit")
    print(f"{'material':<8} {'v(km/s)':>7} {'R (m)':>10} {'N_t':>8} {'Qbar_D*':>11} {'+-':>9} {'Mlif*/Mpb':>9} "
          f"{'angles':>16}")
    for i in range(ds.sizes["mean"]):
        star = "*" if ds.mean_in_law.values[i] else " "
        print(f"{ds.mean_material.values[i]:<8} {ds.mean_velocity.values[i] / 1e5:>7.3g} "
              f"{ds.mean_radius.values[i] / 1e2:>10.4g} {ds.mean_n_target.values[i]:>8d} "
              f"{ds.qbar_dstar.values[i]:>11.4g}{star}"
              f"{ds.qbar_dstar_sigma.values[i]:>9.2g} {ds.mbar_lif_star.values[i]:>9.3f} {ds.angles_used.values[i]:>16}")
    print()


def main(argv=None) -> int:
    """Entry point of the ``qdstar`` console script; returns the exit status."""
    try:
        args = _parser().parse_args(argv)
        cmd = {"fit": _cmd_fit, "threshold": _cmd_threshold, "table": _cmd_table, "laws": _cmd_laws,
               "validate": _cmd_validate}[args.command]
        return cmd(args)
    except (_CLIError, ValueError, FileNotFoundError, OSError, KeyError, RuntimeError) as exc:
        msg = str(exc).replace("\n", " ").strip() or type(exc).__name__
        print(f"qdstar: error: {msg}", file=sys.stderr)
        return 2
    except BrokenPipeError:
        return 0
    except KeyboardInterrupt:
        print("qdstar: interrupted", file=sys.stderr)
        return 130


if __name__ == "__main__":
    sys.exit(main())
