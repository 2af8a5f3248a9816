"""The software a result was produced with: Python and the packages that shape the numbers.

Results are bit-reproducible only within one set of these versions. Across two installs the
same code and seed discovered the shelf's failure dataset with the same failures, types and
run count but other bytes in every state file, and PPO's cluttered-shelf RC seed 0 gave 47.5
and 44.5 %. So runs, evaluations, failure datasets and nominal-prefix caches record them, and
the report names runs that differ.
"""

from __future__ import annotations

import platform
from importlib import metadata

# distributions whose versions can change a trained policy or a simulated outcome
PACKAGES = (
    "rc-bullet",
    "numpy",
    "torch",
    "stable-baselines3",
    "gymnasium",
    "pybullet",
    "pin",
    "lightgbm",
    "scipy",
)


def versions() -> dict[str, str]:
    """``{"python": ..., package: version}``; a package not installed reads "absent"."""
    out = {"python": platform.python_version()}
    for name in PACKAGES:
        try:
            out[name] = metadata.version(name)
        except metadata.PackageNotFoundError:
            out[name] = "absent"
    return out


def differences(records: list[dict[str, str] | None]) -> dict[str, list[str]]:
    """``{name: sorted distinct versions}`` over the records that disagree on ``name``; a
    record that is ``None`` (a run from before versions were recorded) reads "unrecorded"."""
    known = [r for r in records if r]
    names = sorted({k for r in known for k in r})
    out = {}
    for name in names:
        seen = {r.get(name, "unrecorded") for r in known}
        if len(known) < len(records):
            seen.add("unrecorded")
        if len(seen) > 1:
            out[name] = sorted(seen)
    return out
