"""qdstar.atomic: the one implementation of atomic (and thread-safe netCDF) writes."""
import threading

import numpy as np
import pytest
import xarray as xr

from qdstar.atomic import write_dataset, write_text


def test_failed_write_leaves_old_file_and_no_temporary(tmp_path):
    p = tmp_path / "a.txt"
    write_text(p, "old")

    class Boom(Exception):
        pass

    ds = xr.Dataset({"x": ("n", np.arange(3.0))})
    target = tmp_path / "d.nc"
    write_dataset(ds, target)
    bad = xr.Dataset({"x": ("n", np.arange(3.0))})
    bad["x"].attrs["bad"] = object()          # not serialisable: to_netcdf raises
    with pytest.raises(Exception):
        write_dataset(bad, target)
    assert p.read_text() == "old"
    assert xr.load_dataset(target)["x"].values.tolist() == [0.0, 1.0, 2.0]
    assert sorted(f.name for f in tmp_path.iterdir()) == ["a.txt", "d.nc"]


def test_concurrent_netcdf_writes_from_threads(tmp_path):
    """netCDF-C/HDF5 are not thread-safe; in-process dask workers write concurrently."""
    errors = []

    def work(k):
        try:
            for i in range(15):
                ds = xr.Dataset({"v": ("n", np.full(200, float(k * 100 + i))),
                                 "name": ("n", np.array([f"run-{k}-{i}-{j}" for j in range(200)], dtype=object))})
                write_dataset(ds, tmp_path / f"t{k}_{i}.nc")
        except Exception as exc:  # pragma: no cover - the failure being tested for
            errors.append(exc)

    threads = [threading.Thread(target=work, args=(k,)) for k in range(4)]
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    assert not errors
    for k in range(4):
        for i in range(15):
            assert float(xr.load_dataset(tmp_path / f"t{k}_{i}.nc")["v"][0]) == k * 100 + i
