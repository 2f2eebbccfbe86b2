"""Report of the paper reproduction campaign (issue 7): our Q_D* beside Benz & Asphaug (1999).

    python -m benchmarks.reproduction_report [--results data/reproduction/basalt_3kms/results.nc]
                                             [--runs-dir DIR] [--config examples/reproduction_basalt_3kms.toml]
                                             [--out docs]

Reads a campaign's ``results.nc`` (plus any run files in ``--runs-dir``, default ``runs/`` next
to the results, that the results file does not hold yet) and writes ``OUT/reproduction.md`` and
the figures ``OUT/figures/reproduction/*.png``.  It works on any subset of the campaign:

* the design (radii, angles, N_t, max_runs) is read from the campaign TOML (``--config``);
* a (radius, angle) group is *done* when its runs contain three with f = M_lr/M_pb in 0.3-0.7
  bracketing f = 0.5 (:func:`qdstar.parabola.select_runs` rule "window", the driver's stopping
  rule); otherwise it is *pending* (or *not converged* once it has ``max_runs`` runs) and is
  listed with its runs, not hidden;
* Q_D* of the done groups, the Shoemaker means and the Eq. 6 fit come from
  :func:`qdstar.campaign.fit_campaign` (the ``qdstar fit`` pipeline, not re-implemented); a
  Shoemaker mean is reported only at radii where every design angle is done, and the Eq. 6 fit
  uses only those radii (it needs >= 4);
* the paper's numbers come from :func:`qdstar.laws.published_law` (Table III) and
  ``table4_r_weak.csv`` (Table IV).

The convergence section quotes ``benchmarks/results/sph_qdstar_convergence.md`` and
``benchmarks/results/sph_qdstar_qdstar.md`` (measured earlier; nothing is rerun here).  No SPH
is run by this module.  Units: CGS inside; tables print R in m or km, Q in erg/g.
"""
from __future__ import annotations

import argparse
import math
import os
import sys
import tempfile
import tomllib
from datetime import datetime, timezone
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import xarray as xr

from qdstar.campaign import fit_campaign
from qdstar.fitting import fit_threshold_law
from qdstar.laws import published_law
from qdstar.parabola import fit_threshold, select_runs
from qdstar.results import GROUP, group_indices, merge_results, read_results, validate
from qdstar.synthetic import PAPER_ANGLES, PAPER_RADII
from qdstar.tables import read_table
from qdstar.units import parse_quantity
from qdstar.atomic import write_figure
from qdstar.plots import radius_label
from qdstar.atomic import write_text as _write_atomic

ROOT = Path(__file__).resolve().parent.parent
DEFAULT_RESULTS = ROOT / "data" / "reproduction" / "basalt_3kms" / "results.nc"
DEFAULT_CONFIG = ROOT / "examples" / "reproduction_basalt_3kms.toml"
CONVERGENCE_MD = ROOT / "benchmarks" / "results" / "sph_qdstar_convergence.md"
QDSTAR_MD = ROOT / "benchmarks" / "results" / "sph_qdstar_qdstar.md"
PAPER_N_TARGET = 42000  # Sect. 3.4: ~42,000 target particles
FIG_SUBDIR = Path("figures") / "reproduction"

__all__ = ["Design", "GroupRow", "Report", "analyse", "design_from_toml", "render_markdown", "make_figures",
           "load_results", "parse_md_tables", "main"]


# ------------------------------------------------------------------------------------------
# input
# ------------------------------------------------------------------------------------------
@dataclass(frozen=True)
class Design:
    """The campaign design: material, speed (cm/s), radii (cm), angles (deg), N_t, max runs per group."""

    material: str = "basalt"
    velocity: float = 3.0e5
    radii: tuple = PAPER_RADII
    angles: tuple = PAPER_ANGLES
    n_target: int = 5000
    max_runs: int = 8
    name: str = "reproduction_basalt_3kms"


def design_from_toml(path) -> Design:
    """The :class:`Design` of a campaign TOML (``sph campaign`` format, first material and speed)."""
    path = Path(path)
    if not path.is_file():
        raise ValueError(f"config={str(path)!r} does not exist (a campaign TOML is needed for the design)")
    with open(path, "rb") as fh:
        cfg = tomllib.load(fh)
    c = cfg.get("campaign", {})
    try:
        radii = tuple(sorted(float(parse_quantity(r, "length", "radii")) for r in c["radii"]))
        angles = tuple(sorted(float(parse_quantity(a, "angle", "angles")) for a in c["angles"]))
        vel = float(parse_quantity(c["speeds"][0], "velocity", "speeds"))
        mat = str(c["materials"][0])
    except (KeyError, IndexError) as exc:
        raise ValueError(f"config={str(path)!r} lacks [campaign] {exc}") from None
    nt = c.get("n_target", 42000)
    nt = int(nt[0] if isinstance(nt, list) else nt)
    return Design(material=mat, velocity=vel, radii=radii, angles=angles, n_target=nt,
                  max_runs=int(cfg.get("driver", {}).get("max_runs", 8)), name=str(c.get("name", path.stem)))


def load_results(results: Path | None, runs_dir: Path | None) -> tuple[xr.Dataset | None, list[str]]:
    """The runs of ``results`` plus run files of ``runs_dir`` not in it (by ``run_id``); notes on what was read."""
    notes, parts, seen = [], [], set()
    if results is not None and results.is_file():
        ds = read_results(results)
        parts.append(ds)
        seen |= set(ds.run_id.values.astype(str))
        notes.append(f"`{_rel(results)}`: {ds.sizes['run']} runs")
    elif results is not None:
        notes.append(f"`{_rel(results)}` does not exist yet")
    if runs_dir is not None and runs_dir.is_dir():
        extra = []
        for p in sorted(runs_dir.glob("*.nc")):
            try:
                r = read_results(p)
            except (ValueError, OSError):
                continue  # a file being written: read it next time
            ids = set(r.run_id.values.astype(str))
            if ids - seen:
                extra.append(r.drop_vars([v for v in r.data_vars if v not in (parts[0].data_vars if parts else r.data_vars)]))
                seen |= ids
        if extra:
            notes.append(f"`{_rel(runs_dir)}`: {len(extra)} " + ("further run files" if seen - {i for e in extra for i in e.run_id.values.astype(str)} else "run files"))
        parts.extend(extra)
    if not parts:
        return None, notes
    ds = parts[0] if len(parts) == 1 else merge_results(*parts)
    return ds, notes


def _rel(p) -> str:
    p = Path(p).resolve()
    try:
        return str(p.relative_to(ROOT))
    except ValueError:
        return str(p)


def parse_md_tables(path) -> list[list[dict]]:
    """The pipe tables of a markdown file as lists of {header: cell} rows (cells as stripped text)."""
    path = Path(path)
    if not path.is_file():
        return []
    tables, cur, head = [], None, None
    for line in path.read_text().splitlines():
        s = line.strip()
        if s.startswith("|") and s.endswith("|"):
            cells = [c.strip() for c in s.strip("|").split("|")]
            if head is None:
                head, cur = cells, []
            elif set("".join(cells)) <= set("-: "):
                continue
            else:
                cur.append(dict(zip(head, cells)))
        elif head is not None:
            tables.append(cur)
            head, cur = None, None
    if head is not None:
        tables.append(cur)
    return tables


def _num(s) -> float:
    try:
        return float(str(s).replace("+", "") if str(s).startswith("+") else s)
    except (TypeError, ValueError):
        return math.nan


# ------------------------------------------------------------------------------------------
# analysis
# ------------------------------------------------------------------------------------------
@dataclass
class GroupRow:
    """One (radius, angle) group of the design; CGS (R cm, Q erg/g, times s)."""

    radius: float
    angle: float
    status: str                  # done, pending, not converged
    n_runs: int = 0
    f: tuple = ()                # M_lr/M_pb of its runs, in Q order
    q_runs: tuple = ()           # Q of its runs (erg/g)
    wall: float = 0.0            # summed run wall time (s)
    q_dstar: float = math.nan
    q_dstar_sigma: float = math.nan
    m_lif_star: float = math.nan
    paper_qbar: float = math.nan  # Table III Qbar_D*(R)
    angle_factor: float = math.nan  # driver's Q_D*(alpha)/Qbar_D* assumption
    provisional: float = math.nan  # pending groups with >= 3 runs bracketing 0.5 outside the window: parabola root
    provisional_rule: str = ""

    @property
    def ratio(self) -> float:
        return self.q_dstar / self.paper_qbar

    @property
    def ratio_angle(self) -> float:
        return self.q_dstar / (self.paper_qbar * self.angle_factor)


@dataclass
class Report:
    design: Design
    groups: list = field(default_factory=list)
    means: list = field(default_factory=list)      # dicts per design radius
    law: dict | None = None                        # our Table III/IV row
    paper: dict = field(default_factory=dict)
    fit_done: object = None                        # CampaignFit of the done groups
    fit_law: object = None                         # CampaignFit of the complete radii
    results_done: xr.Dataset | None = None
    results_law: xr.Dataset | None = None
    messages: list = field(default_factory=list)
    notes: list = field(default_factory=list)
    n_runs: int = 0
    wall_total: float = 0.0
    wall_per_run: tuple = ()
    synthetic: bool = False
    extra_groups: list = field(default_factory=list)  # groups in the data but not in the design
    angle_laws: dict = field(default_factory=dict)    # angle -> Eq. 6 fit of Q_D*(alpha, R) (>= 4 radii done)
    driver_check: str = ""                            # comparison with the driver's <stem>_qdstar.nc


def _angle_factor(angle: float) -> float:
    try:
        from sph.driver import angle_factor
    except Exception:  # sph not importable: the column is left empty
        return math.nan
    return float(angle_factor(angle))


def analyse(results: xr.Dataset | None, design: Design, *, f_sigma: float = 0.05) -> Report:
    """Everything the report prints, from the runs present (any subset of the design)."""
    rep = Report(design=design)
    pub = published_law(design.material, design.velocity)
    t4 = [r for r in read_table("table4_r_weak.csv")
          if r["material"] == design.material and abs(r["velocity"] - design.velocity) <= 0.01 * design.velocity]
    rep.paper = {"law": pub, "r_weak_table4": t4[0]["r_weak"] * 100.0 if t4 else math.nan,
                 "rho_table4": t4[0]["rho_reproducing"] if t4 else math.nan,
                 "r_weak_eq7": pub.r_weak()}
    close = lambda x, y: abs(float(x) - float(y)) <= 1e-6 * max(abs(float(y)), 1e-30)  # noqa: E731
    groups = {}
    if results is not None:
        rep.synthetic = results.attrs.get("synthetic") == "yes"
        mats = results.material.values.astype(str)
        keep = (mats == design.material) & np.isclose(results.velocity.values, design.velocity, rtol=1e-6)
        if "n_target_particles" in results:
            nts = results.n_target_particles.values
            # the stored count is the lattice's (e.g. 5014 for a requested 5000): within 10 %
            keep &= (np.abs(nts - design.n_target) <= 0.1 * design.n_target) | (nts <= 0)
        results = results.isel(run=np.flatnonzero(keep))
        rep.n_runs = int(results.sizes["run"])
        if rep.n_runs:
            wt = results.wall_time.values if "wall_time" in results else np.full(rep.n_runs, math.nan)
            rep.wall_per_run = tuple(float(x) for x in wt)
            rep.wall_total = float(np.nansum(wt))
            for key, idx in group_indices(results, GROUP):
                groups[(float(key[2]), float(key[3]))] = idx
    q_all = results.Q.values if rep.n_runs else np.zeros(0)
    f_all = (results.largest_remnant_mass.values / results.target_mass.values) if rep.n_runs else np.zeros(0)
    done_idx = []
    for R in design.radii:
        for a in design.angles:
            idx = next((v for (r, aa), v in groups.items() if close(r, R) and close(aa, a)), np.zeros(0, int))
            order = idx[np.argsort(q_all[idx])] if idx.size else idx
            g = GroupRow(radius=R, angle=a, status="pending", n_runs=int(idx.size),
                         f=tuple(float(x) for x in f_all[order]), q_runs=tuple(float(x) for x in q_all[order]),
                         wall=float(np.nansum(np.asarray(rep.wall_per_run)[order])) if idx.size else 0.0,
                         paper_qbar=pub.qdstar(R), angle_factor=_angle_factor(a))
            rule = select_runs(q_all[idx], f_all[idx])[1] if idx.size >= 3 else ""
            if rule == "window":
                g.status = "done"
                done_idx.extend(idx.tolist())
            else:
                if idx.size >= design.max_runs:
                    g.status = "not converged"
                if rule == "outside_window":  # a bracket exists, not yet three runs in 0.3-0.7
                    sel, _ = select_runs(q_all[idx], f_all[idx])
                    pf = fit_threshold(q_all[idx][sel], f_all[idx][sel], warn=False)
                    g.provisional, g.provisional_rule = float(pf.q_dstar), rule
            rep.groups.append(g)
    rep.extra_groups = [k for k in groups if not any(close(k[0], R) and close(k[1], a)
                                                     for R in design.radii for a in design.angles)]
    if not done_idx:
        rep.means = [_mean_row(R, design, rep, None) for R in design.radii]
        rep.messages.append("no group is done yet: no Q_D* to fit")
        return rep
    sub = results.isel(run=np.sort(np.array(done_idx)))
    rep.results_done = sub
    problems = validate(sub)
    if problems:
        raise ValueError("; ".join(problems))
    cf = fit_campaign(sub, f_sigma=f_sigma)
    rep.fit_done = cf
    rep.messages.extend(cf.messages)
    th = cf.dataset
    for g in rep.groups:
        if g.status != "done":
            continue
        m = np.flatnonzero(np.isclose(th.threshold_radius.values, g.radius, rtol=1e-6)
                           & np.isclose(th.threshold_angle.values, g.angle, rtol=1e-6, atol=1e-9))
        j = int(m[0])
        g.q_dstar = float(th.q_dstar.values[j])
        g.q_dstar_sigma = float(th.q_dstar_sigma.values[j])
        g.m_lif_star = float(th.m_lif_star.values[j])
    complete = [R for R in design.radii
                if all(g.status == "done" for g in rep.groups if g.radius == R)]
    if complete:
        sel = np.flatnonzero(np.any([np.isclose(sub.target_radius.values, R, rtol=1e-6) for R in complete], axis=0))
        rep.results_law = sub.isel(run=sel)
        cl = fit_campaign(rep.results_law, f_sigma=f_sigma)
        rep.fit_law = cl
        rep.messages.extend(m for m in cl.messages if m not in rep.messages)
        lk = (design.material, float(design.velocity))
        lf = next((v for k, v in cl.laws.items() if k[0] == lk[0] and close(k[1], lk[1])), None)
        sl = next((v for k, v in cl.slopes.items() if k[0] == lk[0] and close(k[1], lk[1])), {})
        if lf is not None:
            U = lf.law.uncertainties
            rep.law = {"Q0": lf.law.Q0, "B": lf.law.B, "a": lf.law.a, "b": lf.law.b, "rho": lf.law.rho,
                       "Q0_sigma": U["Q0"], "B_sigma": U["B"], "a_sigma": U["a"], "b_sigma": U["b"],
                       "r_weak": lf.r_weak, "r_weak_sigma": lf.r_weak_sigma, "chi2": lf.chi2, "dof": lf.dof,
                       "s": sl.get("s", math.nan), "s_sigma": sl.get("s_sigma", math.nan), "n_radii": len(complete),
                       "fit": lf.law}
        elif sl:
            rep.law = {"s": sl.get("s", math.nan), "s_sigma": sl.get("s_sigma", math.nan),
                       "n_radii": len(complete)}
    if rep.law is None or not np.isfinite(rep.law.get("s", math.nan)):
        sl = next((v for k, v in cf.slopes.items() if k[0] == design.material and close(k[1], design.velocity)), {})
        rep.law = dict(rep.law or {"n_radii": len(complete)})
        rep.law.update(s=sl.get("s", math.nan), s_sigma=sl.get("s_sigma", math.nan), s_from_done=True)
    # Eq. 6 through the Q_D* of one angle: a and b, and R_weak (which depends on B/Q0 only), are
    # unchanged by an angle factor that does not depend on R, so they compare with Table III directly
    rho = float(np.median(sub.target_mass.values / (4.0 / 3.0 * math.pi * sub.target_radius.values ** 3)))
    for a in design.angles:
        gs = [g for g in rep.groups if g.angle == a and g.status == "done"]
        if len(gs) >= 4:
            sig = np.array([g.q_dstar_sigma for g in gs])
            try:
                rep.angle_laws[a] = fit_threshold_law(
                    np.array([g.radius for g in gs]), np.array([g.q_dstar for g in gs]), rho=rho,
                    sigma=sig if np.all(np.isfinite(sig) & (sig > 0)) else None,
                    material=design.material, velocity=design.velocity)
            except ValueError as exc:
                rep.messages.append(f"Eq. 6 through the {a:g}-deg Q_D* not fitted ({exc})")
    rep.means = [_mean_row(R, design, rep, rep.fit_law if R in complete else None) for R in design.radii]
    return rep


def _mean_row(R, design, rep, cf) -> dict:
    n_done = sum(1 for g in rep.groups if g.radius == R and g.status == "done")
    row = {"radius": R, "n_done": n_done, "n_angles": len(design.angles), "paper": rep.paper["law"].qdstar(R),
           "qbar": math.nan, "sigma": math.nan, "mlif": math.nan}
    if cf is not None:
        ds = cf.dataset
        m = np.flatnonzero(np.isclose(ds.mean_radius.values, R, rtol=1e-6))
        if m.size:
            row.update(qbar=float(ds.qbar_dstar.values[m[0]]), sigma=float(ds.qbar_dstar_sigma.values[m[0]]),
                       mlif=float(ds.mbar_lif_star.values[m[0]]))
    row["ratio"] = row["qbar"] / row["paper"]
    return row


# ------------------------------------------------------------------------------------------
# figures
# ------------------------------------------------------------------------------------------
_rlabel = radius_label


def _save(fig, path: Path) -> Path:
    return write_figure(fig, path, dpi=110)


def make_figures(rep: Report, figdir: Path) -> dict[str, Path]:
    """Figures in the style of Figs. 2, 6, 8 (here) and 10, 11, 13 (:func:`qdstar.plots.campaign_figures`)."""
    import matplotlib

    matplotlib.use("Agg", force=False)
    import matplotlib.pyplot as plt

    figdir.mkdir(parents=True, exist_ok=True)
    d, pub = rep.design, rep.paper["law"]
    tag = " (SYNTHETIC)" if rep.synthetic else ""
    title = f"{d.material}, {d.velocity / 1e5:g} km/s, N_t = {d.n_target}{tag}"
    rr = np.logspace(math.log10(min(d.radii) / 2), math.log10(max(d.radii) * 2), 200)
    files = {}
    markers = "os^vDPX*"

    # Fig. 2: Q_D*(alpha) vs R per angle, paper's Shoemaker-mean law
    fig, ax = plt.subplots(figsize=(6.4, 4.8))
    for k, a in enumerate(d.angles):
        gs = [g for g in rep.groups if g.angle == a and g.status == "done"]
        if gs:
            ax.plot([g.radius for g in gs], [g.q_dstar for g in gs], "-" + markers[k % 8], ms=5, lw=0.8,
                    label=f"{a:g} deg")
        gp = [g for g in rep.groups if g.angle == a and g.status != "done" and np.isfinite(g.provisional)]
        if gp:
            ax.plot([g.radius for g in gp], [g.provisional for g in gp], markers[k % 8], ms=7, mfc="none",
                    color=f"C{k}", label=f"{a:g} deg, provisional (pending)")
    ax.plot(rr, pub.qdstar(rr), "k--", lw=1.2, label="paper, Table III (Shoemaker mean)")
    n_pend = sum(g.status != "done" for g in rep.groups)
    ax.set(xscale="log", yscale="log", xlabel="target radius R_pb (cm)", ylabel="Q_D* (erg/g)",
           title=f"Fig. 2 style: Q_D* per angle, {title}\n({n_pend} of {len(rep.groups)} groups pending)")
    ax.legend(fontsize=7, title="impact angle", title_fontsize=7)
    ax.grid(True, which="major", alpha=0.3)
    files["fig2"] = _save(fig, figdir / "fig02_qdstar_per_angle.png")
    plt.close(fig)

    # Fig. 6: Shoemaker mean vs R, our Eq. 6 fit and the paper's
    means = [m for m in rep.means if np.isfinite(m["qbar"])]
    fig, ax = plt.subplots(figsize=(6.4, 4.8))
    if means:
        ax.errorbar([m["radius"] for m in means], [m["qbar"] for m in means], yerr=[m["sigma"] for m in means],
                    fmt="ks", ms=6, capsize=2, label="our Shoemaker mean")
    if rep.law and "fit" in rep.law:
        ax.plot(rr, rep.law["fit"].qdstar(rr), "b-", lw=1.6,
                label=f"our Eq. 6 fit, R_weak = {rep.law['r_weak'] / 100:.0f} m")
    ax.plot(rr, pub.qdstar(rr), "r--", lw=1.2, label=f"paper Table III, R_weak = {rep.paper['r_weak_eq7'] / 100:.0f} m")
    ax.set(xscale="log", yscale="log", xlabel="target radius R_pb (cm)", ylabel="Qbar_D* (erg/g)",
           title=f"Fig. 6 style: Shoemaker mean, {title}\n"
                 f"({len(means)} of {len(d.radii)} radii with all {len(d.angles)} angles)")
    ax.legend(fontsize=7)
    ax.grid(True, which="major", alpha=0.3)
    files["fig6"] = _save(fig, figdir / "fig06_shoemaker_mean.png")
    plt.close(fig)

    # Fig. 8: our result against the paper's law (mean where complete, 45 deg / factor otherwise)
    fig, (a1, a2) = plt.subplots(2, 1, figsize=(6.4, 7.0), sharex=True, gridspec_kw={"height_ratios": [2, 1]})
    a1.plot(rr, pub.qdstar(rr), "r--", lw=1.2, label="paper Table III")
    if means:
        a1.plot([m["radius"] for m in means], [m["qbar"] for m in means], "ks", ms=6, label="our Shoemaker mean")
        a2.plot([m["radius"] for m in means], [m["ratio"] for m in means], "ks-", ms=6, label="mean / Table III")
    for k, a in enumerate(d.angles):
        gs = [g for g in rep.groups if g.angle == a and g.status == "done"]
        if gs:
            a2.plot([g.radius for g in gs], [g.ratio for g in gs], markers[k % 8], ms=4, mfc="none", alpha=0.7,
                    label=f"Q_D*({a:g} deg) / Table III")
        gp = [g for g in rep.groups if g.angle == a and g.status != "done" and np.isfinite(g.provisional)]
        if gp:
            a2.plot([g.radius for g in gp], [g.provisional / g.paper_qbar for g in gp], markers[k % 8], ms=7,
                    mfc="none", color="0.5", label=f"Q_D*({a:g} deg) provisional / Table III")
    a2.axhline(1.0, color="r", lw=0.8, ls="--")
    a1.set(xscale="log", yscale="log", ylabel="Qbar_D* (erg/g)", title=f"Fig. 8 style: ours vs the paper, {title}")
    a2.set(xscale="log", yscale="log", xlabel="target radius R_pb (cm)", ylabel="ratio to Table III")
    for a_ in (a1, a2):
        if a_.get_legend_handles_labels()[1]:
            a_.legend(fontsize=6, ncol=2, loc="best")
        a_.grid(True, which="both", alpha=0.3)
    files["fig8"] = _save(fig, figdir / "fig08_vs_paper.png")
    plt.close(fig)

    # Figs. 10, 11, 13 from qdstar.plots on the done groups
    if rep.fit_done is not None:
        from qdstar.plots import campaign_figures

        name = f"{d.material}_{d.velocity / 1e5:g}kms"
        want = {"fig10": (f"largest_remnant_{name}.png", "fig10_largest_remnant.png"),
                "fig11": (f"largest_intact_{name}.png", "fig11_largest_intact.png"),
                "fig13": (f"ejection_{name}.png", "fig13_ejection_speed.png")}
        with tempfile.TemporaryDirectory(dir=figdir) as tmp:
            try:
                campaign_figures(rep.results_done, rep.fit_done, tmp)
            except (ValueError, IndexError, KeyError) as exc:  # too few groups for a panel
                rep.messages.append(f"qdstar.plots.campaign_figures failed on the done groups: {exc}")
            for key, (src, dst) in want.items():
                if (Path(tmp) / src).is_file():
                    os.replace(Path(tmp) / src, figdir / dst)
                    files[key] = figdir / dst
    for stale in ("fig10_largest_remnant.png", "fig11_largest_intact.png", "fig13_ejection_speed.png"):
        if not any(p.name == stale for p in files.values()) and (figdir / stale).exists():
            (figdir / stale).unlink()  # left from an earlier report: would not match the tables
    return files


# ------------------------------------------------------------------------------------------
# markdown
# ------------------------------------------------------------------------------------------
def _e(x, fmt=".3g") -> str:
    return "-" if x is None or not np.isfinite(x) else format(x, fmt)


def _pm(x, s, fmt=".3g") -> str:
    if not np.isfinite(x):
        return "-"
    return f"{x:{fmt}} +- {s:.2g}" if np.isfinite(s) else f"{x:{fmt}}"


def _ratio_range(rows) -> str:
    r = [x for x in rows if np.isfinite(x)]
    if not r:
        return "none yet"
    return f"{min(r):.2f}-{max(r):.2f} (median {float(np.median(r)):.2f}, {len(r)} values)"


def _regime(law, R) -> str:
    return "strength" if law.strength_term(R) > law.gravity_term(R) else "gravity"


def render_markdown(rep: Report, files: dict, out: Path, command: str, sources: list[str],
                    convergence_md: Path = CONVERGENCE_MD, qdstar_md: Path = QDSTAR_MD) -> str:
    d, pub = rep.design, rep.paper["law"]
    n_done = sum(g.status == "done" for g in rep.groups)
    n_pend = sum(g.status == "pending" for g in rep.groups)
    n_nc = sum(g.status == "not converged" for g in rep.groups)
    L = []
    w = L.append
    w("# Reproduction of Benz & Asphaug (1999) with our solver: basalt at 3 km/s" if not rep.synthetic
      else "# Reproduction report (SYNTHETIC data: a test of the report, not a result)")
    w("")
    w(f"Generated by `{command}` at {datetime.now(timezone.utc):%Y-%m-%d %H:%M} UTC.  Input: " + "; ".join(sources) + ".  "
      f"Campaign `{d.name}`: {d.material}, {d.velocity / 1e5:g} km/s, radii "
      + ", ".join(_rlabel(r) for r in d.radii) + f"; angles " + ", ".join(f"{a:g}" for a in d.angles)
      + f" deg; {d.n_target} target particles (the paper: ~{PAPER_N_TARGET}).")
    w("")
    w(f"**State: {n_done} of {len(rep.groups)} (radius, angle) groups done, {n_pend} pending"
      + (f", {n_nc} not converged (>= {d.max_runs} runs without a bracket)" if n_nc else "")
      + f"; {rep.n_runs} runs.**  A group is done when three of its runs have f = M_lr/M_pb in 0.3-0.7 "
        "bracketing 0.5 (the driver's rule and `qdstar.parabola.select_runs`); pending groups are listed "
        "with their runs below.  Q_D*, Shoemaker means and the Eq. 6 fit are computed by "
        "`qdstar.campaign.fit_campaign` (the `qdstar fit` pipeline, default settings: parabola through the "
        "three bracketing runs, Shoemaker rule `extend`, f_sigma = 0.05) on the done groups only.")
    w("")
    w("The campaign and the fit:")
    w("")
    w("```")
    w("sph campaign examples/reproduction_basalt_3kms.toml -o data/reproduction/basalt_3kms/results.nc")
    w("qdstar fit data/reproduction/basalt_3kms/results.nc -o data/reproduction/basalt_3kms/fit.nc")
    w("python -m benchmarks.reproduction_report    # this page")
    w("```")
    w("")
    # wall time
    wt = np.array(rep.wall_per_run, dtype=float)
    wt = wt[np.isfinite(wt)]
    if wt.size:
        w(f"Wall time (from the run records, `wall_time`; 2 workers x 1 thread on a shared 2-core machine, "
          f"under load from other jobs): {wt.size} runs, {wt.sum():.0f} s in total "
          f"({wt.sum() / 3600:.2f} h of worker time, ~{wt.sum() / 7200:.2f} h elapsed on 2 workers), "
          f"per run median {np.median(wt):.0f} s, range {wt.min():.0f}-{wt.max():.0f} s.")
        w("")

    # (1) per group
    w("## 1. Q_D* per radius and angle, beside Table III")
    w("")
    w("Qbar_D*(R) of Table III is the paper's Shoemaker-mean law; a single angle is not expected to equal it. "
      "The column 'x angle factor' multiplies it by the driver's assumed Q_D*(alpha)/Qbar_D* "
      "(`sph.driver.angle_factor`, cos(alpha)^-1.70 normalised to a Shoemaker mean of 1, Sect. 4.1's "
      "factor 10 between 0 and 75 deg): an assumption of ours, not a number of the paper.  "
      "+- is the propagated 1-sigma error for f_sigma = 0.05.")
    w("")
    w("| R | angle (deg) | status | runs | f of the runs (Q order) | Q_D* (erg/g) | M_lif*/M_pb | "
      "Table III Qbar_D*(R) | Q_D*/Qbar_D* | Q_D*/(Qbar_D* x angle factor) | provisional Q_D* (ratio) | group wall (s) |")
    w("|---|---|---|---|---|---|---|---|---|---|---|---|")
    for g in rep.groups:
        w(f"| {_rlabel(g.radius)} | {g.angle:g} | {g.status} | {g.n_runs} | "
          + (" ".join(f"{x:.2f}" for x in g.f) or "-") + f" | {_pm(g.q_dstar, g.q_dstar_sigma)} | "
          f"{_e(g.m_lif_star, '.2g')} | {g.paper_qbar:.3g} | {_e(g.ratio, '.2f')} | {_e(g.ratio_angle, '.2f')} | "
          + (f"{g.provisional:.3g} ({g.provisional / g.paper_qbar:.2f})" if np.isfinite(g.provisional) else "-")
          + f" | {g.wall:.0f} |")
    w("")
    if rep.extra_groups:
        w(f"Groups in the data outside the design (not used): {len(rep.extra_groups)}.")
        w("")
    if rep.driver_check:
        w(rep.driver_check)
        w("")
    w("'provisional Q_D*': for a pending group whose runs already bracket f = 0.5 but not with three runs in "
      "0.3-0.7, the root of the parabola through the three runs `qdstar.parabola.select_runs` picks outside "
      "the window (its fallback rule); not a final value, not used in any mean or fit.")
    w("")
    pend = [g for g in rep.groups if g.status != "done"]
    started = [g for g in pend if g.n_runs]
    if pend:
        w(f"Pending ({len(pend)}): " + (", ".join(f"{_rlabel(g.radius)}/{g.angle:g} deg ({g.n_runs} runs)"
                                                   for g in started) or "none started")
          + (f"; not started: {len(pend) - len(started)} groups" if len(pend) > len(started) else "") + ".")
        w("")

    # (2) means, Table III, IV
    w("## 2. Shoemaker mean per radius and the Eq. 6 fit (Tables III and IV)")
    w("")
    w("| R | angles done | our Qbar_D* (erg/g) | Table III Qbar_D*(R) | ours / paper | Mbar_lif*/M_pb |")
    w("|---|---|---|---|---|---|")
    for m in rep.means:
        w(f"| {_rlabel(m['radius'])} | {m['n_done']} of {m['n_angles']} | "
          + (_pm(m["qbar"], m["sigma"]) if np.isfinite(m["qbar"]) else "pending")
          + f" | {m['paper']:.3g} | {_e(m['ratio'], '.2f')} | {_e(m['mlif'], '.2g')} |")
    w("")
    lw = rep.law or {}
    w("Table III (Eq. 6: Qbar_D* = Q0 (R/cm)^a + B rho (R/cm)^b; 1-sigma errors):")
    w("")
    w("| | Q0 (erg/g) | B (erg cm^3/g^2) | a | b | s (Eq. 8) | rho (g/cm^3) | radii in the fit |")
    w("|---|---|---|---|---|---|---|---|")
    w(f"| paper | {pub.Q0:.3g} | {pub.B:.3g} | {pub.a:.2f} | {pub.b:.2f} | {_e(pub.s, '.2f')} | {pub.rho:g} | 8 |")
    if "Q0" in lw:
        w(f"| ours | {_pm(lw['Q0'], lw['Q0_sigma'])} | {_pm(lw['B'], lw['B_sigma'])} | {_pm(lw['a'], lw['a_sigma'], '.3f')} | "
          f"{_pm(lw['b'], lw['b_sigma'], '.3f')} | {_pm(lw['s'], lw['s_sigma'], '.2f')} | {lw['rho']:.3f} | {lw['n_radii']} |")
        w(f"| ours / paper | {lw['Q0'] / pub.Q0:.2f} | {lw['B'] / pub.B:.2f} | {lw['a'] - pub.a:+.3f} (diff) | "
          f"{lw['b'] - pub.b:+.3f} (diff) | {_e(lw['s'] - pub.s if pub.s else math.nan, '+.2f')} (diff) | | |")
    else:
        n_c = sum(1 for m in rep.means if np.isfinite(m["qbar"]))
        w(f"| ours | pending: {n_c} radii with all angles, Eq. 6 needs >= 4 | | | | "
          f"{_pm(lw.get('s', math.nan), lw.get('s_sigma', math.nan), '.2f')} | | {n_c} |")
    w("")
    if lw.get("s_from_done"):
        w("(s: from the Eq. 8 line fits of all done groups, since no radius has all angles yet.)")
        w("")
    if rep.angle_laws:
        w("Eq. 6 through the Q_D* of a single angle (>= 4 radii done).  An angle factor independent of R "
          "scales Q0 and B alike, so a, b and R_weak (Eq. 7 depends on B/Q0 only) compare with the paper's "
          "Shoemaker-mean law directly; Q0 and B do not:")
        w("")
        w("| angle (deg) | radii | Q0 (erg/g) | B (erg cm^3/g^2) | a | b | R_weak (m) |")
        w("|---|---|---|---|---|---|---|")
        w(f"| paper (mean) | 8 | {pub.Q0:.3g} | {pub.B:.3g} | {pub.a:.2f} | {pub.b:.2f} | {rep.paper['r_weak_eq7'] / 100:.0f} |")
        for a, lf in rep.angle_laws.items():
            U = lf.law.uncertainties
            n = sum(1 for g in rep.groups if g.angle == a and g.status == "done")
            w(f"| {a:g} | {n} | {_pm(lf.law.Q0, U['Q0'])} | {_pm(lf.law.B, U['B'])} | {_pm(lf.law.a, U['a'], '.3f')} | "
              f"{_pm(lf.law.b, U['b'], '.3f')} | {_pm(lf.r_weak / 100, lf.r_weak_sigma / 100, '.0f')} |")
        w("")
    w("Table IV (Eq. 7, radius of the weakest body):")
    w("")
    w("| | R_weak (m) | density used (g/cm^3) |")
    w("|---|---|---|")
    w(f"| paper, printed | {rep.paper['r_weak_table4'] / 100:.0f} | {rep.paper['rho_table4']:g} (reproduces the printed value) |")
    w(f"| paper's Table III through Eq. 7 | {rep.paper['r_weak_eq7'] / 100:.0f} | {pub.rho:g} (Table II) |")
    if "r_weak" in lw:
        w(f"| ours | {_pm(lw['r_weak'] / 100, lw['r_weak_sigma'] / 100, '.0f')} | {lw['rho']:.3f} "
          "(median M_pb / (4/3 pi R_pb^3) of our runs) |")
    else:
        w("| ours | pending | |")
    w("")
    w("Density note (METHOD.md): Table IV's basalt rows follow from Table III with Eq. 7 and rho = 2.7 g/cm^3; "
      "its ice rows are reproduced only with rho = 1.0 g/cm^3 (with Table II's 0.917 Eq. 7 gives 108 m and 225 m). "
      "Our R_weak uses the density of our own targets.")
    w("")
    if "fit" in lw:
        w(f"Eq. 6 fit: chi^2 = {lw['chi2']:.2f} for {lw['dof']} degrees of freedom.")
        w("")

    # (3) figures
    w("## 3. Figures")
    w("")
    cap = {"fig2": "Fig. 2 style: Q_D* per angle vs R, with the paper's Shoemaker-mean law (dashed).",
           "fig6": "Fig. 6 style: our Shoemaker means with our Eq. 6 fit and the paper's law.",
           "fig8": "Fig. 8 style: ours against the paper's law; lower panel the ratios (means and single angles).",
           "fig10": "Fig. 10 style: M_lr/M_pb vs Q/Q_D* (done groups), Eq. 8 with our s and the paper's s = 0.5 "
                    "(`qdstar.plots`).",
           "fig11": "Fig. 11 style: M_lif*/M_pb at Q_D* vs R per angle (`qdstar.plots`).",
           "fig13": "Fig. 13 style: largest-remnant speed vs M_lr/M_pb, and over the escape speed for R >= 1 km "
                    "(`qdstar.plots`)."}
    for k, c in cap.items():
        if k in files:
            w(f"{c}")
            w("")
            w(f"![{k}]({os.path.relpath(files[k], out)})")
            w("")
        else:
            w(f"{c} *Not drawn yet: no done group.*")
            w("")

    # (4) convergence
    w("## 4. Convergence (measured earlier, quoted, not rerun)")
    w("")
    conv = parse_md_tables(convergence_md)
    qd = parse_md_tables(qdstar_md)
    if conv:
        w(f"From `{_rel(convergence_md)}` (basalt 3 km/s, 45 deg, R = 3 m, strength regime; wall times on the "
          "shared machine):")
        w("")
        w("| N target | Q_D* (erg/g) | Q_D*/Qbar_D*(Table III) | Q_D*/Q_D*(finest) - 1 | group wall (s) |")
        w("|---|---|---|---|---|")
        rel = {r.get("N target"): r.get("Q_D* / Q_D*(finest) - 1") for r in (conv[1] if len(conv) > 1 else [])}
        for r in conv[0]:
            w(f"| {r.get('N target')} | {r.get('Q_D* (erg/g)')} | {r.get('Q_D*/Qbar_D*')} | {rel.get(r.get('N target'), '-')} | "
              f"{r.get('group wall (s)')} |")
        w("")
    else:
        w(f"`{_rel(convergence_md)}` not found.")
        w("")
    if qd:
        w(f"At 1e4 target particles, from `{_rel(qdstar_md)}` (45 deg), beside ours at {d.n_target}:")
        w("")
        w("| R | Q_D* at 1e4 (erg/g) | ratio to Table III | ours at 45 deg (erg/g) | ours / 1e4 | group wall at 1e4 (s) |")
        w("|---|---|---|---|---|---|")
        for r in qd[0]:
            Rm = _num(r.get("R (m)"))
            R = Rm * 100.0
            q4 = _num(r.get("Q_D* (erg/g)"))
            ours = next((g for g in rep.groups if np.isclose(g.radius, R) and g.angle == 45 and g.status == "done"), None)
            w(f"| {_rlabel(R)} | {r.get('Q_D* (erg/g)')} | {r.get('Q_D*/Qbar_D*')} | "
              f"{_e(ours.q_dstar) if ours else 'pending'} | {_e(ours.q_dstar / q4, '.2f') if ours else '-'} | "
              f"{r.get('group wall (s)')} |")
        w("")
    w("These files hold no gravity-regime resolution study (three resolutions at 10 km); at 1e4 particles one "
      "10 km group took ~1700 s of worker time under load, and the 2 cores were given to the campaign.")
    w("")

    # (5) differences
    w("## 5. Differences from the paper and likely causes")
    w("")
    w("Measured (generated from the tables above):")
    w("")
    done = [g for g in rep.groups if g.status == "done"]
    for reg in ("strength", "gravity"):
        gs = [g for g in done if _regime(pub, g.radius) == reg]
        radii = sorted({g.radius for g in gs})
        w(f"- {reg} regime (radii where Table III's {reg} term dominates: "
          + (", ".join(_rlabel(r) for r in radii) or "none done") + "): Q_D*(alpha)/Qbar_D* "
          + _ratio_range([g.ratio for g in gs]) + "; Q_D*(alpha)/(Qbar_D* x angle factor) "
          + _ratio_range([g.ratio_angle for g in gs]) + ".")
    ms = [m for m in rep.means if np.isfinite(m["qbar"])]
    if ms:
        w("- Shoemaker means / Table III: " + ", ".join(f"{_rlabel(m['radius'])} {m['ratio']:.2f}" for m in ms) + ".")
    if "Q0" in lw:
        w(f"- Eq. 6: a = {lw['a']:.3f} (paper {pub.a}), b = {lw['b']:.3f} (paper {pub.b}); R_weak = "
          f"{lw['r_weak'] / 100:.0f} m (paper {rep.paper['r_weak_table4'] / 100:.0f} m).")
    for a, lf in rep.angle_laws.items():
        w(f"- Eq. 6 through the {a:g}-deg values: a = {lf.law.a:.3f} (paper {pub.a}), b = {lf.law.b:.3f} "
          f"(paper {pub.b}), R_weak = {lf.r_weak / 100:.0f} m (paper {rep.paper['r_weak_table4'] / 100:.0f} m).")
    if np.isfinite(lw.get("s", math.nan)):
        w(f"- Eq. 8 slope s = {lw['s']:.2f} +- {lw['s_sigma']:.2f} (paper {pub.s}).")
    for a in d.angles:
        gs = [g for g in done if g.angle == a]
        if len(gs) >= 2:
            r = [g.ratio for g in gs]
            w(f"- at {a:g} deg, Q_D*/Qbar_D* runs from {r[0]:.2f} at {_rlabel(gs[0].radius)} to {r[-1]:.2f} at "
              f"{_rlabel(gs[-1].radius)}" + (" (rises with R: our large targets are relatively harder to disperse)"
                                             if r[-1] > 1.2 * r[0] else " (falls with R)" if r[-1] < r[0] / 1.2
                                             else " (within 20 %: the same shape as the paper's law)") + ".")
    prov = [g for g in rep.groups if g.status != "done" and np.isfinite(g.provisional)]
    if prov:
        w("- provisional (pending groups, section 1): " + ", ".join(
            f"{_rlabel(g.radius)}/{g.angle:g} deg {g.provisional / g.paper_qbar:.2f}" for g in prov)
          + " of Table III (x angle factor: " + ", ".join(
            f"{g.provisional / (g.paper_qbar * g.angle_factor):.2f}" for g in prov) + ").")
    if not done:
        w("- no group is done yet.")
    w("")
    w("Hypotheses (not tested here; each says what would test it):")
    w("")
    w(f"1. *Resolution.* {d.n_target} target particles against the paper's ~{PAPER_N_TARGET} (a smoothing length "
      f"~{(PAPER_N_TARGET / d.n_target) ** (1 / 3):.1f}x larger, impactors of ~{max(1, round(800 * d.n_target / PAPER_N_TARGET))} "
      "particles).  At 3 m, 45 deg Q_D* fell by 11.5 % from 1e3 to 1e4 particles (section 4), so in the "
      "strength regime our values are expected to be high by several per cent, more at 42,000 if the trend "
      "continues.  Test: the same groups at 1e4 and 2e4 particles.")
    w("2. *Analysis time vs reaccumulation.* Our M_lr is the bound aggregate (iterative energy criterion, "
      "`sph.aggregates`) at the moment the end-of-run rule sees the mean damage and the largest fragment's "
      "speed settle (>= 2 crossing times, `sph.run.EndRule`); nothing is followed further (no N-body "
      "reaccumulation phase).  If the paper's bound mass was judged at a later time, mass that is still "
      "moving apart or falling back at our end time biases f, hence Q_D*, most in the gravity regime.  "
      "Test: rerun a 10 km group with larger t_min_crossings.")
    w("3. *Angle factor.* Until all five angles exist at a radius, the comparison with Table III goes through an "
      "assumed angle dependence (cos(alpha)^-1.70); the 45-deg value alone is not the mean.  Ratios in the "
      "column 'x angle factor' that differ from those of the Shoemaker means measure that assumption.")
    w("4. *Lattice noise.* With ~5000 particles on a lattice the outcome of one run scatters by a few per cent in "
      "f between seeds (one seed per group here); the parabola turns an error of 0.03-0.05 in f into ~5-10 % in "
      "Q_D*.  Test: the same group with seeds 2 and 3.")
    w("5. *The damage cut.* Intact fragments are friends-of-friends of particles with D < 0.9 "
      "(`docs/scenes_and_analysis.md`); M_lif*/M_pb (Fig. 11 style) depends directly on that cut, and M_lr "
      "through the rigid units of the bound-aggregate search.  Test: re-analyse the final states with cuts "
      "0.5 and 0.99.")
    w("6. *Flaws at low resolution.* The Weibull flaws are spread over ~8x fewer particles than in the paper, "
      "so crack growth and the fraction of the target that keeps strength are coarser; this acts mainly in "
      "the strength regime.  Test: as 1.")
    w("")
    if rep.messages:
        w("Messages of the fit pipeline:")
        w("")
        for m in rep.messages:
            w(f"- {m}")
        w("")
    return "\n".join(L) + "\n"


def driver_check(rep: Report, path: Path) -> str:
    """One line comparing our Q_D* with the sph driver's ``<stem>_qdstar.nc`` (written at the campaign's end)."""
    if not path.is_file():
        return ""
    try:
        with xr.open_dataset(path) as f:
            q = f.load()
    except (OSError, ValueError) as exc:
        return f"`{_rel(path)}` not readable ({exc})"
    rel, n_nc = [], 0
    for i in range(q.sizes.get("group", 0)):
        g = next((g for g in rep.groups if np.isclose(g.radius, float(q.target_radius.values[i]), rtol=1e-6)
                  and np.isclose(g.angle, float(q.angle.values[i]))), None)
        if g is None:
            continue
        if int(q.converged.values[i]) != 1:
            n_nc += 1
        elif np.isfinite(g.q_dstar):
            rel.append(abs(g.q_dstar / float(q.qdstar.values[i]) - 1.0))
    return (f"Check against the driver's `{_rel(path)}`: {len(rel)} groups compared, largest relative difference "
            f"of Q_D* {max(rel) if rel else math.nan:.1e}; {n_nc} groups not converged by the driver.")


def run(results: Path | None, out: Path, *, config: Path = DEFAULT_CONFIG, runs_dir: Path | None = None,
        design: Design | None = None, command: str = "python -m benchmarks.reproduction_report",
        convergence_md: Path = CONVERGENCE_MD, qdstar_md: Path = QDSTAR_MD) -> tuple[Report, Path]:
    """Analyse, draw and write ``out/reproduction.md``; returns the report and the markdown path."""
    design = design or design_from_toml(config)
    ds, notes = load_results(results, runs_dir)
    rep = analyse(ds, design)
    rep.notes = notes
    if results is not None:
        rep.driver_check = driver_check(rep, results.with_name(f"{results.stem}_qdstar.nc"))
    files = make_figures(rep, out / FIG_SUBDIR)
    md = out / "reproduction.md"
    _write_atomic(md, render_markdown(rep, files, out, command, notes or ["no runs"], convergence_md, qdstar_md))
    return rep, md


def main(argv=None) -> int:
    p = argparse.ArgumentParser(prog="python -m benchmarks.reproduction_report", description=__doc__.split("\n")[0])
    p.add_argument("--results", default=str(DEFAULT_RESULTS),
                   help="results.nc of the campaign (default: %(default)s; missing is allowed: runs-dir only)")
    p.add_argument("--runs-dir", default=None,
                   help="run files to add (default: runs/ next to --results); 'none' to read --results only")
    p.add_argument("--config", default=str(DEFAULT_CONFIG), help="campaign TOML with the design (default: %(default)s)")
    p.add_argument("--out", default=str(ROOT / "docs"), help="output directory (default: %(default)s)")
    a = p.parse_args(argv)
    res = Path(a.results)
    runs_dir = None if a.runs_dir == "none" else Path(a.runs_dir) if a.runs_dir else res.parent / "runs"
    cmd = "python -m benchmarks.reproduction_report" + (f" {' '.join(argv if argv is not None else sys.argv[1:])}"
                                                       if (argv if argv is not None else sys.argv[1:]) else "")
    try:
        rep, md = run(res, Path(a.out), config=Path(a.config), runs_dir=runs_dir, command=cmd.strip())
    except (ValueError, FileNotFoundError) as exc:
        print(f"reproduction_report: {exc}", file=sys.stderr)
        return 2
    n_done = sum(g.status == "done" for g in rep.groups)
    print(f"wrote {md} ({n_done} of {len(rep.groups)} groups done, {rep.n_runs} runs)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
