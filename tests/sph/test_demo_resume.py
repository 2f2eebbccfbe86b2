"""``python -m sph.demo`` on an output directory whose runs were made with other settings (an earlier
demo or earlier solver defaults): a resume would refuse them, so the demo sets them aside (renamed,
not deleted), says so in one line, and starts afresh.  The synthetic runner keeps it fast."""
from __future__ import annotations

from sph import demo
from sph.runs.campaign import read_run_file


def test_runs_of_other_settings_are_set_aside_with_one_note_and_the_demo_starts_afresh(tmp_path, capsys):
    out = tmp_path / "demo"
    assert demo.main(["--synthetic", "--serial", "--output", str(out)]) == 0
    runs = sorted((out / "runs").glob("*.nc"))
    assert runs
    fp = read_run_file(runs[0])[1]["campaign_fingerprint"]
    assert demo._set_aside_other_runs(out / "runs", fp) is None and (out / "runs").is_dir()   # same settings
    # the demo file with one solver option changed: another fingerprint
    other = tmp_path / "other.toml"
    text = demo.DEFAULT_CONFIG.read_text()
    assert "[scene]" not in text
    other.write_text(text.replace("[driver]", '[scene]\ngrowth_law = "linear"\n\n[driver]', 1))
    capsys.readouterr()
    assert demo.main(["--synthetic", "--serial", "--output", str(out), "--config", str(other)]) == 0
    notes = [line for line in capsys.readouterr().err.splitlines() if "held runs of other settings" in line]
    assert len(notes) == 1 and notes[0].startswith("sph: note: ")
    kept = out / f"runs.earlier-{fp}"
    assert sorted(p.name for p in kept.glob("*.nc")) == [p.name for p in runs]      # kept whole
    new = sorted((out / "runs").glob("*.nc"))
    assert new and read_run_file(new[0])[1]["campaign_fingerprint"] != fp            # a fresh campaign
    # a second set aside under a fingerprint already taken gets its own name
    again = out / "again"
    again.mkdir()
    for p in kept.glob("*.nc"):
        (again / p.name).write_bytes(p.read_bytes())
    assert demo._set_aside_other_runs(again, "0" * 16) == out / f"runs.earlier-{fp}-1"
    assert kept.is_dir() and not again.exists()
