"""Campaigns (sph.runs.campaign): TOML parsing, per-run files, results.nc, resume after a crash or SIGKILL.

Synthetic runner (sph.runs.run.SyntheticRunner): no SPH, so these tests check the bookkeeping exactly.
"""
import os
import signal
import subprocess
import sys
import textwrap
import time
from pathlib import Path

import numpy as np
import pytest
import xarray as xr

from qdstar.results import read_results, validate
from sph.runs.campaign import _execute_run, load_campaign, parse_campaign, read_run_file, run_campaign
from sph.runs.driver import LawQDStar
from sph.runs.run import SyntheticRunner

ROOT = Path(__file__).resolve().parents[2]

TOML = """
[campaign]
name = "unit"
mode = "qdstar"
materials = ["basalt"]
speeds = ["3km/s"]
radii = ["3m", "300m", "10km"]
angles = [0, "45deg"]
n_target = 1000
seeds = [1]

[runner]
kind = "synthetic"
model = "logistic"
scale = 2.0
noise = 0.02
{extra}
"""


def write_toml(tmp_path, extra="", name="c.toml"):
    p = tmp_path / name
    p.write_text(TOML.format(extra=extra))
    return p


def comparable(ds: xr.Dataset) -> xr.Dataset:
    """results.nc content that must not depend on interruptions: all variables (with their
    attributes) but the wall-clock time; global attributes (history, timestamps) dropped."""
    out = ds.drop_vars("wall_time")
    out.attrs = {}
    return out


def test_parse_and_groups(tmp_path):
    camp = load_campaign(write_toml(tmp_path))
    assert camp.mode == "qdstar" and len(camp.groups) == 6
    radii = sorted({g.target_radius for g in camp.groups})
    assert radii == [300.0, 30000.0, 1e6]
    assert sorted({g.angle for g in camp.groups}) == [0.0, 45.0]


def test_qdstar_campaign_recovers_known_thresholds(tmp_path):
    camp = load_campaign(write_toml(tmp_path))
    out = run_campaign(camp, tmp_path / "results.nc", executor="serial", progress=False)
    ds = read_results(tmp_path / "results.nc")
    # every run is in results.nc and in its own file, units and long names present
    assert ds.sizes["run"] == len(out["records"]) == len(list((tmp_path / "runs").glob("*.nc")))
    assert validate(ds) == []
    for v in ds.data_vars:
        assert "units" in ds[v].attrs and "long_name" in ds[v].attrs
    assert ds.attrs["synthetic"] == "yes"
    for res, base in zip(out["qdstar"], camp.groups):
        true = LawQDStar(2.0)(base)
        assert res.converged
        # noise sigma_f = 0.02 and |df/dlnQ| = 1/2 at Q_D*: sigma(ln Q_D*) ~ 0.04; 5 sigma bound
        assert abs(np.log(res.qdstar / true)) < 0.2
    # the group summary and the selected runs; qdstar's own fit of the selected runs gives the
    # driver's Q_D* (same parabola through the same three runs)
    qd = xr.load_dataset(out["qdstar_file"])
    assert qd.sizes["group"] == 6 and np.all(qd.converged.values == 1)
    for v in qd.data_vars:
        assert "units" in qd[v].attrs and "long_name" in qd[v].attrs
    sel = read_results(out["selected_file"])
    assert sel.sizes["run"] == 18 and validate(sel) == []
    from qdstar.campaign import fit_campaign

    cf = fit_campaign(sel, f_sigma=0.02)
    got = sorted(fit.q_dstar for _, fit in cf.thresholds)
    assert np.allclose(got, sorted(qd.qdstar.values), rtol=1e-9)


def test_batch_mode_converges_with_parallel_runs(tmp_path):
    """[driver] batch = true: after the first run each group proposes its open targets at once."""
    camp = load_campaign(write_toml(tmp_path, "[driver]\nbatch = true\n"))
    out = run_campaign(camp, tmp_path / "results.nc", executor="serial", progress=False)
    seq = run_campaign(load_campaign(write_toml(tmp_path, name="s.toml")), tmp_path / "s" / "results.nc",
                       executor="serial", progress=False)
    for res, ref, base in zip(out["qdstar"], seq["qdstar"], camp.groups):
        assert res.converged and res.n_runs <= 8
        assert abs(np.log(res.qdstar / LawQDStar(2.0)(base))) < 0.2
    # batches put several runs of a group in flight; that costs at most a few extra runs
    assert sum(r.n_runs for r in out["qdstar"]) <= sum(r.n_runs for r in seq["qdstar"]) + 2 * len(camp.groups)


def test_explicit_mode(tmp_path):
    extra = ""
    text = TOML.format(extra=extra).replace('mode = "qdstar"', 'mode = "explicit"\nQ_over_guess = [0.5, 1.0, 2.0]')
    p = tmp_path / "e.toml"
    p.write_text(text)
    camp = load_campaign(p)
    out = run_campaign(camp, tmp_path / "r.nc", executor="serial", progress=False)
    assert len(out["records"]) == 18 and out["n_new"] == 18
    ds = read_results(tmp_path / "r.nc")
    assert ds.sizes["run"] == 18 and validate(ds) == []


@pytest.mark.parametrize("batch", [False, True])
def test_crash_then_resume_equals_uninterrupted(tmp_path, batch):
    camp = load_campaign(write_toml(tmp_path, "[driver]\nbatch = true\n" if batch else ""))
    ref = run_campaign(camp, tmp_path / "ref" / "results.nc", executor="serial", progress=False)
    n_total = len(ref["records"])
    crashing = SyntheticRunner(LawQDStar(2.0), model="logistic", noise=0.02, fail_after=7)
    broken = run_campaign(camp, tmp_path / "b" / "results.nc", executor="serial", progress=False, runner=crashing)
    # every run after the 7th raised: reported per run, each group stopped at its first failure
    # (in batch mode the other runs of a failed batch still run and fail too)
    assert broken["n_new"] == 7 and (len(broken["failed"]) >= 6 if batch else len(broken["failed"]) == 6)
    assert all("simulated failure" in msg for _, msg in broken["failed"])
    assert len(list((tmp_path / "b" / "runs").glob("*.nc"))) == 7
    assert read_results(tmp_path / "b" / "results.nc").sizes["run"] == 7  # written after every run
    counting = SyntheticRunner(LawQDStar(2.0), model="logistic", noise=0.02)
    again = run_campaign(camp, tmp_path / "b" / "results.nc", executor="serial", progress=False, runner=counting)
    assert again["n_resumed"] == 7 and again["n_new"] == n_total - 7 and counting.calls == n_total - 7
    a = comparable(read_results(tmp_path / "ref" / "results.nc"))
    b = comparable(read_results(tmp_path / "b" / "results.nc"))
    xr.testing.assert_identical(a, b)
    # a third start redoes nothing
    third = run_campaign(camp, tmp_path / "b" / "results.nc", executor="serial", progress=False)
    assert third["n_new"] == 0 and third["n_resumed"] == n_total


def test_sigkill_on_dask_then_resume_equals_uninterrupted(tmp_path):
    """A real `python -m sph.cli campaign` on a dask LocalCluster (2 workers, threads in-process so
    SIGKILL takes the whole cluster down) killed after >= 3 finished runs, then restarted."""
    extra = 'sleep = 0.3\n[cluster]\nn_workers = 2\nthreads_per_worker = 1\nprocesses = false\n'
    toml = write_toml(tmp_path, extra)
    camp = load_campaign(toml)
    ref = run_campaign(camp, tmp_path / "ref" / "results.nc", executor="serial", progress=False)
    n_total = len(ref["records"])

    out = tmp_path / "k" / "results.nc"
    env = dict(os.environ, NUMBA_CACHE_DIR=str(ROOT / ".numba_cache"))
    proc = subprocess.Popen([sys.executable, "-m", "sph.cli", "campaign", str(toml), "-o", str(out), "--no-progress"],
                            env=env, stdout=subprocess.PIPE, stderr=subprocess.PIPE, cwd=tmp_path)
    runs = tmp_path / "k" / "runs"
    t0 = time.monotonic()
    try:
        while time.monotonic() - t0 < 120:
            if runs.is_dir() and len(list(runs.glob("*.nc"))) >= 3:
                break
            if proc.poll() is not None:
                pytest.fail(f"campaign ended before the kill: {proc.stderr.read().decode()[-500:]}")
            time.sleep(0.05)
        proc.send_signal(signal.SIGKILL)
    finally:
        proc.wait(timeout=30)
    assert proc.returncode == -signal.SIGKILL
    n_done = len(list(runs.glob("*.nc")))
    assert 3 <= n_done < n_total
    counting = SyntheticRunner(LawQDStar(2.0), model="logistic", noise=0.02)
    again = run_campaign(camp, out, executor="serial", progress=False, runner=counting)
    assert again["n_resumed"] == n_done and counting.calls == n_total - n_done
    a = comparable(read_results(tmp_path / "ref" / "results.nc"))
    b = comparable(read_results(out))
    xr.testing.assert_identical(a, b)


class _MarkingRunner:
    """The unit campaign's synthetic runner, leaving one file per call in ``marks`` (the calls of a
    runner in a worker process are not visible in this one)."""

    def __init__(self, marks):
        self.marks = str(marks)

    def __call__(self, spec, **kw):
        (Path(self.marks) / f"runner-{os.getpid()}-{time.monotonic_ns()}").touch()
        return SyntheticRunner(LawQDStar(2.0), model="logistic", noise=0.02)(spec, **kw)


def _marked_task(marks, *args):
    """`_execute_run`, leaving one file per start of the task in ``marks``."""
    (Path(marks) / f"task-{os.getpid()}-{time.monotonic_ns()}").touch()
    return _execute_run(*args)


def _first_run(tmp_path):
    camp = load_campaign(write_toml(tmp_path))
    runs = tmp_path / "runs"
    runs.mkdir()
    return camp, camp.search(0).propose_batch()[0], runs, {"campaign_fingerprint": camp.fingerprint}


def test_a_run_whose_file_is_there_is_read_not_run(tmp_path):
    camp, spec, runs, attrs = _first_run(tmp_path)
    counting = SyntheticRunner(LawQDStar(2.0), model="logistic", noise=0.02)
    first = _execute_run(spec, counting, str(runs), attrs)
    again = _execute_run(spec, counting, str(runs), attrs)
    assert counting.calls == 1 and again == first
    with pytest.raises(ValueError, match="other runner/scene/end-rule settings"):
        _execute_run(spec, counting, str(runs), {"campaign_fingerprint": "other"})
    assert counting.calls == 1


def test_a_task_dask_recomputes_after_losing_its_worker_does_not_rerun(tmp_path):
    """A finished run whose result lived only on a worker that is then restarted (as a nanny
    restarts workers that missed their heartbeats after a SIGSTOP pause): dask starts the task a
    second time; the run itself must not be made twice."""
    distributed = pytest.importorskip("distributed")
    camp, spec, runs, attrs = _first_run(tmp_path)
    marks = tmp_path / "marks"
    marks.mkdir()
    with distributed.LocalCluster(n_workers=1, threads_per_worker=1, processes=True,
                                  dashboard_address=":0") as cluster, distributed.Client(cluster) as client:
        fut = client.submit(_marked_task, str(marks), spec, _MarkingRunner(marks), str(runs), attrs, 1, None,
                            pure=False)
        distributed.wait(fut, timeout=60)
        first = read_run_file(runs / f"{spec.run_id}.nc")[0]
        client.restart_workers(list(client.scheduler_info()["workers"]))
        rec = fut.result(timeout=60)
    assert len(list(marks.glob("task-*"))) == 2  # the loss happened: dask started the task again
    assert len(list(marks.glob("runner-*"))) == 1  # but the run was made once
    assert rec == first


def test_run_file_round_trip(tmp_path):
    camp = load_campaign(write_toml(tmp_path))
    out = run_campaign(camp, tmp_path / "results.nc", executor="serial", progress=False)
    rec = out["records"][0]
    back, attrs = read_run_file(tmp_path / "runs" / f"{rec['run_id']}.nc")
    for k, v in rec.items():
        assert back[k] == v, k
    assert attrs["campaign_fingerprint"] == camp.fingerprint


def test_other_settings_refuse_old_run_files(tmp_path):
    camp = load_campaign(write_toml(tmp_path))
    run_campaign(camp, tmp_path / "results.nc", executor="serial", progress=False)
    other = load_campaign(write_toml(tmp_path, "s = 0.7", name="d.toml"))
    with pytest.raises(ValueError, match="other runner/scene/end-rule settings"):
        run_campaign(other, tmp_path / "results.nc", executor="serial", progress=False)


@pytest.mark.parametrize("edit,match", [
    (('radii = ["3m", "300m", "10km"]', 'radii = ["-3m"]'), "radii"),
    (('materials = ["basalt"]', 'materials = ["cheese"]'), "material='cheese'"),
    (('angles = [0, "45deg"]', 'angles = [90]'), "0 <= angle <= 85"),
    (('n_target = 1000', 'n_target = 0'), "n_target=0"),
    (('mode = "qdstar"', 'mode = "bogus"'), "mode='bogus'"),
    (('speeds = ["3km/s"]', 'speeds = ["3 furlong/s"]'), "speeds"),
    (('kind = "synthetic"', 'kind = "magic"'), "runner kind='magic'"),
])
def test_bad_campaign_files(tmp_path, edit, match):
    text = TOML.format(extra="").replace(*edit)
    with pytest.raises(ValueError, match=match):
        parse_campaign(__import__("tomllib").loads(text))


def test_cli_bad_file_one_line(tmp_path):
    p = tmp_path / "bad.toml"
    p.write_text(TOML.format(extra="").replace('radii = ["3m", "300m", "10km"]', 'radii = ["-3m"]'))
    r = subprocess.run([sys.executable, "-m", "sph.cli", "campaign", str(p), "-o", str(tmp_path / "r.nc")],
                       capture_output=True, text=True, cwd=tmp_path)
    assert r.returncode != 0
    assert len(r.stderr.strip().splitlines()) == 1 and "radii" in r.stderr and "Traceback" not in r.stderr
    assert not (tmp_path / "r.nc").exists() and not (tmp_path / "runs").exists()


def test_a_selected_part_runs_alone_and_the_parts_make_the_whole(tmp_path):
    """--only radius=3m: only that radius's groups get runs; the results file holds the finished
    runs of every group.  The other part run next gives, with the first, the uninterrupted
    campaign's results file exactly, and a third start with no selection redoes nothing."""
    camp = load_campaign(write_toml(tmp_path))
    ref = run_campaign(camp, tmp_path / "ref" / "results.nc", executor="serial", progress=False)
    part = camp.select({"radius": ["3m"]})
    assert [camp.groups[i].target_radius for i in part.active_groups()] == [300.0, 300.0]
    assert part.fingerprint == camp.fingerprint and part.n_runs_estimate() == 6
    counting = SyntheticRunner(LawQDStar(2.0), model="logistic", noise=0.02)
    first = run_campaign(part, tmp_path / "p" / "results.nc", executor="serial", progress=False, runner=counting)
    n3 = sum(1 for r in ref["records"] if r["target_radius"] == 300.0)
    assert first["n_new"] == counting.calls == n3 and {r["target_radius"] for r in first["records"]} == {300.0}
    rest = camp.select({"radius": ["300m", "10km"], "angle": [0, "45deg"]})
    second = run_campaign(rest, tmp_path / "p" / "results.nc", executor="serial", progress=False)
    assert second["n_resumed"] == n3 and second["n_new"] == len(ref["records"]) - n3
    xr.testing.assert_identical(comparable(read_results(tmp_path / "ref" / "results.nc")),
                                comparable(read_results(tmp_path / "p" / "results.nc")))
    again = run_campaign(camp, tmp_path / "p" / "results.nc", executor="serial", progress=False)
    assert again["n_new"] == 0 and all(r.converged for r in again["qdstar"])


@pytest.mark.parametrize("only, match", [
    ({"radius": ["4m"]}, r"--only radius=4m: no group of campaign 'unit' has it; its radius values: 3m, 300m, 10000m"),
    ({"size": ["3m"]}, r"--only key 'size' is not allowed; use one of material, speed, radius, angle"),
    ({"speed": ["3kg"]}, r"speed"),
    ({"material": ["ice"]}, r"--only material=ice: no group .* its material values: basalt"),
    ({"radius": []}, r"--only radius= needs at least one value"),
])
def test_a_selection_that_names_no_group_is_refused(tmp_path, only, match):
    with pytest.raises(ValueError, match=match):
        load_campaign(write_toml(tmp_path)).select(only)


def test_cli_selection_dry_run_and_bad_selection(tmp_path):
    """From the shell: the dry run names the selection and estimates only it; a bad --only is one
    line, exit status 2, nothing written."""
    cfg = write_toml(tmp_path)
    env = dict(os.environ, PYTHONPATH=str(ROOT))
    cmd = [sys.executable, "-m", "sph.cli", "campaign", str(cfg), "-o", str(tmp_path / "o" / "r.nc")]
    r = subprocess.run(cmd + ["--only", "angle=45", "--dry-run"], capture_output=True, text=True, env=env)
    assert r.returncode == 0 and "6 groups" in r.stdout and "3 selected (--only)" in r.stdout
    assert "runs: 9 to 24" in r.stdout
    r = subprocess.run(cmd + ["--only", "radius"], capture_output=True, text=True, env=env)
    assert r.returncode == 2 and r.stderr.strip().count("\n") == 0
    assert "--only='radius' is not allowed; write KEY=V1,V2" in r.stderr
    assert not (tmp_path / "o").exists()
    # a piece run from the shell: one summary line per selected group, one line for the others
    r = subprocess.run(cmd + ["--only", "radius=3m", "--only", "angle=0", "--executor", "serial", "--quiet"],
                       capture_output=True, text=True, env=env)
    assert r.returncode == 0, r.stderr
    lines = r.stdout.splitlines()
    assert sum("Q_D* =" in x for x in lines) == 1 and "R=3 m angle=0 deg" in r.stdout
    assert lines[-1] == f"5 other groups got no new runs (--only); their finished runs are in {tmp_path / 'o' / 'r.nc'}"


def test_dry_run_of_a_campaign_under_way_estimates_what_is_left(tmp_path):
    """With the runs directory of a campaign under way the estimate covers only what is left: a
    finished group costs nothing, one with n finished runs max(1, k - n) of each count k, one not
    started the full counts.  A finished campaign has nothing left; a runs directory with no run
    file changes nothing."""
    from sph.runs.campaign import campaign_progress, dry_run, estimate_cost

    camp = load_campaign(write_toml(tmp_path))
    out = tmp_path / "o" / "results.nc"
    runs = out.parent / "runs"
    full = estimate_cost(camp)
    assert campaign_progress(camp, runs) is None and dry_run(camp, runs_dir=runs) == dry_run(camp)
    part = camp.select({"radius": ["3m"]})
    first = run_campaign(part, out, executor="serial", progress=False)
    pg = campaign_progress(camp, runs)
    done = set(part.active_groups())
    assert [p["finished"] for p in pg] == [gi in done for gi in range(len(camp.groups))]
    assert [p["n_done"] for p in pg if p["finished"]] == [r.n_runs for r in first["qdstar"] if r.n_runs]
    left = estimate_cost(camp, pg)
    rest = estimate_cost(camp.select({"radius": ["300m", "10km"]}).active_part())
    assert left["n_runs"] == rest["n_runs"] and left["core_hours"] == pytest.approx(rest["core_hours"])
    text = dry_run(camp, runs_dir=runs)
    assert (f"resuming: {len(first['records'])} finished runs in {runs}; of the 6 groups estimated, 2 finished, "
            "0 under way (0 runs), 4 not started" in text)
    # one group's last run lost: that group is under way again, with one run or more to go
    gi = min(done)
    n = pg[gi]["n_done"]
    last = max((r for r in first["records"] if abs(r["target_radius"] - camp.groups[gi].target_radius) < 1e-9
                and abs(r["angle"] - camp.groups[gi].angle) < 1e-9), key=lambda r: r["Q"])
    (runs / f"{last['run_id']}.nc").unlink()
    pg2 = campaign_progress(camp, runs)
    assert not pg2[gi]["finished"] and pg2[gi]["n_done"] <= n - 1
    k = pg2[gi]["n_done"]
    per = full["runs_per_group"]
    left2 = estimate_cost(camp, pg2)
    assert left2["n_runs"] == {key: rest["n_runs"][key] + max(1, per[key] - k) for key in per}
    run_campaign(camp, out, executor="serial", progress=False)
    nothing = estimate_cost(camp, campaign_progress(camp, runs))
    assert nothing["n_runs"] == {"low": 0, "expected": 0, "high": 0} and nothing["core_hours"]["high"] == 0.0
