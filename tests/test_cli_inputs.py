"""Inputs of the three commands (`sph`, `qdstar`, `evolution`) are checked before any work.

Each case runs the real command (a subprocess) and asserts the exit status, the one-line message
with the command's prefix, and that nothing was written.  Runs use the synthetic runner or fail
before any simulation; the one real SPH run is a 200-particle target.
"""
import fcntl
import json
import os
import pty
import select
import signal
import struct
import subprocess
import sys
import termios
import time
from pathlib import Path

import numpy as np
import pytest

ROOT = Path(__file__).resolve().parent.parent
ENV = {**os.environ, "MPLBACKEND": "Agg", "PYTHONPATH": str(ROOT), "NUMBA_CACHE_DIR": str(ROOT / ".numba_cache")}


def command(prog, *args, cwd, timeout=300):
    return subprocess.run([sys.executable, "-m", f"{prog}.cli", *map(str, args)], capture_output=True, text=True,
                          cwd=cwd, env=ENV, timeout=timeout)


def one_error_line(r, prefix, status=2):
    assert r.returncode == status, (r.returncode, r.stderr)
    lines = r.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith(f"{prefix}: error: ") and "Traceback" not in r.stderr, r.stderr
    return lines[0]


def tree(path: Path) -> list:
    return sorted(str(p.relative_to(path)) for p in path.rglob("*"))


IMPACT = ["impact", "--velocity", "3km/s", "--radius", "3m", "--angle", "45"]


# ----------------------------------------------------------------------------------------------
# physical sense of `sph impact` (every row: exit 2, one line naming the parameter, nothing written)
# ----------------------------------------------------------------------------------------------
@pytest.mark.parametrize("args,word", [
    (["--Q", "4e6erg/g", "--n-target", "10000000000"], "GiB of memory"),          # was a MemoryError traceback
    (["--Q", "1e30erg/g", "--n-target", "1000"], "Q=1e+30 erg/g is not allowed"),
    (["--Q", "1e7erg/g", "--velocity", "3e10km/s", "--n-target", "1000"], "velocity=3e+10 km/s is not allowed"),
    (["--Q", "1e7erg/g", "--radius", "1e30km", "--n-target", "1000"], "target_radius=1e+30 km is not allowed"),
    (["--Q", "1e7erg/g", "--n-target", "1"], "n_target=1 is not allowed"),
    (["--Q", "1e7erg/g", "--radius", "1mm", "--n-target", "1000"], "need 0.01 m <= radius"),
    (["--impactor-mass", "1e9kg", "--n-target", "1000"], "target masses"),
    (["--Q", "1e3erg/g", "--velocity", "1cm/s", "--radius", "100km", "--n-target", "1000"], "mutual escape speed"),
    (["--Q", "1e7erg/g", "--material", "ice", "--velocity", "6km/s", "--n-target", "1000"], "4.93 km/s"),
    (["--Q", "1e7erg/g", "--n-target", "1000", "--threads", "999"], "--threads=999"),
])
def test_impact_refuses_absurd_values(tmp_path, args, word):
    base = [a for a in IMPACT]
    for flag in ("--velocity", "--radius"):           # a row's own value replaces the default one
        if flag in args:
            i = base.index(flag)
            del base[i:i + 2]
    r = command("sph", *base, *args, "-o", "x.nc", cwd=tmp_path)
    assert word in one_error_line(r, "sph")
    assert tree(tmp_path) == []


def test_ranges_are_what_the_docstring_says():
    from sph.runs.spec import MIN_TARGET_PARTICLES, clumping_time, radius_range, speed_range

    assert abs(clumping_time("basalt") / 1.8e3 - 1) < 0.01            # B&A99 Sect. 3.1: tau = 1.8e3 s
    assert 195 <= 4 * np.pi / 3 * 3.6**3 <= MIN_TARGET_PARTICLES      # 3 kernel supports across
    r_b, r_i = radius_range("basalt")[1], radius_range("ice")[1]
    assert 1e7 < r_b < r_i and abs(r_b / 2.076e7 - 1) < 0.01          # the paper's 100 km targets inside
    assert abs(speed_range("basalt")[1] / 12.07e5 - 1) < 0.01 and abs(speed_range("ice")[1] / 4.93e5 - 1) < 0.01
    assert speed_range("ice", "basalt")[1] == speed_range("ice")[1]   # the weaker material bounds it


def test_paper_configurations_are_all_allowed():
    from sph.runs.driver import guess_qdstar
    from sph.runs.run import ImpactSpec

    for mat, speeds in (("basalt", (3e5, 5e5)), ("ice", (0.5e5, 3e5))):
        for v in speeds:
            for R in (3.0, 3e2, 3e4, 1e5, 3e5, 1e6, 3e6, 1e7):
                for a in (0, 30, 45, 60, 75):
                    q = 3.0 * guess_qdstar(mat, v, R, a)                # a bracketing run well above Q_D*
                    ImpactSpec.from_Q(q, material=mat, velocity=v, target_radius=R, angle=a)


# ----------------------------------------------------------------------------------------------
# output paths
# ----------------------------------------------------------------------------------------------
CAMPAIGN = """
[campaign]
name = "syn"
materials = "basalt"
speeds = "3km/s"
radii = ["300m", "1km", "3km", "10km"]
angles = 45
n_target = 1000
[runner]
kind = "synthetic"
scale = 1.5
"""


def write_campaign(d: Path, extra: str = "", text: str = CAMPAIGN) -> Path:
    p = d / "syn.toml"
    p.write_text(text + extra)
    return p


@pytest.mark.parametrize("output,word", [
    ("EXISTING", "is a directory"),
    ("/proc/x.nc", "cannot write in '/proc'"),
    ("/proc/sys/new/x.nc", "cannot write in '/proc/sys'"),
    ("afile/x.nc", "'afile' is not a directory"),
])
def test_campaign_output_checked_before_any_run(tmp_path, output, word):
    toml = write_campaign(tmp_path)
    (tmp_path / "EXISTING").mkdir()
    (tmp_path / "afile").write_text("")
    before = tree(tmp_path)
    r = command("sph", "campaign", toml, "-o", output, "--executor", "serial", cwd=tmp_path)
    assert word in one_error_line(r, "sph")
    assert tree(tmp_path) == before                                    # no runs/ anywhere, no lock


def test_campaign_too_large_for_the_memory(tmp_path):
    text = CAMPAIGN.replace("n_target = 1000", "n_target = 10000000000").replace('kind = "synthetic"', 'kind = "sph"')
    toml = write_campaign(tmp_path, text=text.replace("scale = 1.5\n", ""))
    r = command("sph", "campaign", toml, "-o", "results.nc", "--executor", "serial", cwd=tmp_path)
    assert "GiB of memory" in one_error_line(r, "sph")
    assert tree(tmp_path) == ["syn.toml"]


def test_disk_space_is_checked(tmp_path):
    from qdstar.checks import check_output_dir, check_output_file

    with pytest.raises(ValueError, match="MiB free"):
        check_output_file(tmp_path / "x.nc", "-o", estimate_bytes=1e18)
    with pytest.raises(ValueError, match="MiB free"):
        check_output_dir(tmp_path / "figs", "--plots", estimate_bytes=1e18)
    assert tree(tmp_path) == []


def test_sph_run_output_dir_checked(tmp_path):
    (tmp_path / "afile").write_text("")
    scene = tmp_path / "s.toml"
    scene.write_text('[run]\nt_end = 0.01\noutput_dir = "afile/out"\n[particles]\ngenerator = "sod"\nn_left = 20\n'
                     '[[materials]]\neos = "ideal_gas"\ngamma = 1.4\n')
    before = tree(tmp_path)
    r = command("sph", "run", scene, cwd=tmp_path)
    assert "afile' is not a directory" in one_error_line(r, "sph")
    assert tree(tmp_path) == before


@pytest.fixture(scope="module")
def results_file(tmp_path_factory):
    from qdstar.laws import published_law
    from qdstar.results import results_dataset, write_results
    from qdstar.synthetic import synthetic_campaign

    p = tmp_path_factory.mktemp("res") / "R.nc"
    write_results(results_dataset(synthetic_campaign(published_law("basalt", "3km/s"), radii=(3.0, 3e4, 1e6),
                                                     seed=5)), p)
    return p


@pytest.mark.parametrize("plots,word", [("afile/figs", "'afile' is not a directory"),
                                        ("/proc/figs", "cannot write in '/proc'"),
                                        ("afile", "exists and is not a directory")])
def test_fit_checks_the_figure_directory_first(tmp_path, results_file, plots, word):
    (tmp_path / "afile").write_text("")
    r = command("qdstar", "fit", results_file, "-o", "out.nc", "--plots", plots, cwd=tmp_path)
    assert word in one_error_line(r, "qdstar")
    assert tree(tmp_path) == ["afile"]                                 # no out.nc: nothing partial


def test_fit_failing_figure_leaves_nothing(tmp_path, results_file, monkeypatch, capsys):
    import qdstar.plots
    from qdstar.cli import main

    real = qdstar.plots.campaign_figures

    def one_then_fail(results, cf, outdir):
        real(results, cf, outdir)                                      # every figure written ...
        raise OSError("disk full (simulated)")                         # ... then the last write fails

    monkeypatch.setattr(qdstar.plots, "campaign_figures", one_then_fail)
    monkeypatch.chdir(tmp_path)
    assert main(["fit", str(results_file), "-o", "out.nc", "--plots", "figs"]) == 2
    assert "disk full" in capsys.readouterr().err
    assert tree(tmp_path) == []                                        # no figures, no out.nc, no staging


def test_fit_writes_both_on_success(tmp_path, results_file):
    r = command("qdstar", "fit", results_file, "-o", "out.nc", "--plots", "figs", cwd=tmp_path)
    assert r.returncode == 0, r.stderr
    names = tree(tmp_path)
    assert "out.nc" in names and any(n.startswith("figs/qdstar_vs_radius") for n in names)
    assert not [n for n in names if n.startswith(".")]


@pytest.mark.parametrize("args,word", [(["-o", "afile/o.nc"], "'afile' is not a directory"),
                                       (["-o", "o.nc", "--plots", "afile"], "exists and is not a directory"),
                                       (["-o", "o.nc", "--plots", "/proc/figs"], "cannot write in '/proc'"),
                                       (["-o", "EXISTING"], "is a directory")])
def test_evolution_outputs_checked_first(tmp_path, args, word):
    (tmp_path / "afile").write_text("")
    (tmp_path / "EXISTING.nc").mkdir()
    args = [a.replace("EXISTING", "EXISTING.nc") for a in args]
    before = tree(tmp_path)
    r = command("evolution", "run", *args, cwd=tmp_path)
    assert word in one_error_line(r, "evolution")
    assert tree(tmp_path) == before


def test_stale_temporaries_of_dead_writers_are_removed(tmp_path):
    from qdstar.atomic import _HOST
    from sph.runs.campaign import load_campaign, run_campaign

    runs = tmp_path / "runs"
    runs.mkdir()
    dead = subprocess.Popen([sys.executable, "-c", "pass"])
    dead.wait()
    stale = runs / f".x.nc.{_HOST}.{dead.pid}.abc123.tmp"
    live = runs / f".y.nc.{_HOST}.{os.getpid()}.abc123.tmp"
    stale_out = tmp_path / f".results.nc.{_HOST}.{dead.pid}.zz.tmp"
    for p in (stale, live, stale_out):
        p.write_text("half")
    run_campaign(load_campaign(write_campaign(tmp_path)), tmp_path / "results.nc", executor="serial", progress=False)
    assert not stale.exists() and not stale_out.exists() and live.exists()


# ----------------------------------------------------------------------------------------------
# one campaign, one output: the lock; Ctrl-C
# ----------------------------------------------------------------------------------------------
def start(args, cwd):
    return subprocess.Popen([sys.executable, "-m", "sph.cli", *map(str, args)], cwd=cwd, env=ENV, text=True,
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, start_new_session=True)


def wait_for(cond, proc, what, limit=240):
    t0 = time.monotonic()
    while not cond():
        if proc.poll() is not None:
            pytest.fail(f"the campaign ended before {what}: {proc.stderr.read()[-800:]}")
        if time.monotonic() - t0 > limit:
            pytest.fail(f"no {what} after {limit} s")
        time.sleep(0.05)


def test_second_copy_stops_naming_the_first(tmp_path):
    toml = write_campaign(tmp_path, "sleep = 3.0\n")                  # 12 runs of 3 s: long enough to meet
    first = start(["campaign", toml, "-o", "results.nc", "--executor", "serial", "--quiet"], tmp_path)
    try:
        wait_for(lambda: (tmp_path / "results.nc.lock").exists() and (tmp_path / "runs").is_dir(), first, "a lock")
        r = command("sph", "campaign", toml, "-o", "results.nc", "--executor", "serial", cwd=tmp_path)
        assert first.poll() is None, "the first copy ended before the second one started"
        line = one_error_line(r, "sph")
        assert f"in use by process {first.pid}" in line and "resuming" not in r.stderr
        # another output, the same runs directory: refused as well
        r = command("sph", "campaign", toml, "-o", "other.nc", "--executor", "serial", cwd=tmp_path)
        # the runs directory is named absolutely (workers elsewhere write to it by that path)
        runs = (tmp_path / "runs").resolve()
        assert f"runs directory '{runs}' is in use by process {first.pid}" in one_error_line(r, "sph")
        assert not (tmp_path / "other.nc").exists()
    finally:
        os.killpg(first.pid, signal.SIGINT)
        first.wait(timeout=120)
    assert first.returncode == 130, first.stderr.read()
    assert not (tmp_path / "results.nc.lock").exists() and not (tmp_path / "runs.lock").exists()


def test_lock_of_a_killed_campaign_is_taken_over(tmp_path):
    from qdstar.checks import OutputLock

    lock = tmp_path / "results.nc.lock"
    lock.write_text("999999999 elsewhere\n")                           # a leftover without a holder
    with OutputLock(lock) as held:
        assert lock.read_text().split()[0] == str(os.getpid())
        with pytest.raises(ValueError, match=f"in use by process {os.getpid()}"):
            OutputLock(lock).acquire()
    assert not lock.exists() and held._fd is None


# the dask variant (its own cluster start-up, ~35 s) runs in make verify; the serial one in make test
@pytest.mark.parametrize("executor", ["serial", pytest.param("dask", marks=pytest.mark.verify)])
def test_ctrl_c_stops_with_one_line_and_resumes(tmp_path, executor):
    extra = "sleep = 2.0\n" + ("[cluster]\nn_workers = 1\n" if executor == "dask" else "")
    toml = write_campaign(tmp_path, extra)
    proc = start(["campaign", toml, "-o", "results.nc", "--executor", executor, "--quiet"], tmp_path)
    runs = tmp_path / "runs"
    try:
        wait_for(lambda: runs.is_dir() and len(list(runs.glob("*.nc"))) >= 2, proc, "two finished runs")
        os.killpg(proc.pid, signal.SIGINT)                             # what Ctrl-C on a terminal does
        out, err = proc.communicate(timeout=120)
    finally:
        if proc.poll() is None:
            os.killpg(proc.pid, signal.SIGKILL)
    assert proc.returncode == 130, err
    lines = err.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("sph: interrupted;") and "resume" in lines[0], err
    n_done = len(list(runs.glob("*.nc")))
    assert n_done >= 2 and not list(runs.glob(".*.tmp")) and not (tmp_path / "results.nc.lock").exists()
    from qdstar.results import read_results

    # results.nc holds the runs the client had taken in (a run file may be newer: a restart reads it)
    assert 1 <= read_results(tmp_path / "results.nc").sizes["run"] <= n_done
    again = command("sph", "campaign", toml, "-o", "results.nc", "--executor", "serial", "--quiet", cwd=tmp_path)
    assert again.returncode == 0, again.stderr
    assert f"resuming: {n_done} finished runs" in again.stderr and f"{n_done} resumed" in again.stdout


# ----------------------------------------------------------------------------------------------
# progress bars: on a terminal only
# ----------------------------------------------------------------------------------------------
def on_a_tty(args, cwd, timeout=600):
    """Run ``python -m sph.cli ARGS`` with stderr on a pseudo-terminal; (status, what it showed)."""
    master, slave = pty.openpty()
    fcntl.ioctl(slave, termios.TIOCSWINSZ, struct.pack("HHHH", 24, 160, 0, 0))
    p = subprocess.Popen([sys.executable, "-m", "sph.cli", *map(str, args)], cwd=cwd, env=ENV,
                         stdout=subprocess.DEVNULL, stderr=slave)
    os.close(slave)
    chunks = []
    t0 = time.monotonic()
    while time.monotonic() - t0 < timeout:
        ready, _, _ = select.select([master], [], [], 1.0)
        if ready:
            try:
                data = os.read(master, 4096)
            except OSError:
                break
            if not data:
                break
            chunks.append(data)
        elif p.poll() is not None:
            break
    p.wait(timeout=60)
    os.close(master)
    return p.returncode, b"".join(chunks).decode(errors="replace")


def test_campaign_bar_with_rate_and_time_left_on_a_terminal(tmp_path):
    toml = write_campaign(tmp_path, "sleep = 0.2\n")
    rc, shown = on_a_tty(["campaign", toml, "-o", "a.nc", "--executor", "serial"], tmp_path)
    assert rc == 0 and "run/s" in shown and "<" in shown, shown[-500:]
    rc, shown = on_a_tty(["campaign", toml, "-o", "b.nc", "--runs-dir", "r2", "--executor", "serial", "--quiet"],
                         tmp_path)
    assert rc == 0 and "run/s" not in shown
    r = command("sph", "campaign", toml, "-o", "c.nc", "--runs-dir", "r3", "--executor", "serial", cwd=tmp_path)
    assert r.returncode == 0 and "run/s" not in r.stderr                # no TTY: no bar


def test_sph_impact_bar_on_a_terminal_real_run(tmp_path):
    args = ["impact", "--velocity", "3km/s", "--radius", "3cm", "--angle", "0", "--Q", "2e7erg/g",
            "--n-target", "200", "--threads", "1"]
    rc, shown = on_a_tty(args, tmp_path)
    assert rc == 0 and "steps/s" in shown and "%" in shown and "<" in shown, shown[-800:]
    r = command("sph", *args, "--json", cwd=tmp_path)
    assert r.returncode == 0 and "steps/s" not in r.stderr, r.stderr
    assert json.loads(r.stdout)["n_target_particles"] >= 200


def test_impact_passes_progress_only_on_a_terminal(tmp_path, monkeypatch):
    import sph.runs.run
    from sph.cli import main

    seen = []
    monkeypatch.setattr(sph.runs.run, "run_impact", lambda spec, runner=None, **kw: seen.append(kw) or _record(spec))
    monkeypatch.setattr(sph.runs.run, "check_memory", lambda n, name="n_target": None)
    monkeypatch.chdir(tmp_path)

    class TTY:
        def isatty(self):
            return True

        def write(self, s):
            return len(s)

        def flush(self):
            pass

    args = IMPACT + ["--Q", "1e7erg/g", "--n-target", "1000"]
    assert main(args) == 0 and seen[-1]["progress"] is False          # pytest's stderr is no terminal
    monkeypatch.setattr(sys, "stderr", TTY())
    assert main(args) == 0 and seen[-1]["progress"] is True
    assert main(args + ["--quiet"]) == 0 and seen[-1]["progress"] is False


def _record(spec):
    from sph.runs.run import RECORD_KEYS

    rec = {k: 0.0 for k in RECORD_KEYS}
    rec.update(run_id=spec.run_id, target_mass=spec.target_mass, target_radius=spec.target_radius, end_reason="x",
               n_steps=0)
    return rec


# ----------------------------------------------------------------------------------------------
# --threads
# ----------------------------------------------------------------------------------------------
def test_threads_option_reaches_the_integrator_below_serial_below():
    from sph.cli import SERIAL_BELOW, _base_spec, build_parser
    from sph.core.options import SolverOptions
    from sph.runs import solver

    assert SERIAL_BELOW == SolverOptions().serial_below
    for threads, expect in ((None, 1), ("2", 2)):
        argv = IMPACT + ["--Q", "1e7erg/g", "--n-target", "300"] + (["--threads", threads] if threads else [])
        args = build_parser().parse_args(argv)
        spec = _base_spec(args).with_impactor_mass(1e3)
        _, sim, _ = solver.build(spec)
        assert sim.p.n < SERIAL_BELOW and sim.integrator.threads == expect
    help_text = build_parser()._subparsers._group_actions[0].choices["impact"].format_help()
    assert "automatic" in help_text and "20,000" in help_text


# ----------------------------------------------------------------------------------------------
# quantities with units in the Python API
# ----------------------------------------------------------------------------------------------
def test_api_takes_quantities_with_units():
    import qdstar
    from sph.runs.run import ImpactSpec

    law = qdstar.published_law("basalt", "3km/s")
    assert law.qdstar("1km") == law.qdstar(1e5) and law.strength_term("1km") == law.strength_term(1e5)
    assert np.allclose(law.qdstar(["1km", "300m"]), law.qdstar(np.array([1e5, 3e4])))
    assert bool(law.in_range("1km")) and law.r_weak("1000kg/m3") == law.r_weak(1.0)
    assert law.with_density("2700kg/m3").rho == 2.7
    assert qdstar.law("ba99-basalt-3kms").qdstar("1km") == law.qdstar(1e5)
    assert qdstar.threshold("basalt", "3km/s", "1km") == law.qdstar(1e5)
    ls = qdstar.law("ls12-small-bodies").at("3km/s")
    assert ls.qdstar("10km") == ls.qdstar(1e6)
    assert qdstar.escape_speed("1kg", "1m") == qdstar.escape_speed(1e3, 1e2)
    s = ImpactSpec(material="basalt", velocity="3km/s", target_radius="300m", angle="45deg", impactor_mass="2kg",
                   n_target=1000)
    assert (s.velocity, s.target_radius, s.angle, s.impactor_mass) == (3e5, 3e4, 45.0, 2e3)
    with pytest.raises(ValueError, match="radius='1 parsec'"):
        law.qdstar("1 parsec")


# ----------------------------------------------------------------------------------------------
# help, versions, prefixes, one length unit, q_guess
# ----------------------------------------------------------------------------------------------
@pytest.mark.parametrize("prog", ["sph", "qdstar", "evolution"])
def test_version_and_usage_errors(tmp_path, prog):
    r = command(prog, "--version", cwd=tmp_path)
    assert r.returncode == 0 and r.stdout.strip().startswith(f"{prog} 0.")
    one_error_line(command(prog, "--bogus", cwd=tmp_path), prog)
    assert "required" in one_error_line(command(prog, cwd=tmp_path), prog)


def _all_actions(parser):
    import argparse

    for a in parser._actions:
        if isinstance(a, argparse._SubParsersAction):
            for sub in a.choices.values():
                yield from _all_actions(sub)
        else:
            yield parser.prog, a


def test_every_option_has_help_text():
    from evolution.cli import _parser as evolution_parser
    from qdstar.cli import _parser as qdstar_parser
    from sph.cli import build_parser

    for parser in (build_parser(), qdstar_parser(), evolution_parser()):
        for prog, a in _all_actions(parser):
            assert a.help, f"{prog} {a.option_strings or a.dest} has no help text"


def test_threshold_material_help_and_check(tmp_path):
    r = command("qdstar", "threshold", "--help", cwd=tmp_path)
    assert "a target material of the paper" in r.stdout and "--law" in r.stdout
    line = one_error_line(command("qdstar", "threshold", "--material", "ba99-basalt", "--velocity", "3km/s",
                                  "--radius", "1km", cwd=tmp_path), "qdstar")
    assert "names a law, not a material; use --law ba99-basalt" in line


def test_sph_speaks_metres(tmp_path):
    r = command("sph", *IMPACT, "--Q", "1e7erg/g", "--n-target", "1000", "--synthetic", "1", cwd=tmp_path)
    assert r.returncode == 0 and "R = 3 m" in r.stdout and " m/s" in r.stdout and " cm" not in r.stdout
    r = command("sph", "qdstar", "--velocity", "3km/s", "--radius", "1km", "--angle", "45", "--n-target", "1000",
                "--synthetic", "1.5", "--quiet", "-o", "q.nc", cwd=tmp_path)
    assert r.returncode == 0 and "R=1000 m" in r.stdout and " cm" not in r.stdout, r.stdout


def test_campaign_q_guess_per_group_or_for_all(tmp_path):
    from sph.runs.campaign import load_campaign

    ice4 = CAMPAIGN.replace('"basalt"', '"ice"').replace('"3km/s"', '"4km/s"').replace('scale = 1.5', 'scale = 1.0')
    toml = write_campaign(tmp_path, text=ice4)                          # no published law at 4 km/s
    line = one_error_line(command("sph", "campaign", toml, "-o", "r.nc", cwd=tmp_path), "sph")
    assert "q_guess is needed" in line and "[driver] table, q_guess =" in line
    assert tree(tmp_path) == ["syn.toml"]

    (tmp_path / "syn.toml").write_text(ice4 + '[driver]\nq_guess = ["1e6erg/g", "2e6erg/g", "3e6erg/g", "4e6erg/g"]\n')
    camp = load_campaign(tmp_path / "syn.toml")
    assert camp.q_guess == (1e6, 2e6, 3e6, 4e6) and "q_guess" not in camp.driver
    assert [camp.search(i).q_guess for i in range(4)] == [1e6, 2e6, 3e6, 4e6]
    (tmp_path / "syn.toml").write_text(ice4 + '[driver]\nq_guess = "1e6erg/g"\n')
    assert load_campaign(tmp_path / "syn.toml").q_guess == (1e6,) * 4
    (tmp_path / "syn.toml").write_text(ice4 + '[driver]\nq_guess = [1e6, 2e6]\n')
    line = one_error_line(command("sph", "campaign", "syn.toml", "-o", "r.nc", cwd=tmp_path), "sph")
    assert "q_guess has 2 values" in line and "one per group (4" in line
