"""The layer catalogue: one home for every layer's metadata and presentation.

This module is the catalogue's API (lookup, CF attributes, the layer sets); the entries are
in :mod:`hazardmap.fields.layer_entries`, the :class:`Layer` / :class:`LayerClass` types in
:mod:`hazardmap.fields.layer_types` (both re-exported here).

Per layer: units, long name, CF ``standard_name``/``comment``/``valid_range``, the classes of
a categorical layer (CF ``flag_values``/``flag_meanings``, colour and legend label of each),
whether it is in the standard GeoTIFF set, its overview resampling and its QGIS style kind.
Writers, maps and styles read it; no kernel carries layer metadata.

The NetCDF attributes are those the modules used before the catalogue (issue 11); one choice:
``snow_depth`` had two long names (``fields/hazard.py`` and ``io/rasters.depth_array``);
the catalogue keeps the one the written ``hazard.nc`` carried, ``fields/hazard.py``'s.

Class palette (issue 14): ``hazard_class`` is a perceptually ordered sequential ramp, light →
dark in hazard order, after ColorBrewer YlOrRd (Brewer 2003): 0 no collapse domain (no snow)
opaque **white**, 1 stable yellow ``#fecc5c`` (YlOrRd), 2 remote-trigger zone red-orange
``#e81e00``, 3 triggerable dark red ``#67000d`` (the darkest of ColorBrewer Reds). There is no
green ("safe"). Outside the DEM (nodata, 255) is **transparent**: maps show the light-grey
hatched background :data:`OUTSIDE_COLOUR` there, QGIS its canvas colour — so "no snow"
(white) and "outside the DEM" (grey, hatched) differ. The ``change`` classes use ColorBrewer
RdBu: reds for more hazard, blues for less, dark for the triggerable state, light for the
remote-trigger state; unchanged is transparent. Under simulated
deuteranopia, protanopia and tritanopia (Machado et al. 2009, severity 1) every pair of
classes keeps a CIEDE2000 ΔE ≥ 20, opaque over white and at :data:`CLASS_ALPHA` over
hillshade greys (``tests/io/test_palette.py``).
"""

from __future__ import annotations

from collections.abc import Mapping
from types import MappingProxyType

import numpy as np

from hazardmap.fields.layer_entries import (
    ENTRIES,
    EXPOSURE_COLOURS,
    FLAG_ON_COLOUR,
    MODEL_LAYERS,
    RUNOUT_LAYERS,
    SEASON_LAYERS,
    STANDARD_LAYERS,
    TERRAIN_LAYERS,
)
from hazardmap.fields.layer_types import (
    FLAG_NODATA,
    Group,
    Layer,
    LayerClass,
    Resampling,
    StyleKind,
)
from hazardmap.fields.palette import (
    CLASS_ALPHA,
    NODATA_COLOUR,
    OUTSIDE_COLOUR,
    PROBABILITY_RAMP,
    QUALITATIVE,
    RGBA,
    STRESS_RATIO_RAMP,
    TRANSPARENT,
    Ramp,
    fitted_ramp,
    stress_ratio_range,
)
from hazardmap.kernels.classification import HazardClass

#: Every layer hazardmap writes, by name.
LAYERS: Mapping[str, Layer] = MappingProxyType({lay.name: lay for lay in ENTRIES})

ALL_LAYERS = STANDARD_LAYERS + MODEL_LAYERS
#: Categorical (uint8) scenario layers; their nodata is :data:`FLAG_NODATA`.
CATEGORICAL = tuple(n for n in ALL_LAYERS if LAYERS[n].categorical)

#: Class colours of ``hazard_class`` (value → RGBA), nodata included.
CLASS_COLOURS: Mapping[int, RGBA] = MappingProxyType(
    {**LAYERS["hazard_class"].colours(), HazardClass.NODATA: NODATA_COLOUR}
)
#: Legend labels of ``hazard_class`` (value → label).
HAZARD_CLASS_LABELS: Mapping[int, str] = MappingProxyType(LAYERS["hazard_class"].labels())


def layer(name: str) -> Layer:
    """The catalogue entry of a layer.

    Raises:
        KeyError: a name that is not in the catalogue (the message lists the known names).
    """
    try:
        return LAYERS[name]
    except KeyError:
        raise KeyError(f"no layer {name!r} in the catalogue; known: {', '.join(LAYERS)}") from None


def cf_attrs(name: str) -> dict[str, object]:
    """CF attributes of a layer (a fresh dict; flag values and valid range as numpy arrays)."""
    lay = layer(name)
    attrs: dict[str, object] = {}
    if lay.units is not None:
        attrs["units"] = lay.units
    attrs["long_name"] = lay.long_name
    if lay.standard_name is not None:
        attrs["standard_name"] = lay.standard_name
    if lay.comment is not None:
        attrs["comment"] = lay.comment
    if lay.valid_range is not None:
        attrs["valid_range"] = np.array(lay.valid_range, dtype=np.float32)
    if lay.categorical:
        attrs["flag_values"] = np.array([c.value for c in lay.classes], dtype=np.uint8)
        attrs["flag_meanings"] = " ".join(c.meaning for c in lay.classes)
    return attrs


def geotiff_standard(group: Group) -> tuple[str, ...]:
    """The layers of ``group`` written as GeoTIFF by default (``geotiff_layers = "standard"``)."""
    return tuple(n for n, lay in LAYERS.items() if lay.group == group and lay.geotiff_default)


__all__ = [  # the palette's names are re-exported: the catalogue is what maps and styles read
    "ALL_LAYERS",
    "CATEGORICAL",
    "CLASS_ALPHA",
    "CLASS_COLOURS",
    "EXPOSURE_COLOURS",
    "FLAG_NODATA",
    "FLAG_ON_COLOUR",
    "HAZARD_CLASS_LABELS",
    "LAYERS",
    "MODEL_LAYERS",
    "NODATA_COLOUR",
    "OUTSIDE_COLOUR",
    "PROBABILITY_RAMP",
    "QUALITATIVE",
    "RGBA",
    "RUNOUT_LAYERS",
    "SEASON_LAYERS",
    "STANDARD_LAYERS",
    "STRESS_RATIO_RAMP",
    "TERRAIN_LAYERS",
    "TRANSPARENT",
    "Group",
    "Layer",
    "LayerClass",
    "Ramp",
    "Resampling",
    "StyleKind",
    "cf_attrs",
    "fitted_ramp",
    "geotiff_standard",
    "layer",
    "stress_ratio_range",
]
