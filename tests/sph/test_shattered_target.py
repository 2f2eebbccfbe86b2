"""A pre-shattered target (``shattered=True``, ``sph.setup.impact``): D = 1 and every flaw active
from the start, so the damaged stress sigma_eff = -P I in compression and 0 in tension holds.

The physical check: a body in homologous expansion, v = eps_dot x, with no gravity.  Rubble has no
tensile strength, so nothing decelerates it and every particle flies on ballistically (artificial
viscosity acts only on approaching pairs); the same body intact pulls itself together in tension.
"""
from __future__ import annotations

import tomllib
from pathlib import Path

import numpy as np
import pytest

from sph.runs import solver
from sph.runs.campaign import parse_campaign
from sph.runs.spec import ImpactSpec
from sph.setup.impact import build_impact

ROOT = Path(__file__).resolve().parents[2]


def _spec(**opts):
    # a 10 m basalt target and a tiny projectile (Q = 1e3 erg/g), 600 particles
    return ImpactSpec.from_Q(1e3, material="basalt", velocity=3e5, target_radius=1e3, angle=0.0, n_target=600,
                             seed=1, options=tuple(sorted({"threads": 1, **opts}.items())))


def test_the_target_starts_fully_damaged_with_every_flaw_active_and_the_projectile_intact():
    scene = build_impact("10m", "3km/s", Q=1e3, n_target=600, seed=1, shattered=True)
    p = scene.to_particles()
    tgt = scene.body == 0
    nflaws = np.diff(scene.flaw_start)
    assert scene.shattered and (nflaws[tgt] > 0).all()
    assert (p.damage[tgt] == 1.0).all() and (p.n_active[tgt] == nflaws[tgt]).all()
    assert (p.damage[~tgt] == 0.0).all() and (p.n_active[~tgt] == 0).all()
    plain = build_impact("10m", "3km/s", Q=1e3, n_target=600, seed=1).to_particles()
    assert (plain.damage == 0.0).all() and np.array_equal(plain.x, p.x)


def _expand(shattered, eps_dot=10.0, t_end=2e-4):
    """(x0, v0, v_end, far-from-projectile target mask) of the target after ``t_end`` s of
    homologous expansion at ``eps_dot`` 1/s about its centre (strain 2e-3 at the end)."""
    scene, sim, _ = solver.build(_spec(shattered=True) if shattered else _spec())
    p = sim.p
    tgt = p.body == 0
    p.v[:] = eps_dot * (p.x - scene.target_com_position)
    x0, v0 = p.x.copy(), p.v.copy()
    # the projectile's own particles (intact) pull on target particles within their kernels
    far = tgt & (np.linalg.norm(x0 - scene.impactor_com_position, axis=1) > scene.impactor_radius + 6 * p.h.max())
    sim.run(t_end)
    return x0, v0, p.v.copy(), far, p


def test_a_shattered_body_has_no_tensile_strength_and_expands_ballistically():
    x0, v0, v1, far, p = _expand(True)
    assert far.sum() > 250
    dv = np.linalg.norm(v1[far] - v0[far], axis=1)
    assert dv.max() <= 1e-9 * np.linalg.norm(v0[far], axis=1).max()
    assert (p.damage[p.body == 0] == 1.0).all()   # the cap keeps it: every flaw is active


def test_the_same_body_intact_is_held_back_by_its_tension():
    """The control: the check above fails for an intact target."""
    x0, v0, v1, far, _ = _expand(False)
    slowdown = np.einsum("ij,ij->i", v0[far] - v1[far], v0[far]) / np.einsum("ij,ij->i", v0[far], v0[far])
    assert np.median(slowdown) > 0.01


def test_bad_values_are_refused_in_one_line():
    with pytest.raises(ValueError) as e:
        build_impact("10m", "3km/s", Q=1e3, n_target=600, shattered="yes")
    assert str(e.value) == "shattered='yes' is not allowed; use true or false"
    with pytest.raises(ValueError) as e:
        build_impact("10m", "3km/s", Q=1e3, n_target=600, shattered=True, flaws=False)
    assert str(e.value) == ("shattered=True needs the target's flaws (flaws=True and a target material with "
                            "Weibull constants; 'basalt' with flaws=False)")
    with pytest.raises(ValueError) as e:
        _spec(shattered=1)
    assert str(e.value) == "shattered=1 is not allowed; use true or false"


def test_a_campaign_scene_key_gives_its_own_fingerprint():
    doc = tomllib.loads((ROOT / "examples" / "paper_resolution_basalt.toml").read_text())
    base = parse_campaign(doc, source="a").fingerprint
    shat = parse_campaign({**doc, "scene": {**doc.get("scene", {}), "shattered": True}}, source="b")
    assert shat.fingerprint != base
    assert all(dict(g.options)["shattered"] is True for g in shat.groups)


def test_cli_flag_reaches_the_spec():
    from sph.cli import _base_spec, build_parser

    scene = ["--velocity", "3km/s", "--radius", "10m", "--n-target", "600", "--Q", "1e3erg/g"]
    assert dict(_base_spec(build_parser().parse_args(["impact", *scene, "--shattered"])).options) == {"shattered": True}
    assert dict(_base_spec(build_parser().parse_args(["impact", *scene])).options) == {}
