"""The damage rule at the cap as a recorded benchmark setting (``sph.physics.fracture.damage``).

Benchmarks that recorded runs before the rule was a solver option (``damage_cap``) read those
records as the earlier rule; new runs take ``--damage-cap`` (default: the solver's)."""
from __future__ import annotations

from sph.physics.fracture.damage import CAP_RULES, FractureParams
from sph.runs.solver import EARLIER_DEFAULTS

#: the rule of records written before the option existed
EARLIER = EARLIER_DEFAULTS["damage_cap"]
#: the sentence the benchmarks' tables use for the two rules
NOTE = (f"damage rule at the cap (solver option `damage_cap`, `sph.physics.fracture.damage`): `{EARLIER}` is the "
        "earlier rule, which stalls midpoint particles just below their cap; "
        f"`{FractureParams.cap_rule}` is the default")


def rule_of(record: dict) -> str:
    """The damage rule at the cap a record was made with."""
    return record.get("damage_cap", EARLIER)


def add_option(ap) -> None:
    """``--damage-cap`` for the new runs of a benchmark."""
    ap.add_argument("--damage-cap", default=FractureParams.cap_rule, choices=list(CAP_RULES),
                    help=f"the damage rule at the cap of the new runs (default {FractureParams.cap_rule}, "
                         "sph.physics.fracture.damage)")
