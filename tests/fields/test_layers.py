"""The layer catalogue: one entry per layer any module writes, CF attributes unchanged."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
import rasterio
import xarray as xr

from hazardmap.fields import layers as lc
from hazardmap.fields.change import change_layers
from hazardmap.fields.extent import ForestInput, RoughnessParams
from hazardmap.fields.hazard import ConnectivityParams
from hazardmap.fields.runout import RunoutParams
from hazardmap.fields.season import SeasonProducts, season_geotiff_layers
from hazardmap.io import geotiff
from hazardmap.io.styles import class_colours, class_labels, is_categorical
from hazardmap.mapping import ScenarioInput, map_hazard
from hazardmap.synthetic import synthetic_dem
from hazardmap.workflow import WindSpec

#: The CF attributes each layer carried before the catalogue (issue 11), verbatim.
TODAY_TRIGGER_PROBABILITY = {
    "units": "1",
    "long_name": (
        "trigger probability P(tau > tau_star) for uncertain slab density and lognormal "
        "critical stress"
    ),
    "valid_range": np.array([0.0, 1.0], dtype=np.float32),
}


def _same(a: dict[str, object], b: dict[str, object]) -> bool:
    if a.keys() != b.keys():
        return False
    for k, v in a.items():
        w = b[k]
        if isinstance(v, np.ndarray) or isinstance(w, np.ndarray):
            va, wa = np.asarray(v), np.asarray(w)
            if va.dtype != wa.dtype or not np.array_equal(va, wa):
                return False
        elif v != w:
            return False
    return True


@pytest.fixture(scope="module")
def full_ds() -> xr.Dataset:
    """Every optional layer: all model layers, trigger distance, wind, probability, change."""
    dem = synthetic_dem("valley", shape=(40, 60), slope_deg=35.0)
    wind = WindSpec(from_deg=270.0, dmax_m=50.0)
    unc = {"density_sd_kg_m3": 30.0, "tau_star_log_sd": 0.2}
    ds = map_hazard(
        dem,
        {"hs40": 0.40, "hs60w": ScenarioInput(0.60, wind=wind, uncertainty=unc)},
        connectivity=ConnectivityParams(trigger_distance=True),
        layers=lc.ALL_LAYERS,
        runout=RunoutParams(max_release_cells=20),  # issue 16: the runout layers
        # issue 15: the forest, roughness and weak-layer extent layers
        forest=ForestInput(dem.copy(data=np.full(dem.shape, 20.0, np.float32))),
        roughness=RoughnessParams(),
    )
    ds = ds.assign(change=change_layers(ds, [("hs40", "hs60w")]))
    return ds.assign(_season_layers(ds, dem).data_vars)


def _season_layers(ds: xr.Dataset, dem: xr.DataArray) -> xr.Dataset:
    """issue 17: the season products of the two scenarios as two daily steps, and the
    GeoTIFF form of the onset (``first_triggerable_day``)."""
    times = np.array(["2026-01-01", "2026-01-02"], dtype="datetime64[ns]")
    season = SeasonProducts(dem.shape, times)
    for k, name in enumerate(("hs40", "hs60w")):
        one = ds.sel(scenario=name)
        season.add(k, one["hazard_class"].values, one["stress_ratio"].values)
    out = season.dataset(dem, np.isfinite(ds["slope"].values))
    tifs = season_geotiff_layers(out.assign_coords(time=("t", times)))
    return out.assign(first_triggerable_day=tifs["first_triggerable_day"])


def test_catalogue__every_written_layer_has_an_entry_with_its_attrs(full_ds: xr.Dataset) -> None:
    names = [str(n) for n in full_ds.data_vars]
    assert set(names) >= {"trigger_distance", "wind_exposure_sx", "trigger_probability"}
    assert set(names) - set(lc.LAYERS) == set()
    for name in names:
        attrs = {k: v for k, v in full_ds[name].attrs.items() if k in lc.cf_attrs(name)}
        if name == "first_triggerable_day":  # the catalogue's long name + " (<first step>)"
            attrs["long_name"] = str(attrs["long_name"]).rsplit(" (", 1)[0]
        assert _same(attrs, lc.cf_attrs(name)), name
    assert set(lc.LAYERS) - set(names) == set()  # no entry for a layer nobody writes


def test_catalogue__cf_attrs_are_fresh_copies() -> None:
    a = lc.cf_attrs("hazard_class")
    a["long_name"] = "changed"
    flags = a["flag_values"]
    assert isinstance(flags, np.ndarray)
    flags[0] = 9
    assert lc.cf_attrs("hazard_class")["long_name"] != "changed"
    assert np.asarray(lc.cf_attrs("hazard_class")["flag_values"])[0] == 0


def test_catalogue__overview_resampling_and_style_match_the_writers(full_ds: xr.Dataset) -> None:
    for name, lay in lc.LAYERS.items():
        da = full_ds[name]
        da = da.isel({d: 0 for d in da.dims if d not in ("y", "x")})
        assert lay.overview_resampling == geotiff.overview_resampling(da), name
        assert lay.categorical == is_categorical(da), name
    kinds = {n: lay.style for n, lay in lc.LAYERS.items() if lay.style != "none"}
    assert kinds == {
        "stress_ratio": "pseudocolor",
        "trigger_probability": "pseudocolor",
        "triggerable": "paletted",
        "remote_trigger": "paletted",
        "hazard_class": "paletted",
        "change": "paletted",
        "runout_reach": "paletted",  # issue 16
        "exposure_class": "paletted",  # issue 16
        "weak_layer_extent": "paletted",  # issue 15
        "max_stress_ratio": "pseudocolor",  # issue 17
    }


def test_catalogue__colours_and_labels() -> None:
    """The issue-14 palette (ordered, CVD-checked in tests/io/test_palette.py)."""
    hz = lc.layer("hazard_class")
    assert hz.colours() == {
        0: (255, 255, 255, 255),
        1: (254, 204, 92, 255),
        2: (232, 30, 0, 255),
        3: (103, 0, 13, 255),
    }
    assert lc.CLASS_COLOURS[255] == (0, 0, 0, 0)
    assert hz.labels()[3] == "triggerable (τ > τ*)"
    assert lc.layer("triggerable").colours() == {0: (255, 255, 255, 0), 1: (103, 0, 13, 255)}
    assert lc.layer("remote_trigger").labels() == {0: "not remote trigger", 1: "remote trigger"}
    assert lc.layer("remote_trigger").colours()[1] == hz.colours()[2]
    change = lc.layer("change").colours()
    assert change[0][3] == 0 and change[1] == (178, 24, 43, 255) and change[2] == (5, 48, 97, 255)
    with pytest.raises(KeyError, match="no layer 'slop'"):
        lc.layer("slop")


def test_geotiff__colour_table_and_style_come_from_the_catalogue(
    full_ds: xr.Dataset, tmp_path: Path
) -> None:
    change = full_ds["change"].isel(pair=0)
    tif = tmp_path / "change.tif"
    geotiff.write_geotiff(change, tif, {})
    with rasterio.open(tif) as src:
        cmap = src.colormap(1)
    for value, rgba in lc.layer("change").colours().items():
        assert cmap[value][:3] == rgba[:3]  # GTiff colour tables keep RGB (alpha 255)
    assert class_colours(change) == lc.layer("change").colours()
    assert class_labels(change)[1] == "newly triggerable"
    qml = tif.with_suffix(".qml").read_text(encoding="utf-8")
    assert 'label="no longer remote trigger"' in qml


#: issue 17: the season layers' attributes before they moved into the catalogue, verbatim.
SEASON_LAYER_ATTRS_BEFORE: dict[str, dict[str, object]] = {
    "first_triggerable": {"long_name": "time at which the cell first becomes triggerable"},
    "triggerable_steps": {
        "units": "1",
        "long_name": "number of time steps at which the cell is triggerable",
        "comment": "65535 (STEPS_NODATA) where the terrain or the depth is nodata",
    },
    "triggerable_duration": {
        "units": "h",
        "long_name": "time the cell is triggerable (each step until the next step)",
    },
    "max_stress_ratio": {"units": "1", "long_name": "maximum over the time series of tau/tau_star"},
}


def test_season_layers__attrs_unchanged_and_the_geotiff_set(full_ds: xr.Dataset) -> None:
    for name, attrs in SEASON_LAYER_ATTRS_BEFORE.items():
        assert full_ds[name].attrs == attrs, name
        assert lc.layer(name).group == "season"
    assert lc.SEASON_LAYERS[0] == "first_triggerable"
    assert set(lc.geotiff_standard("season")) == {
        "first_triggerable_day",
        "triggerable_steps",
        "triggerable_duration",
        "max_stress_ratio",
    }
    onset = full_ds["first_triggerable_day"]
    assert onset.attrs["units"] == "d"
    assert onset.attrs["long_name"].endswith("(2026-01-01T00:00:00)")


def test_season_geotiff__max_stress_ratio_styled_from_the_catalogue(
    full_ds: xr.Dataset, tmp_path: Path
) -> None:
    tif = tmp_path / "max_stress_ratio.tif"
    geotiff.write_geotiff(full_ds["max_stress_ratio"], tif, {})
    qml = tif.with_suffix(".qml").read_text(encoding="utf-8")
    assert 'type="singlebandpseudocolor"' in qml and "τ = τ*" in qml
    steps = full_ds["triggerable_steps"]
    geotiff.write_geotiff(steps.where(steps != 65535).astype(np.float32), tmp_path / "s.tif", {})
    assert not (tmp_path / "s.qml").exists()  # no ramp in the catalogue: no style
    with rasterio.open(tif) as src:
        assert src.units[0] == "1"
