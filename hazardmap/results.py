"""Reading a run's result back and comparing two of its scenarios (``hazardmap compare``).

:func:`load_result` opens a ``hazard.nc`` and checks that it holds what a comparison reads
(variables, dimensions, class values), naming what is missing; :func:`compare_result`
writes the change layer, ``comparison.csv`` and ``comparison.json`` of one pair beside the
run folder (never inside it: the next ``run --overwrite`` would delete it).
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np
import xarray as xr

from hazardmap.exceptions import InputDataError, OutputError
from hazardmap.fields.change import check_pairs, pair_name, with_changes
from hazardmap.fields.grid import cell_sizes
from hazardmap.io import geotiff
from hazardmap.io import netcdf as nc_writer
from hazardmap.io.jsonfile import write_json
from hazardmap.io.netcdf import open_result
from hazardmap.io.staging import MARKER, staged_directory
from hazardmap.kernels.classification import FLAG_MEANINGS, HazardClass
from hazardmap.statistics import (
    all_statistics,
    change_counts,
    exposure_change,
    write_comparison_csv,
    write_exposure_change_rows,
    write_exposure_rows,
)

#: What ``compare`` reads from a ``hazard.nc``: each variable and its dimensions.
RESULT_VARIABLES: dict[str, tuple[str, ...]] = {
    "hazard_class": ("scenario", "y", "x"),
    "aspect": ("y", "x"),
    "elevation": ("y", "x"),
}
#: What ``compare`` reads when a run wrote it (issue 16: ``[runout]``).
OPTIONAL_VARIABLES: dict[str, tuple[str, ...]] = {"exposure_class": ("scenario", "y", "x")}
_CLASS_VALUES = np.array([*(int(k) for k in FLAG_MEANINGS), int(HazardClass.NODATA)])


def check_result(path: Path, ds: xr.Dataset) -> None:
    """Refuse a Dataset that lacks what ``compare`` reads (variables, dimensions, flags).

    Raises:
        InputDataError: naming the file and everything that is missing or different.
    """
    problems = [f"no variable {n!r}" for n in RESULT_VARIABLES if n not in ds]
    problems += [
        f"{n!r} has dimensions {ds[n].dims}, expected {dims}"
        for n, dims in {**RESULT_VARIABLES, **OPTIONAL_VARIABLES}.items()
        if n in ds and ds[n].dims != dims
    ]
    if "hazard_class" in ds:
        flags = np.asarray(ds["hazard_class"].attrs.get("flag_values", []), dtype=np.int64)
        if sorted(flags.tolist()) != sorted(int(k) for k in FLAG_MEANINGS):
            problems.append(
                f"'hazard_class' has flag_values {flags.tolist()}, expected "
                f"{[int(k) for k in FLAG_MEANINGS]}"
            )
    if problems:
        raise InputDataError(
            f"{path}: not a hazard.nc of hazardmap run ({'; '.join(problems)}); give the "
            "hazard.nc of a hazardmap run"
        )


def _check_classes(path: Path, ds: xr.Dataset) -> None:
    values = np.unique(np.asarray(ds["hazard_class"].values))
    bad = values[~np.isin(values, _CLASS_VALUES)]
    if bad.size:
        raise InputDataError(
            f"{path}: 'hazard_class' holds values {bad.tolist()[:5]} that are no hazard class "
            f"(expected {_CLASS_VALUES.tolist()}); the file is corrupt: rerun hazardmap run"
        )


def load_result(path: Path) -> xr.Dataset:
    """Read what ``compare`` needs of a ``hazard.nc`` written by ``hazardmap run``, checked.

    Raises:
        InputDataError: the file is missing, no hazardmap result, or its data cannot be read
            (truncated or corrupt), naming the file.
    """
    if not path.exists():
        raise InputDataError(f"{path}: file not found; give the hazard.nc of a hazardmap run")
    try:
        ds = open_result(path)
    except (OSError, ValueError, RuntimeError) as exc:
        raise InputDataError(
            f"{path}: cannot be read ({exc}); it is no NetCDF file, or truncated or corrupt: "
            "give the hazard.nc of a hazardmap run"
        ) from exc
    check_result(path, ds)
    try:
        loaded = ds[[*RESULT_VARIABLES, *(n for n in OPTIONAL_VARIABLES if n in ds)]].load()
    except (OSError, ValueError, RuntimeError) as exc:
        raise InputDataError(
            f"{path}: its data cannot be read ({exc}); the file is truncated or corrupt: "
            "rerun hazardmap run"
        ) from exc
    finally:
        ds.close()
    _check_classes(path, loaded)
    return loaded


def default_compare_dir(result: Path, pair: str) -> Path:
    """``<run>_compare_<pair>/`` beside the run folder holding ``result``.

    Not inside it: the next ``hazardmap run --overwrite`` replaces the run folder whole.
    """
    run_dir = Path(result).absolute().parent
    return run_dir.parent / f"{run_dir.name}_compare_{pair}"


def _check_compare_dir(result: Path, out_dir: Path) -> None:
    run_dir = Path(result).absolute().parent
    if (run_dir / MARKER).exists() and out_dir.absolute().is_relative_to(run_dir):
        raise OutputError(
            f"{out_dir} lies inside the run folder {run_dir}, which the next "
            f"`hazardmap run --overwrite` replaces whole; choose an --out outside it (default: "
            f"{default_compare_dir(result, '<base>_vs_<other>')})"
        )


def compare_result(
    result: Path, base: str, against: str, out: Path | None, overwrite: bool
) -> Path:
    """Write the change layer (NetCDF + GeoTIFF), comparison.csv and JSON for one pair.

    Raises:
        InputDataError: ``result`` is no readable hazardmap result (:func:`load_result`).
        WorkflowError: ``base`` or ``against`` is no scenario of it (all are listed).
        OutputError: the output directory is refused or cannot be written.
    """
    ds = load_result(Path(result))
    names = [str(n) for n in ds["scenario"].values]
    check_pairs(names, [(base, against)])
    sub = ds.sel(scenario=[n for n in names if n in (base, against)])
    pair = pair_name(base, against)
    changed = with_changes(sub, [(base, against)])
    out_dir = Path(out) if out is not None else default_compare_dir(Path(result), pair)
    _check_compare_dir(Path(result), out_dir)
    with staged_directory(out_dir, overwrite) as stage:
        nc_writer.write_netcdf(changed[["change"]].assign_attrs(ds.attrs), stage / f"{pair}.nc")
        geotiff.write_geotiff(changed["change"].sel(pair=pair), stage / f"{pair}.tif")
        stats = all_statistics(sub)
        write_comparison_csv(stats, stage / "comparison.csv")
        exposure = compare_exposure(sub, (base, against), stats, stage)  # issue 16
        write_json(
            {
                "pair": [base, against],
                "scenarios": stats,
                "changes": change_counts(changed["change"].sel(pair=pair)),
                **({"exposure": exposure} if exposure is not None else {}),
            },
            stage / "comparison.json",
        )
    return out_dir


# --- issue 16: exposure classes in compare ---


def load_exposure(path: Path, scenarios: list[str]) -> xr.DataArray | None:
    """The ``exposure_class`` of ``scenarios`` from a ``hazard.nc`` (None when the run had
    no ``[runout]``), loaded and checked as :func:`load_result`."""
    ds = load_result(path)
    return ds["exposure_class"].sel(scenario=scenarios) if "exposure_class" in ds else None


def compare_exposure(
    sub: xr.Dataset,
    pair: tuple[str, str],
    stats: dict[str, dict[str, Any]],
    stage: Path,
) -> dict[str, Any] | None:
    """Exposure areas of the pair and their change: rows in comparison.csv,
    ``comparison_exposure.png``, and the ``exposure`` entry of comparison.json returned
    (None, and nothing written, without ``exposure_class`` in the result, as loaded by
    :func:`load_result`)."""
    if "exposure_class" not in sub:
        return None
    change = exposure_change(sub, pair[0], pair[1], cell_sizes(sub))
    valid = {n: float(s["valid_area_m2"]) for n, s in stats.items()}
    write_exposure_rows(change["area_m2"], valid, stage / "comparison.csv")
    write_exposure_change_rows(change, pair_name(*pair), stage / "comparison.csv")
    from hazardmap.io.comparison_plots import exposure_plot  # matplotlib only when needed

    exposure_plot(change["area_m2"], stage / "comparison_exposure.png")
    return change
