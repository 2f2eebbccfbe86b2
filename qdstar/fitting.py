"""Fit of Eq. 6 to the Shoemaker-mean threshold vs radius, with uncertainties.

Model (Benz & Asphaug 1999, Eq. 6; R in cm, rho in g/cm^3, Q in erg/g):

    Qbar_D*(R) = Q0 R^a + B rho R^b.

The paper fitted "by eye".  Here the fit is weighted least squares in ln Q (the scatter of
thresholds is multiplicative) on the parameters theta = (ln Q0, ln B, a, b), which keeps Q0 and
B positive:

    minimise  sum_i [(ln Qbar_i - ln model(R_i; theta)) / sigma_i]^2,

with sigma_i the 1-sigma error of ln Qbar_i (= sigma(Qbar_i) / Qbar_i), or 1 when not given.
scipy.optimize.least_squares (Levenberg-Marquardt) refines the best start of a small grid over
(a, b) (for each (a, b) the amplitudes follow from a linear non-negative least-squares problem), so
no published law is needed as a start.

Uncertainties.  ``cov(theta) = s^2 (J^T J)^-1`` with J the Jacobian of the weighted residuals at
the optimum.  The scale s^2 (``error_scale``):

``"chi2"``      s^2 = chi^2 / (n - 4): only the relative weights matter, the scale comes from the
               scatter (curve_fit's absolute_sigma=False).  With n = 8 radii as in the paper there
               are only 4 degrees of freedom, so the scale is itself uncertain: a +-k sigma
               interval covers the truth with the Student-t probability of 4 degrees of freedom
               (k = 1: 63 %, 2: 88 %, 3: 96 %), and a chance small chi^2 gives too small errors.
``"absolute"``  s^2 = 1: the sigma_i are trusted (Gaussian coverage if they are right).
``"max"``       s^2 = max(1, chi^2 / (n - 4)) (Birge-ratio inflation): never smaller than the
               propagated errors, inflated when the data scatter more.  Default when ``sigma`` is
               given; without ``sigma`` (unit weights) "chi2" is used.
Exactly determined fits (n = 4 radii, 0 degrees of freedom: the curve passes through every
point, chi^2 = 0) have no scatter to scale by.  With ``sigma`` given, "max" and "absolute" then
report the propagated errors (s^2 = 1): for a square Jacobian (J^T J)^-1 = J^-1 J^-T, so cov(theta)
is exactly the linear propagation of the input errors through the solution theta(ln Qbar).
"chi2" and unit weights carry no error information at 0 degrees of freedom: NaN, with a warning.
Errors of Q0 and B are reported both in ln (``*_sigma_ln``, what is fitted) and linear
(delta method, sigma(Q0) = Q0 sigma(ln Q0)).  Optionally a residual bootstrap (``bootstrap=N``):
leverage-corrected standardised residuals are resampled with replacement, added to the fitted
curve and refitted N times; its standard deviations are reported alongside.

Identification.  Eq. 6 is fitted only when the data show both branches: a < 0 < b, the fitted
curve falls at >= 2 of the radii and rises at >= 2, and each exponent's error is finite and below
its value.  Otherwise (radii on one side of R_weak only) :class:`OneBranchError` (a ValueError)
gives the slope k of the single power law Q ~ R^k that fits them instead.

R_weak (Eq. 7) is a function of theta:
    ln R_weak = (ln B + ln rho + ln b - ln(-a) - ln Q0) / (a - b),
and its error follows by linear propagation with the analytic gradient (and from the bootstrap).
"""
from __future__ import annotations

import math
import sys
import warnings
from dataclasses import dataclass, field

import numpy as np
import xarray as xr
from scipy.optimize import least_squares, nnls

from .laws import ThresholdLaw

__all__ = ["LawFit", "OneBranchError", "fit_threshold_law", "fit_power_law", "r_weak_gradient", "PARAMS",
           "ERROR_SCALES"]

PARAMS = ("ln_Q0", "ln_B", "a", "b")


def _model_ln(theta, lnr, rho):
    lq0, lb, a, b = theta
    s1 = np.exp(lq0 + a * lnr)
    s2 = np.exp(lb + b * lnr) * rho
    return np.log(s1 + s2), s1, s2


def _jac(theta, lnr, rho, sig):
    _, s1, s2 = _model_ln(theta, lnr, rho)
    S = s1 + s2
    J = np.column_stack([s1 / S, s2 / S, s1 * lnr / S, s2 * lnr / S])
    return -J / sig[:, None]


def _start(lnr, lny, rho, sig):
    """Best (ln Q0, ln B, a, b) over a grid in (a, b), amplitudes by NNLS on relative residuals."""
    y = np.exp(lny)
    best, best_cost = None, np.inf
    for a in np.linspace(-1.0, -0.05, 20):
        for b in np.linspace(0.5, 2.5, 21):
            M = np.column_stack([np.exp(a * lnr), rho * np.exp(b * lnr)]) / (y * sig)[:, None]
            amp, _ = nnls(M, 1.0 / sig)
            if np.any(amp <= 0):
                continue
            th = np.array([math.log(amp[0]), math.log(amp[1]), a, b])
            cost = float(np.sum(((lny - _model_ln(th, lnr, rho)[0]) / sig) ** 2))
            if cost < best_cost:
                best, best_cost = th, cost
    if best is None:
        raise ValueError("Eq. 6 fit: no start with positive Q0 and B found; the data do not show "
                         "a strength and a gravity branch")
    return best


def _solve(lnr, lny, rho, sig, theta0):
    res = least_squares(lambda th: (lny - _model_ln(th, lnr, rho)[0]) / sig, theta0,
                        jac=lambda th: _jac(th, lnr, rho, sig), method="lm",
                        xtol=1e-14, ftol=1e-14, gtol=1e-14, max_nfev=20000)
    return res


def fit_power_law(radius, qbar, sigma_ln=None) -> tuple[float, float, float]:
    """One power law Q = exp(c) R^k through thresholds ``qbar`` (erg/g) at ``radius`` (cm): weighted
    least squares in ln Q (weights 1/sigma_ln^2, sigma_ln the 1-sigma errors of ln qbar; 1 if None).
    Returns (k, sigma_k, c); sigma_k is scaled by chi^2/dof when there is a degree of freedom, and
    NaN with two radii.  What Eq. 6 reduces to on one side of R_weak (the branch's exponent)."""
    r = np.asarray(radius, dtype=float)
    y = np.asarray(qbar, dtype=float)
    if r.ndim != 1 or r.shape != y.shape or np.unique(r).size < 2:
        raise ValueError(f"radius={r.tolist()} and qbar need >= 2 distinct radii, one threshold each")
    if not (np.all(np.isfinite(r) & (r > 0)) and np.all(np.isfinite(y) & (y > 0))):
        raise ValueError(f"radius={r.tolist()} and qbar={y.tolist()} must be positive and finite")
    sig = np.ones_like(y) if sigma_ln is None else np.asarray(sigma_ln, dtype=float)
    lnr, lny = np.log(r), np.log(y)
    w = 1.0 / sig**2
    A = np.column_stack([np.ones_like(lnr), lnr])
    cov = np.linalg.inv(A.T @ (A * w[:, None]))
    c, k = cov @ (A.T @ (w * lny))
    dof = lnr.size - 2
    chi2 = float(np.sum(w * (lny - c - k * lnr) ** 2))
    k_sig = math.sqrt(cov[1, 1] * chi2 / dof) if dof > 0 else math.nan
    return float(k), k_sig, float(c)


class OneBranchError(ValueError):
    """Eq. 6 is not constrained: the thresholds lie on one side of R_weak.  ``k`` and ``k_sigma`` are
    the exponent of one power law Q ~ R^k through them and its 1-sigma error (:func:`fit_power_law`)."""

    def __init__(self, message: str, k: float, k_sigma: float):
        super().__init__(message)
        self.k, self.k_sigma = k, k_sigma


def _check_two_branches(theta, jtj_inv, r, y, sig, rho):
    """Refuse a fit that is not a falling strength branch plus a rising gravity branch.

    Eq. 6 is identified only if a < 0 < b, the fitted curve falls at two or more of the radii and
    rises at two or more (each power law has two parameters; radii on both sides of the minimum,
    R_weak), and (J^T J)^-1 gives each exponent a finite error smaller than its value (the propagated
    errors of the given sigma, unscaled; without sigma those of an error of 1 in ln Q, which is
    conservative: the reported errors are scaled by the scatter).  Otherwise a
    single power law fits the data, and one term's coefficient and exponent are set by a small
    correction to the other (a step at the last radius, or an exponent of 30) with errors that are
    not finite or exceed the value.  The message gives that power law's slope.
    """
    _, s1, s2 = _model_ln(theta, np.log(r), rho)
    a, b = theta[2], theta[3]
    slope = (a * s1 + b * s2) / (s1 + s2)         # d ln Q / d ln R of the fitted curve
    n_fall, n_rise = int(np.sum(slope < 0)), int(np.sum(slope > 0))
    var = np.diag(jtj_inv)
    determined = bool(np.all(np.isfinite(var) & (var > 0)) and var[2] < a * a and var[3] < b * b)
    if a < 0.0 < b and n_fall >= 2 and n_rise >= 2 and determined:
        return
    k, k_sig, _ = fit_power_law(r, y, sig)
    side = ("rise" if k > 0 else "fall") if abs(k) > 2.0 * k_sig else "neither rise nor fall clearly"
    raise OneBranchError(
        f"Eq. 6 is not constrained by the thresholds at radius={np.round(r, 3).tolist()} cm: the best fit "
        f"(a = {a:.3g}, b = {b:.3g}; falling at {n_fall} radii, rising at {n_rise}"
        f"{'' if determined else ', an exponent not determined'}) is not a falling strength branch plus a "
        "rising gravity branch, each at >= 2 radii. "
        f"One power law Q ~ R^k fits them with k = {k:.3f} +- {k_sig:.3f} (they {side} with R); "
        "radii on both sides of the minimum are needed", k, k_sig)


def r_weak_gradient(theta, rho):
    """ln R_weak (Eq. 7) and its gradient with respect to theta = (ln Q0, ln B, a, b)."""
    lq0, lb, a, b = theta
    if not (a < 0 < b):
        return math.nan, np.full(4, math.nan)
    N = lb + math.log(rho) + math.log(b) - math.log(-a) - lq0
    D = a - b
    g = np.array([-1.0 / D, 1.0 / D, (-1.0 / a) / D - N / D**2, (1.0 / b) / D + N / D**2])
    return N / D, g


@dataclass
class LawFit:
    """Result of :func:`fit_threshold_law` (CGS).

    law : the fitted :class:`ThresholdLaw`, ``uncertainties`` holding 1-sigma errors of
        Q0, B, a, b (linear), ln_Q0, ln_B and r_weak (cm).
    theta, cov : best (ln Q0, ln B, a, b) and its 4x4 covariance.
    r_weak, r_weak_sigma : Eq. 7 radius (cm) and its propagated 1-sigma error.
    chi2, dof, scale : weighted chi^2, n - 4, and the factor s^2 applied to (J^T J)^-1.
    determination : "exactly determined (0 degrees of freedom)" or "N degrees of freedom".
    radius, qbar, sigma_ln : the data fitted (cm, erg/g, dimensionless).
    bootstrap : None or dict with "theta" (N x 4) and "r_weak" (N) samples and their std.
    """

    law: ThresholdLaw
    theta: np.ndarray
    cov: np.ndarray
    r_weak: float
    r_weak_sigma: float
    chi2: float
    dof: int
    scale: float
    radius: np.ndarray
    qbar: np.ndarray
    sigma_ln: np.ndarray
    error_scale: str
    bootstrap: dict | None = field(default=None)

    @property
    def determination(self) -> str:
        """The fit's degrees of freedom in words (printed by ``qdstar fit``, FIT attribute)."""
        return "exactly determined (0 degrees of freedom)" if self.dof == 0 else f"{self.dof} degrees of freedom"

    def sigma(self, name: str) -> float:
        """1-sigma error of ``name`` in Q0, B, a, b, ln_Q0, ln_B, r_weak."""
        return float(self.law.uncertainties[name])

    def to_dataset(self) -> xr.Dataset:
        """The fit as an xarray Dataset (scalars and a ``param`` x ``param2`` covariance)."""
        u = self.law.uncertainties
        L = self.law
        v = {}

        def put(name, val, units, long_name):
            v[name] = ((), float(val), {"units": units, "long_name": long_name})

        put("Q0", L.Q0, "erg g-1", "strength coefficient Q0 of Eq. 6 (R in cm)")
        put("Q0_sigma", u["Q0"], "erg g-1", "1-sigma error of Q0 (delta method)")
        put("ln_Q0_sigma", u["ln_Q0"], "1", "1-sigma error of ln Q0")
        put("B", L.B, "erg cm3 g-2", "gravity coefficient B of Eq. 6")
        put("B_sigma", u["B"], "erg cm3 g-2", "1-sigma error of B (delta method)")
        put("ln_B_sigma", u["ln_B"], "1", "1-sigma error of ln B")
        put("a", L.a, "1", "strength exponent a of Eq. 6")
        put("a_sigma", u["a"], "1", "1-sigma error of a")
        put("b", L.b, "1", "gravity exponent b of Eq. 6")
        put("b_sigma", u["b"], "1", "1-sigma error of b")
        put("rho", L.rho, "g cm-3", "target density used in Eq. 6")
        put("r_weak", self.r_weak, "cm", "radius of the weakest body, Eq. 7")
        put("r_weak_sigma", self.r_weak_sigma, "cm", "1-sigma error of r_weak (linear propagation)")
        put("q_weak", L.qdstar(self.r_weak) if np.isfinite(self.r_weak) else math.nan, "erg g-1",
            "Qbar_D* at r_weak")
        put("chi2", self.chi2, "1", "weighted chi-square of the fit in ln Q")
        put("dof", self.dof, "1", "degrees of freedom (radii - 4)")
        put("r_min", L.r_min, "cm", "smallest fitted radius")
        put("r_max", L.r_max, "cm", "largest fitted radius")
        if self.bootstrap is not None:
            bs = self.bootstrap
            for i, p in enumerate(PARAMS):
                put(f"{p}_sigma_bootstrap", bs["theta_std"][i], "1", f"bootstrap 1-sigma error of {p}")
            put("r_weak_sigma_bootstrap", bs["r_weak_std"], "cm", "bootstrap 1-sigma error of r_weak")
        v["covariance"] = (("param", "param2"), self.cov,
                           {"units": "1", "long_name": "covariance of (ln Q0, ln B, a, b)"})
        ds = xr.Dataset(v, coords={"param": ("param", list(PARAMS), {"units": "1", "long_name": "fit parameter"}),
                                   "param2": ("param2", list(PARAMS), {"units": "1", "long_name": "fit parameter"})})
        ds.attrs.update({"model": "Qbar_D* = Q0 R^a + B rho R^b (Benz & Asphaug 1999, Eq. 6)",
                         "fit": "weighted least squares in ln Q",
                         "error_scale": self.error_scale,
                         "determination": self.determination,
                         "material": L.material,
                         "velocity_cm_s": float(L.velocity) if L.velocity is not None else math.nan})
        return ds


ERROR_SCALES = ("max", "chi2", "absolute")


def fit_threshold_law(radius, qbar, *, rho: float, sigma=None, sigma_is_ln: bool = False,
                      error_scale: str | None = None, bootstrap: int = 0, seed: int = 0,
                      material: str = "", velocity: float | None = None, s: float | None = None,
                      citation: str = "fit of Eq. 6 by qdstar.fitting", progress: bool = False) -> LawFit:
    """Fit Eq. 6 to Shoemaker-mean thresholds ``qbar`` (erg/g) at radii ``radius`` (cm).

    Parameters
    ----------
    rho : target density, g/cm^3 (enters the gravity term, Eq. 6).
    sigma : optional 1-sigma errors of ``qbar`` (erg/g), or of ln qbar if ``sigma_is_ln``.
    error_scale : "max", "chi2" or "absolute" (module docstring); default "max" with ``sigma``,
        "chi2" without.
    bootstrap : number of residual-bootstrap refits (0: none).
    seed : seed of the bootstrap's random generator.
    material, velocity (cm/s), s : labels copied into the returned law.
    progress : a progress bar of the bootstrap refits on stderr.
    """
    r = np.asarray(radius, dtype=float)
    y = np.asarray(qbar, dtype=float)
    if r.ndim != 1 or r.shape != y.shape:
        raise ValueError(f"radius and qbar must be 1-D of equal length, got {r.shape} and {y.shape}")
    if r.size < 4:
        raise ValueError(f"Eq. 6 has 4 parameters: need at least 4 radii, got {r.size}")
    if not np.all(np.isfinite(r)) or np.any(r <= 0):
        raise ValueError(f"radius={r.tolist()} must be positive and finite (cm)")
    if not np.all(np.isfinite(y)) or np.any(y <= 0):
        raise ValueError(f"qbar={y.tolist()} must be positive and finite (erg/g)")
    if not (np.isfinite(rho) and rho > 0):
        raise ValueError(f"rho={rho!r} must be a positive density (g/cm^3)")
    if np.unique(r).size < 4:
        raise ValueError(f"radius={r.tolist()} needs at least 4 distinct values")
    if bootstrap < 0:
        raise ValueError(f"bootstrap={bootstrap} must be >= 0")
    if error_scale is None:
        error_scale = "chi2" if sigma is None else "max"
    if error_scale not in ERROR_SCALES:
        raise ValueError(f"error_scale={error_scale!r} is unknown; allowed: {', '.join(ERROR_SCALES)}")
    if sigma is None:
        sig = np.ones_like(y)
    else:
        sig = np.asarray(sigma, dtype=float)
        if sig.shape != y.shape or not np.all(np.isfinite(sig)) or np.any(sig <= 0):
            raise ValueError(f"sigma={np.asarray(sigma).tolist()} must be positive finite, one per radius")
        if not sigma_is_ln:
            sig = sig / y
    order = np.argsort(r)
    r, y, sig = r[order], y[order], sig[order]
    lnr, lny = np.log(r), np.log(y)

    res = _solve(lnr, lny, rho, sig, _start(lnr, lny, rho, sig))
    theta = res.x
    if not (np.all(np.isfinite(theta)) and abs(theta[0]) < 700.0 and abs(theta[1]) < 700.0):
        # exp() of the coefficients would overflow: one of the two terms is not constrained, as when
        # the best fit is one branch (_check_two_branches), and the same power law is what they give
        k, k_sig, _ = fit_power_law(r, y, sig)
        raise OneBranchError(
            f"Eq. 6 is not constrained: the fit ran away (ln Q0 = {theta[0]:.3g}, ln B = {theta[1]:.3g}, "
            f"a = {theta[2]:.3g}, b = {theta[3]:.3g}) on the thresholds at radius={np.round(r, 3).tolist()} cm. "
            f"One power law Q ~ R^k fits them with k = {k:.3f} +- {k_sig:.3f}; "
            "radii on both sides of the minimum are needed", k, k_sig)
    n = r.size
    dof = n - 4
    chi2 = float(np.sum(res.fun**2))
    J = res.jac
    try:
        jtj_inv = np.linalg.inv(J.T @ J)
    except np.linalg.LinAlgError:
        jtj_inv = np.full((4, 4), math.nan)
    _check_two_branches(theta, jtj_inv, r, y, sig, rho)
    if error_scale == "absolute":
        scale = 1.0
    elif dof > 0:
        scale = chi2 / dof if error_scale == "chi2" else max(1.0, chi2 / dof)
    elif error_scale == "max" and sigma is not None:
        scale = 1.0  # exactly determined: no scatter to inflate by, the propagated errors stand
    else:
        scale = math.nan
        warnings.warn(f"Eq. 6 fit with 4 radii is exactly determined (0 degrees of freedom): error_scale="
                      f"{error_scale!r}{'' if sigma is not None else ' without sigma'} gives no uncertainties "
                      "(NaN); give sigma and error_scale 'max' or 'absolute' for the propagated errors",
                      RuntimeWarning, stacklevel=2)
    cov = jtj_inv * scale
    perr = np.sqrt(np.abs(np.diag(cov)))
    lq0, lb, a, b = theta
    Q0, B = math.exp(lq0), math.exp(lb)
    ln_rw, g = r_weak_gradient(theta, rho)
    r_w = math.exp(ln_rw) if np.isfinite(ln_rw) else math.nan
    r_w_sig = r_w * math.sqrt(max(float(g @ cov @ g), 0.0)) if np.isfinite(ln_rw) else math.nan

    boot = None
    if bootstrap:
        rng = np.random.default_rng(seed)
        W = -J  # d(model/sig)/dtheta
        H = W @ jtj_inv @ W.T
        lev = np.clip(np.diag(H), 0, 0.9999)
        e = res.fun / np.sqrt(1 - lev)
        e = e - e.mean()
        fit_ln = _model_ln(theta, lnr, rho)[0]
        th_s, rw_s = np.empty((bootstrap, 4)), np.empty(bootstrap)
        from tqdm import tqdm

        label = f"bootstrap {material} {velocity / 1e5:g} km/s" if velocity else "bootstrap"
        for k in tqdm(range(bootstrap), desc=label, unit="fit", disable=not progress, leave=False,
                      file=sys.stderr, dynamic_ncols=True):
            lny_b = fit_ln + sig * rng.choice(e, size=n, replace=True)
            rb = _solve(lnr, lny_b, rho, sig, theta)
            th_s[k] = rb.x
            lrw, _ = r_weak_gradient(rb.x, rho)
            rw_s[k] = math.exp(lrw) if np.isfinite(lrw) else math.nan
        boot = {"theta": th_s, "r_weak": rw_s, "theta_std": th_s.std(axis=0, ddof=1),
                "r_weak_std": float(np.nanstd(rw_s, ddof=1))}

    unc = {"ln_Q0": perr[0], "ln_B": perr[1], "a": perr[2], "b": perr[3],
           "Q0": Q0 * perr[0], "B": B * perr[1], "r_weak": r_w_sig}
    law = ThresholdLaw(Q0=Q0, B=B, a=float(a), b=float(b), rho=float(rho), material=material,
                       velocity=velocity, r_min=float(r[0]), r_max=float(r[-1]), citation=citation,
                       s=s, uncertainties=unc)
    return LawFit(law=law, theta=theta, cov=cov, r_weak=r_w, r_weak_sigma=r_w_sig, chi2=chi2,
                  dof=dof, scale=scale, radius=r, qbar=y, sigma_ln=sig,
                  error_scale=error_scale, bootstrap=boot)
