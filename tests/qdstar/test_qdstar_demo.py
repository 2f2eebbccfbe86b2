"""`python -m qdstar.demo` prints the tables and fits the shipped synthetic example."""
import os
import subprocess
import sys

import xarray as xr

from qdstar.tables import data_path


def test_demo_runs(tmp_path):
    r = subprocess.run([sys.executable, "-m", "qdstar.demo", "--output", str(tmp_path / "out")],
                       capture_output=True, text=True, env={**os.environ, "MPLBACKEND": "Agg"}, timeout=300)
    assert r.returncode == 0, r.stderr
    assert "Table IV: R_weak" in r.stdout and "Table III (fitted)" in r.stdout
    assert (tmp_path / "out" / "fit.nc").is_file()
    assert len(list((tmp_path / "out" / "figures").glob("*.png"))) == 12


def test_shipped_example_is_labelled_synthetic():
    with xr.open_dataset(data_path("example_campaign_synthetic.nc")) as ds:
        assert ds.attrs["synthetic"] == "yes"
        assert "SYNTHETIC" in ds.attrs["title"]
        assert ds.sizes["run"] == 360
