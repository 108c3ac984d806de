"""The layer catalogue's types: :class:`Layer` and :class:`LayerClass` (see
:mod:`hazardmap.fields.layers`, which re-exports them; the entries are in
:mod:`hazardmap.fields.layer_entries`)."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Literal

from hazardmap.fields.palette import RGBA, Ramp

#: ``season``: the season products of a time-series run (issue 17), on (y, x).
Group = Literal["terrain", "scenario", "change", "season"]
StyleKind = Literal["paletted", "pseudocolor", "none"]
Resampling = Literal["MODE", "NEAREST", "AVERAGE"]

#: Nodata value of the uint8 categorical layers.
FLAG_NODATA = 255


@dataclass(frozen=True)
class LayerClass:
    """One class of a categorical layer."""

    value: int  #: the uint8 cell value (CF ``flag_values`` entry)
    meaning: str  #: CF ``flag_meanings`` word
    label: str  #: human-readable legend label
    colour: RGBA  #: map / colour-table / QGIS colour


@dataclass(frozen=True)
class Layer:
    """Metadata and presentation of one output layer."""

    name: str
    long_name: str
    group: Group
    units: str | None = None
    standard_name: str | None = None
    comment: str | None = None
    valid_range: tuple[float, float] | None = None  #: written as float32
    classes: tuple[LayerClass, ...] = ()  #: non-empty for categorical (uint8) layers
    geotiff_default: bool = False  #: in the ``geotiff_layers = "standard"`` set
    circular: bool = False  #: angles on a circle: overviews pick, never average
    ramp: Ramp | None = None  #: QGIS pseudocolor ramp of a float layer
    ramp_centre_label: str = ""  #: legend label of the ramp's centre value

    @property
    def categorical(self) -> bool:
        """True for class layers (uint8, CF flags, nodata :data:`FLAG_NODATA`)."""
        return bool(self.classes)

    @property
    def overview_resampling(self) -> Resampling:
        """GeoTIFF overview resampling: MODE (classes), NEAREST (angles), AVERAGE (rest)."""
        if self.categorical:
            return "MODE"
        return "NEAREST" if self.circular else "AVERAGE"

    @property
    def style(self) -> StyleKind:
        """QGIS style kind: paletted (classes), pseudocolor (a ramp) or none."""
        if self.categorical:
            return "paletted"
        return "pseudocolor" if self.ramp is not None else "none"

    def colours(self) -> dict[int, RGBA]:
        """Class value → colour."""
        return {c.value: c.colour for c in self.classes}

    def labels(self) -> dict[int, str]:
        """Class value → legend label."""
        return {c.value: c.label for c in self.classes}

    def meanings(self) -> dict[int, str]:
        """Class value → CF flag meaning."""
        return {c.value: c.meaning for c in self.classes}
