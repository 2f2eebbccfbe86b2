"""Shared checks of a solver option added as a campaign ``[scene]`` key and an impact/qdstar flag
(not a test module)."""
import tomllib
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]
#: a committed campaign file that sets none of the ablation options
CAMPAIGN = ROOT / "examples" / "resolution_study_5k_10k.toml"
#: a small scene for the command line
SCENE = ["--velocity", "3km/s", "--radius", "3m", "--angle", "45", "--n-target", "1000", "--Q", "1e7erg/g"]


def check_scene_key_fingerprint(key, default, other, bad):
    """Setting ``key`` to its ``default`` keeps the campaign's fingerprint (its committed runs
    resume); ``other`` gives another fingerprint and reaches every group; ``bad`` is refused."""
    from sph.runs.campaign import parse_campaign

    doc = tomllib.loads(CAMPAIGN.read_text())
    assert key not in doc.get("scene", {})
    fp = parse_campaign(doc, source="a").fingerprint

    def with_value(value):
        return parse_campaign({**doc, "scene": {**doc.get("scene", {}), key: value}}, source="b")

    assert with_value(default).fingerprint == fp
    changed = with_value(other)
    assert changed.fingerprint != fp and all(dict(g.options)[key] == other for g in changed.groups)
    with pytest.raises(ValueError, match=f"{key}='{bad}' is not allowed"):
        with_value(bad)


def check_cli_flag(tmp_path, key, value, bad, allowed):
    """``sph impact --<key> value`` reaches the spec's options; a ``bad`` value is one error line
    naming the flag and ``allowed``, with nothing written."""
    from sph.cli import _base_spec, build_parser
    from tests.test_cli_inputs import command, one_error_line

    flag = "--" + key.replace("_", "-")
    spec = _base_spec(build_parser().parse_args(["impact", *SCENE, flag, value]))
    assert dict(spec.options) == {key: value}
    r = command("sph", "impact", *SCENE, flag, bad, "-o", "x.nc", cwd=tmp_path)
    assert one_error_line(r, "sph") == f"sph: error: {flag}='{bad}' is not allowed; use one of {allowed}"
    assert list(tmp_path.iterdir()) == []
