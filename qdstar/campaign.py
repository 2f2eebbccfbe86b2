"""From a campaign's ``results.nc`` to thresholds, laws and FIT.nc (the work of ``qdstar fit``).

Steps, for each (material, velocity):

1. per (radius, angle, n_target_particles) group of >= 3 runs: the parabola of Section 4.1
   (:func:`qdstar.parabola.fit_threshold`) through three runs chosen by the paper's rule
   (:func:`qdstar.parabola.select_runs`: f in 0.3-0.7 bracketing 0.5; ``runs="all"``: least
   squares through every run): Q_D*(alpha, R), its uncertainty, M_lif*/M_pb;
2. per (radius, resolution): the Shoemaker mean (Eqs. 4-5, :mod:`qdstar.shoemaker`) over the
   angles whose Q_D* is finite, with the propagated error sqrt(sum w_i^2 sigma_i^2);
3. the Eq. 6 fit (:func:`qdstar.fitting.fit_threshold_law`) of the means vs radius, weighted by
   their errors when all are finite (unweighted otherwise), with R_weak (Eq. 7).  Where a radius
   has several resolutions (a convergence study), the fit takes, at that radius, the mean of the
   finest resolution among those with the most angles; the others are reported, kept in FIT.nc
   (``mean_in_law`` = 0), and left out of steps 3-5;
4. the Eq. 8 slope s from the intercepts of per-group straight lines
   (:func:`qdstar.remnant.fit_slope_groups`, unbiased), and for comparison the paper-style
   regression of f on Q/Q_D* of all runs (:func:`qdstar.remnant.fit_slope`, biased low);
5. the ejection-speed fits of Section 4.4 (:func:`qdstar.remnant.fit_ejection_speed`).

The target density of Eq. 6 is taken from the runs: median of M_pb / (4/3 pi R_pb^3).

Before step 1 the runs that fail :func:`qdstar.results.run_problems` (what cannot be: non-finite
values, M_lr > M_t + m_p, ...) are excluded, each named with its reason in ``excluded`` and in
the FIT attributes (``strict=True`` refuses the file instead); groups left with fewer than three
runs (or fewer than three distinct Q) have no parabola and are skipped with a message.

The FIT Dataset has flat dimensions ``threshold`` (one entry per group), ``mean`` (one per
(material, velocity, n_target_particles, radius)), ``law`` (one per (material, velocity)),
``ejection`` (one per (material, velocity, radius) with an ejection fit) and ``param`` x
``param2`` for the covariance of (ln Q0, ln B, a, b).  Every variable has ``units`` and
``long_name``.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
import xarray as xr

from .fitting import PARAMS, OneBranchError, fit_threshold_law
from .parabola import fit_threshold, select_runs
from .remnant import fit_ejection_speed, fit_slope, fit_slope_groups
from .results import GROUP, exclude_invalid_runs, group_indices, validate
from .shoemaker import DEFAULT_METHOD, METHODS, mean_weights

__all__ = ["CampaignFit", "fit_campaign", "format_tables", "RUNS"]


@dataclass
class CampaignFit:
    """Everything ``qdstar fit`` computes; ``dataset`` is FIT.nc, ``messages`` the warnings."""

    dataset: xr.Dataset
    thresholds: list = field(default_factory=list)   # (key, ThresholdFit)
    laws: dict = field(default_factory=dict)         # (material, velocity) -> LawFit
    branches: dict = field(default_factory=dict)     # (material, velocity) -> (k, k_sigma) where Eq. 6 is
                                                     # not constrained (one branch: Q ~ R^k)
    slopes: dict = field(default_factory=dict)       # (material, velocity) -> SlopeFit
    ejection: dict = field(default_factory=dict)     # (material, velocity) -> Dataset
    messages: list = field(default_factory=list)
    selections: list = field(default_factory=list)   # per threshold: (rule, run indices, n in group, run ids)
    run_qdstar: np.ndarray = None                    # per run of ``results``: Q_D* of its group (erg/g)
    run_in_law: np.ndarray = None                    # per run of ``results``: its group is in Eq. 6
    results: xr.Dataset = None                       # the runs fitted (the input less ``excluded``)
    excluded: list = field(default_factory=list)     # (index in the input, run_id, reason) per excluded run
    n_runs_input: int = 0                            # runs in the input


def _attrs(units, long_name):
    return {"units": units, "long_name": long_name}


RUNS = ("bracket", "all")


def _label(key) -> str:
    mat, vel, rad, ang, nt = key
    return f"{mat} {float(vel) / 1e5:g} km/s R={float(rad) / 1e2:g} m angle={float(ang):g} deg N_t={int(nt)}"


def fit_campaign(results: xr.Dataset, *, method: str = DEFAULT_METHOD, f_sigma: float | None = 0.05,
                 bootstrap: int = 0, seed: int = 0, error_scale: str | None = None,
                 check: bool = True, strict: bool = False, drop_flagged: bool = False,
                 runs: str = "bracket", f_window=(0.3, 0.7), progress: bool = False) -> CampaignFit:
    """Analyse a results Dataset (see module docstring).

    method : Shoemaker rule (:data:`qdstar.shoemaker.METHODS`; default "paper", the trapezoid of
        Benz & Asphaug 1999, Sect. 4.1).
    f_sigma : assumed 1-sigma error of each run's M_lr/M_pb for the parabola's Q_D* error (None:
        estimated from the residuals where a group has > 3 runs, else NaN, and the Eq. 6 fit is
        then unweighted).
    bootstrap, seed, error_scale, progress : passed to :func:`qdstar.fitting.fit_threshold_law`
        (progress: a bar of the bootstrap refits on stderr).
    check : validate first: file-level problems (:func:`qdstar.results.file_problems`) raise
        ValueError; runs failing :func:`qdstar.results.run_problems` are excluded (listed in
        ``excluded``), or, with ``strict``, raise ValueError (one line, all problems joined by "; ").
        ``check=False`` fits every run as given.
    drop_flagged : leave parabola fits with a flag (not bracketed, root out of range, linear
        fallback) out of the Shoemaker means; by default they are kept, as the paper's driver would,
        and reported as warnings.  Radii whose set of usable angles differs from the most common set
        of their (material, velocity) are reported (their mean uses fewer angles).
    runs : which runs of a group the parabola goes through: "bracket" (default, Section 4.1):
        three runs chosen by :func:`qdstar.parabola.select_runs` with ``f_window`` (a group where
        that is impossible falls back to the rule over all its runs, reported in one warning line
        per (material, velocity)); "all": least squares through every run of the group.
    f_window : (lo, hi) of M_lr/M_pb for ``runs="bracket"`` (default the paper's 0.3-0.7).
    """
    if runs not in RUNS:
        raise ValueError(f"runs={runs!r} is not allowed; use one of {', '.join(RUNS)}")
    if method not in METHODS:
        raise ValueError(f"method={method!r} is unknown; allowed: {', '.join(METHODS)}")
    n_input = int(results.sizes.get("run", 0))
    excluded = []
    if check:
        if strict:
            problems = validate(results)
            if problems:
                raise ValueError("; ".join(problems))
        else:
            results, excluded = exclude_invalid_runs(results)
        if results.sizes["run"] == 0:
            raise ValueError(f"all {n_input} runs fail validation: nothing to fit")
    mt = results["target_mass"].values
    f_all = results["largest_remnant_mass"].values / mt
    lif_all = results["largest_intact_fragment_mass"].values / mt
    q_all = results["Q"].values
    n_all = q_all.size
    run_ids = (results["run_id"].values.astype(str) if "run_id" in results.variables
               else np.array([str(i) for i in range(n_all)]))
    out = CampaignFit(dataset=xr.Dataset(), results=results, excluded=excluded, n_runs_input=n_input)
    qstar_run = np.full(n_all, math.nan)
    group_of_run = np.full(n_all, -1, dtype=np.int64)
    rows = []
    fallbacks: dict[tuple, list] = {}
    for gi, (key, idx) in enumerate(group_indices(results, GROUP)):
        group_of_run[idx] = gi
        label = _label(key)
        if idx.size < 3:
            out.messages.append(f"{label}: {idx.size} run(s), a Q_D* parabola needs 3: group skipped")
            continue
        if runs == "all":
            use, rule = idx, "all"
        else:
            sel, rule = select_runs(q_all[idx], f_all[idx], f_window=f_window)
            use = idx[sel]
        try:
            fit = fit_threshold(q_all[use], f_all[use], lif_all[use], f_sigma=f_sigma, label=label, warn=False)
        except ValueError as exc:
            out.messages.append(f"{label}: no parabola ({exc}): group skipped")
            continue
        if rule not in ("window", "all"):
            fallbacks.setdefault((key[0], float(key[1])), []).append((label, rule, idx.size))
        out.thresholds.append((key, fit))
        out.selections.append((rule, use, idx.size, " ".join(run_ids[use])))
        out.messages.extend(fit.messages)
        qstar_run[idx] = fit.q_dstar
        rows.append((key, fit))
    n_groups_mv: dict[tuple, int] = {}
    for key, _ in rows:
        n_groups_mv[(key[0], float(key[1]))] = n_groups_mv.get((key[0], float(key[1])), 0) + 1
    for mv, fb in fallbacks.items():
        n_out = sum(1 for _, r, _ in fb if r == "outside_window")
        n_near = len(fb) - n_out
        n_three = sum(1 for *_, n in fb if n == 3)
        out.messages.append(
            f"{mv[0]} {mv[1] / 1e5:g} km/s: {len(fb)} of {n_groups_mv[mv]} groups lack three runs with f in "
            f"[{f_window[0]:g}, {f_window[1]:g}] bracketing f = 0.5 ({n_three} of them have only three runs); "
            f"fitted instead the runs nearest f = 0.5 bracketing it ({n_out}) or, with no bracket, the three "
            f"nearest ({n_near}); e.g. {fb[0][0]}")

    # --- per (material, velocity, n_target, radius): Shoemaker mean ------------------------
    means = []
    laws_keys = []
    for key, fit in rows:
        mv = (key[0], float(key[1]))
        if mv not in laws_keys:
            laws_keys.append(mv)
    for mv in laws_keys:
        rn = sorted({(float(k[2]), int(k[4])) for k, _ in rows if (k[0], float(k[1])) == mv})
        for R, nt in rn:
            sel = [(float(k[3]), fit) for k, fit in rows
                   if (k[0], float(k[1])) == mv and float(k[2]) == R and int(k[4]) == nt
                   and np.isfinite(fit.q_dstar) and (fit.ok or not drop_flagged)]
            sel.sort(key=lambda t: t[0])
            if not sel:
                out.messages.append(f"{mv[0]} {mv[1] / 1e5:g} km/s R={R / 1e2:g} m N_t={nt}: no finite Q_D*, skipped")
                continue
            ang = np.array([a for a, _ in sel])
            q = np.array([fit.q_dstar for _, fit in sel])
            sq = np.array([fit.q_dstar_sigma for _, fit in sel])
            lif = np.array([fit.m_lif_star for _, fit in sel])
            w = mean_weights(ang, method)  # one angle: weight 1, that angle's Q_D* (reported below)
            qbar = float(w @ q)
            sbar = float(math.sqrt(np.sum(w**2 * sq**2)))
            lbar = float(w @ lif)
            means.append([mv, R, qbar, sbar, lbar, len(sel), ",".join(f"{a:g}" for a in ang), nt, False])
        # resolution used in Eq. 6 at each radius: the finest among those with the most angles
        for R in sorted({m[1] for m in means if m[0] == mv}):
            cand = [m for m in means if m[0] == mv and m[1] == R]
            max(cand, key=lambda m: (m[5], m[7]))[8] = True
        used = [m for m in means if m[0] == mv and m[8]]
        single = [m for m in used if m[5] == 1]
        if single:
            out.messages.append(
                f"{mv[0]} {mv[1] / 1e5:g} km/s: {len(single)} of {len(used)} radii have one angle only "
                f"({', '.join(sorted({m[6] for m in single}))} deg): their qbar_dstar is that angle's Q_D*, "
                "not a Shoemaker mean")
        sets = [m[6] for m in used]
        if sets:
            common = max(set(sets), key=sets.count)
            for m in used:
                if m[6] != common:
                    out.messages.append(f"{mv[0]} {mv[1] / 1e5:g} km/s R={m[1] / 1e2:g} m: Shoemaker mean over angles "
                                        f"{m[6]} deg instead of {common} deg")
        nts = sorted({m[7] for m in used})
        if len(nts) > 1:
            out.messages.append(f"{mv[0]} {mv[1] / 1e5:g} km/s: the Eq. 6 fit mixes resolutions: "
                                + ", ".join(f"N_t={m[7]} at R={m[1] / 1e2:g} m" for m in used))
        left = [m for m in means if m[0] == mv and not m[8]]
        if left:
            out.messages.append(f"{mv[0]} {mv[1] / 1e5:g} km/s: {len(left)} Shoemaker mean(s) at other "
                                f"resolutions not in the Eq. 6 fit (e.g. N_t={left[0][7]} at R={left[0][1] / 1e2:g} m)")

    # --- per (material, velocity): Eq. 6, s, ejection (runs at the resolutions in the fit) ---
    mats = results["material"].values.astype(str)
    vels = results["velocity"].values
    radii_all = results["target_radius"].values
    nt_all = results["n_target_particles"].values
    run_in_law = np.zeros(n_all, dtype=bool)
    for mv in laws_keys:
        in_mv = (mats == mv[0]) & (np.abs(vels - mv[1]) <= 1e-6 * mv[1])
        m = [x for x in means if x[0] == mv and x[8]]
        sel_runs = np.zeros(n_all, dtype=bool)
        for x in m:
            sel_runs |= in_mv & (np.abs(radii_all - x[1]) <= 1e-6 * x[1]) & (nt_all == x[7])
        if not sel_runs.any():  # no usable mean at all: every run of (material, velocity)
            sel_runs = in_mv
        run_in_law |= sel_runs
        idx = np.flatnonzero(sel_runs)
        rho = float(np.median(mt[idx] / (4.0 / 3.0 * math.pi * radii_all[idx] ** 3)))
        r = np.array([x[1] for x in m])
        qb = np.array([x[2] for x in m])
        sb = np.array([x[3] for x in m])
        try:
            sl = fit_slope_groups(q_all[idx], f_all[idx], group_of_run[idx])
        except ValueError as exc:
            sl = {"s": math.nan, "s_sigma": math.nan, "n": 0, "rms": math.nan}
            out.messages.append(f"{mv[0]} {mv[1] / 1e5:g} km/s: Eq. 8 slope not fitted ({exc})")
        try:
            pooled = fit_slope(q_all[idx] / qstar_run[idx], f_all[idx])
        except ValueError:
            pooled = {"s": math.nan, "s_sigma": math.nan}
        sl["s_pooled"], sl["s_pooled_sigma"] = pooled["s"], pooled["s_sigma"]
        out.slopes[mv] = sl
        if r.size < 4:
            out.messages.append(f"{mv[0]} {mv[1] / 1e5:g} km/s: only {r.size} radii, Eq. 6 needs >= 4; not fitted")
        else:
            sig = sb if np.all(np.isfinite(sb) & (sb > 0)) else None
            try:
                out.laws[mv] = fit_threshold_law(r, qb, rho=rho, sigma=sig, error_scale=error_scale,
                                                 bootstrap=bootstrap, seed=seed, material=mv[0], velocity=mv[1],
                                                 s=sl["s"] if np.isfinite(sl["s"]) else None,
                                                 progress=progress)
            except OneBranchError as exc:
                out.branches[mv] = (exc.k, exc.k_sigma)
                out.messages.append(f"{mv[0]} {mv[1] / 1e5:g} km/s: Eq. 6 not fitted ({exc})")
            except ValueError as exc:
                out.messages.append(f"{mv[0]} {mv[1] / 1e5:g} km/s: Eq. 6 not fitted ({exc})")
        out.ejection[mv] = fit_ejection_speed(radii_all[idx], f_all[idx],
                                              results["largest_remnant_speed"].values[idx], mt[idx])
        nt_of_r = {x[1]: x[7] for x in m}
        out.ejection[mv]["n_target"] = ("radius", np.array(
            [nt_of_r.get(float(R), int(np.max(nt_all[idx][np.abs(radii_all[idx] - R) <= 1e-6 * R])))
             for R in out.ejection[mv].radius.values], dtype=np.int64),
            {"units": "1", "long_name": "target particles of the runs fitted"})
    out.run_qdstar, out.run_in_law = qstar_run, run_in_law
    out.dataset = _to_dataset(results, out, means, laws_keys, method, f_sigma, runs, f_window)
    return out


def _to_dataset(results, out: CampaignFit, means, laws_keys, method, f_sigma, runs, f_window) -> xr.Dataset:
    th = out.thresholds
    A = _attrs
    in_law = {(m[0], m[1], m[7]) for m in means if m[8]}
    v = {
        "threshold_material": ("threshold", np.array([k[0] for k, _ in th], dtype=object), A("1", "target material")),
        "threshold_velocity": ("threshold", np.array([float(k[1]) for k, _ in th]), A("cm s-1", "impact speed")),
        "threshold_radius": ("threshold", np.array([float(k[2]) for k, _ in th]), A("cm", "target radius R_pb")),
        "threshold_angle": ("threshold", np.array([float(k[3]) for k, _ in th]),
                            A("degree", "impact angle from the surface normal")),
        "q_dstar": ("threshold", np.array([f.q_dstar for _, f in th]),
                    A("erg g-1", "Q_D* of the group: root of the parabola f(Q) = 0.5 (Section 4.1)")),
        "q_dstar_sigma": ("threshold", np.array([f.q_dstar_sigma for _, f in th]),
                          A("erg g-1", "1-sigma error of Q_D* propagated from f_sigma")),
        "q_dstar_model_sigma": ("threshold", np.array([f.q_dstar_model_sigma for _, f in th]),
                                A("erg g-1", "|Q_D*(parabola) - Q_D*(straight line)|")),
        "m_lif_star": ("threshold", np.array([f.m_lif_star for _, f in th]),
                       A("1", "M_lif*/M_pb: parabola of M_lif/M_pb at Q_D* (Section 4.3)")),
        "parabola_a": ("threshold", np.array([f.coeffs[0] for _, f in th]), A("g2 erg-2", "a of f = a Q^2 + b Q + c")),
        "parabola_b": ("threshold", np.array([f.coeffs[1] for _, f in th]), A("g erg-1", "b of f = a Q^2 + b Q + c")),
        "parabola_c": ("threshold", np.array([f.coeffs[2] for _, f in th]), A("1", "c of f = a Q^2 + b Q + c")),
        "bracketed": ("threshold", np.array([int(f.bracketed) for _, f in th], dtype=np.int8),
                      A("1", "1 if the runs bracket f = 0.5")),
        "root_in_range": ("threshold", np.array([int(f.root_in_range) for _, f in th], dtype=np.int8),
                          A("1", "1 if the root lies inside the runs' Q range")),
        "status": ("threshold", np.array([f.status for _, f in th], dtype=object),
                   A("1", "ok or the flags of the parabola fit")),
        "threshold_n_target": ("threshold", np.array([int(k[4]) for k, _ in th], dtype=np.int64),
                               A("1", "target particles (n_target_particles) of the group")),
        "n_runs": ("threshold", np.array([sel[2] for sel in out.selections], dtype=np.int64),
                   A("1", "runs in the group")),
        "n_runs_used": ("threshold", np.array([f.n_runs for _, f in th], dtype=np.int64),
                        A("1", "runs the parabola was fitted to")),
        "selection": ("threshold", np.array([sel[0] for sel in out.selections], dtype=object),
                      A("1", "how the fitted runs were chosen: window, outside_window, nearest "
                             "(qdstar.parabola.select_runs) or all")),
        "runs_used": ("threshold", np.array([sel[3] for sel in out.selections], dtype=object),
                      A("1", "run_id of the fitted runs, space-separated")),
        "threshold_in_law": ("threshold", np.array([int(((k[0], float(k[1])), float(k[2]), int(k[4])) in in_law)
                                                    for k, _ in th], dtype=np.int8),
                             A("1", "1 if the group is at the resolution used in the Eq. 6 fit at its radius")),
    }
    v.update({
        "mean_material": ("mean", np.array([m[0][0] for m in means], dtype=object), A("1", "target material")),
        "mean_velocity": ("mean", np.array([m[0][1] for m in means]), A("cm s-1", "impact speed")),
        "mean_radius": ("mean", np.array([m[1] for m in means]), A("cm", "target radius R_pb")),
        "qbar_dstar": ("mean", np.array([m[2] for m in means]),
                       A("erg g-1", f"Shoemaker-mean threshold Qbar_D* (Eq. 5, method {method})")),
        "qbar_dstar_sigma": ("mean", np.array([m[3] for m in means]), A("erg g-1", "1-sigma error of Qbar_D*")),
        "mbar_lif_star": ("mean", np.array([m[4] for m in means]), A("1", "Shoemaker mean of M_lif*/M_pb")),
        "n_angles": ("mean", np.array([m[5] for m in means], dtype=np.int64), A("1", "angles in the mean")),
        "angles_used": ("mean", np.array([m[6] for m in means], dtype=object), A("degree", "angles in the mean")),
        "mean_n_target": ("mean", np.array([m[7] for m in means], dtype=np.int64),
                          A("1", "target particles (n_target_particles) of the mean's groups")),
        "mean_in_law": ("mean", np.array([int(m[8]) for m in means], dtype=np.int8),
                        A("1", "1 if the mean is in the Eq. 6 fit (finest resolution with the most angles "
                               "at its radius)")),
    })
    lk = [mv for mv in laws_keys]

    def lawvar(fn, units, long_name, dtype=float):
        vals = []
        for mv in lk:
            lf = out.laws.get(mv)
            vals.append(fn(lf, mv) if lf is not None else math.nan)
        return ("law", np.array(vals, dtype=dtype), A(units, long_name))

    u = lambda name: (lambda lf, mv: lf.law.uncertainties[name])  # noqa: E731
    v.update({
        "law_material": ("law", np.array([mv[0] for mv in lk], dtype=object), A("1", "target material")),
        "law_velocity": ("law", np.array([mv[1] for mv in lk]), A("cm s-1", "impact speed")),
        "Q0": lawvar(lambda lf, mv: lf.law.Q0, "erg g-1", "Q0 of Eq. 6 (R in cm)"),
        "Q0_sigma": lawvar(u("Q0"), "erg g-1", "1-sigma error of Q0"),
        "ln_Q0_sigma": lawvar(u("ln_Q0"), "1", "1-sigma error of ln Q0"),
        "B": lawvar(lambda lf, mv: lf.law.B, "erg cm3 g-2", "B of Eq. 6"),
        "B_sigma": lawvar(u("B"), "erg cm3 g-2", "1-sigma error of B"),
        "ln_B_sigma": lawvar(u("ln_B"), "1", "1-sigma error of ln B"),
        "a": lawvar(lambda lf, mv: lf.law.a, "1", "strength exponent a of Eq. 6"),
        "a_sigma": lawvar(u("a"), "1", "1-sigma error of a"),
        "b": lawvar(lambda lf, mv: lf.law.b, "1", "gravity exponent b of Eq. 6"),
        "b_sigma": lawvar(u("b"), "1", "1-sigma error of b"),
        "law_n_target_min": ("law", np.array([min([m[7] for m in means if m[0] == mv and m[8]], default=-1)
                                              for mv in lk], dtype=np.int64),
                             A("1", "smallest n_target_particles among the means in the Eq. 6 fit")),
        "law_n_target_max": ("law", np.array([max([m[7] for m in means if m[0] == mv and m[8]], default=-1)
                                              for mv in lk], dtype=np.int64),
                             A("1", "largest n_target_particles among the means in the Eq. 6 fit")),
        "branch_k": ("law", np.array([out.branches.get(mv, (math.nan, math.nan))[0] for mv in lk]),
                     A("1", "exponent k of one power law Qbar_D* ~ R^k through the means where Eq. 6 is not "
                            "constrained (radii on one side of R_weak; NaN where Eq. 6 is fitted)")),
        "branch_k_sigma": ("law", np.array([out.branches.get(mv, (math.nan, math.nan))[1] for mv in lk]),
                           A("1", "1-sigma error of branch_k")),
        "rho": lawvar(lambda lf, mv: lf.law.rho, "g cm-3", "target density in Eq. 6 (from the runs)"),
        "r_weak": lawvar(lambda lf, mv: lf.r_weak, "cm", "radius of the weakest body, Eq. 7"),
        "r_weak_sigma": lawvar(lambda lf, mv: lf.r_weak_sigma, "cm", "1-sigma error of r_weak"),
        "chi2": lawvar(lambda lf, mv: lf.chi2, "1", "weighted chi-square of the Eq. 6 fit in ln Q"),
        "dof": lawvar(lambda lf, mv: lf.dof, "1", "degrees of freedom of the Eq. 6 fit"),
        "error_scale_factor": lawvar(lambda lf, mv: lf.scale, "1",
                                     "factor s^2 applied to (J^T J)^-1 in the Eq. 6 covariance (1: propagated errors)"),
        "s": ("law", np.array([out.slopes[mv]["s"] for mv in lk]),
              A("1", "slope s of Eq. 8 from per-group line intercepts (qdstar.remnant.fit_slope_groups)")),
        "s_sigma": ("law", np.array([out.slopes[mv]["s_sigma"] for mv in lk]), A("1", "1-sigma error of s")),
        "s_pooled": ("law", np.array([out.slopes[mv].get("s_pooled", math.nan) for mv in lk]),
                     A("1", "slope s of Eq. 8 regressing f on Q/Q_D* of all runs (biased low by noise)")),
        "s_pooled_sigma": ("law", np.array([out.slopes[mv].get("s_pooled_sigma", math.nan) for mv in lk]),
                           A("1", "1-sigma error of s_pooled (ignores the errors of Q_D*)")),
        "u0": ("law", np.array([float(out.ejection[mv]["u0"]) for mv in lk]),
               A("1", "intercept of v_lr/v_esc = u0 + u1 M_lr/M_pb (R_pb >= 1 km)")),
        "u1": ("law", np.array([float(out.ejection[mv]["u1"]) for mv in lk]),
               A("1", "slope of v_lr/v_esc = u0 + u1 M_lr/M_pb (R_pb >= 1 km)")),
    })
    if any(lf.bootstrap is not None for lf in out.laws.values()):
        v["r_weak_sigma_bootstrap"] = lawvar(
            lambda lf, mv: lf.bootstrap["r_weak_std"] if lf.bootstrap else math.nan, "cm",
            "bootstrap 1-sigma error of r_weak")
    cov = np.full((len(lk), 4, 4), math.nan)
    for i, mv in enumerate(lk):
        if mv in out.laws:
            cov[i] = out.laws[mv].cov
    v["covariance"] = (("law", "param", "param2"), cov, A("1", "covariance of (ln Q0, ln B, a, b)"))
    ej = [(mv, e) for mv in lk for e in [out.ejection[mv]]]
    v.update({
        "ejection_material": ("ejection", np.array([mv[0] for mv, e in ej for _ in e.radius.values], dtype=object),
                              A("1", "target material")),
        "ejection_velocity": ("ejection", np.array([mv[1] for mv, e in ej for _ in e.radius.values]),
                              A("cm s-1", "impact speed")),
        "ejection_radius": ("ejection", np.concatenate([e.radius.values for _, e in ej]) if ej else np.zeros(0),
                            A("cm", "target radius R_pb")),
    })
    v["ejection_n_target"] = ("ejection", np.concatenate([e["n_target"].values for _, e in ej]) if ej
                              else np.zeros(0, dtype=np.int64), A("1", "target particles of the runs fitted"))
    for name in ("v0", "v1", "v0_sigma", "v1_sigma"):
        vals = np.concatenate([e[name].values for _, e in ej]) if ej else np.zeros(0)
        v[f"ejection_{name}"] = ("ejection", vals, A("cm s-1", ej[0][1][name].attrs["long_name"] if ej else name))
    coords = {"param": ("param", list(PARAMS), A("1", "fit parameter")),
              "param2": ("param2", list(PARAMS), A("1", "fit parameter"))}
    ds = xr.Dataset(v, coords=coords)
    ds.attrs.update({
        "Conventions": "CF-1.10",
        "title": "Q_D* analysis of an impact campaign (qdstar fit)",
        "references": "Benz & Asphaug (1999), Icarus 142, 5-20",
        "shoemaker_method": method,
        "f_sigma": "estimated" if f_sigma is None else float(f_sigma),
        "run_selection": runs,
        "f_window": [float(f_window[0]), float(f_window[1])],
        "synthetic": results.attrs.get("synthetic", "no"),
        "source_title": results.attrs.get("title", ""),
        "n_runs_input": int(out.n_runs_input),
        "n_runs_excluded": len(out.excluded),
        "n_runs_fitted": int(results.sizes["run"]),
        "excluded_runs": "\n".join(f"run {i} ({rid}): {why}" for i, rid, why in out.excluded),
        "n_runs_remnant_above_target": int(np.sum(results["largest_remnant_mass"].values
                                                  > results["target_mass"].values)),
        "eq6_determination": "; ".join(f"{mv[0]} {mv[1] / 1e5:g} km/s: {out.laws[mv].determination}"
                                       for mv in lk if mv in out.laws),
    })
    return ds


def format_tables(cf: CampaignFit) -> str:
    """Tables III (Eq. 6 fit, s) and IV (R_weak) of the fitted campaign as text (errors 1 sigma)."""
    lines = ["Table III (fitted): Qbar_D* = Q0 (R/cm)^a + B rho (R/cm)^b   [1-sigma errors]",
             f"{'material':<8} {'v(km/s)':>7} {'Q0 (erg/g)':>22} {'B (erg cm3/g2)':>20} "
             f"{'a':>15} {'b':>15} {'s':>13}"]
    for mv, lf in cf.laws.items():
        L, U = lf.law, lf.law.uncertainties
        sl = cf.slopes.get(mv, {})
        lines.append(f"{mv[0]:<8} {mv[1] / 1e5:>7.3g} {L.Q0:>10.3e} +- {U['Q0']:<8.2e} {L.B:>8.3g} +- {U['B']:<8.2g} "
                     f"{L.a:>6.3f} +- {U['a']:<5.3f} {L.b:>6.3f} +- {U['b']:<5.3f} "
                     f"{sl.get('s', math.nan):>5.3f} +- {sl.get('s_sigma', math.nan):<5.3f}")
    for mv, (k, k_sig) in cf.branches.items():
        lines.append(f"{mv[0]:<8} {mv[1] / 1e5:>7.3g}   one branch only (radii on one side of R_weak): "
                     f"Qbar_D* ~ R^k, k = {k:.3f} +- {k_sig:.3f}")
    if not cf.laws and not cf.branches:
        lines.append("(no law fitted: the warnings above say why)")
    for mv, lf in cf.laws.items():
        if lf.scale == 1.0:
            basis = "propagated errors (s^2 = 1)"
        elif np.isfinite(lf.scale):
            basis = f"errors scaled by s^2 = {lf.scale:.3g} ({lf.error_scale})"
        else:
            basis = "no errors (no scatter to scale by and no propagated errors)"
        lines.append(f"  {mv[0]} {mv[1] / 1e5:g} km/s: Eq. 6 fit {lf.determination}, chi^2 = {lf.chi2:.3g}, {basis}")
    lines.append("")
    lines.append("Table IV (fitted): radius of the weakest body, Eq. 7")
    lines.append(f"{'material':<8} {'v(km/s)':>7} {'R_weak (m)':>20} {'rho (g/cm3)':>12}")
    if not cf.laws:
        lines.append("(none: it needs a fitted Eq. 6)")
    for mv, lf in cf.laws.items():
        lines.append(f"{mv[0]:<8} {mv[1] / 1e5:>7.3g} {lf.r_weak / 100:>9.1f} +- {lf.r_weak_sigma / 100:<7.1f} "
                     f"{lf.law.rho:>12.3f}")
    return "\n".join(lines)
