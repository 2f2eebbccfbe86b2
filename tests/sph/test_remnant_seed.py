"""The seed rule of the bound-aggregate search (sph.analysis.aggregates, ``remnant_seed``).

The paper seeds the search at "the largest fragment, or if too small, the particle closest to the
potential minimum".  The default ("largest") grows the aggregate from both seeds and keeps the
heavier; "fragment" (the rule of the earlier results files) takes the fragment whenever it has 10
particles.  The scene that tells them apart is the one met at the paper's resolution: a shattered,
bound body at rest and a small intact chip of it leaving at three times the escape speed.
"""
from __future__ import annotations

import math
import os
import subprocess
import sys
import tomllib
from pathlib import Path

import numpy as np
import pytest

from sph.analysis.aggregates import SEED_RULES, find_bound_aggregate
from sph.analysis.fragments import find_fragments
from sph.physics.fracture.overburden import G_CGS as G
from sph.runs import solver
from sph.runs.campaign import parse_campaign
from sph.runs.spec import ImpactSpec
from sph.setup.arrangements import sphere

ROOT = Path(__file__).resolve().parents[2]
ENV = {**os.environ, "MPLBACKEND": "Agg", "PYTHONPATH": str(ROOT), "NUMBA_CACHE_DIR": str(ROOT / ".numba_cache")}
R_BODY = 1e5  # 1 km


def _shattered_body_with_a_fast_chip():
    """(x, v, m, h, D, chip mask): a 1 km body of 1500 particles, all damaged and at rest but for
    an intact chip of the particles within 0.25 R of (0.75 R, 0, 0) leaving radially at 3 v_esc."""
    a = sphere(R_BODY, 1500, 2.7, kind="hcp")
    x, m = a.positions, a.masses
    h = np.full(a.n, 1.2 * a.spacing)
    chip = np.linalg.norm(x - [0.75 * R_BODY, 0.0, 0.0], axis=1) < 0.25 * R_BODY
    v = np.zeros_like(x)
    v[chip] = [3.0 * math.sqrt(2 * G * a.mass / R_BODY), 0.0, 0.0]
    D = np.where(chip, 0.0, 1.0)
    return x, v, m, h, D, chip


def test_a_fast_chip_seeds_only_itself_under_the_earlier_rule_and_the_default_finds_the_body():
    x, v, m, h, D, chip = _shattered_body_with_a_fast_chip()
    fr = find_fragments(x, v, m, D, h)
    assert fr.sizes["fragment"] == 1 and int(fr.n_particles.values[0]) == chip.sum() >= 10
    old = find_bound_aggregate(x, v, m, h, fr, seed="fragment", method="direct")
    new = find_bound_aggregate(x, v, m, h, fr, method="direct")            # the default: "largest"
    # the earlier rule: the aggregate is the chip alone (the body at rest moves at 3 v_esc relative to it)
    assert old.seed == "fragment" and np.array_equal(old.members, chip)
    assert old.mass == pytest.approx(m[chip].sum(), rel=1e-13) and len(old.candidates) == 1
    # the default: the shattered body, bound at rest; the chip escapes
    assert new.seed == "potential_minimum" and np.array_equal(new.members, ~chip) and new.converged
    assert new.mass == pytest.approx(m[~chip].sum(), rel=1e-13)
    kinds = dict(new.candidates)
    assert set(kinds) == {"fragment", "potential_minimum"}
    assert kinds["fragment"] == pytest.approx(m[chip].sum(), rel=1e-13)
    assert kinds["potential_minimum"] == pytest.approx(new.mass, rel=1e-13)


def test_when_both_seeds_find_the_same_aggregate_the_fragment_is_kept_and_nothing_else_changes():
    x, v, m, h, D, chip = _shattered_body_with_a_fast_chip()
    v[:] = 0.0                                                             # the chip at rest: all bound
    fr = find_fragments(x, v, m, D, h)
    old = find_bound_aggregate(x, v, m, h, fr, seed="fragment", method="direct")
    new = find_bound_aggregate(x, v, m, h, fr, method="direct")
    assert new.members.all() and np.array_equal(new.members, old.members)
    assert new.seed == old.seed == "fragment" and new.seed_unit == old.seed_unit
    assert new.mass == old.mass and new.history == old.history and new.n_iterations == old.n_iterations
    assert [k for k, _ in new.candidates] == ["fragment", "potential_minimum"]


def test_a_bad_seed_rule_is_refused():
    x, v, m, h, D, _ = _shattered_body_with_a_fast_chip()
    with pytest.raises(ValueError, match="seed='minimum' is not allowed; use one of largest, fragment"):
        find_bound_aggregate(x, v, m, h, damage=D, seed="minimum")


# ---------------------------------------------------------------------------------------------
# the impact solver option
# ---------------------------------------------------------------------------------------------
def _spec(**opts):
    return ImpactSpec(material="basalt", velocity=3e5, target_radius=1e5, angle=0.0, impactor_mass=1e12,
                      n_target=300, seed=1, options=tuple(sorted(opts.items())))


def test_the_default_and_the_earlier_value():
    assert SEED_RULES == ("largest", "fragment")
    assert solver.SOLVER_OPTIONS["remnant_seed"] == "largest"
    assert solver.EARLIER_DEFAULTS["remnant_seed"] == "fragment"
    scene_opts, sopt = solver.split_options((("remnant_seed", "fragment"),))
    assert scene_opts == {} and sopt["remnant_seed"] == "fragment"


def test_a_bad_option_is_refused_when_the_spec_is_made():
    with pytest.raises(ValueError) as e:
        _spec(remnant_seed="chip")
    assert str(e.value) == "remnant_seed='chip' is not allowed; use one of largest, fragment"


def test_the_option_reaches_the_analysis_of_a_run(monkeypatch):
    """simulate() hands remnant_seed to the analysis of the final state (a 300-particle impact)."""
    import sph.analysis.outcome as outcome

    seen = []
    real = outcome.analyse

    def spy(*args, **kw):
        seen.append(kw.get("seed"))
        return real(*args, **kw)

    monkeypatch.setattr(outcome, "analyse", spy)
    for value in SEED_RULES:
        solver.simulate(_spec(remnant_seed=value, threads=1))
    solver.simulate(_spec(threads=1))
    assert seen == ["largest", "fragment", "largest"]


def test_fingerprint_names_the_rule_unless_it_is_the_earlier_one():
    doc = tomllib.loads((ROOT / "examples" / "resolution_study_5k_10k.toml").read_text())
    assert doc["scene"]["remnant_seed"] == "fragment"
    fp = parse_campaign(doc, source="a").fingerprint
    without = parse_campaign({**doc, "scene": {k: v for k, v in doc["scene"].items() if k != "remnant_seed"}},
                             source="b")
    largest = parse_campaign({**doc, "scene": {**doc["scene"], "remnant_seed": "largest"}}, source="c")
    assert without.fingerprint == largest.fingerprint != fp
    with pytest.raises(ValueError) as e:
        parse_campaign({**doc, "scene": {**doc["scene"], "remnant_seed": "chip"}}, source="d.toml")
    assert str(e.value) == "d.toml: [scene] remnant_seed='chip' is not allowed; use one of largest, fragment"


def test_cli_flag_reaches_the_spec_and_a_bad_value_is_one_line_exit_2(tmp_path):
    from sph.cli import _base_spec, build_parser

    scene = ["--velocity", "3km/s", "--radius", "1km", "--angle", "0", "--n-target", "1000"]
    args = build_parser().parse_args(["impact", *scene, "--Q", "1e6erg/g", "--remnant-seed", "fragment"])
    assert dict(_base_spec(args).options) == {"remnant_seed": "fragment"}
    r = subprocess.run([sys.executable, "-m", "sph.cli", "impact", *scene, "--Q", "1e6erg/g", "--remnant-seed",
                        "chip", "-o", "x.nc"], capture_output=True, text=True, cwd=tmp_path, env=ENV, timeout=120)
    assert r.returncode == 2 and "Traceback" not in r.stderr, r.stderr
    assert r.stderr.strip().splitlines() == [
        "sph: error: --remnant-seed='chip' is not allowed; use one of largest, fragment"]
    assert list(tmp_path.iterdir()) == []
