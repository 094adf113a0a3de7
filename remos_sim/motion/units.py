"""Length units and up axes of imported motion: file units to metres, Y up to Z up.

remos_sim works in metres with Z up (SPEC "Units and frames"); importers call these on the way in.
"""

from __future__ import annotations

import numpy as np

from remos_sim.errors import InputError

# Metres per file unit. CMU's BVH conversion uses 1/0.45 inch = 0.05644 m per unit
# (../shared/data/cmu_pairs/README.md).
UNIT_SCALES: dict[str, float] = {
    "m": 1.0,
    "cm": 0.01,
    "mm": 0.001,
    "inch": 0.0254,
    "cmu": 0.0254 / 0.45,
}
UNIT_CHOICES = ("auto", *UNIT_SCALES)

# Standing heights [m] `auto` accepts. With these bounds no two units overlap: cmu covers
# 17.7-39.0 file units, inch 39.4-86.6, cm 100-220, mm 1000-2200, m 1.0-2.2.
PLAUSIBLE_HEIGHT_M = (1.0, 2.2)
_TYPICAL_HEIGHT_M = 1.7

# Y up -> Z up: (x, y, z) -> (x, -z, y), a +90 degree rotation about X (det +1: stays right-handed).
Y_UP_TO_Z_UP = np.array([[1.0, 0.0, 0.0], [0.0, 0.0, -1.0], [0.0, 1.0, 0.0]])
UP_AXES = ("y", "z")


def unit_scale(units: str) -> float:
    """Metres per file unit of a named unit (not ``auto``)."""
    try:
        return UNIT_SCALES[units]
    except KeyError:
        raise InputError(f"unknown units {units!r}; expected one of {', '.join(UNIT_SCALES)}") from None


# Standing heights [m] an explicit --units must give; outside them the units are surely wrong.
CHECKED_HEIGHT_M = (1.0, 2.3)


def check_height(height: float, units: str, *, what: str = "the person") -> None:
    """Refuses explicit `units` that make a standing height of `height` file units implausible.

    Raises:
      InputError: the height in metres is outside :data:`CHECKED_HEIGHT_M`; the message gives the height
        found and the units that would give a plausible one.
    """
    lo, hi = CHECKED_HEIGHT_M
    h = height * unit_scale(units)
    if lo <= h <= hi:
        return
    fits = [u for u, s in UNIT_SCALES.items() if PLAUSIBLE_HEIGHT_M[0] <= height * s <= PLAUSIBLE_HEIGHT_M[1]]
    tried = (f"try --units {' or '.join(fits)} (or auto)" if fits else "no unit gives a 1.0-2.2 m person; check "
             "the file")
    raise InputError(f"with --units {units}, {what} stands {h:.3g} m tall ({height:.4g} file units), outside "
                     f"{lo}-{hi} m; {tried}")


def guess_units(height: float, *, what: str = "the person") -> str:
    """The unit that makes a standing height of `height` file units plausible (1.0 to 2.2 m).

    Raises:
      InputError: if no unit gives a plausible height (the message lists what each would give).
    """
    lo, hi = PLAUSIBLE_HEIGHT_M
    fits = [u for u, s in UNIT_SCALES.items() if lo <= height * s <= hi]
    if not fits:
        tried = ", ".join(f"{u}: {height * s:.3g} m" for u, s in UNIT_SCALES.items())
        raise InputError(
            f"cannot guess the units of {what}: its standing height is {height:.4g} file units, and no unit "
            f"gives {lo}-{hi} m ({tried}); pass --units explicitly"
        )
    return min(fits, key=lambda u: abs(np.log(height * UNIT_SCALES[u] / _TYPICAL_HEIGHT_M)))


def up_to_z(points: np.ndarray, up: str) -> np.ndarray:
    """(..., 3) points of a `up`-up frame (``"y"`` or ``"z"``) in the Z-up world frame."""
    if up == "z":
        return np.asarray(points)
    if up == "y":
        return np.asarray(points) @ Y_UP_TO_Z_UP.T
    raise InputError(f"unknown up axis {up!r}; expected one of {', '.join(UP_AXES)}")


def vertical_extent(points: np.ndarray, up: str) -> float:
    """Extent [file units] of (..., P, 3) points along the up axis (max over leading dims)."""
    z = up_to_z(points, up)[..., 2]
    return float(np.max(z.max(axis=-1) - z.min(axis=-1)))
