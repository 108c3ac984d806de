"""Per-scenario hazard fields: eq. 13 stress, τ* flags, connectivity and classes.

Takes the terrain fields (slope) and a vertical depth on the same grid, and returns the
scenario's layers as DataArrays carrying units, long names and CF flag metadata.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np
import numpy.typing as npt
import xarray as xr

from hazardmap.fields.grid import CellSizes
from hazardmap.fields.snow import SX_ATTRS
from hazardmap.fields.weak_layer import MODEL_LAYER_ATTRS, model_layers
from hazardmap.kernels import classification as kc
from hazardmap.kernels import connectivity as kconn
from hazardmap.kernels import stress as ks
from hazardmap.kernels.classification import FLAG_MEANINGS, HazardClass

#: Nodata value of the uint8 categorical layers.
FLAG_NODATA = 255

LAYER_ATTRS: dict[str, dict[str, Any]] = {
    "snow_depth": {
        "units": "m",
        "long_name": "vertical snow depth (slab depth measured vertically, h_parallel)",
        "standard_name": "surface_snow_thickness",
    },
    "slab_thickness": {
        "units": "m",
        "long_name": "slope-normal slab thickness h = h_parallel cos(alpha)",
    },
    "shear_stress": {
        "units": "Pa",
        "long_name": (
            "weak-layer shear stress tau = rho g h_parallel sin(alpha) cos(alpha) (eq. 13)"
        ),
    },
    "stress_ratio": {
        "units": "1",
        "long_name": "ratio of weak-layer shear stress to critical stress tau/tau_star",
    },
    "triggerable": {
        "long_name": "triggerable: collapse domain with tau > tau_star (layer stays fluid)",
        "flag_values": np.array([0, 1], dtype=np.uint8),
        "flag_meanings": "not_triggerable triggerable",
    },
    "remote_trigger": {
        "long_name": "remote-trigger zone: flat collapse cell connected to a triggerable cell",
        "flag_values": np.array([0, 1], dtype=np.uint8),
        "flag_meanings": "not_remote_trigger remote_trigger",
    },
    "hazard_class": {
        "long_name": "slab-avalanche triggering hazard class",
        "flag_values": np.array([int(k) for k in FLAG_MEANINGS], dtype=np.uint8),
        "flag_meanings": " ".join(FLAG_MEANINGS.values()),
    },
    "trigger_distance": {
        "units": "m",
        "long_name": (
            "geodesic distance through the collapse domain to the nearest triggerable cell"
        ),
    },
}

LAYER_ATTRS.update(MODEL_LAYER_ATTRS)
LAYER_ATTRS["snow_depth_input"] = {
    "units": "m",
    "long_name": "vertical snow depth before wind redistribution",
}
LAYER_ATTRS["wind_exposure_sx"] = dict(SX_ATTRS)

#: Categorical (uint8) layers; their nodata is :data:`FLAG_NODATA`.
CATEGORICAL = ("triggerable", "remote_trigger", "hazard_class")


@dataclass(frozen=True)
class ConnectivityParams:
    """Parameters of the collapse-domain connectivity pass (``[connectivity]``)."""

    min_depth_m: float = 0.05
    flat_slope_max_deg: float = 20.0
    connectivity: kconn.Connectivity = 8
    max_propagation_m: float | None = None
    trigger_distance: bool = False


def _flag(mask: npt.NDArray[np.bool_], valid: npt.NDArray[np.bool_]) -> npt.NDArray[np.uint8]:
    out = mask.astype(np.uint8)
    out[~valid] = FLAG_NODATA
    return out


def scenario_arrays(
    slope_deg: npt.NDArray[np.float32],
    depth_m: npt.NDArray[np.float32],
    density_kg_m3: float,
    tau_star_pa: float | npt.NDArray[np.floating],
    params: ConnectivityParams,
    sizes: CellSizes,
) -> dict[str, npt.NDArray[Any]]:
    """All per-scenario layers as numpy arrays (see :data:`LAYER_ATTRS`)."""
    valid = np.isfinite(slope_deg) & np.isfinite(depth_m)
    if np.ndim(tau_star_pa):
        valid &= np.isfinite(tau_star_pa)
    depth = np.where(valid, depth_m, np.float32(np.nan)).astype(np.float32)
    tau = ks.shear_stress(depth, slope_deg, density_kg_m3)
    domain = kconn.collapse_domain(depth, params.min_depth_m)
    trig = kconn.triggerable(domain, tau, tau_star_pa)
    flat = kconn.flat_collapse_zone(domain, trig, slope_deg, params.flat_slope_max_deg)
    connected = kconn.components_with_trigger(domain, trig, params.connectivity)
    distance = None
    if params.trigger_distance or params.max_propagation_m is not None:
        distance = kconn.trigger_distance(
            domain,
            trig,
            sizes.dx_m,
            sizes.dy_m,
            params.connectivity,
            np.inf if params.max_propagation_m is None else params.max_propagation_m,
        )
    remote = kconn.remote_trigger(flat, connected, distance, params.max_propagation_m)
    layers: dict[str, npt.NDArray[Any]] = {
        "snow_depth": depth,
        "slab_thickness": ks.slab_thickness(depth, slope_deg),
        "shear_stress": tau,
        "stress_ratio": ks.stress_ratio(tau, tau_star_pa),
        "triggerable": _flag(trig, valid),
        "remote_trigger": _flag(remote, valid),
        "hazard_class": kc.hazard_class(valid, domain, trig, remote),
        **model_layers(tau, tau_star_pa, slope_deg, density_kg_m3, valid),
    }
    if params.trigger_distance and distance is not None:
        layers["trigger_distance"] = distance
    return layers


def scenario_dataset(
    slope: xr.DataArray,
    depth: xr.DataArray,
    density_kg_m3: float,
    tau_star_pa: float | xr.DataArray,
    params: ConnectivityParams,
    sizes: CellSizes,
) -> xr.Dataset:
    """Per-scenario layers as a Dataset on the slope's (y, x) grid, with CF attributes."""
    tau_star = tau_star_pa.values if isinstance(tau_star_pa, xr.DataArray) else tau_star_pa
    arrays = scenario_arrays(
        np.asarray(slope.values, np.float32),
        np.asarray(depth.values, np.float32),
        density_kg_m3,
        tau_star,
        params,
        sizes,
    )
    ds = xr.Dataset(coords={"y": slope["y"], "x": slope["x"]})
    for name, values in arrays.items():
        ds[name] = (("y", "x"), values, dict(LAYER_ATTRS[name]))
    return ds


def class_counts(hazard: npt.NDArray[np.uint8]) -> dict[str, int]:
    """Cell count per hazard class name (nodata excluded)."""
    return {FLAG_MEANINGS[k]: int((hazard == k).sum()) for k in FLAG_MEANINGS}


def class_areas_m2(hazard: npt.NDArray[np.uint8], sizes: CellSizes) -> dict[str, float]:
    """Area (m²) per hazard class name, with per-row cell areas (geographic grids)."""
    area = sizes.area_m2.reshape(-1, 1)
    return {
        FLAG_MEANINGS[k]: float((np.where(hazard == k, 1.0, 0.0) * area).sum())
        for k in FLAG_MEANINGS
    }


__all__ = [
    "CATEGORICAL",
    "FLAG_NODATA",
    "LAYER_ATTRS",
    "ConnectivityParams",
    "HazardClass",
    "class_areas_m2",
    "class_counts",
    "scenario_dataset",
]
