"""Demo of the qdstar toolkit: ``python -m qdstar.demo [--output DIR]``.

1. prints Tables III and IV as computed from ``data/`` (``qdstar table``);
2. prints a threshold of the built-in laws (``qdstar threshold``);
3. runs ``qdstar fit`` on the shipped example campaign ``data/example_campaign_synthetic.nc``
   (SYNTHETIC: generated from the Table III laws with 10 % noise, not simulation results),
   writing ``DIR/fit.nc`` and the figures into ``DIR/figures/`` (default DIR = ``demo_output``).

The example campaign is regenerated, bit for bit from its seed, by::

    python -m qdstar.demo --regenerate-example

which runs ``python -m qdstar.synthetic`` with the arguments in :data:`EXAMPLE_ARGS`.
"""
from __future__ import annotations

import argparse
import sys
from pathlib import Path

from . import cli, synthetic
from .tables import data_path

__all__ = ["EXAMPLE", "EXAMPLE_ARGS", "main"]

EXAMPLE = "example_campaign_synthetic.nc"
#: arguments of ``python -m qdstar.synthetic`` that produce the shipped example (output appended)
EXAMPLE_ARGS = ["--law", "basalt:5km/s", "--law", "basalt:3km/s", "--law", "ice:3km/s",
                "--noise", "0.1", "--seed", "1999"]


def regenerate_example(path=None) -> Path:
    """Write the example campaign (default: into the package's data directory)."""
    if path is None:
        path = Path(__file__).resolve().parent.parent / "data" / EXAMPLE
    rc = synthetic.main(EXAMPLE_ARGS + ["-o", str(path)])
    if rc != 0:
        raise SystemExit(rc)
    return Path(path)


def main(argv=None) -> int:
    p = argparse.ArgumentParser(prog="python -m qdstar.demo", description="qdstar demo")
    p.add_argument("--output", default="demo_output", help="output directory (default demo_output)")
    p.add_argument("--regenerate-example", action="store_true", help="rewrite data/" + EXAMPLE + " and exit")
    args = p.parse_args(argv)
    if args.regenerate_example:
        regenerate_example()
        return 0
    out = Path(args.output)
    print("=" * 100)
    print("qdstar table: the paper's Tables III and IV from data/")
    print("=" * 100)
    rc = cli.main(["table"])
    print()
    print("qdstar threshold --material basalt --velocity 3km/s --radius 3cm 100m 1km 100km")
    rc |= cli.main(["threshold", "--material", "basalt", "--velocity", "3km/s",
                    "--radius", "3cm", "100m", "1km", "100km"])
    try:
        example = data_path(EXAMPLE)
    except FileNotFoundError:
        print(f"qdstar demo: error: the example campaign {EXAMPLE} is missing; "
              "run python -m qdstar.demo --regenerate-example", file=sys.stderr)
        return 2
    print()
    print("=" * 100)
    print(f"qdstar fit {EXAMPLE} -o {out / 'fit.nc'} --plots {out / 'figures'}")
    print("(SYNTHETIC example campaign generated from the Table III laws with 10 % noise;")
    print(" the fit should recover them within the printed 1-sigma errors)")
    print("=" * 100)
    sys.stdout.flush()
    rc |= cli.main(["fit", str(example), "-o", str(out / "fit.nc"), "--plots", str(out / "figures")])
    return rc


if __name__ == "__main__":
    sys.exit(main())
