"""``python -m sph.demo`` on an output directory whose runs were made with other settings (an earlier
demo or earlier solver defaults): a resume would refuse them, so the demo sets them aside (renamed,
not deleted), says so in one line, and starts afresh.  The synthetic runner keeps it fast."""
from __future__ import annotations

import numpy as np

from sph import demo


def test_runs_of_other_settings_are_set_aside_and_the_demo_starts_afresh(tmp_path, capsys):
    out = tmp_path / "demo"
    assert demo.main(["--synthetic", "--serial", "--output", str(out)]) == 0
    runs = sorted((out / "runs").glob("*.nc"))
    assert runs
    from sph.runs.campaign import load_campaign, read_run_file

    fp = read_run_file(runs[0])[1]["campaign_fingerprint"]
    # the same settings resume: nothing is moved
    assert demo._set_aside_other_runs(out / "runs", fp) is None and (out / "runs").is_dir()
    # the SPH demo has another fingerprint than the synthetic one: its runs are moved aside, kept whole
    camp = load_campaign(demo.DEFAULT_CONFIG)
    assert camp.fingerprint != fp
    moved = demo._set_aside_other_runs(out / "runs", camp.fingerprint)
    assert moved == out / f"runs.earlier-{fp}" and not (out / "runs").exists()
    assert sorted(p.name for p in moved.glob("*.nc")) == [p.name for p in runs]
    # a second set of the same fingerprint gets its own name
    capsys.readouterr()
    assert demo.main(["--synthetic", "--serial", "--output", str(out)]) == 0
    assert demo._set_aside_other_runs(out / "runs", camp.fingerprint) == out / f"runs.earlier-{fp}-1"
    assert np.all([p.is_dir() for p in (out / f"runs.earlier-{fp}", out / f"runs.earlier-{fp}-1")])


def test_the_demo_notes_the_move_in_one_line(tmp_path, capsys):
    """Runs of the demo file, then the demo with a config that differs in one solver option: one note
    line, the earlier runs kept aside, a complete fresh campaign."""
    out = tmp_path / "demo"
    assert demo.main(["--synthetic", "--serial", "--output", str(out)]) == 0
    n_before = len(list((out / "runs").glob("*.nc")))
    other = tmp_path / "other.toml"
    text = demo.DEFAULT_CONFIG.read_text()
    other.write_text(text.replace("[driver]", "[scene]\ngrowth_law = \"linear\"\n\n[driver]", 1) if "[scene]" not in text
                     else text.replace("[scene]", "[scene]\ngrowth_law = \"linear\"", 1))
    capsys.readouterr()
    assert demo.main(["--synthetic", "--serial", "--output", str(out), "--config", str(other)]) == 0
    notes = [line for line in capsys.readouterr().err.splitlines() if "held runs of other settings" in line]
    assert len(notes) == 1 and notes[0].startswith("sph: note: ")
    kept = [p for p in out.glob("runs.earlier-*") if p.is_dir()]
    assert len(kept) == 1 and len(list(kept[0].glob("*.nc"))) == n_before
    assert list((out / "runs").glob("*.nc"))
