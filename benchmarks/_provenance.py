"""Which solver made a benchmark record: the checkout's commit, for records kept in
``benchmarks/results/`` (a record is reproducible by the code that made it, and the solver's
defaults change between commits)."""
from __future__ import annotations

import subprocess
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent


def solver_commit() -> str:
    """The checkout's commit (short hash, "+changes" when sph/ differs from it), or "unknown": a
    record is reproducible only by the code that made it, and the solver's defaults change."""
    try:
        head = subprocess.run(["git", "rev-parse", "--short", "HEAD"], cwd=ROOT, capture_output=True, text=True,
                              check=True).stdout.strip()
        dirty = subprocess.run(["git", "status", "--porcelain", "--", "sph"], cwd=ROOT, capture_output=True,
                               text=True, check=True).stdout.strip()
    except (OSError, subprocess.CalledProcessError):
        return "unknown"
    return head + ("+changes" if dirty else "")
