"""Run a list of benchmark modules one after another (``make bench``, ``make verify``).

Each entry runs as ``python -m benchmarks.<name> [args]`` in its own process (numba threads and
caches are then those of a fresh run); each writes its own report under ``benchmarks/output/``
and its summary section in ``benchmarks/results/``.  A failing entry does not stop the others;
the exit status is non-zero if any failed.
"""
from __future__ import annotations

import argparse
import subprocess
import sys
import time


def run_suite(title: str, entries: list[tuple[str, list[str]]], argv=None) -> int:
    ap = argparse.ArgumentParser(description=title)
    ap.add_argument("--only", nargs="*", default=None, help="run only these entries (module names)")
    ap.add_argument("--list", action="store_true", help="list the entries and exit")
    args = ap.parse_args(argv)
    if args.list:
        for name, extra in entries:
            print(f"python -m benchmarks.{name} {' '.join(extra)}".rstrip())
        return 0
    failed, rows = [], []
    for name, extra in entries:
        if args.only is not None and name not in args.only:
            continue
        cmd = [sys.executable, "-m", f"benchmarks.{name}", *extra]
        print(f"== {' '.join(cmd[1:])}", flush=True)
        t0 = time.perf_counter()
        rc = subprocess.call(cmd)
        dt = time.perf_counter() - t0
        rows.append((name, rc, dt))
        if rc != 0:
            failed.append(name)
    print(f"\n{title}: summary")
    for name, rc, dt in rows:
        print(f"  {'ok  ' if rc == 0 else 'FAIL'} {name:28s} {dt:8.1f} s")
    return 1 if failed else 0
