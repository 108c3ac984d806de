"""Issue 17: a time series mapped step after step (the terrain and each wind Sx once)."""

from __future__ import annotations

import numpy as np
import xarray as xr

from hazardmap.constants import PAPER_DENSITY_KG_M3, PAPER_TAU_STAR_PA
from hazardmap.fields.backend import is_lazy
from hazardmap.fields.grid import cell_sizes
from hazardmap.fields.hazard import ConnectivityParams
from hazardmap.fields.layers import STANDARD_LAYERS
from hazardmap.io.dem import check_dem_values
from hazardmap.mapping.coords import _stack_scenarios
from hazardmap.mapping.core import _Run, _scenario_layers, _WindCache, terrain_dataset
from hazardmap.mapping.inputs import ScenarioInput


class StepMapper:
    """Map one scenario at a time on one DEM: the terrain and each wind Sx computed once.

    :meth:`step` returns what :func:`map_hazard` returns for that one scenario, without
    the terrain layers (:attr:`terrain`) and without the grid mapping (added once to the
    assembled result), so a long series is mapped in the memory of one step.
    """

    def __init__(
        self,
        dem: xr.DataArray,
        *,
        density_kg_m3: float = PAPER_DENSITY_KG_M3,
        tau_star_pa: float | xr.DataArray = PAPER_TAU_STAR_PA,
        connectivity: ConnectivityParams | None = None,
        layers: tuple[str, ...] = STANDARD_LAYERS,
    ) -> None:
        if not is_lazy(dem):
            check_dem_values(np.asarray(dem.values), "DEM of the time series", check_range=False)
        sizes = cell_sizes(dem)
        terrain = terrain_dataset(dem, sizes)
        # chunked: the terrain computed once and kept (three grids), not once per step
        self.run = _Run(
            dem,
            terrain.persist() if is_lazy(dem) else terrain,
            sizes,
            _WindCache(dem, sizes),
            density_kg_m3,
            tau_star_pa,
            connectivity or ConnectivityParams(),
            layers,
        )

    @property
    def terrain(self) -> xr.Dataset:
        """Elevation, slope and aspect (computed once)."""
        return self.run.terrain

    def step(self, name: str, inp: ScenarioInput) -> xr.Dataset:
        """One scenario's layers on a length-1 ``scenario`` dimension, with its coordinates."""
        if inp.wind is not None:
            sx = self.run.winds.get(inp.wind)
            if is_lazy(sx):  # computed once and kept, not once per step
                self.run.winds.fields[inp.wind.exposure_key] = sx.persist()
        layers = _scenario_layers(name, inp, self.run)
        run = self.run
        return _stack_scenarios([layers], {name: inp}, run.density_kg_m3, run.tau_star_pa)
