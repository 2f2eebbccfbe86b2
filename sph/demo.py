"""The main demo: a small REAL SPH campaign, then ``qdstar fit`` with plots.

``python -m sph.demo [--output demo_output] [--config FILE.toml] [--synthetic] [--serial]``

1. runs the campaign of ``examples/campaign_demo.toml`` (basalt, 3 km/s, 45 deg, radii 3 cm - 10 km
   across the strength and gravity regimes, 1000 target particles) with the Q_D* driver on a
   dask LocalCluster (2 workers x 1 thread), writing ``DIR/runs/*.nc``, ``DIR/results.nc``,
   ``DIR/results_qdstar.nc`` and ``DIR/results_selected.nc``;
2. runs ``qdstar fit DIR/results_selected.nc -o DIR/fit.nc --plots DIR/figures`` (the three runs
   per radius that the driver fitted);
3. prints and writes ``DIR/summary.md``: Q_D*(45 deg) per radius with its uncertainty, M_lif*/M_t,
   the runs used, and the ratio to Table III's angle-averaged Qbar_D*(R).

Rerunning resumes (finished runs are not redone); runs made with other settings (an earlier
demo, or earlier solver defaults) are moved to ``DIR/runs.earlier-<fingerprint>`` and the demo starts
afresh; delete DIR to start afresh yourself.  ``--synthetic``
replaces SPH by the synthetic runner (seconds; checks the plumbing only).  At 1000 particles the
thresholds are rough: this shows the pipeline end to end, not converged numbers.
"""
from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

__all__ = ["main", "DEFAULT_CONFIG"]

DEFAULT_CONFIG = Path(__file__).resolve().parent.parent / "examples" / "campaign_demo.toml"


def _summary(qd, wall: float, synthetic: bool) -> str:
    lines = [
        "# sph demo: Q_D* of basalt at 3 km/s" + (" (SYNTHETIC runner, not SPH)" if synthetic else ""),
        "",
        f"Wall time {wall:.0f} s (2 cores shared with other jobs).",
        "",
        "| R (m) | angle (deg) | Q_D* (erg/g) | +- | M_lif*/M_t | runs | converged | Table III Qbar_D*(R) | Q_D*/Qbar_D* |",
        "|---|---|---|---|---|---|---|---|---|",
    ]
    for i in range(qd.sizes["group"]):
        g = qd.isel(group=i)
        lines.append(
            f"| {float(g.target_radius) / 100:g} | {float(g.angle):g} | {float(g.qdstar):.3g} | "
            f"{float(g.qdstar_sigma):.2g} | {float(g.m_lif_star_fraction):.3g} | {int(g.n_runs)} | "
            f"{'yes' if int(g.converged) else 'no'} | {float(g.law_qbar_dstar):.3g} | {float(g.ratio_to_law):.3g} |")
    lines += ["", "Table III's law is the Shoemaker mean over the paper's five angles; this is one angle, and",
              "the target resolution is far below the paper's 42,000 particles: rough numbers."]
    return "\n".join(lines) + "\n"


def _set_aside_other_runs(runs: Path, fingerprint: str) -> Path | None:
    """Rename the demo's runs directory (to ``runs.earlier-<fingerprint>``, kept, not deleted) if any of
    its run files was made with other settings, which a resume refuses; return the new path or None."""
    from sph.runs.campaign import read_run_file

    if not runs.is_dir():
        return None
    for path in sorted(runs.glob("*.nc")):
        try:
            other = read_run_file(path)[1].get("campaign_fingerprint")
        except (ValueError, OSError):
            continue             # an unreadable file: the campaign's own message names it
        if other != fingerprint:
            target = runs.with_name(f"runs.earlier-{other}")
            k = 1
            while target.exists():
                target, k = runs.with_name(f"runs.earlier-{other}-{k}"), k + 1
            runs.rename(target)
            return target
    return None


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(prog="python -m sph.demo", description=__doc__.split("\n\n")[0])
    ap.add_argument("--output", default="demo_output", help="output directory (default demo_output)")
    ap.add_argument("--config", default=str(DEFAULT_CONFIG), help="campaign TOML (default examples/campaign_demo.toml)")
    ap.add_argument("--synthetic", action="store_true", help="synthetic runner instead of SPH (plumbing check)")
    ap.add_argument("--serial", action="store_true", help="run in-process instead of on a dask LocalCluster")
    args = ap.parse_args(argv)
    from sph.runs.campaign import load_campaign, run_campaign

    try:
        camp = load_campaign(args.config)
    except ValueError as e:
        print(f"sph: error: {e}", file=sys.stderr)
        return 2
    if args.synthetic:
        camp.runner = {"kind": "synthetic", "model": "logistic", "scale": 1.5, "noise": 0.02}
    out = Path(args.output)
    out.mkdir(parents=True, exist_ok=True)
    moved = _set_aside_other_runs(out / "runs", camp.fingerprint)
    if moved is not None:
        print(f"sph: note: {out}/runs held runs of other settings (an earlier version of the demo or of the "
              f"solver's defaults); moved to {moved}/, the demo starts afresh", file=sys.stderr)
    print(f"campaign {camp.name}: {len(camp.groups)} Q_D* groups -> {out}/results.nc", file=sys.stderr)
    t0 = time.perf_counter()
    res = run_campaign(camp, out / "results.nc", executor="serial" if args.serial else "dask",
                       log=lambda s: print(s, file=sys.stderr))
    wall = time.perf_counter() - t0
    for r in res["qdstar"]:
        print(r.summary())
    import xarray as xr

    qd = xr.load_dataset(res["qdstar_file"])
    text = _summary(qd, wall, args.synthetic)
    (out / "summary.md").write_text(text)
    print(text)
    if res["selected_file"] is None:
        print("no group converged: nothing to fit", file=sys.stderr)
        return 1
    from qdstar import cli as qcli

    rc = qcli.main(["fit", str(res["selected_file"]), "-o", str(out / "fit.nc"), "--plots", str(out / "figures")])
    print(f"demo finished in {time.perf_counter() - t0:.0f} s; outputs in {out}/", file=sys.stderr)
    return int(rc)


if __name__ == "__main__":
    sys.exit(main())
