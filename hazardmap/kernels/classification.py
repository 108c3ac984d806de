"""Hazard classification of each cell (categorical layer ``hazard_class``)."""

from __future__ import annotations

from enum import IntEnum

import numpy as np
import numpy.typing as npt

BoolArray = npt.NDArray[np.bool_]


class HazardClass(IntEnum):
    """Values of the ``hazard_class`` layer (uint8)."""

    NO_SNOW = 0  #: no collapse domain: depth below the continuous-weak-layer minimum
    STABLE = 1  #: collapse clots (τ < τ*): whumpf only, not connected to a trigger
    REMOTE_TRIGGER = 2  #: flat collapse zone connected through the weak layer to a trigger
    TRIGGERABLE = 3  #: τ > τ*: a collapse stays fluid and the slab glides
    NODATA = 255  #: no valid terrain or depth


#: CF flag meanings, in the order of :class:`HazardClass` values.
FLAG_MEANINGS = {
    HazardClass.NO_SNOW: "no_collapse_domain",
    HazardClass.STABLE: "stable_whumpf_only",
    HazardClass.REMOTE_TRIGGER: "remote_trigger_zone",
    HazardClass.TRIGGERABLE: "triggerable",
}

#: RGBA colours of the classes for maps and GeoTIFF colour tables.
CLASS_COLOURS: dict[int, tuple[int, int, int, int]] = {
    HazardClass.NO_SNOW: (255, 255, 255, 0),
    HazardClass.STABLE: (120, 190, 120, 255),
    HazardClass.REMOTE_TRIGGER: (255, 170, 0, 255),
    HazardClass.TRIGGERABLE: (220, 30, 30, 255),
    HazardClass.NODATA: (0, 0, 0, 0),
}


def hazard_class(
    valid: BoolArray, domain: BoolArray, trig: BoolArray, remote: BoolArray
) -> npt.NDArray[np.uint8]:
    """Hazard class per cell (uint8, see :class:`HazardClass`).

    Args:
        valid: cells with valid terrain, slope and depth.
        domain: collapse domain W.
        trig: triggerable cells T ⊆ W.
        remote: remote-trigger cells R ⊆ W ∖ T.

    Returns:
        0 no collapse domain, 1 stable, 2 remote-trigger zone, 3 triggerable, 255 nodata.
    """
    out = np.full(valid.shape, HazardClass.NODATA, dtype=np.uint8)
    out[valid] = HazardClass.NO_SNOW
    out[valid & domain] = HazardClass.STABLE
    out[valid & remote] = HazardClass.REMOTE_TRIGGER
    out[valid & trig] = HazardClass.TRIGGERABLE
    return out
