"""The layer catalogue's entries (the table; :mod:`hazardmap.fields.layers` is the lookup API
and documents the palette choices). Entries keep their order; a new family of layers is
appended in one block."""

from __future__ import annotations

from hazardmap.fields.layer_types import Layer, LayerClass
from hazardmap.fields.palette import (
    PROBABILITY_RAMP,
    RGBA,
    STRESS_RATIO_RAMP,
    TRANSPARENT,
)
from hazardmap.kernels.classification import (
    CHANGE_MEANINGS,
    FLAG_MEANINGS,
    ChangeClass,
    HazardClass,
)

_HAZARD_LABELS = {
    HazardClass.NO_SNOW: "no collapse domain (no snow, or no weak layer)",
    HazardClass.STABLE: "stable: clots, whumpf only",
    HazardClass.REMOTE_TRIGGER: "remote-trigger zone",
    HazardClass.TRIGGERABLE: "triggerable (τ > τ*)",
}
_HAZARD_COLOURS: dict[HazardClass, RGBA] = {
    HazardClass.NO_SNOW: (255, 255, 255, 255),
    HazardClass.STABLE: (254, 204, 92, 255),
    HazardClass.REMOTE_TRIGGER: (232, 30, 0, 255),
    HazardClass.TRIGGERABLE: (103, 0, 13, 255),
}
#: Colour of the "1" class of the 0/1 flag layers (``triggerable``, ``remote_trigger``):
#: the triggerable class colour.
FLAG_ON_COLOUR: RGBA = _HAZARD_COLOURS[HazardClass.TRIGGERABLE]
_CHANGE_COLOURS: dict[ChangeClass, RGBA] = {
    ChangeClass.UNCHANGED: TRANSPARENT,
    ChangeClass.NEWLY_TRIGGERABLE: (178, 24, 43, 255),
    ChangeClass.NO_LONGER_TRIGGERABLE: (5, 48, 97, 255),
    ChangeClass.NEWLY_REMOTE_TRIGGER: (239, 138, 98, 255),
    ChangeClass.NO_LONGER_REMOTE_TRIGGER: (103, 169, 207, 255),
}


def _flag_classes(off: str, on: str, colour: RGBA = FLAG_ON_COLOUR) -> tuple[LayerClass, ...]:
    return (
        LayerClass(0, off, off.replace("_", " "), TRANSPARENT),
        LayerClass(1, on, on.replace("_", " "), colour),
    )


_HAZARD_CLASSES = tuple(
    LayerClass(int(k), m, _HAZARD_LABELS[k], _HAZARD_COLOURS[k]) for k, m in FLAG_MEANINGS.items()
)
_CHANGE_CLASSES = tuple(
    LayerClass(int(k), m, m.replace("_", " "), _CHANGE_COLOURS[k])
    for k, m in CHANGE_MEANINGS.items()
)

_TERRAIN = (
    Layer(
        "elevation",
        "surface elevation",
        "terrain",
        units="m",
        standard_name="surface_altitude",
    ),
    Layer(
        "slope",
        "slope angle (Horn 1981)",
        "terrain",
        units="degree",
        comment="Horn (1981) 3x3 stencil as gdaldem slope -compute_edges; metric cell sizes",
        geotiff_default=True,
    ),
    Layer(
        "aspect",
        "slope aspect, clockwise from north, direction the slope faces",
        "terrain",
        units="degree",
        comment="NaN on flat cells (zero gradient)",
        circular=True,
    ),
)

_STANDARD = (
    Layer(
        "snow_depth",
        "vertical snow depth (slab depth measured vertically, h_parallel)",
        "scenario",
        units="m",
        standard_name="surface_snow_thickness",
        geotiff_default=True,
    ),
    Layer(
        "slab_thickness",
        "slope-normal slab thickness h = h_parallel cos(alpha)",
        "scenario",
        units="m",
    ),
    Layer(
        "shear_stress",
        "weak-layer shear stress tau = rho g h_parallel sin(alpha) cos(alpha) (eq. 13)",
        "scenario",
        units="Pa",
    ),
    Layer(
        "stress_ratio",
        "ratio of weak-layer shear stress to critical stress tau/tau_star",
        "scenario",
        units="1",
        geotiff_default=True,
        ramp=STRESS_RATIO_RAMP,
        ramp_centre_label="τ = τ*",
    ),
    Layer(
        "triggerable",
        "triggerable: collapse domain with tau > tau_star (layer stays fluid)",
        "scenario",
        classes=_flag_classes("not_triggerable", "triggerable"),
        geotiff_default=True,
    ),
    Layer(
        "remote_trigger",
        "remote-trigger zone: flat collapse cell connected to a triggerable cell",
        "scenario",
        classes=_flag_classes(
            "not_remote_trigger", "remote_trigger", _HAZARD_COLOURS[HazardClass.REMOTE_TRIGGER]
        ),
        geotiff_default=True,
    ),
    Layer(
        "hazard_class",
        "slab-avalanche triggering hazard class",
        "scenario",
        classes=_HAZARD_CLASSES,
        geotiff_default=True,
    ),
)

_MODEL = (
    Layer(
        "critical_stress",
        "critical weak-layer shear stress tau_star (fluid-solid transition)",
        "scenario",
        units="Pa",
    ),
    Layer(
        "critical_depth",
        "critical vertical snow depth h_crit = 2 tau_star / (rho g sin 2 alpha)",
        "scenario",
        units="m",
        comment="vertical depth above which this cell becomes triggerable; inf on flat "
        "(and vertical) cells where no depth reaches tau_star",
    ),
    Layer(
        "sigma",
        "dimensionless stress Sigma = 4 (A/B) (tau/eta0)^2",
        "scenario",
        units="1",
        comment="computed as Sigma_star (tau/tau_star)^2 with Sigma_star from eq. 10",
    ),
    Layer(
        "repulsor_nc",
        "repulsor cluster concentration N_R (where tau > tau_star)",
        "scenario",
        units="1",
        comment="a shock must drop N_C below N_R to fluidise the weak layer; NaN where "
        "tau <= tau_star (no fluid fixed point: any fluidised layer clots back)",
    ),
    Layer(
        "trigger_sensitivity",
        "trigger sensitivity N_R / N_p clipped to [0, 1]",
        "scenario",
        units="1",
        comment="1: any shock that fluidises the layer (N_C below N_p = 0.3) releases the "
        "slab; near 0: only a very strong shock does; 0 where tau <= tau_star",
    ),
)

_OPTIONAL = (
    Layer(
        "trigger_distance",
        "geodesic distance through the collapse domain to the nearest triggerable cell",
        "scenario",
        units="m",
    ),
    Layer(
        "snow_depth_input",
        "vertical snow depth before wind redistribution",
        "scenario",
        units="m",
        geotiff_default=True,
    ),
    Layer(
        "wind_exposure_sx",
        "wind exposure: maximum upwind slope Sx (Winstral et al. 2002)",
        "scenario",
        units="degree",
        comment="positive sheltered (deposition), negative exposed (scour); wind direction is "
        "where the wind comes FROM, clockwise from north",
        geotiff_default=True,
    ),
    Layer(
        "trigger_probability",
        "trigger probability P(tau > tau_star) for uncertain slab density and lognormal "
        "critical stress",
        "scenario",
        units="1",
        valid_range=(0.0, 1.0),
        geotiff_default=True,
        ramp=PROBABILITY_RAMP,
        ramp_centre_label="P = 0.5",
    ),
    Layer(
        "change",
        "change of triggering state from the base scenario to the other scenario",
        "change",
        classes=_CHANGE_CLASSES,
    ),
)

# --- issue 16: runout of the triggerable zones and the thalweg trap (fields/runout.py) ---
#: Colours of ``exposure_class`` 1–3 (runout zone, trap, release zone).
EXPOSURE_COLOURS: tuple[RGBA, RGBA, RGBA] = (
    (86, 180, 233, 255),
    (204, 0, 153, 255),
    (220, 30, 30, 255),
)
_EXPOSURE_CLASSES = (
    LayerClass(0, "not_reached", "not reached by a runout", TRANSPARENT),
    LayerClass(1, "runout_zone", "runout zone of a triggerable zone", EXPOSURE_COLOURS[0]),
    LayerClass(
        2, "trap", "trap: remote trigger inside the runout it can release", EXPOSURE_COLOURS[1]
    ),
    LayerClass(3, "release_zone", "release zone (triggerable)", EXPOSURE_COLOURS[2]),
)
_RUNOUT = (
    Layer(
        "runout_reach",
        "reached by the Flow-Py runout of a triggerable zone",
        "scenario",
        classes=_flag_classes("not_reached", "reached"),
    ),
    Layer(
        "runout_z_delta",
        "largest Flow-Py energy-line height z_delta (kinetic energy height v^2/2g)",
        "scenario",
        units="m",
        comment="NaN where no runout reaches the cell",
    ),
    Layer(
        "runout_travel_angle",
        "largest Flow-Py flow-path travel angle from a release cell",
        "scenario",
        units="degree",
        comment="atan(drop / flow-path length); NaN where no runout reaches the cell",
    ),
    Layer(
        "runout_release_zone",
        "id of the release zone whose runout brings the largest z_delta into the cell",
        "scenario",
        units="1",
        comment="release zones are the connected components of the triggerable cells, "
        "numbered from 1 in raster order; NaN where no runout reaches the cell",
    ),
    Layer(
        "exposure_class",
        "exposure to the runout of triggerable zones (trap: remote trigger that releases it)",
        "scenario",
        classes=_EXPOSURE_CLASSES,
        geotiff_default=True,
    ),
)
#: Runout layers of a workflow with a ``[runout]`` table.
RUNOUT_LAYERS = tuple(lay.name for lay in _RUNOUT)
# --- end issue 16 ---

# issue 15: where the weak layer is (written only when an extent, forest or roughness is set)
_EXTENT = (
    Layer(
        "forest_cover",
        "tree cover density on the DEM grid (forest interrupts the weak layer)",
        "terrain",
        units="percent",
        comment="tree-cover density in % (average-resampled onto the DEM), or a 0/1 forest "
        "mask; cells above [terrain] forest_cover_max_pct leave the collapse domain",
        geotiff_default=True,
    ),
    Layer(
        "weak_layer_extent",
        "weak-layer extent: aspects, elevation band, layer mask, no forest, no anchoring roughness",
        "scenario",
        comment="outside the extent there is no collapse domain (hazard_class 0)",
        classes=_flag_classes("no_weak_layer", "weak_layer"),
        geotiff_default=True,
    ),
    Layer(
        "snow_roughness",
        "snow-smoothed terrain roughness: vector ruggedness measure at the scale set by the "
        "snow depth (Veitinger et al. 2016; Sappington et al. 2007)",
        "scenario",
        units="1",
        valid_range=(0.0, 1.0),
        geotiff_default=True,
    ),
)

# --- issue 17: the season products of a time-series run (fields/season.py), on (y, x) ---
_SEASON = (
    Layer(
        "first_triggerable",
        "time at which the cell first becomes triggerable",
        "season",
    ),
    Layer(
        "first_triggerable_day",
        "days from the first step of the series to the first triggerable step",
        "season",
        units="d",
        comment="GeoTIFF form of first_triggerable (GeoTIFF has no time type); nodata where "
        "the cell is never triggerable",
        geotiff_default=True,
    ),
    Layer(
        "triggerable_steps",
        "number of time steps at which the cell is triggerable",
        "season",
        units="1",
        comment="65535 (STEPS_NODATA) where the terrain or the depth is nodata",
        geotiff_default=True,
    ),
    Layer(
        "triggerable_duration",
        "time the cell is triggerable (each step until the next step)",
        "season",
        units="h",
        geotiff_default=True,
    ),
    Layer(
        "max_stress_ratio",
        "maximum over the time series of tau/tau_star",
        "season",
        units="1",
        geotiff_default=True,
        ramp=STRESS_RATIO_RAMP,
        ramp_centre_label="τ = τ*",
    ),
)
#: Season layers of a time-series run, in the order written.
SEASON_LAYERS = tuple(lay.name for lay in _SEASON)
# --- end issue 17 ---

#: Every entry, in catalogue order.
ENTRIES: tuple[Layer, ...] = _TERRAIN + _STANDARD + _MODEL + _OPTIONAL + _RUNOUT + _EXTENT + _SEASON
#: Terrain layers of every run, computed once.
TERRAIN_LAYERS = tuple(lay.name for lay in _TERRAIN)
#: Scenario layers of a standard run (``[output] layers = "standard"``, the default).
STANDARD_LAYERS = tuple(lay.name for lay in _STANDARD)
#: The weak-layer model layers added by ``layers = "all"``.
MODEL_LAYERS = tuple(lay.name for lay in _MODEL)
