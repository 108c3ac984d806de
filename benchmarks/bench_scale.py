"""Benchmark: the performance targets of issue 13, each against a reference in the same run.

Generates a synthetic DEM (sum of ridged and smooth waves, 0–58° slopes, median ≈ 34°, 5 m
cells, EPSG:32632, tiled ZSTD GeoTIFF written block by block) in a work directory and
prints one row per target (medians of ``--repeats`` ≥ 3 runs; every timed command runs in a
fresh child process, measured side by side with its reference, repeat by repeat):

=========  ===========================================================================  ========
row        measured / reference                                                         target
=========  ===========================================================================  ========
full       ``hazardmap run`` (in memory, one uniform 0.45 m scenario, NetCDF + the      ≤ 2.0×
           standard GeoTIFFs) wall / ``gdaldem slope -compute_edges`` wall
compute    ``map_hazard`` + ``ds.load()`` (DEM read untimed) / gdaldem wall             ≤ 0.5×
scenario   each extra scenario's cost / the first scenario's cost, in one child:        ≤ 0.3
           (t(3 scenarios) − t(1)) / 2 / t(1)
rss        peak RSS of the ``full`` job / cells                                         ≤ 24 B
demo       ``hazardmap run workflows/demo.toml`` (every format) / gdaldem on the DEM     ≤ 1.5×
help       ``hazardmap --help`` wall (absolute: the machine's load shows in it)         ≤ 0.3 s
nc_bytes   the ``full`` job's NetCDF / the same variables by netCDF4 (zlib 1 + shuffle)  ≤ 1.10
tif_bytes  its GeoTIFFs / the same layers by the pre-change COG options (ZSTD 3)         ≤ 1.10
full_scen  each extra scenario of the ``full`` job (3 compared scenarios: their change     —
           layers too) / the ``full`` job: (t(3) − t(1)) / 2 / t(1); no target, the
           ``scenario`` row's I/O-inclusive counterpart (session 15)
=========  ===========================================================================  ========

Ratios are taken pair by pair (run i against reference run i) and their median reported:
the machine is shared, ratios hold where seconds drift. ``--quick`` runs the same rows on a
2048² DEM (about a minute); the demo's reference is then gdaldem on that small DEM, so its
ratio is not comparable with the target (flagged in the table).

Children run ``python -m hazardmap.cli`` with this checkout first on ``PYTHONPATH``.

Usage: ``python benchmarks/bench_scale.py [--quick] [--size 8192] [--repeats 3] [--only ROW ...]
[--workdir DIR] [--keep] [--results PATH] [--unstreamed]``; ``--unstreamed`` also runs the
full job without issue 13's streamed write (details of rows ``full`` and ``rss``). Prints a
markdown table and writes ``results/scale.json`` and ``scale.md`` (``--quick``:
``scale_quick.json``/``.md``). Above 4096² cells the ``full`` job is streamed (issue 13).
"""

from __future__ import annotations

import argparse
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
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import numpy.typing as npt
import rasterio
import rasterio.shutil
from rasterio.transform import from_origin
from rasterio.windows import Window

REPO = Path(__file__).resolve().parents[1]
RESULTS = REPO / "benchmarks" / "results"
CELL_M = 5.0
CRS = "EPSG:32632"
ORIGIN = (600_000.0, 5_250_000.0)
DEPTH_M = 0.45
EXTRA_DEPTHS_M = (0.6, 0.8)
ROWS = ("full", "compute", "scenario", "rss", "demo", "help", "nc_bytes", "tif_bytes", "full_scen")

#: The GeoTIFF writer's COG options before issue 13 (io/writers.py at 4673598): the
#: reference of the ``tif_bytes`` row.
PRE_CHANGE_COG = dict(blocksize=256, compress="ZSTD", level=3, predictor="YES")
PRE_CHANGE_COG.update(bigtiff="IF_SAFER", overviews="AUTO")

#: Terrain waves: (amplitude m, wavelength m, direction deg, phase rad, ridged).
WAVES = (
    (380.0, 6000.0, 20.0, 0.3, True),
    (230.0, 3100.0, 110.0, 1.1, True),
    (110.0, 1500.0, 65.0, 2.0, False),
    (60.0, 640.0, 155.0, 0.7, False),
    (16.0, 230.0, 35.0, 1.9, False),
)

WORKFLOW = (
    '[dem]\npath = "{dem}"\n\n[[scenario]]\nname = "s"\ndepth_m = {depth}\n\n{extra}'
    '[output]\ndir = "{out}"\nformats = ["netcdf", "geotiff"]\n'
)
#: The ``full_scen`` row's two further scenarios (compared with the first by default).
EXTRA_SCENARIOS = "".join(
    f'[[scenario]]\nname = "s{k}"\ndepth_m = {d}\n\n' for k, d in enumerate(EXTRA_DEPTHS_M, 2)
)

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

#: Compute-only child: read the DEM (untimed), then map_hazard (+ load) timed, for 1 and
#: for 1 + len(EXTRA_DEPTHS_M) scenarios, alternately (argv: dem, repeats, depths...).
COMPUTE = textwrap.dedent(
    """
    import json, sys, time
    try:
        from hazardmap.io.dem import read_dem
    except ImportError:  # before issue 11
        from hazardmap.io.rasters import read_dem
    try:
        from hazardmap.mapping import map_hazard
    except ImportError:  # before issue 11
        from hazardmap.pipeline import map_hazard
    dem = read_dem(sys.argv[1])
    dem.load()
    repeats, depths = int(sys.argv[2]), [float(d) for d in sys.argv[3:]]
    map_hazard(dem[:256, :256], {"warm": depths[0]}).load()  # imports, caches: untimed
    one, many = [], []
    for _ in range(repeats):
        for n, out in ((1, one), (len(depths), many)):
            t0 = time.perf_counter()
            ds = map_hazard(dem, {f"s{i}": d for i, d in enumerate(depths[:n])})
            ds.load()
            out.append(time.perf_counter() - t0)
            del ds
    print(json.dumps({"one_s": one, "many_s": many}))
    """
)


#: Issue 13: the ``full`` job without the streamed write (``run_workflow(stream=False)``), for
#: ``--unstreamed``: the same job holding its whole result in memory (argv: workflow).
UNSTREAMED = textwrap.dedent(
    """
    import sys
    from pathlib import Path
    from hazardmap.pipeline import run_workflow
    from hazardmap.workflow import load_workflow
    run_workflow(load_workflow(Path(sys.argv[1])), overwrite=True, chunks=0, stream=False)
    """
)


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
    profile = dict(driver="GTiff", width=size, height=size, count=1, dtype="float32")
    profile.update(nodata=-9999.0, crs=CRS, transform=from_origin(*ORIGIN, CELL_M, CELL_M))
    profile.update(tiled=True, blockxsize=512, blockysize=512, compress="ZSTD", zstd_level=1)
    profile.update(predictor=3, bigtiff="IF_SAFER")
    with rasterio.open(path, "w", **profile) as dst:
        for r0 in range(0, size, rows_per_write):
            r1 = min(size, r0 + rows_per_write)
            dst.write(elevation(r0, r1, size), 1, window=Window(0, r0, size, r1 - r0))
    return path


@dataclass
class Run:
    wall_s: float
    maxrss_b: int
    stdout: str


def child_env() -> dict[str, str]:
    """This checkout first on PYTHONPATH, so the children run its code."""
    env = dict(os.environ)
    env["PYTHONPATH"] = os.pathsep.join(p for p in (str(REPO), env.get("PYTHONPATH")) if p)
    return env


def run_child(cmd: list[str], cwd: Path | None = None) -> Run:
    """Run ``cmd`` in a fresh wrapper child; its wall time and peak RSS."""
    p = subprocess.run(
        [sys.executable, "-c", WRAPPER, *cmd],
        capture_output=True,
        text=True,
        cwd=cwd,
        env=child_env(),
    )
    if p.returncode != 0:
        raise RuntimeError(f"wrapper failed: {p.stderr}")
    out = json.loads(p.stdout)
    if out["rc"] != 0:
        raise RuntimeError(f"{' '.join(cmd)} exited {out['rc']}:\n{out['stderr']}")
    return Run(out["wall_s"], int(out["maxrss_b"]), out["stdout"])


HAZARDMAP = [sys.executable, "-m", "hazardmap.cli"]


def gdaldem(dem: Path, work: Path) -> Run:
    out = work / "gdaldem_slope.tif"
    run = run_child(["gdaldem", "slope", "-compute_edges", "-q", str(dem), str(out)])
    out.unlink()
    return run


def workflow(work: Path, dem: Path, name: str, extra: str = "") -> Path:
    wf = work / f"{name}.toml"
    wf.write_text(WORKFLOW.format(dem=dem, depth=DEPTH_M, out=work / f"out_{name}", extra=extra))
    return wf


#: Target of each row: (text, limit on the ratio — or on the measured value if no ratio).
TARGETS = {
    "full": ("≤ 2.0×", 2.0),
    "compute": ("≤ 0.5×", 0.5),
    "scenario": ("≤ 0.3", 0.3),
    "rss": ("≤ 24 B/cell", 24.0),
    "demo": ("≤ 1.5×", 1.5),
    "help": ("≤ 0.3 s", 0.3),
    "nc_bytes": ("≤ 1.10", 1.10),
    "tif_bytes": ("≤ 1.10", 1.10),
    "full_scen": ("— (information)", None),
}


@dataclass
class Row:
    row: str
    what: str
    measured: float
    unit: str
    reference: float | None = None
    ratio: float | None = None
    details: dict[str, Any] = field(default_factory=dict)
    target: str = ""
    met: bool | None = False  # None: a row without a target

    def __post_init__(self) -> None:
        self.target, limit = TARGETS[self.row]
        value = self.ratio if self.ratio is not None else self.measured
        self.met = None if limit is None else value <= limit


def median(xs: list[float]) -> float:
    return float(statistics.median(xs))


def paired(xs: list[float], refs: list[float]) -> float:
    """Median of the pair-by-pair ratios."""
    return median([x / r for x, r in zip(xs, refs, strict=True)])


@dataclass
class Samples:
    """Everything the repeats measured, per row."""

    gdaldem: list[Run] = field(default_factory=list)
    full: list[Run] = field(default_factory=list)
    full3: list[Run] = field(default_factory=list)  # session 15: 3 compared scenarios
    one_s: list[float] = field(default_factory=list)
    many_s: list[float] = field(default_factory=list)
    demo: list[Run] = field(default_factory=list)
    help: list[Run] = field(default_factory=list)
    unstreamed: list[Run] = field(default_factory=list)  # issue 13, --unstreamed


def _wants(only: list[str] | None, *rows: str) -> bool:
    return only is None or any(r in rows for r in only)


def measure(
    dem: Path, work: Path, repeats: int, only: list[str] | None, unstreamed: bool = False
) -> Samples:
    """Run every measurement ``repeats`` times, each next to a gdaldem run (``unstreamed``:
    the full job also without the streamed write, next to it)."""
    wf = workflow(work, dem, "full")
    wf3 = workflow(work, dem, "full3", EXTRA_SCENARIOS)
    demo = REPO / "workflows" / "demo.toml"
    s = Samples()
    for i in range(repeats):
        s.gdaldem.append(gdaldem(dem, work))
        if _wants(only, "full", "rss", "nc_bytes", "tif_bytes", "full_scen"):
            s.full.append(
                run_child([*HAZARDMAP, "run", str(wf), "--overwrite", "--chunk-size", "0"])
            )
        if _wants(only, "full_scen"):
            s.full3.append(
                run_child([*HAZARDMAP, "run", str(wf3), "--overwrite", "--chunk-size", "0"])
            )
            if unstreamed:
                s.unstreamed.append(run_child([sys.executable, "-c", UNSTREAMED, str(wf)]))
        if _wants(only, "compute", "scenario"):
            depths = [str(d) for d in (DEPTH_M, *EXTRA_DEPTHS_M)]
            c = run_child([sys.executable, "-c", COMPUTE, str(dem), "1", *depths])
            times = json.loads(c.stdout)
            s.one_s += times["one_s"]
            s.many_s += times["many_s"]
        if _wants(only, "demo"):
            out = work / "out_demo"
            s.demo.append(
                run_child([*HAZARDMAP, "run", str(demo), "--overwrite", "--out", str(out)])
            )
        if _wants(only, "help"):
            s.help.append(run_child([*HAZARDMAP, "--help"]))
        print(f"  repeat {i + 1}/{repeats} done", file=sys.stderr)
    return s


def time_rows(s: Samples, size: int, quick: bool) -> list[Row]:
    """Rows full, compute, scenario, rss, demo and help from the samples."""
    g = [r.wall_s for r in s.gdaldem]
    g_med, cells, rows = median(g), size * size, []
    ref = {"gdaldem_s": g, "gdaldem_rss_b_per_cell": s.gdaldem[0].maxrss_b / cells}
    if s.full:
        t = [r.wall_s for r in s.full]
        what = f"hazardmap run in memory, {size}² (NetCDF + standard GeoTIFFs) / gdaldem"
        full = {**ref, "run_s": t, **_unstreamed(s, t, cells)}
        rows.append(Row("full", what, median(t), "s", g_med, paired(t, g), full))
        peak = max(r.maxrss_b for r in s.full)
        what = "peak RSS of the in-memory run per cell"
        rss = {"peak_rss_b": peak}
        if s.unstreamed:
            rss["unstreamed_peak_rss_b_per_cell"] = max(r.maxrss_b for r in s.unstreamed) / cells
        rows.append(Row("rss", what, peak / cells, "B/cell", details=rss))
    if s.full3:
        one, many = [r.wall_s for r in s.full], [r.wall_s for r in s.full3]
        extra = [(m - o) / 2 for m, o in zip(many, one, strict=True)]
        what = "each extra compared scenario of the full job / the full job (3 vs 1)"
        details = {
            "one_s": one,
            "three_s": many,
            "three_peak_rss_b": max(r.maxrss_b for r in s.full3),
        }
        rows.append(
            Row("full_scen", what, median(extra), "s", median(one), paired(extra, one), details)
        )
    if s.one_s:
        what, one = "map_hazard + load, no I/O / gdaldem", s.one_s
        rows.append(Row("compute", what, median(one), "s", g_med, paired(one, g), ref))
        k = 1 + len(EXTRA_DEPTHS_M)
        extra = [(m - o) / (k - 1) for m, o in zip(s.many_s, one, strict=True)]
        what = f"each extra scenario / the first ({k} vs 1 scenario in one child)"
        details = {"one_s": one, "many_s": s.many_s}
        rows.append(
            Row("scenario", what, median(extra), "s", median(one), paired(extra, one), details)
        )
    if s.demo:
        t = [r.wall_s for r in s.demo]
        note = " (quick: not the target's 8192²)" if quick else ""
        what = f"demo.toml, every format / gdaldem on the {size}² DEM{note}"
        rows.append(Row("demo", what, median(t), "s", g_med, paired(t, g), {"demo_s": t}))
    if s.help:
        t = [r.wall_s for r in s.help]
        rows.append(
            Row(
                "help",
                "hazardmap --help wall (absolute)",
                median(t),
                "s",
                None,
                None,
                {"help_s": t},
            )
        )
    return rows


def _unstreamed(s: Samples, streamed_s: list[float], cells: int) -> dict[str, Any]:
    """Issue 13: the unstreamed full job's times and the same-run ratio streamed/unstreamed."""
    if not s.unstreamed:
        return {}
    t = [r.wall_s for r in s.unstreamed]
    return {"unstreamed_s": t, "streamed_over_unstreamed": paired(streamed_s, t)}


def netcdf_reference(src: Path, dst: Path) -> None:
    """Rewrite ``src`` with netCDF4 alone (zlib 1 + shuffle, same chunks): today's writer."""
    import netCDF4

    with netCDF4.Dataset(src) as a, netCDF4.Dataset(dst, "w", format="NETCDF4") as b:
        b.setncatts({k: a.getncattr(k) for k in a.ncattrs()})
        for name, dim in a.dimensions.items():
            b.createDimension(name, None if dim.isunlimited() else len(dim))
        for name, var in a.variables.items():
            var.set_auto_maskandscale(False)
            attrs = {k: var.getncattr(k) for k in var.ncattrs()}
            fill = attrs.pop("_FillValue", None)
            chunks = var.chunking()
            filt = var.filters() or {}
            kw: dict[str, Any] = {"fill_value": fill}
            if chunks != "contiguous" and var.dtype != str:
                kw.update(
                    chunksizes=chunks,
                    zlib=bool(filt.get("zlib")),
                    complevel=1,
                    shuffle=bool(filt.get("shuffle")),
                )
            out = b.createVariable(name, var.dtype, var.dimensions, **kw)
            out.set_auto_maskandscale(False)
            out.setncatts(attrs)
            out[...] = var[...]


def _resampling(path: Path) -> str:
    """The pre-change writer's overview resampling of a layer GeoTIFF."""
    with rasterio.open(path) as ds:
        dtype = ds.dtypes[0]
    if dtype == "uint8":
        return "MODE"
    return "NEAREST" if "aspect" in path.stem else "AVERAGE"


def bytes_rows(out_dir: Path, work: Path) -> list[Row]:
    """NetCDF and GeoTIFF sizes of the ``full`` job against the pre-change writers."""
    ref_dir = work / "reference_writers"
    ref_dir.mkdir(exist_ok=True)
    rows: list[Row] = []
    ncs = sorted(out_dir.rglob("*.nc"))
    if ncs:
        new = sum(p.stat().st_size for p in ncs)
        for p in ncs:
            netcdf_reference(p, ref_dir / p.name)
        ref = sum((ref_dir / p.name).stat().st_size for p in ncs)
        what = "NetCDF bytes / netCDF4 zlib 1 + shuffle (pre-change)"
        rows.append(Row("nc_bytes", what, new / 1e6, "MB", ref / 1e6, new / ref))
    tifs = sorted(out_dir.rglob("*.tif"))
    if tifs:
        new = sum(p.stat().st_size for p in tifs)
        ref = 0
        for p in tifs:
            dst = ref_dir / p.name
            rasterio.shutil.copy(
                p, dst, driver="COG", overview_resampling=_resampling(p), **PRE_CHANGE_COG
            )
            ref += dst.stat().st_size
        what = "GeoTIFF bytes / pre-change COG options (ZSTD 3)"
        rows.append(Row("tif_bytes", what, new / 1e6, "MB", ref / 1e6, new / ref))
    shutil.rmtree(ref_dir, ignore_errors=True)
    return rows


def machine() -> dict[str, Any]:
    import scipy
    import xarray

    cpu = [ln for ln in Path("/proc/cpuinfo").read_text().splitlines() if "model name" in ln]
    mem_kb = int(Path("/proc/meminfo").read_text().split("MemTotal:")[1].split()[0])
    gdal = subprocess.run(["gdalinfo", "--version"], capture_output=True, text=True).stdout
    return {
        "nproc": os.cpu_count(),
        "nproc_usable": len(os.sched_getaffinity(0)),
        "loadavg_at_start": [round(x, 2) for x in os.getloadavg()],
        "ram_gib": round(mem_kb / 1024**2, 1),
        "cpu": cpu[0].split(":", 1)[1].strip() if cpu else platform.processor(),
        "python": platform.python_version(),
        "platform": platform.platform(),
        "numpy": np.__version__,
        "scipy": scipy.__version__,
        "xarray": xarray.__version__,
        "rasterio": rasterio.__version__,
        "gdal_rasterio": rasterio.__gdal_version__,
        "gdal_cli": gdal.strip(),
    }


def _fmt(x: float | None, unit: str = "") -> str:
    return "—" if x is None else f"{x:.3g} {unit}".strip()


def table(rows: list[Row]) -> str:
    lines = [
        "| row | what | measured | reference | ratio | target | met? |",
        "| --- | --- | --- | --- | --- | --- | --- |",
    ]
    for r in rows:
        met = {True: "yes", False: "**no**", None: "—"}[r.met]
        ratio = "—" if r.ratio is None else f"{r.ratio:.2f}"
        lines.append(
            f"| {r.row} | {r.what} | {_fmt(r.measured, r.unit)} | {_fmt(r.reference, r.unit)} "
            f"| {ratio} | {r.target} | {met} |"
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
    ap.add_argument("--quick", action="store_true", help="2048² DEM (about a minute)")
    ap.add_argument("--size", type=int, default=None, help="DEM side (cells; default 8192)")
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--workdir", type=Path, default=None, help="default: a temporary dir")
    ap.add_argument("--only", choices=ROWS, nargs="+", default=None, help="run these rows")
    ap.add_argument("--keep", action="store_true", help="keep the work directory")
    ap.add_argument("--results", type=Path, default=None)
    ap.add_argument(
        "--unstreamed", action="store_true", help="also the full job without the streamed write"
    )
    args = ap.parse_args(argv)
    size = args.size or (2048 if args.quick else 8192)
    results = args.results or RESULTS / ("scale_quick.json" if args.quick else "scale.json")
    work = Path(tempfile.mkdtemp(prefix="hazardmap-scale-", dir=args.workdir))
    meta: dict[str, Any] = {"date": time.strftime("%Y-%m-%d %H:%M"), "machine": machine()}
    try:
        t0 = time.perf_counter()
        dem = write_dem(work / "dem.tif", size)
        print(f"DEM {size}² written in {time.perf_counter() - t0:.1f} s", file=sys.stderr)
        samples = measure(dem, work, args.repeats, args.only, args.unstreamed)
        rows = time_rows(samples, size, args.quick)
        if samples.full and _wants(args.only, "nc_bytes", "tif_bytes"):
            rows += bytes_rows(work / "out_full", work)
        if args.only is not None:
            rows = [r for r in rows if r.row in args.only]
    finally:
        if args.keep:
            print(f"work directory kept: {work}", file=sys.stderr)
        else:
            shutil.rmtree(work, ignore_errors=True)
    meta.update(
        command="python benchmarks/bench_scale.py " + " ".join(argv or sys.argv[1:]),
        size=size,
        repeats=args.repeats,
        depth_m=DEPTH_M,
        extra_depths_m=EXTRA_DEPTHS_M,
        git=subprocess.run(
            ["git", "-C", str(REPO), "rev-parse", "--short", "HEAD"], capture_output=True, text=True
        ).stdout.strip(),
    )
    print(table(rows))
    write_results(results, rows, meta)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
