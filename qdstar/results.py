"""The campaign results file ``results.nc`` (format: ``docs/results_format.md``).

One entry per impact simulation along the dimension ``run``.  This module builds such a Dataset
from per-run records (a list of dicts), writes it atomically, reads it back, merges campaigns and
validates them.  Units are CGS; every variable carries ``units`` and ``long_name``.

>>> ds = results_dataset([{"material": "basalt", "velocity": 3e5, ...}, ...])   # doctest: +SKIP
>>> write_results(ds, "results.nc"); problems = validate(read_results("results.nc"))  # doctest: +SKIP
"""
from __future__ import annotations

import math
from datetime import datetime, timezone
from pathlib import Path

import numpy as np
import xarray as xr

from .atomic import write_dataset
from .tables import material_names

__all__ = [
    "VARIABLES",
    "REQUIRED",
    "KEY",
    "GROUP",
    "results_dataset",
    "write_atomic",
    "write_results",
    "read_results",
    "merge_results",
    "validate",
    "group_indices",
]

#: name -> (dtype, units, long_name).  dtype "str" is a netCDF string.
VARIABLES: dict[str, tuple[str, str, str]] = {
    "run_id": ("str", "1", "unique key of the run"),
    "material": ("str", "1", "target material"),
    "impactor_material": ("str", "1", "impactor material"),
    "velocity": ("f8", "cm s-1", "impact speed"),
    "angle": ("f8", "degree", "impact angle from the surface normal (0 = head-on)"),
    "target_radius": ("f8", "cm", "target (parent body) radius R_pb"),
    "target_mass": ("f8", "g", "target (parent body) mass M_pb"),
    "impactor_radius": ("f8", "cm", "impactor radius"),
    "impactor_mass": ("f8", "g", "impactor mass m_p"),
    "Q": ("f8", "erg g-1", "specific impact energy m_p v^2 / (2 M_pb)"),
    "largest_remnant_mass": ("f8", "g", "mass of the largest remnant (with reaccumulation) M_lr"),
    "largest_intact_fragment_mass": ("f8", "g", "mass of the largest intact fragment M_lif"),
    "largest_remnant_speed": ("f8", "cm s-1",
                              "speed of the largest remnant relative to the target's initial centre of mass"),
    "n_target_particles": ("i8", "1", "SPH particles in the target"),
    "n_impactor_particles": ("i8", "1", "SPH particles in the impactor"),
    "seed": ("i8", "1", "random seed (flaws, lattice jitter)"),
    "end_time": ("f8", "s", "simulated time at the end of the run"),
    "wall_time": ("f8", "s", "wall-clock time of the run"),
}

#: variables a record must provide (Q is computed from m_p v^2 / (2 M_pb) when absent).
REQUIRED = (
    "material", "velocity", "angle", "target_radius", "target_mass", "impactor_radius",
    "impactor_mass", "Q", "largest_remnant_mass", "largest_intact_fragment_mass",
    "largest_remnant_speed",
)
#: fill values of the optional variables when a record lacks them.
_DEFAULTS = {"n_target_particles": -1, "n_impactor_particles": -1, "seed": -1,
             "end_time": math.nan, "wall_time": math.nan}
#: variables that identify a run (two entries with the same key are duplicates).  The particle
#: counts are part of it: the same scene at several resolutions (a convergence study) is several runs.
KEY = ("material", "velocity", "target_radius", "angle", "impactor_mass", "seed",
       "n_target_particles", "n_impactor_particles")
#: variables that define one Q_D* determination (Section 4.1: >= 3 runs varying impactor mass) at
#: one target resolution.  ``n_impactor_particles`` is not part of it: with an impactor resolved at
#: the target's spacing it changes with the impactor mass inside a group.
GROUP = ("material", "velocity", "target_radius", "angle", "n_target_particles")

#: relative tolerance of the check Q == m_p v^2 / (2 M_pb).
_Q_RTOL = 1e-6


def _run_id(rec: dict) -> str:
    return (f"{rec['material']}_v{rec['velocity'] / 1e5:.6g}kms_R{rec['target_radius']:.6g}cm_"
            f"a{rec['angle']:.6g}_mp{rec['impactor_mass']:.6g}g_s{int(rec.get('seed', -1))}"
            f"_Nt{int(rec.get('n_target_particles', -1))}_Ni{int(rec.get('n_impactor_particles', -1))}")


def results_dataset(records, attrs: dict | None = None) -> xr.Dataset:
    """Build a results Dataset from per-run records.

    Parameters
    ----------
    records : sequence of dict
        One dict per simulation with at least the :data:`REQUIRED` keys (CGS: cm, g, cm/s,
        erg/g; ``angle`` in degrees from the surface normal).  ``Q`` is computed as
        m_p v^2 / (2 M_pb) when absent; ``impactor_material`` defaults to ``material``;
        ``run_id`` is derived from the key when absent; particle counts and seed default to -1,
        times to NaN.  Unknown keys raise ValueError (catches typos).
    attrs : dict, optional
        Global attributes added to (and overriding) the defaults.
    """
    records = list(records)
    if not records:
        raise ValueError("records is empty: a results file needs at least one run")
    cols: dict[str, list] = {k: [] for k in VARIABLES}
    for i, rec in enumerate(records):
        if not isinstance(rec, dict):
            raise ValueError(f"records[{i}] is a {type(rec).__name__}, expected a dict")
        unknown = set(rec) - set(VARIABLES)
        if unknown:
            raise ValueError(f"records[{i}] has unknown keys {sorted(unknown)}; allowed: {', '.join(VARIABLES)}")
        r = dict(rec)
        if "Q" not in r and all(k in r for k in ("impactor_mass", "velocity", "target_mass")):
            r["Q"] = 0.5 * float(r["impactor_mass"]) * float(r["velocity"]) ** 2 / float(r["target_mass"])
        missing = [k for k in REQUIRED if k not in r]
        if missing:
            raise ValueError(f"records[{i}] lacks required keys {missing}")
        r.setdefault("impactor_material", r["material"])
        for k, v in _DEFAULTS.items():
            r.setdefault(k, v)
        r.setdefault("run_id", _run_id(r))
        for k in VARIABLES:
            cols[k].append(r[k])
    data_vars = {}
    for name, (dtype, units, long_name) in VARIABLES.items():
        if dtype == "str":
            arr = np.array([str(v) for v in cols[name]], dtype=object)
        else:
            arr = np.asarray(cols[name], dtype=np.float64 if dtype == "f8" else np.int64)
        data_vars[name] = ("run", arr, {"units": units, "long_name": long_name})
    ds = xr.Dataset(data_vars)
    ds.attrs.update(default_attrs())
    if attrs:
        ds.attrs.update(attrs)
    return ds


def default_attrs() -> dict:
    """Global attributes of a results file (CF-1.10 discovery attributes)."""
    from . import __version__

    now = datetime.now(timezone.utc).strftime("%Y-%m-%dT%H:%M:%SZ")
    return {
        "Conventions": "CF-1.10",
        "title": "impact-simulation campaign results",
        "institution": "",
        "source": f"qdstar {__version__}",
        "history": f"{now} created by qdstar.results",
        "references": "Benz & Asphaug (1999), Icarus 142, 5-20",
        "synthetic": "no",
    }


def write_atomic(ds: xr.Dataset, path) -> Path:
    """Write ``ds`` to netCDF4 at ``path`` atomically (``qdstar.atomic.write_dataset``)."""
    return write_dataset(ds, path)


def write_results(ds: xr.Dataset, path) -> Path:
    """Write a results Dataset atomically to ``path`` (netCDF4)."""
    return write_atomic(ds, path)


def read_results(path) -> xr.Dataset:
    """Read ``results.nc`` fully into memory (the file is closed on return).

    Raises FileNotFoundError for a missing file and ValueError for a file that is not netCDF
    or has no ``run`` dimension.
    """
    path = Path(path)
    if not path.is_file():
        raise FileNotFoundError(f"results file {str(path)!r} does not exist")
    try:
        with xr.open_dataset(path, engine="netcdf4") as f:
            ds = f.load()
    except Exception as exc:  # netCDF4 raises OSError/ValueError/RuntimeError variants
        raise ValueError(f"results file {str(path)!r} is not a readable netCDF4 file ({exc})") from None
    if "run" not in ds.dims:
        raise ValueError(f"results file {str(path)!r} has no 'run' dimension (dims: {list(ds.dims)})")
    return ds


def merge_results(*datasets: xr.Dataset) -> xr.Dataset:
    """Concatenate results along ``run`` and drop entries that are exact duplicates (all variables equal).

    Entries that share a run key (:data:`KEY`) but differ elsewhere are kept; :func:`validate`
    reports them.  Attributes are those of the first Dataset, with ``synthetic`` = "yes" if any
    input is synthetic and a ``history`` line appended.
    """
    if not datasets:
        raise ValueError("merge_results needs at least one Dataset")
    ds = xr.concat(list(datasets), dim="run", data_vars="all", join="outer",
                   combine_attrs="override")
    n = ds.sizes["run"]
    rows = [tuple(_hashable(ds[v].values[i]) for v in ds.data_vars) for i in range(n)]
    seen, keep = set(), []
    for i, row in enumerate(rows):
        if row not in seen:
            seen.add(row)
            keep.append(i)
    ds = ds.isel(run=keep)
    if any(d.attrs.get("synthetic") == "yes" for d in datasets):
        ds.attrs["synthetic"] = "yes"
    now = datetime.now(timezone.utc).strftime("%Y-%m-%dT%H:%M:%SZ")
    ds.attrs["history"] = (ds.attrs.get("history", "") +
                           f"\n{now} merged {len(datasets)} files, {n - len(keep)} exact duplicates dropped").strip()
    return ds


def _hashable(v):
    if isinstance(v, float) and math.isnan(v):
        return "nan"
    if isinstance(v, np.floating) and np.isnan(v):
        return "nan"
    return v.item() if hasattr(v, "item") else v


def _runs(idx, n) -> str:
    idx = list(idx)
    shown = ", ".join(str(i) for i in idx[:5]) + (", ..." if len(idx) > 5 else "")
    return f"run {shown} ({len(idx)} of {n})"


def _quantise(x: np.ndarray) -> np.ndarray:
    """Floats rounded to a 2^-20 (~1e-6) relative mantissa step, for grouping nearly equal values."""
    m, e = np.frexp(np.asarray(x, dtype=float))
    return np.ldexp(np.round(m * 2.0**20) / 2.0**20, e)


def group_indices(ds: xr.Dataset, by=GROUP) -> list[tuple[tuple, np.ndarray]]:
    """Indices of the runs in each group of equal ``by`` values.

    Strings and integers must be equal; floats are compared after rounding to a relative step of 2^-20
    (~1e-6), so values written with a few digits of round-off fall into one group.  Returns a
    list of (key, indices), key = tuple of the group's values (first member's), sorted by key.
    O(n) in the number of runs.
    """
    cols = []
    for v in by:
        vals = ds[v].values
        if vals.dtype.kind in "OUS":
            cols.append(vals.astype(str))
        elif vals.dtype.kind in "iub":
            cols.append(vals)  # integers (particle counts, seeds): exact
        else:
            cols.append(_quantise(vals))
    groups: dict[tuple, list] = {}
    for i, key in enumerate(zip(*[c.tolist() for c in cols])):
        groups.setdefault(key, []).append(i)
    raw = [ds[v].values for v in by]
    out = [(tuple(_hashable(r[m[0]]) for r in raw), np.array(m)) for m in groups.values()]
    out.sort(key=lambda t: tuple(str(x) if isinstance(x, str) else float(x) for x in t[0]))
    return out


def validate(ds: xr.Dataset, min_group_size: int = 3) -> list[str]:
    """Problems of a results Dataset, one line each (an empty list means valid).

    Checks: missing variables and ``run`` dimension, wrong ``units`` attributes, NaNs and
    infinities, duplicate run keys (:data:`KEY`, particle counts included), non-positive
    radii/masses/speeds, angles outside [0, 90),
    unknown materials (not in Tables I-II), masses of remnants above the target mass or negative,
    M_lif > M_lr, Q inconsistent with m_p v^2 / (2 M_pb) (relative 1e-6), and
    (material, velocity, radius, angle, n_target_particles) groups (:data:`GROUP`) with fewer than
    ``min_group_size`` runs (Section 4.1 needs three runs per Q_D*, at each resolution).
    """
    problems: list[str] = []
    if "run" not in ds.dims:
        return [f"no 'run' dimension (dims: {list(ds.dims)})"]
    n = ds.sizes["run"]
    if n == 0:
        return ["the file has no runs (run dimension of length 0)"]
    missing = [v for v in VARIABLES if v not in ds.variables]
    if missing:
        problems.append(f"missing variables: {', '.join(missing)}")
    present = [v for v in VARIABLES if v in ds.variables]
    for v in present:
        units = ds[v].attrs.get("units")
        want = VARIABLES[v][1]
        if units is None:
            problems.append(f"variable {v} has no units attribute (expected {want!r})")
        elif str(units).strip() != want:
            problems.append(f"variable {v} has units {units!r}, expected {want!r}")
        if ds[v].dims != ("run",):
            problems.append(f"variable {v} has dims {ds[v].dims}, expected ('run',)")
    for v in present:
        if VARIABLES[v][0] == "f8":
            x = np.asarray(ds[v].values, dtype=float)
            bad = np.flatnonzero(~np.isfinite(x))
            if v in ("end_time", "wall_time"):
                continue  # optional provenance: NaN means "not recorded"
            if bad.size:
                problems.append(f"NaN or infinite {v} at {_runs(bad, n)}")
    for v in ("target_radius", "target_mass", "impactor_radius", "impactor_mass", "velocity", "Q"):
        if v in ds.variables:
            x = np.asarray(ds[v].values, dtype=float)
            bad = np.flatnonzero(np.isfinite(x) & (x <= 0))
            if bad.size:
                problems.append(f"non-positive {v} at {_runs(bad, n)} (must be > 0)")
    for v in ("largest_remnant_mass", "largest_intact_fragment_mass", "largest_remnant_speed"):
        if v in ds.variables:
            x = np.asarray(ds[v].values, dtype=float)
            bad = np.flatnonzero(np.isfinite(x) & (x < 0))
            if bad.size:
                problems.append(f"negative {v} at {_runs(bad, n)}")
    if "angle" in ds.variables:
        x = np.asarray(ds["angle"].values, dtype=float)
        bad = np.flatnonzero(np.isfinite(x) & ((x < 0) | (x >= 90)))
        if bad.size:
            problems.append(f"angle outside [0, 90) degree at {_runs(bad, n)}")
    known = set(material_names())
    for v in ("material", "impactor_material"):
        if v in ds.variables:
            vals = [str(s) for s in ds[v].values]
            unknown = sorted({s for s in vals if s not in known})
            if unknown:
                problems.append(f"unknown {v} {', '.join(map(repr, unknown))}; known: {', '.join(sorted(known))}")
    if {"largest_remnant_mass", "target_mass"} <= set(ds.variables):
        lr, mt = ds["largest_remnant_mass"].values, ds["target_mass"].values
        bad = np.flatnonzero(lr > mt * (1 + 1e-12))
        if bad.size:
            problems.append(f"largest_remnant_mass exceeds target_mass at {_runs(bad, n)}")
    if {"largest_remnant_mass", "largest_intact_fragment_mass"} <= set(ds.variables):
        lr, lif = ds["largest_remnant_mass"].values, ds["largest_intact_fragment_mass"].values
        bad = np.flatnonzero(lif > lr * (1 + 1e-12))
        if bad.size:
            problems.append(f"largest_intact_fragment_mass exceeds largest_remnant_mass at {_runs(bad, n)}")
    if {"Q", "impactor_mass", "velocity", "target_mass"} <= set(ds.variables):
        with np.errstate(all="ignore"):
            q = ds["Q"].values
            qq = 0.5 * ds["impactor_mass"].values * ds["velocity"].values ** 2 / ds["target_mass"].values
            bad = np.flatnonzero(np.isfinite(q) & np.isfinite(qq) & (np.abs(q - qq) > _Q_RTOL * np.abs(qq)))
        if bad.size:
            problems.append(f"Q differs from impactor_mass velocity^2 / (2 target_mass) at {_runs(bad, n)}")
    if set(KEY) <= set(ds.variables):
        keys = group_indices(ds, KEY)
        dups = [idx for _, idx in keys if idx.size > 1]
        if dups:
            shown = "; ".join("runs " + ", ".join(map(str, d)) for d in dups[:3])
            problems.append(f"{len(dups)} duplicate run keys ({', '.join(KEY)}): "
                            f"{shown}{' ...' if len(dups) > 3 else ''}")
    if set(GROUP) <= set(ds.variables) and min_group_size > 1:
        small = [(k, idx) for k, idx in group_indices(ds, GROUP) if idx.size < min_group_size]
        if small:
            k, idx = small[0]
            problems.append(
                f"{len(small)} (material, velocity, radius, angle, n_target_particles) groups have fewer than "
                f"{min_group_size} runs, e.g. {k[0]} {float(k[1]) / 1e5:g} km/s R={float(k[2]):g} cm "
                f"angle={float(k[3]):g} deg N_t={int(k[4])} with {idx.size} run(s)"
            )
    return problems
