"""``hazardmap compare``: compare two scenarios of an existing ``hazard.nc``."""

from __future__ import annotations

from pathlib import Path

import rioxarray  # noqa: F401  (registers the .rio accessor)
import xarray as xr

from hazardmap.comparison import all_statistics, change_counts, pair_name, write_comparison_csv
from hazardmap.exceptions import InputDataError
from hazardmap.io import writers
from hazardmap.io.staging import staged_directory
from hazardmap.outputs import open_result, with_changes


def load_result(path: Path) -> xr.Dataset:
    """Open a ``hazard.nc`` written by ``hazardmap run``, checking that it is one."""
    if not path.exists():
        raise InputDataError(f"{path}: file not found; give the hazard.nc of a hazardmap run")
    try:
        ds = open_result(path)
    except (OSError, ValueError) as exc:
        raise InputDataError(f"{path}: not a NetCDF file hazardmap can read ({exc})") from exc
    if "hazard_class" not in ds or "scenario" not in ds.coords:
        raise InputDataError(f"{path}: no hazard_class/scenario variables; not a hazardmap result")
    return ds.load()


def compare_result(
    result: Path, base: str, against: str, out: Path | None, overwrite: bool
) -> Path:
    """Write the change layer (NetCDF + GeoTIFF), comparison.csv and JSON for one pair."""
    ds = load_result(Path(result))
    names = [str(n) for n in ds["scenario"].values]
    sub = ds.sel(scenario=[n for n in names if n in (base, against)])
    pair = pair_name(base, against)
    changed = with_changes(sub.drop_vars(["change", "pair"], errors="ignore"), [(base, against)])
    out_dir = out if out is not None else Path(result).parent / f"compare_{pair}"
    with staged_directory(out_dir, overwrite) as stage:
        writers.write_netcdf(changed[["change"]].assign_attrs(ds.attrs), stage / f"{pair}.nc")
        writers.write_geotiff(changed["change"].sel(pair=pair), stage / f"{pair}.tif")
        stats = all_statistics(sub)
        write_comparison_csv(stats, stage / "comparison.csv")
        writers.write_json(
            {
                "pair": [base, against],
                "scenarios": stats,
                "changes": change_counts(changed["change"].sel(pair=pair)),
            },
            stage / "comparison.json",
        )
    return out_dir
