"""Eq. 6 fit in ln Q: exact recovery without noise, uncertainties, R_weak propagation."""
import math

import numpy as np
import pytest

from qdstar.fitting import fit_threshold_law, r_weak_gradient
from qdstar.laws import published_law
from qdstar.synthetic import PAPER_RADII

R = np.array(PAPER_RADII)


@pytest.mark.parametrize("mat,vel", [("basalt", "3km/s"), ("basalt", "5km/s"), ("ice", "3km/s"), ("ice", "0.5km/s")])
def test_noise_free_recovery(mat, vel):
    law = published_law(mat, vel)
    fit = fit_threshold_law(R, law.qdstar(R), rho=law.rho)
    assert fit.law.Q0 == pytest.approx(law.Q0, rel=1e-6)
    assert fit.law.B == pytest.approx(law.B, rel=1e-6)
    assert fit.law.a == pytest.approx(law.a, abs=1e-7)
    assert fit.law.b == pytest.approx(law.b, abs=1e-7)
    assert fit.r_weak == pytest.approx(law.r_weak(), rel=1e-6)
    assert fit.chi2 < 1e-16


def test_r_weak_gradient_matches_finite_difference():
    law = published_law("basalt", "3km/s")
    th = np.array([math.log(law.Q0), math.log(law.B), law.a, law.b])
    ln_rw, g = r_weak_gradient(th, law.rho)
    assert math.exp(ln_rw) == pytest.approx(law.r_weak(), rel=1e-12)
    for i in range(4):
        h = np.zeros(4)
        h[i] = 1e-6
        fd = (r_weak_gradient(th + h, law.rho)[0] - r_weak_gradient(th - h, law.rho)[0]) / 2e-6
        assert g[i] == pytest.approx(fd, rel=1e-6)


def test_noisy_fit_within_reported_errors_and_bootstrap():
    law = published_law("basalt", "3km/s")
    rng = np.random.default_rng(7)
    radii = np.logspace(np.log10(3), 7, 16)
    sig = 0.05
    y = law.qdstar(radii) * np.exp(sig * rng.standard_normal(radii.size))
    fit = fit_threshold_law(radii, y, rho=law.rho, sigma=np.full(radii.size, sig), sigma_is_ln=True,
                            error_scale="absolute", bootstrap=200, seed=3)
    U = fit.law.uncertainties
    # 16 radii, known Gaussian errors: 3-sigma (99.7 %) bounds on each parameter
    assert abs(math.log(fit.law.Q0 / law.Q0)) < 3 * U["ln_Q0"]
    assert abs(math.log(fit.law.B / law.B)) < 3 * U["ln_B"]
    assert abs(fit.law.a - law.a) < 3 * U["a"]
    assert abs(fit.law.b - law.b) < 3 * U["b"]
    assert abs(fit.r_weak - law.r_weak()) < 3 * fit.r_weak_sigma
    # the residual bootstrap and the covariance agree to within a factor 1.5 on every parameter
    ratio = fit.bootstrap["theta_std"] / np.sqrt(np.diag(fit.cov))
    assert np.all((ratio > 1 / 1.5) & (ratio < 1.5))
    assert 1 / 1.5 < fit.bootstrap["r_weak_std"] / fit.r_weak_sigma < 1.5
    ds = fit.to_dataset()
    for v in ds.variables:
        assert "units" in ds[v].attrs and "long_name" in ds[v].attrs, v


def test_error_scales():
    law = published_law("ice", "3km/s")
    rng = np.random.default_rng(0)
    y = law.qdstar(R) * np.exp(0.05 * rng.standard_normal(R.size))
    s = np.full(R.size, 0.05)
    f_abs = fit_threshold_law(R, y, rho=law.rho, sigma=s, sigma_is_ln=True, error_scale="absolute")
    f_chi = fit_threshold_law(R, y, rho=law.rho, sigma=s, sigma_is_ln=True, error_scale="chi2")
    f_max = fit_threshold_law(R, y, rho=law.rho, sigma=s, sigma_is_ln=True)
    assert f_abs.scale == 1.0
    assert f_chi.scale == pytest.approx(f_chi.chi2 / 4)
    assert f_max.scale == pytest.approx(max(1.0, f_chi.chi2 / 4))
    np.testing.assert_allclose(f_chi.cov, f_abs.cov * f_chi.scale, rtol=1e-10)


@pytest.mark.parametrize("kw,match", [
    ({"radius": [1, 2, 3], "qbar": [1, 2, 3]}, "at least 4 radii"),
    ({"radius": [1, -2, 3, 4], "qbar": [1, 2, 3, 4]}, "radius="),
    ({"radius": [1, 2, 3, 4], "qbar": [1, 2, np.nan, 4]}, "qbar="),
    ({"radius": [1, 2, 3, 4], "qbar": [1, 2, 3, 4], "error_scale": "foo"}, "error_scale='foo'"),
])
def test_bad_input(kw, match):
    kw.setdefault("rho", 2.7)
    with pytest.raises(ValueError, match=match):
        fit_threshold_law(**kw)


def test_unconstrained_strength_term_is_a_clear_error():
    """Only one strength-regime radius (3 cm) and a low value at 1 km: the least-squares solution
    sends ln Q0 -> +inf, a -> -inf (the strength term becomes a step at 3 cm).  That must be a
    ValueError naming the radii, not an OverflowError from exp(); like a one-branch fit it is a
    OneBranchError with the slope of one power law through the points.  The values are one draw of
    Table III's basalt 3 km/s law x exp(0.4 N(0,1)) (seed 0, 14th draw); rounded to 4 digits
    the same data happen to converge, so they are given in full."""
    from qdstar.fitting import OneBranchError, fit_power_law

    r = np.array([3.0, 1e5, 3e5, 3e6, 1e7])
    q = np.array([20789468.370525833, 10458712.948569447, 39105774.02272187, 672194983.9522468, 1110985892.833677])
    with pytest.raises(OneBranchError, match="not constrained: the fit ran away.*radius=") as exc:
        fit_threshold_law(r, q, rho=2.7)
    k, k_sig, _ = fit_power_law(r, q, None)
    assert exc.value.k == pytest.approx(k) and exc.value.k_sigma == pytest.approx(k_sig) and exc.value.k_sigma > 0


@pytest.mark.parametrize("radii,side", [((1e5, 3e5, 1e6, 3e6, 1e7), "rise"), ((3.0, 30.0, 300.0, 3e3, 1e4), "fall")])
def test_one_branch_only_is_refused_with_its_power_law(radii, side):
    """Radii on one side of the minimum only: Table III's basalt 3 km/s law at 1-100 km (gravity side)
    or at 3 cm-100 m (strength side), x exp(0.15 N(0,1)).  Eq. 6 is then not identified (one power law
    fits; a free fit drifts to a > 0 or to a term that is nowhere half the model, with non-finite
    errors).  It must be a ValueError that says so and gives that power law's slope, which for the
    gravity side is close to Table III's b and for the strength side close to its a."""
    law = published_law("basalt", "3km/s")
    r = np.array(radii)
    q = law.qdstar(r) * np.exp(0.15 * np.random.default_rng(3).standard_normal(r.size))
    with pytest.raises(ValueError, match=f"not constrained.*they {side} with R") as exc:
        fit_threshold_law(r, q, rho=law.rho, sigma=0.15 * q)
    from qdstar.fitting import OneBranchError, fit_power_law

    assert isinstance(exc.value, OneBranchError)
    assert f"k = {exc.value.k:.3f} +- {exc.value.k_sigma:.3f}" in str(exc.value)
    assert exc.value.k == pytest.approx(fit_power_law(r, q, np.full(r.size, 0.15))[0], abs=1e-12)
    assert exc.value.k == pytest.approx(law.b if side == "rise" else law.a, abs=0.25)


def test_both_branches_pass_the_identification_check():
    """The control: the same noise on all eight of the paper's radii gives a finite fit and errors."""
    law = published_law("basalt", "3km/s")
    q = law.qdstar(R) * np.exp(0.15 * np.random.default_rng(3).standard_normal(R.size))
    fit = fit_threshold_law(R, q, rho=law.rho, sigma=0.15 * q)
    assert fit.law.a < 0 < fit.law.b
    assert np.all(np.isfinite(np.diag(fit.cov)))


def test_exactly_determined_fit_reports_the_propagated_errors():
    """Four radii, four parameters: chi^2 = 0 and no scatter, but the input errors are known.

    The reported covariance must be the linear propagation of those errors through the solution
    theta(ln Qbar): checked against central finite differences of refits, cov = D diag(sigma^2) D^T
    with D_ij = d theta_i / d ln Qbar_j, and likewise for R_weak (Eq. 7)."""
    law = published_law("basalt", "3km/s")
    r = np.array([3.0, 300.0, 1e6, 1e7])                  # two radii on each side of R_weak (120 m)
    sig_ln = np.array([0.05, 0.08, 0.10, 0.06])           # known 1-sigma errors of ln Qbar
    lny = np.log(law.qdstar(r)) + np.array([0.03, -0.05, 0.04, -0.02])   # not exactly on the law

    def refit(ln_q):
        return fit_threshold_law(r, np.exp(ln_q), rho=law.rho, sigma=sig_ln, sigma_is_ln=True)

    fit = refit(lny)
    assert fit.dof == 0 and fit.chi2 < 1e-20
    assert fit.scale == 1.0 and fit.error_scale == "max"
    assert fit.determination == "exactly determined (0 degrees of freedom)"
    assert fit.to_dataset().attrs["determination"] == "exactly determined (0 degrees of freedom)"
    h = 1e-6
    D = np.empty((4, 4))
    drw = np.empty(4)
    for j in range(4):
        e = np.zeros(4)
        e[j] = h
        hi, lo = refit(lny + e), refit(lny - e)
        D[:, j] = (hi.theta - lo.theta) / (2 * h)
        drw[j] = (hi.r_weak - lo.r_weak) / (2 * h)
    cov_fd = D @ np.diag(sig_ln**2) @ D.T
    np.testing.assert_allclose(fit.cov, cov_fd, rtol=1e-5, atol=1e-9 * np.abs(cov_fd).max())
    U = fit.law.uncertainties
    for i, name in enumerate(("ln_Q0", "ln_B", "a", "b")):
        assert U[name] == pytest.approx(math.sqrt(cov_fd[i, i]), rel=1e-5)
    assert U["Q0"] == pytest.approx(fit.law.Q0 * math.sqrt(cov_fd[0, 0]), rel=1e-5)
    assert U["B"] == pytest.approx(fit.law.B * math.sqrt(cov_fd[1, 1]), rel=1e-5)
    assert fit.r_weak_sigma == pytest.approx(math.sqrt(float(drw**2 @ sig_ln**2)), rel=1e-5)
    assert all(np.isfinite(float(U[k])) and U[k] > 0 for k in ("Q0", "B", "a", "b", "r_weak"))
    # "absolute" gives the same; "chi2" and unit weights have nothing to scale by: NaN, with a warning
    ab = fit_threshold_law(r, np.exp(lny), rho=law.rho, sigma=sig_ln, sigma_is_ln=True, error_scale="absolute")
    np.testing.assert_allclose(ab.cov, fit.cov, rtol=1e-12)
    for kw in ({"sigma": sig_ln, "sigma_is_ln": True, "error_scale": "chi2"}, {}):
        with pytest.warns(RuntimeWarning, match="exactly determined"):
            nf = fit_threshold_law(r, np.exp(lny), rho=law.rho, **kw)
        assert np.isnan(nf.scale) and np.isnan(nf.law.uncertainties["a"])


def test_bootstrap_progress_bar_counts_the_refits_and_changes_nothing(capsys):
    law = published_law("basalt", "3km/s")
    radii = np.logspace(np.log10(3), 7, 10)
    y = law.qdstar(radii) * np.exp(0.05 * np.random.default_rng(2).standard_normal(radii.size))
    kw = dict(rho=law.rho, sigma=np.full(radii.size, 0.05), sigma_is_ln=True, bootstrap=30, seed=5,
              material="basalt", velocity=3e5)
    quiet = fit_threshold_law(radii, y, **kw)
    assert capsys.readouterr().err == ""
    shown = fit_threshold_law(radii, y, progress=True, **kw)
    err = capsys.readouterr().err
    assert "bootstrap basalt 3 km/s" in err and "/30 " in err  # the bar names the law and the number of refits
    np.testing.assert_array_equal(quiet.bootstrap["theta"], shown.bootstrap["theta"])


def test_power_law_fit_recovers_a_branch_and_its_error():
    """Noise-free Q = 5 R^1.3: k and c exact.  With 10 % noise over 200 draws of 5 radii, the
    reported 1-sigma covers the true k in 55-80 % of them (Student-t with 3 degrees of freedom: 61 %)."""
    from qdstar.fitting import fit_power_law

    r = np.array([1e5, 3e5, 1e6, 3e6, 1e7])
    k, k_sig, c = fit_power_law(r, 5.0 * r**1.3)
    assert k == pytest.approx(1.3, abs=1e-12) and c == pytest.approx(math.log(5.0), abs=1e-9)
    rng = np.random.default_rng(7)
    hits = 0
    for _ in range(200):
        q = 5.0 * r**1.3 * np.exp(0.1 * rng.standard_normal(r.size))
        k, k_sig, _ = fit_power_law(r, q, np.full(r.size, 0.1))
        hits += abs(k - 1.3) <= k_sig
    assert 0.55 <= hits / 200 <= 0.80, hits
    assert math.isnan(fit_power_law(r[:2], 5.0 * r[:2] ** 1.3)[1])
    with pytest.raises(ValueError, match="need >= 2 distinct radii"):
        fit_power_law(r[:1], r[:1])
