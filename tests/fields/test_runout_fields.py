"""Runout of the triggerable zones, the thalweg trap and the exposure classes (issue 16)."""

from __future__ import annotations

from dataclasses import replace
from typing import Any

import numpy as np
import pytest
import xarray as xr

from hazardmap.exceptions import UnsupportedError
from hazardmap.fields.grid import CellSizes, cell_sizes
from hazardmap.fields.layers import RUNOUT_LAYERS
from hazardmap.fields.runout import (
    SIDE_BY_SIDE_CELLS,
    ExposureClass,
    RunoutParams,
    block_tops,
    label_components,
    routed_cells,
    runout_arrays,
    scenario_workers,
    zone_window,
)
from hazardmap.kernels import runout as kr
from hazardmap.kernels.classification import HazardClass
from hazardmap.mapping import map_hazard
from hazardmap.synthetic import synthetic_dem
from tests.conftest import assert_numpy_equals_dask

#: α = 32° on a 35° slope: the runout crosses the foot of the slope and stops on the floor.
PARAMS = RunoutParams(alpha_deg=32.0)


@pytest.fixture(scope="module")
def valley() -> xr.Dataset:
    """Flat floor (west third, x < 200 m) below a 35° slope rising east; 0.4 m of snow."""
    dem = synthetic_dem("valley", (20, 60), 10.0, 35.0)
    return map_hazard(dem, {"hs40": 0.40}, runout=PARAMS)


def test_valley__floor_below_the_slope_is_a_trap_beyond_the_runout_not(
    valley: xr.Dataset,
) -> None:
    one = valley.sel(scenario="hs40")
    hz = one["hazard_class"].values
    ex = one["exposure_class"].values
    row = 10
    assert (hz[row, 20:] == HazardClass.TRIGGERABLE).all()  # the slope (x >= 200 m)
    assert (hz[row, 1:20] == HazardClass.REMOTE_TRIGGER).all()  # the whole flat floor
    assert (ex[row, 20:] == ExposureClass.RELEASE).all()
    # the energy line reaches H/tan α = 1.12 × the slope's length: ~50 m onto the floor
    assert (ex[row, 16:20] == ExposureClass.TRAP).all()
    assert (ex[row, 1:14] == ExposureClass.NOT_REACHED).all()  # remote trigger, out of reach
    reach = one["runout_reach"].values[row]
    # (the border columns are no Flow-Py cells: com4FlowPy computes nothing there)
    np.testing.assert_array_equal(reach[1:59] == 1, ex[row, 1:59] != 0)
    zd = one["runout_z_delta"].values[row]
    assert np.isnan(zd[1:14]).all() and (zd[16:20] > 0).all()
    assert (one["runout_release_zone"].values[row, 16:20] == 1).all()  # one zone, id 1
    angle = one["runout_travel_angle"].values[row, 16:20]
    assert (angle >= PARAMS.alpha_deg - 1e-3).all() and (angle < 35.0).all()


def test_valley__trap_needs_the_zone_of_its_own_collapse_component(valley: xr.Dataset) -> None:
    """The same runout over remote-trigger cells of ANOTHER collapse component is class 1."""
    one = valley.sel(scenario="hs40")
    hz = one["hazard_class"].values.copy()
    hz[:, 18] = HazardClass.NO_SNOW  # a snow-free strip cuts the floor from the slope
    sizes = cell_sizes(valley)
    out = runout_arrays(one["elevation"].values, hz, sizes, PARAMS, 8)
    ex = out["exposure_class"][10]
    assert ex[18] == ExposureClass.RUNOUT  # reached, no snow
    assert (ex[16:18] == ExposureClass.RUNOUT).all()  # reached, remote, other component
    assert (ex[19] == ExposureClass.TRAP).all()  # still connected to the slope


def test_exposure__nodata_and_no_triggerable_cells() -> None:
    dem = synthetic_dem("valley", (20, 60), 10.0, 35.0)
    ds = map_hazard(dem, {"hs10": 0.10}, runout=PARAMS)  # below the critical depth
    one = ds.sel(scenario="hs10")
    assert set(np.unique(one["exposure_class"].values)) == {0}
    assert set(np.unique(one["runout_reach"].values)) == {0}
    assert np.isnan(one["runout_z_delta"].values).all()
    hz = np.full((5, 5), HazardClass.NODATA, np.uint8)
    hz[2, 2] = HazardClass.TRIGGERABLE
    out = runout_arrays(np.zeros((5, 5)), hz, CellSizes(np.ones(5), np.ones(5)), PARAMS)
    assert out["exposure_class"][0, 0] == 255 and out["runout_reach"][0, 0] == 255
    assert out["exposure_class"][2, 2] == ExposureClass.RELEASE


def _ridge_inputs(
    strip: int = HazardClass.STABLE,
) -> tuple[np.ndarray, np.ndarray, CellSizes]:
    dem = synthetic_dem("ridge", (40, 50), 10.0, 35.0)
    ds = map_hazard(dem, {"a": 0.4})
    hz = ds["hazard_class"].isel(scenario=0).values.copy()
    hz[18:22, :] = strip  # cut each flank into two zones: four zones
    return np.asarray(dem.values, np.float64), hz, cell_sizes(dem)


@pytest.mark.parametrize("strip", [HazardClass.STABLE, HazardClass.NO_SNOW])
def test_windowed_zones__equal_the_whole_grid_kernel(strip: int) -> None:
    """Per collapse component on windows (one component; or two, whose runouts overlap in
    the snow-free strip) = one kernel call on the whole grid, cell for cell."""
    z, hz, sizes = _ridge_inputs(strip)
    params = RunoutParams(alpha_deg=30.0, release_stride=3)
    zones = label_components(hz == HazardClass.TRIGGERABLE, 8)
    assert zones.max() == 4
    routed, _ = routed_cells(z, zones, params)
    whole = kr.runout(
        z, np.where(routed, zones, 0), sizes.dx_m, sizes.dy_m, alpha_deg=params.alpha_deg
    )
    out = runout_arrays(z, hz, sizes, params, 8)
    np.testing.assert_array_equal(out["runout_reach"] == 1, whole.reach)
    np.testing.assert_allclose(out["runout_z_delta"], whole.z_delta_m, rtol=1e-6, atol=1e-4)
    np.testing.assert_allclose(
        out["runout_travel_angle"], whole.travel_angle_deg, rtol=1e-6, atol=1e-4
    )
    zone = np.where(whole.reach, whole.release_zone, np.nan)
    np.testing.assert_array_equal(out["runout_release_zone"], zone)


def test_zone_window__holds_every_reachable_cell() -> None:
    z, hz, sizes = _ridge_inputs()
    zones = label_components(hz == HazardClass.TRIGGERABLE, 8)
    box = (slice(0, 18), slice(0, 25))  # zone 1: north-west flank
    mine = zones[box] == 1
    tan = float(np.tan(np.deg2rad(30.0)))
    rs, cs = zone_window(z, mine, box, sizes, tan)
    res = kr.runout(z, np.where(zones == 1, 1, 0), 10.0, alpha_deg=30.0)
    inside = np.zeros(z.shape, bool)
    inside[rs, cs] = True
    assert res.reach.any() and not (res.reach & ~inside).any()
    drop = np.nanmax(z[box][mine]) - np.nanmin(z[rs, cs])
    assert rs.stop - box[0].stop <= int(np.ceil(drop / tan / 10.0)) + 2


def test_routed_cells__budget_stride_and_zone_tops() -> None:
    z, hz, _ = _ridge_inputs()
    zones = label_components(hz == HazardClass.TRIGGERABLE, 8)
    every, s1 = routed_cells(z, zones, RunoutParams())
    assert s1 == 1 and every.sum() == (zones > 0).sum()
    bounded, stride = routed_cells(z, zones, RunoutParams(max_release_cells=40))
    assert bounded.sum() <= 40 and stride > 1
    assert not (bounded & (zones == 0)).any()
    for k in range(1, 5):  # each zone keeps its highest cell
        assert np.nanmax(z[bounded & (zones == k)]) == np.nanmax(z[zones == k])
    again, _ = routed_cells(z, zones, RunoutParams(max_release_cells=40))
    np.testing.assert_array_equal(bounded, again)
    tops, _ = routed_cells(z, zones, RunoutParams(max_release_cells=1))  # < zones: tops only
    assert tops.sum() == 4
    cells = block_tops(z, zones, 7)  # one cell per zone and 7 × 7 block: the block's highest
    for k in range(1, 5):
        for r0 in range(0, 40, 7):
            for c0 in range(0, 50, 7):
                inz = zones[r0 : r0 + 7, c0 : c0 + 7] == k
                got = cells[r0 : r0 + 7, c0 : c0 + 7] & inz
                assert got.sum() == int(inz.any())
                if inz.any():
                    assert (
                        z[r0 : r0 + 7, c0 : c0 + 7][got][0]
                        == z[r0 : r0 + 7, c0 : c0 + 7][inz].max()
                    )


def test_numpy_equals_dask() -> None:
    """Chunked runs gather the grid, route in memory and return layers chunked like the DEM."""
    dem = synthetic_dem("ridge", (40, 50), 10.0, 35.0)
    params = RunoutParams(alpha_deg=30.0, max_release_cells=60)
    eager = map_hazard(dem, {"a": 0.4, "b": 0.6}, runout=params)
    lazy = map_hazard(dem.chunk({"y": 16, "x": 16}), {"a": 0.4, "b": 0.6}, runout=params)
    for name in RUNOUT_LAYERS:
        assert lazy[name].chunks is not None, name
        assert_numpy_equals_dask(eager[name], lazy[name])
    assert (eager["exposure_class"].values == ExposureClass.RELEASE).any()


@pytest.mark.parametrize("preview", [False, True])
def test_scenarios_side_by_side__the_layers_of_one_at_a_time(
    monkeypatch: pytest.MonkeyPatch, preview: bool
) -> None:
    """Issue 13: on two threads the scenarios are routed side by side, one thread each; the
    layers equal routing them one after the other on one thread."""
    import threading

    import hazardmap.mapping.core as core

    seen: list[tuple[str, int]] = []
    routed = core.runout_dataset

    def spy(*args: Any) -> xr.Dataset:
        seen.append((threading.current_thread().name, args[3].n_threads))
        return routed(*args)

    monkeypatch.setattr(core, "runout_dataset", spy)
    dem = synthetic_dem("ridge", (40, 50), 10.0, 35.0)
    depths = {"a": 0.4, "b": 0.6, "c": 0.9}
    base = RunoutParams(alpha_deg=30.0, max_release_cells=60, preview_mode=preview)
    serial = map_hazard(dem, depths, runout=base)
    assert seen == [("MainThread", 1)] * 3
    seen.clear()
    side = map_hazard(dem, depths, runout=replace(base, threads=2))
    assert sorted(n for _, n in seen) == [1, 1, 1]
    assert all(name.startswith("runout") for name, _ in seen)
    xr.testing.assert_identical(serial, side)
    assert (serial["exposure_class"].values == ExposureClass.RELEASE).any()


def test_scenario_workers__threads_shared_on_small_grids_only() -> None:
    four = RunoutParams(threads=4)
    assert scenario_workers(four, 5, SIDE_BY_SIDE_CELLS) == 4
    assert scenario_workers(four, 3, 100) == 3  # no more workers than scenarios
    assert scenario_workers(four, 5, SIDE_BY_SIDE_CELLS + 1) == 1  # large: one at a time
    assert scenario_workers(RunoutParams(threads=1), 5, 100) == 1
    assert scenario_workers(four, 5, 100, most=2) == 2  # the budget's bound (pipeline)
    assert scenario_workers(four, 5, 100, most=0) == 1
    assert four.shared(3).threads == 1 and four.shared(2).threads == 2
    assert four.shared(1) == four


def test_chunked__too_large_a_grid_to_gather_is_refused(monkeypatch: pytest.MonkeyPatch) -> None:
    import hazardmap.fields.runout as fr

    monkeypatch.setattr(fr, "MAX_GATHERED_CELLS", 999)
    dem = synthetic_dem("ridge", (40, 50), 10.0, 35.0).chunk({"y": 16, "x": 16})
    with pytest.raises(UnsupportedError, match="gathers the grid into memory; 2000 cells"):
        map_hazard(dem, {"a": 0.4}, runout=PARAMS)
    map_hazard(dem.compute(), {"a": 0.4}, runout=PARAMS)  # in memory: no limit


def test_no_runout__no_runout_layers_and_the_same_layers() -> None:
    dem = synthetic_dem("valley", (20, 60), 10.0, 35.0)
    plain = map_hazard(dem, {"hs40": 0.40})
    with_runout = map_hazard(dem, {"hs40": 0.40}, runout=PARAMS)
    assert not set(RUNOUT_LAYERS) & set(plain.data_vars)
    assert set(with_runout.data_vars) == set(plain.data_vars) | set(RUNOUT_LAYERS)
    for name in plain.data_vars:
        xr.testing.assert_identical(plain[name], with_runout[name])


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        ({"alpha_deg": 0.0}, "alpha_deg"),
        ({"exponent": 0}, "exponent"),
        ({"flux_threshold": 2.0}, "flux_threshold"),
    ],
)
def test_bad_parameters__refused_by_the_kernel(kwargs: dict[str, Any], match: str) -> None:
    z, hz, sizes = _ridge_inputs()
    with pytest.raises(ValueError, match=match):
        runout_arrays(z, hz, sizes, RunoutParams(**kwargs))
