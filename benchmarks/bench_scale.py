"""Benchmark: hazardmap at scale, each number against ``gdaldem`` or scipy in the same run.

Generates a synthetic DEM (sum of ridged and smooth waves, 0–58° slopes, median ≈ 34°, 5 m
cells, EPSG:32632, tiled ZSTD GeoTIFF written block by block) in a work directory and
measures (median of ``--repeats``; machines are noisy):

========  ========================================================================  ========
row       measured                                                                  target
========  ========================================================================  ========
full      ``hazardmap run`` (one uniform 0.45 m scenario, netcdf + geotiff), wall   ≤ 2.0×
          time / ``gdaldem slope -compute_edges`` wall time on the same DEM
compute   ``map_hazard(dem, {"s": 0.45})`` (+ ``ds.load()``), no I/O, in a child     ≤ 0.5×
          process / gdaldem wall time
rss       peak RSS of the in-memory ``hazardmap run`` / cells (bytes per cell)       ≤ 24 B
dask_rss  ``hazardmap run WF --chunks N`` on a ``--dask-size``² DEM: peak RSS        ≤ 6 GiB
dask_tp   its throughput (cells/s) / the in-memory job's throughput                 ≥ 0.5
label     ``dask_image.ndmeasure.label`` (chunks N) / ``scipy.ndimage.label`` on     ≤ 2×
          the mask slope > 30°
label_hm  hazardmap's own chunked labelling (a function with "label" in its name    ≤ 2×
          in ``hazardmap.fields`` / ``hazardmap.kernels.connectivity`` taking a
          dask array) / scipy — "not available" when there is none
comp_hm   (extra) ``fields.chunked.components_with_trigger_dask`` / the in-memory   ≤ 2×
          ``kernels.connectivity.components_with_trigger`` on the same mask
========  ========================================================================  ========

Every timed command runs in a fresh child (a small Python wrapper that times it and reads
``resource.getrusage(RUSAGE_CHILDREN).ru_maxrss``), so each RSS figure is that one job's.
The dask rows need ``hazardmap run --chunks`` (detected from ``--help``; "not available"
otherwise). DEMs and outputs are deleted at the end (``--keep`` keeps them).

Usage::

    python benchmarks/bench_scale.py [--size 8192] [--dask-size 32768 | --skip-dask]
        [--chunks 4096] [--repeats 3] [--workdir DIR] [--only ROW] [--results PATH]

Prints a markdown table and writes ``benchmarks/results/scale.json`` and ``scale.md``.
"""

from __future__ import annotations

import argparse
import importlib
import importlib.metadata
import inspect
import json
import os
import platform
import shutil
import statistics
import subprocess
import sys
import tempfile
import textwrap
import time
from collections.abc import Callable
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import numpy.typing as npt
import rasterio
from rasterio.transform import from_origin
from rasterio.windows import Window

CELL_M = 5.0
CRS = "EPSG:32632"
ORIGIN = (600_000.0, 5_250_000.0)
DEPTH_M = 0.45
LABEL_SLOPE_DEG = 30.0
RESULTS = Path(__file__).resolve().parent / "results" / "scale.json"
ROWS = ("full", "compute", "rss", "dask_rss", "dask_tp", "label", "label_hm", "comp_hm")
GIB = 1024**3

#: Terrain waves: (amplitude m, wavelength m, direction deg, phase rad, ridged).
#: Ridged waves A (1 − 2|sin(φ/2)|) give sharp crests and V valleys; slopes 0–58°.
WAVES = (
    (380.0, 6000.0, 20.0, 0.3, True),
    (230.0, 3100.0, 110.0, 1.1, True),
    (110.0, 1500.0, 65.0, 2.0, False),
    (60.0, 640.0, 155.0, 0.7, False),
    (16.0, 230.0, 35.0, 1.9, False),
)

WORKFLOW = """\
[dem]
path = "{dem}"

[[scenario]]
name = "s"
depth_m = {depth}

[output]
dir = "{out}"
formats = ["netcdf", "geotiff"]
"""

#: Child wrapper: runs argv[1:], prints wall time and the child's peak RSS as JSON.
WRAPPER = textwrap.dedent(
    """
    import json, resource, subprocess, sys, time
    t0 = time.perf_counter()
    p = subprocess.run(sys.argv[1:], capture_output=True, text=True)
    wall = time.perf_counter() - t0
    rss_kb = resource.getrusage(resource.RUSAGE_CHILDREN).ru_maxrss
    print(json.dumps({"wall_s": wall, "maxrss_b": rss_kb * 1024, "rc": p.returncode,
                      "stdout": p.stdout[-3000:], "stderr": p.stderr[-3000:]}))
    """
)

#: Compute-only child: read the DEM (untimed), then map_hazard (+ load) timed.
COMPUTE = textwrap.dedent(
    """
    import json, sys, time
    from hazardmap.io.rasters import read_dem
    from hazardmap.pipeline import map_hazard
    dem = read_dem(sys.argv[1])
    dem.load()
    t0 = time.perf_counter()
    ds = map_hazard(dem, {"s": float(sys.argv[2])})
    ds.load()
    print(json.dumps({"compute_s": time.perf_counter() - t0}))
    """
)


# --------------------------------------------------------------------------- terrain


def elevation(r0: int, r1: int, nx: int) -> npt.NDArray[np.float32]:
    """Elevation (m) of rows r0..r1 of the synthetic terrain (a function of position only)."""
    y = ((np.arange(r0, r1) + 0.5) * CELL_M)[:, None]
    x = ((np.arange(nx) + 0.5) * CELL_M)[None, :]
    z = np.full((r1 - r0, nx), 1800.0)
    for amp, lam, deg, phase, ridged in WAVES:
        t = np.radians(deg)
        arg = 2 * np.pi * (x * np.cos(t) + y * np.sin(t)) / lam + phase
        z += amp * (1 - 2 * np.abs(np.sin(arg / 2))) if ridged else amp * np.sin(arg)
    return z.astype(np.float32)


def write_dem(path: Path, size: int, rows_per_write: int = 1024) -> Path:
    """Write the size × size DEM as a tiled ZSTD GeoTIFF, block rows at a time."""
    profile = {
        "driver": "GTiff",
        "width": size,
        "height": size,
        "count": 1,
        "dtype": "float32",
        "nodata": -9999.0,
        "crs": CRS,
        "transform": from_origin(*ORIGIN, CELL_M, CELL_M),
        "tiled": True,
        "blockxsize": 512,
        "blockysize": 512,
        "compress": "ZSTD",
        "zstd_level": 1,
        "predictor": 3,
        "bigtiff": "IF_SAFER",
    }
    with rasterio.open(path, "w", **profile) as dst:
        for r0 in range(0, size, rows_per_write):
            r1 = min(size, r0 + rows_per_write)
            dst.write(elevation(r0, r1, size), 1, window=Window(0, r0, size, r1 - r0))
    return path


# --------------------------------------------------------------------------- children


@dataclass
class Run:
    wall_s: float
    maxrss_b: int
    stdout: str


def run_child(cmd: list[str], cwd: Path | None = None) -> Run:
    """Run ``cmd`` in a fresh wrapper child; its wall time and peak RSS."""
    p = subprocess.run(
        [sys.executable, "-c", WRAPPER, *cmd], capture_output=True, text=True, cwd=cwd
    )
    if p.returncode != 0:
        raise RuntimeError(f"wrapper failed: {p.stderr}")
    out = json.loads(p.stdout)
    if out["rc"] != 0:
        raise RuntimeError(f"{' '.join(cmd)} exited {out['rc']}:\n{out['stderr']}")
    return Run(out["wall_s"], int(out["maxrss_b"]), out["stdout"])


def gdaldem(dem: Path, work: Path) -> Run:
    out = work / "gdaldem_slope.tif"
    run = run_child(["gdaldem", "slope", "-compute_edges", "-q", str(dem), str(out)])
    out.unlink()
    return run


def hazardmap_exe() -> str:
    """The console script beside this interpreter (not a pyenv/conda shim), else PATH's."""
    beside = Path(sys.executable).parent / "hazardmap"
    return str(beside) if beside.is_file() else shutil.which("hazardmap") or "hazardmap"


def hazardmap_run(wf: Path, extra: list[str] | None = None) -> Run:
    return run_child([hazardmap_exe(), "run", str(wf), "--overwrite", *(extra or [])])


def compute_only(dem: Path) -> tuple[float, int]:
    run = run_child([sys.executable, "-c", COMPUTE, str(dem), str(DEPTH_M)])
    return float(json.loads(run.stdout)["compute_s"]), run.maxrss_b


def workflow(work: Path, dem: Path, name: str) -> Path:
    wf = work / f"{name}.toml"
    wf.write_text(WORKFLOW.format(dem=dem, depth=DEPTH_M, out=work / f"out_{name}"))
    return wf


def has_chunks_option() -> bool:
    p = subprocess.run([hazardmap_exe(), "run", "--help"], capture_output=True, text=True)
    return "--chunks" in p.stdout


# --------------------------------------------------------------------------- results


@dataclass
class Row:
    row: str
    what: str
    measured: float | None
    unit: str
    reference: float | None
    ratio: float | None
    target: str
    met: bool | None
    details: dict[str, Any] = field(default_factory=dict)


def _met(ratio: float | None, limit: float, at_most: bool = True) -> bool | None:
    if ratio is None:
        return None
    return ratio <= limit if at_most else ratio >= limit


def not_available(row: str, what: str, target: str, why: str) -> Row:
    return Row(row, what, None, "", None, None, target, None, {"not_available": why})


def median(xs: list[float]) -> float:
    return float(statistics.median(xs))


# --------------------------------------------------------------------------- rows


def in_memory_rows(dem: Path, work: Path, size: int, repeats: int, only: str | None) -> list[Row]:
    """Rows full, compute and rss (gdaldem interleaved with each repeat)."""
    wf = workflow(work, dem, "memory")
    ref, full, comp, comp_rss = [], [], [], []
    for i in range(repeats):
        ref.append(gdaldem(dem, work))
        if only in (None, "full", "rss", "dask_tp"):
            full.append(hazardmap_run(wf))
        if only in (None, "compute"):
            c, r = compute_only(dem)
            comp.append(c)
            comp_rss.append(r)
        print(f"  repeat {i + 1}/{repeats} done", file=sys.stderr)
    shutil.rmtree(work / "out_memory", ignore_errors=True)
    cells = size * size
    t_ref = median([r.wall_s for r in ref])
    ref_details = {"gdaldem_s": [r.wall_s for r in ref], "gdaldem_rss_b": ref[0].maxrss_b}
    rows: list[Row] = []
    if full:
        t = median([r.wall_s for r in full])
        rows.append(
            Row(
                "full",
                f"hazardmap run, {size}² cells (netcdf + geotiff)",
                t,
                "s",
                t_ref,
                t / t_ref,
                "≤ 2.0× gdaldem",
                _met(t / t_ref, 2.0),
                {**ref_details, "run_s": [r.wall_s for r in full], "cells_per_s": cells / t},
            )
        )
        peak = max(r.maxrss_b for r in full)
        ref_bpc = ref[0].maxrss_b / cells
        rows.append(
            Row(
                "rss",
                "peak RSS of the in-memory hazardmap run",
                peak / cells,
                "B/cell",
                ref_bpc,
                (peak / cells) / ref_bpc,
                "≤ 24 B/cell",
                peak / cells <= 24.0,
                {
                    "peak_rss_b": peak,
                    "reference": "gdaldem peak RSS per cell",
                    "compute_only_rss_b_per_cell": (max(comp_rss) / cells) if comp_rss else None,
                },
            )
        )
    if comp:
        t = median(comp)
        rows.append(
            Row(
                "compute",
                "map_hazard + load, no I/O",
                t,
                "s",
                t_ref,
                t / t_ref,
                "≤ 0.5× gdaldem",
                _met(t / t_ref, 0.5),
                {
                    **ref_details,
                    "compute_s": comp,
                    "compute_rss_b_per_cell": max(comp_rss) / cells,
                },
            )
        )
    return rows


def dask_rows(work: Path, dask_size: int, chunks: int, mem_cells_per_s: float | None) -> list[Row]:
    what_rss = f"hazardmap run --chunks {chunks}, {dask_size}² cells: peak RSS"
    what_tp = "dask throughput / in-memory throughput"
    if not has_chunks_option():
        why = "hazardmap run has no --chunks option (yet)"
        return [
            not_available("dask_rss", what_rss, "≤ 6 GiB", why),
            not_available("dask_tp", what_tp, "≥ 0.5", why),
        ]
    need = dask_size * dask_size * 4 * 12  # DEM + outputs, compressed: generous
    free = shutil.disk_usage(work).free
    if free < need:
        why = f"{free / GIB:.0f} GiB free in {work}, want {need / GIB:.0f} GiB"
        return [
            not_available("dask_rss", what_rss, "≤ 6 GiB", why),
            not_available("dask_tp", what_tp, "≥ 0.5", why),
        ]
    t0 = time.perf_counter()
    dem = write_dem(work / "dem_dask.tif", dask_size)
    gen_s = time.perf_counter() - t0
    wf = workflow(work, dem, "dask")
    try:
        run = hazardmap_run(wf, ["--chunks", str(chunks)])
    finally:
        shutil.rmtree(work / "out_dask", ignore_errors=True)
        dem.unlink(missing_ok=True)
    cells = dask_size * dask_size
    tp = cells / run.wall_s
    ratio = tp / mem_cells_per_s if mem_cells_per_s else None
    details = {"wall_s": run.wall_s, "dem_generation_s": gen_s, "chunks": chunks}
    return [
        Row(
            "dask_rss",
            what_rss,
            run.maxrss_b / GIB,
            "GiB",
            6.0,
            run.maxrss_b / GIB / 6.0,
            "≤ 6 GiB",
            run.maxrss_b <= 6 * GIB,
            details,
        ),
        Row(
            "dask_tp",
            what_tp,
            tp,
            "cells/s",
            mem_cells_per_s,
            ratio,
            "≥ 0.5",
            _met(ratio, 0.5, at_most=False),
            details,
        ),
    ]


def _timed(fn: Callable[[], Any], repeats: int) -> tuple[float, list[float], Any]:
    times, out = [], None
    for _ in range(repeats):
        t0 = time.perf_counter()
        out = fn()
        times.append(time.perf_counter() - t0)
    return median(times), times, out


def find_chunked_label() -> tuple[str, Callable[..., Any]] | None:
    """hazardmap's own chunked labelling: a function with 'label' in its name taking dask."""
    modules = ["hazardmap.kernels.connectivity"]
    fields_dir = Path(importlib.import_module("hazardmap.fields").__path__[0])
    modules += [f"hazardmap.fields.{p.stem}" for p in sorted(fields_dir.glob("*.py"))]
    for name in modules:
        try:
            mod = importlib.import_module(name)
        except ImportError:
            continue
        for fname, fn in inspect.getmembers(mod, inspect.isfunction):
            if "label" not in fname.lower() or fn.__module__ != mod.__name__:
                continue
            src = inspect.getsource(fn)
            if "dask" in src or "dsa." in src or "da.Array" in src:
                return f"{name}.{fname}", fn
    return None


def label_rows(dem_path: Path, chunks: int, repeats: int) -> list[Row]:
    import dask
    import dask.array as dsa
    from dask_image import ndmeasure
    from scipy import ndimage

    from hazardmap.kernels import connectivity as kconn
    from hazardmap.kernels.terrain import slope

    with rasterio.open(dem_path) as ds:
        z = ds.read(1)
    mask = slope(z, CELL_M, CELL_M) > LABEL_SLOPE_DEG
    del z
    st = kconn.structure(8)
    cells = mask.size
    t_sp, sp_times, (_, n_sp) = _timed(lambda: ndimage.label(mask, structure=st), repeats)
    dmask = dsa.from_array(mask, chunks=chunks)

    def di() -> Any:
        labels, n = ndmeasure.label(dmask, structure=st)
        return dask.compute(labels, n)

    t_di, di_times, (_, n_di) = _timed(di, repeats)
    common = {
        "cells": cells,
        "chunks": chunks,
        "mask_fraction": float(mask.mean()),
        "scipy_s": sp_times,
        "components_scipy": int(n_sp),
    }
    rows = [
        Row(
            "label",
            f"dask_image label, chunks {chunks}",
            t_di,
            "s",
            t_sp,
            t_di / t_sp,
            "≤ 2× scipy",
            _met(t_di / t_sp, 2.0),
            {**common, "dask_image_s": di_times, "components_dask_image": int(n_di)},
        )
    ]
    found = find_chunked_label()
    if found is None:
        why = "no function with 'label' in its name taking a dask array in hazardmap"
        rows.append(not_available("label_hm", "hazardmap chunked label", "≤ 2× scipy", why))
    else:
        name, fn = found
        try:
            t_hm, hm_times, _ = _timed(lambda: dask.compute(fn(dmask)), repeats)
            ratio = t_hm / t_sp
            details = {**common, "hazardmap_s": hm_times}
            row = Row("label_hm", name, t_hm, "s", t_sp, ratio, "≤ 2× scipy", _met(ratio, 2.0))
            row.details = details
            rows.append(row)
        except TypeError as exc:
            rows.append(not_available("label_hm", name, "≤ 2× scipy", f"cannot call: {exc}"))
    rows.append(_components_row(mask, dmask, repeats, common))
    return rows


def _components_row(mask: Any, dmask: Any, repeats: int, common: dict[str, Any]) -> Row:
    """Extra: the lead's chunked connected-components pass vs the in-memory one."""
    from hazardmap.kernels import connectivity as kconn

    what = "fields.chunked.components_with_trigger_dask"
    try:
        chunked = importlib.import_module("hazardmap.fields.chunked")
        fn = chunked.components_with_trigger_dask
    except (ImportError, AttributeError) as exc:
        return not_available("comp_hm", what, "≤ 2× in-memory", str(exc))
    trig = np.zeros_like(mask)
    trig[::97, ::89] = True  # sparse seeds: a realistic T inside W
    trig &= mask
    import dask.array as dsa

    dtrig_arr = dsa.from_array(trig, chunks=dmask.chunks)
    t_mem, mem_times, _ = _timed(lambda: kconn.components_with_trigger(mask, trig, 8), repeats)
    t_dk, dk_times, _ = _timed(lambda: fn(dmask, dtrig_arr, 8).compute(), repeats)
    return Row(
        "comp_hm",
        what,
        t_dk,
        "s",
        t_mem,
        t_dk / t_mem,
        "≤ 2× in-memory",
        _met(t_dk / t_mem, 2.0),
        {**common, "in_memory_s": mem_times, "dask_s": dk_times},
    )


# --------------------------------------------------------------------------- report


def machine() -> dict[str, Any]:
    import dask
    import scipy
    import xarray

    info: dict[str, Any] = {
        "nproc": os.cpu_count(),
        "nproc_usable": len(os.sched_getaffinity(0)),
        "python": platform.python_version(),
        "platform": platform.platform(),
        "numpy": np.__version__,
        "scipy": scipy.__version__,
        "xarray": xarray.__version__,
        "rasterio": rasterio.__version__,
        "gdal_rasterio": rasterio.__gdal_version__,
        "dask": dask.__version__,
    }
    try:
        info["dask_image"] = importlib.metadata.version("dask-image")
    except importlib.metadata.PackageNotFoundError:
        info["dask_image"] = None
    meminfo = Path("/proc/meminfo")
    if meminfo.exists():
        kb = int(meminfo.read_text().split("MemTotal:")[1].split()[0])
        info["ram_gib"] = round(kb / 1024**2, 1)
    cpuinfo = Path("/proc/cpuinfo")
    if cpuinfo.exists():
        lines = cpuinfo.read_text().splitlines()
        models = [ln.split(":", 1)[1].strip() for ln in lines if ln.startswith("model name")]
        info["cpu"] = models[0] if models else platform.processor()
    p = subprocess.run(["gdalinfo", "--version"], capture_output=True, text=True)
    info["gdal_cli"] = p.stdout.strip()
    return info


def _fmt(x: float | None, unit: str = "") -> str:
    if x is None:
        return "—"
    if unit == "cells/s":
        return f"{x:.3g} cells/s"
    return f"{x:.3g} {unit}".strip()


def table(rows: list[Row]) -> str:
    lines = [
        "| row | what | measured | reference | ratio | target | met? |",
        "| --- | --- | --- | --- | --- | --- | --- |",
    ]
    for r in rows:
        if "not_available" in r.details:
            met = f"not available ({r.details['not_available']})"
        else:
            met = {True: "yes", False: "**no**", None: "—"}[r.met]
        ref_unit = "cells/s" if r.row == "dask_tp" else r.unit
        lines.append(
            f"| {r.row} | {r.what} | {_fmt(r.measured, r.unit)} | {_fmt(r.reference, ref_unit)} "
            f"| {'—' if r.ratio is None else f'{r.ratio:.2f}'} | {r.target} | {met} |"
        )
    return "\n".join(lines)


def write_results(path: Path, rows: list[Row], meta: dict[str, Any]) -> None:
    path.parent.mkdir(parents=True, exist_ok=True)
    doc = {**meta, "rows": [asdict(r) for r in rows]}
    path.write_text(json.dumps(doc, indent=2, ensure_ascii=False) + "\n")
    md = [
        f"# Scale benchmark ({meta['date']})",
        "",
        f"`{meta['command']}`",
        "",
        table(rows),
        "",
        "Machine: " + ", ".join(f"{k} {v}" for k, v in meta["machine"].items()),
        "",
    ]
    path.with_suffix(".md").write_text("\n".join(md))


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--size", type=int, default=8192, help="in-memory DEM side (cells)")
    ap.add_argument("--dask-size", type=int, default=32768, help="dask DEM side (cells)")
    ap.add_argument("--skip-dask", action="store_true", help="skip the dask job")
    ap.add_argument("--chunks", type=int, default=4096, help="dask chunk side (cells)")
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--workdir", type=Path, default=None, help="default: a temporary dir")
    ap.add_argument("--only", choices=ROWS, default=None, help="run one row")
    ap.add_argument("--keep", action="store_true", help="keep the work directory")
    ap.add_argument("--results", type=Path, default=RESULTS)
    args = ap.parse_args(argv)
    work = Path(tempfile.mkdtemp(prefix="hazardmap-scale-", dir=args.workdir))
    only = args.only
    rows: list[Row] = []
    try:
        t0 = time.perf_counter()
        dem = write_dem(work / "dem.tif", args.size)
        print(f"DEM {args.size}² written in {time.perf_counter() - t0:.1f} s", file=sys.stderr)
        if only in (None, "full", "compute", "rss", "dask_tp"):
            rows += in_memory_rows(dem, work, args.size, args.repeats, only)
        if only in (None, "dask_rss", "dask_tp") and not args.skip_dask:
            full = next((r for r in rows if r.row == "full"), None)
            tp = full.details["cells_per_s"] if full else None
            rows += dask_rows(work, args.dask_size, args.chunks, tp)
        if only in (None, "label", "label_hm", "comp_hm"):
            rows += label_rows(dem, args.chunks, args.repeats)
        if only is not None:
            rows = [r for r in rows if r.row == only]
    finally:
        if args.keep:
            print(f"work directory kept: {work}", file=sys.stderr)
        else:
            shutil.rmtree(work, ignore_errors=True)
    meta = {
        "date": time.strftime("%Y-%m-%d %H:%M"),
        "command": "python benchmarks/bench_scale.py " + " ".join(argv or sys.argv[1:]),
        "size": args.size,
        "dask_size": None if args.skip_dask else args.dask_size,
        "chunks": args.chunks,
        "repeats": args.repeats,
        "depth_m": DEPTH_M,
        "machine": machine(),
    }
    print(table(rows))
    write_results(args.results, rows, meta)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
