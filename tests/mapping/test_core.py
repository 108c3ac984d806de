"""map_hazard's in-memory run (issue 13, session 5): grids shared between scenarios."""

from __future__ import annotations

import numpy as np
import xarray as xr

from hazardmap.mapping import core
from hazardmap.mapping.inputs import ScenarioInput
from hazardmap.mapping.steps import StepMapper
from hazardmap.synthetic import synthetic_dem


def _dem() -> xr.DataArray:
    dem = synthetic_dem("valley", shape=(80, 66), slope_deg=35.0)
    dem = dem + (4.0 * np.sin(np.arange(66) / 3.0)).astype(np.float32)
    dem[30:33, 8:12] = np.nan
    return dem


def _patchy(dem: xr.DataArray, seed: int) -> xr.DataArray:
    rng = np.random.default_rng(seed)
    d = rng.uniform(0.0, 0.9, dem.shape).astype(np.float32)
    d[rng.random(dem.shape) < 0.05] = np.nan
    return dem.copy(data=d)


def _bits(a: xr.DataArray) -> np.ndarray:
    v = np.asarray(a.values)
    return v.view(np.uint32) if v.dtype == np.float32 else v


def test_map_hazard__each_scenario_as_mapped_alone() -> None:
    """W changes, comes back and vanishes between scenarios (labels reused or replaced, W and
    F grids recycled): every layer equals the scenario mapped on its own (W, F in its class
    and remote grids), bit for bit."""
    dem = _dem()
    depths = {
        "a": 0.45,
        "b": 0.8,  # the same W: a's labels
        "p": _patchy(dem, 1),
        "c": 0.6,
        "d": 0.3,
        "q": _patchy(dem, 2),
        "thin": 0.01,  # no W at all
        "e": 0.5,
    }
    ds = core.map_hazard(dem, depths)
    for k, (name, depth) in enumerate(depths.items()):
        alone = core.map_hazard(dem, {name: depth})
        for layer in alone.data_vars:
            got = ds[layer].isel(scenario=k) if "scenario" in ds[layer].dims else ds[layer]
            want = (
                alone[layer].isel(scenario=0) if "scenario" in alone[layer].dims else alone[layer]
            )
            np.testing.assert_array_equal(_bits(got), _bits(want), strict=True, err_msg=layer)
    assert set(np.unique(ds["hazard_class"].values).tolist()) == {0, 1, 2, 3, 255}


def test_step_mapper__steps_as_map_hazard() -> None:
    """Steps share one run (its recycled W grids and components) across calls."""
    dem = _dem()
    depths = {"a": 0.45, "p": _patchy(dem, 3), "b": 0.45, "c": 0.7}
    mapper = StepMapper(dem)
    ds = core.map_hazard(dem, depths)
    for k, (name, depth) in enumerate(depths.items()):
        step = mapper.step(name, ScenarioInput(depth=depth))
        for layer in step.data_vars:
            got = step[layer].isel(scenario=0)
            np.testing.assert_array_equal(
                _bits(got), _bits(ds[layer].isel(scenario=k)), strict=True, err_msg=layer
            )


def test_terrain_dataset__float32_dem_not_copied() -> None:
    """The elevation layer is the DEM's float32 array (issue 13), a float64 DEM is cast."""
    dem = _dem()
    attrs = dict(dem.attrs)
    ds = core.map_hazard(dem, {"a": 0.45})
    assert np.shares_memory(ds["elevation"].values, dem.values)
    assert dem.attrs == attrs  # the layer's CF attributes are its own
    assert ds["elevation"].attrs["units"] == "m"
    ds64 = core.map_hazard(dem.astype(np.float64), {"a": 0.45})
    assert ds64["elevation"].dtype == np.float32
    np.testing.assert_array_equal(ds64["elevation"].values, ds["elevation"].values)
    np.testing.assert_array_equal(_bits(ds64["slope"]), _bits(ds["slope"]))
