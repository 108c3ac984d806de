"""Benchmark: the whole demo scenario hs40 routed at full resolution, and the release-cell
reductions of ``[runout]`` against it (issue 16).

The demo's hs40 hazard classes (bundled DEM data/tirol_wog_5m.tif, 5 m, 40 cm, τ* 480 Pa,
the demo's connectivity) feed :func:`hazardmap.fields.runout.runout_arrays`, i.e. exactly
what a run computes for the exposure layers, with:

- ``full``: every release cell routed (com4FlowPy's definition; the reference);
- ``dominance f``: ``dominance_flux = f`` (skip a release cell that a higher cell of its zone
  reached with flux ≥ f);
- ``max_release_cells N``: the demo's subsample;
- ``preview, t thr``: ``preview_mode = true`` (com4FlowPy's previewMode: a release cell that
  an earlier path reached with z_δ > 0 is not routed) on t threads;
- ``preview + max_release_cells N``: both (the demo's setting, N = 3000).

Per case: release cells routed, wall time (median of ``--repeats``), ms per routed cell and
per release cell, and against ``full``: reach IoU, reached cells lost, the largest and the
99th-percentile |Δz_δ| and |Δ travel angle| on the common cells, exposure_class cells that
differ. Also ``gdaldem slope`` on a synthetic ``--gdal-size``² DEM in the same run (median
of 3), for the issue's target "hs40 under gdaldem slope on 8192²".

Usage: ``python benchmarks/bench_runout_release.py [--repeats 1] [--full-threads 1 2] [--threads 1]
[--dominance 1 0.5 0.2] [--preview-threads 1 2] [--gdal-size 8192] [--skip-full]
[--full-cache FILE.npz]``. The full routing takes minutes (~9 min on one thread here); with
``--full-cache`` its layers are kept in FILE.npz and reused as the reference (its time is then
not measured again: the kernel is deterministic).
"""

from __future__ import annotations

import argparse
import dataclasses
import statistics
import subprocess
import tempfile
import time
from pathlib import Path
from typing import Any

import numpy as np
import numpy.typing as npt

from hazardmap.fields.grid import cell_sizes
from hazardmap.fields.hazard import ConnectivityParams
from hazardmap.fields.runout import RunoutParams, label_components, scenario_runout
from hazardmap.io.dem import read_dem
from hazardmap.mapping import map_hazard

REPO = Path(__file__).resolve().parents[1]
DEM_PATH = REPO / "data" / "tirol_wog_5m.tif"


def hs40() -> tuple[Any, npt.NDArray[np.uint8], Any]:
    """The bundled DEM, its hs40 hazard classes (the demo's parameters) and cell sizes."""
    dem = read_dem(DEM_PATH)
    conn = ConnectivityParams(min_depth_m=0.05, flat_slope_max_deg=20.0, connectivity=8)
    ds = map_hazard(dem, {"hs40": 0.40}, density_kg_m3=300.0, tau_star_pa=480.0,
                    connectivity=conn)  # fmt: skip
    hazard = np.asarray(ds["hazard_class"].sel(scenario="hs40").values)
    return np.asarray(dem.values, dtype=np.float64), hazard, cell_sizes(dem)


def timed(fn: Any, repeats: int) -> tuple[float, Any]:
    times, out = [], None
    for _ in range(repeats):
        start = time.perf_counter()
        out = fn()
        times.append(time.perf_counter() - start)
    return statistics.median(times), out


def errors(ref: dict[str, Any], got: dict[str, Any]) -> str:
    """IoU, lost cells, max / p99 |Δz_δ| and |Δ angle| on common cells, exposure diffs."""
    a, b = ref["runout_reach"] == 1, got["runout_reach"] == 1
    both = a & b
    iou = (a & b).sum() / max((a | b).sum(), 1)
    dz = np.abs(ref["runout_z_delta"][both] - got["runout_z_delta"][both])
    da = np.abs(ref["runout_travel_angle"][both] - got["runout_travel_angle"][both])
    rel = dz / np.maximum(ref["runout_z_delta"][both], 1e-9)

    def q(v: npt.NDArray[Any], p: float) -> float:
        return float(np.percentile(v, p)) if v.size else 0.0

    diff = int((ref["exposure_class"] != got["exposure_class"]).sum())
    return (
        f"{iou:.4f} | {int((a & ~b).sum())} | {q(dz, 100):.2f} / {q(dz, 99):.2f} "
        f"| {q(rel, 50) * 100:.2f} % | {q(da, 100):.2f} / {q(da, 99):.2f} | {diff}"
    )


def gdaldem_slope(size: int) -> float:
    """Median of 3 ``gdaldem slope`` runs on a synthetic size² float32 GeoTIFF (5 m)."""
    import rasterio
    from rasterio.transform import from_origin

    with tempfile.TemporaryDirectory() as tmp:
        src = Path(tmp) / "dem.tif"
        y, x = np.mgrid[0:size, 0:size].astype(np.float32)
        z = 2000 + 300 * np.sin(x / 300) * np.cos(y / 400) + 0.2 * (x + y)
        prof = dict(driver="GTiff", width=size, height=size, count=1, dtype="float32")
        prof.update(crs="EPSG:31254", transform=from_origin(0, 0, 5.0, 5.0), tiled=True)
        with rasterio.open(src, "w", **prof) as dst:
            dst.write(z, 1)
        del z, x, y
        cmd = ["gdaldem", "slope", "-q", "-compute_edges", str(src), str(Path(tmp) / "s.tif")]
        return timed(lambda: subprocess.run(cmd, check=True), 3)[0]


def build_cases(
    args: argparse.Namespace, base: RunoutParams, with_full: bool
) -> list[tuple[str, RunoutParams]]:
    """The cases to time, the reference (full routing) first if it is measured."""
    rep = dataclasses.replace
    cases: list[tuple[str, RunoutParams]] = []
    if with_full:
        cases += [(f"full, {t} thr", rep(base, threads=t)) for t in args.full_threads]
    for f in args.dominance:
        for t in args.threads:
            cases.append((f"dominance {f}, {t} thr", rep(base, dominance_flux=f, threads=t)))
    for n in args.max_release_cells:
        cases.append((f"max_release_cells {n}", rep(base, max_release_cells=n)))
    for t in args.preview_threads:
        cases.append((f"preview, {t} thr", rep(base, preview_mode=True, threads=t)))
    for n in args.preview_max_release_cells:
        demo = rep(base, preview_mode=True, max_release_cells=n, threads=2)
        cases.append((f"preview + max_release_cells {n}, 2 thr", demo))
    return cases


def main(argv: list[str] | None = None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeats", type=int, default=1)
    ap.add_argument("--threads", type=int, nargs="+", default=[1], help="of the reductions")
    ap.add_argument("--full-threads", type=int, nargs="+", default=[1, 2])
    ap.add_argument("--dominance", type=float, nargs="*", default=[1.0, 0.5, 0.2])
    ap.add_argument("--max-release-cells", type=int, nargs="*", default=[300])
    ap.add_argument("--gdal-size", type=int, default=8192)
    ap.add_argument("--skip-full", action="store_true", help="reference: the smallest f")
    ap.add_argument("--preview-threads", type=int, nargs="*", default=[1, 2])
    ap.add_argument("--preview-max-release-cells", type=int, nargs="*", default=[3000])
    ap.add_argument("--full-cache", type=Path, help="npz of the full routing's layers")
    args = ap.parse_args(argv)
    z, hazard, sizes = hs40()
    zones = label_components(hazard == 3, 8)
    n_rel = int((zones > 0).sum())
    print(f"hs40: {n_rel} release cells in {int(zones.max())} zones, grid {z.shape}")
    base = RunoutParams()
    scenario_runout(z[:40, :40], hazard[:40, :40], sizes, base)  # compile / load the cache
    ref: dict[str, Any] | None = None
    if args.full_cache is not None and args.full_cache.exists():
        ref = dict(np.load(args.full_cache))
        print(f"reference: the full routing's layers from {args.full_cache}")
    cases = build_cases(args, base, with_full=ref is None and not args.skip_full)
    print("| case | routed cells | time (s) | ms / routed cell | ms / release cell | reach IoU "
          "| reached cells lost | max / p99 abs Δz_δ (m) | median rel Δz_δ "
          "| max / p99 abs Δ angle (°) | exposure cells differing |")  # fmt: skip
    print("|---|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|")
    times: dict[str, float] = {}
    for name, params in cases:
        t, (got, fields) = timed(
            lambda p=params: scenario_runout(z, hazard, sizes, p), args.repeats
        )
        routed = int(fields.routed.sum())
        if ref is None:
            ref = got
            if args.full_cache is not None and name.startswith("full"):
                np.savez_compressed(args.full_cache, **got)  # type: ignore[arg-type]
        times[name] = t
        print(f"| {name} | {routed} | {t:.2f} "
              f"| {1e3 * t / routed:.2f} | {1e3 * t / n_rel:.3f} | {errors(ref, got)} |",
              flush=True)  # fmt: skip
    if args.gdal_size > 0:
        t = gdaldem_slope(args.gdal_size)
        print(f"gdaldem slope -compute_edges on {args.gdal_size}² float32: {t:.2f} s (median of 3)")
        for name, t_case in times.items():  # the target: hs40 under gdaldem's time
            verdict = "met" if t_case < t else "not met"
            print(f"{name} / gdaldem: {t_case / t:.2f} ({verdict})")


if __name__ == "__main__":
    main()
