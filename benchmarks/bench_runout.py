"""Benchmark: the Flow-Py runout kernel against AvaFrame's com4FlowPy on the same input.

Both run in this process on one thread: the kernel (numba, compiled before timing; the
compile time is reported apart) and com4FlowPy's core ``flowCore.calculation`` (what its
tile runner gives each worker process; com4FlowPyMain itself does not import next to numpy 2,
see tests/kernels/test_runout_com4flowpy.py). Same DEM, release raster and parameters
(com4FlowPy's defaults: α 25°, exponent 8, flux threshold 3e-4, max z_δ 8848 m). Times are
medians of ``--repeats`` runs; the reach IoU and the largest z_δ difference are printed so a
fast wrong answer cannot pass.

Cases: ``small`` — the synthetic 100 × 100, 10 m test case (16 release cells); ``medium`` — the
bundled DEM data/tirol_wog_5m.tif (555 × 490, 5 m) with the release cells of 30–60° slope in
a ``--window`` (rows, cols, side; bounded so com4FlowPy finishes in about a minute per run),
and the kernel alone on the 30–60° cells of a larger ``--big-window``.

A ``preview mode`` row runs both in com4FlowPy's ``previewMode`` on the 30–60° cells of
``--preview-window`` (a release cell reached by an earlier path is not routed).

Usage: ``python benchmarks/bench_runout.py [--repeats 3] [--window 424 424 2]
[--big-window 400 400 32] [--skip-big] [--preview-window 408 408 16]``.
"""

from __future__ import annotations

import argparse
import math
import platform
import statistics
import sys
import time
from collections.abc import Callable
from pathlib import Path

import numpy as np
import numpy.typing as npt

from hazardmap.kernels.runout import RunoutResult, runout

REPO = Path(__file__).resolve().parents[1]
DEM_PATH = REPO / "data" / "tirol_wog_5m.tif"
NODATA = -9999.0
F64 = npt.NDArray[np.float64]
I32 = npt.NDArray[np.int32]


def small_case() -> tuple[F64, I32, float]:
    """The validation test's synthetic terrain (10 m cells)."""
    sys.path.insert(0, str(REPO / "tests" / "kernels"))
    from test_runout_com4flowpy import terrain

    z, rel = terrain()
    return z, rel, 10.0


def bundled_dem() -> tuple[F64, float]:
    import rasterio

    with rasterio.open(DEM_PATH) as src:
        z = src.read(1).astype(np.float64)
        nodata = src.nodata
        cell = float(src.res[0])
    if nodata is not None:
        z[z == nodata] = np.nan
    return z, cell


def steep_release(z: F64, cell: float) -> npt.NDArray[np.bool_]:
    """Cells of 30–60° Horn slope (the usual potential-release-area slope band)."""
    from hazardmap.kernels.terrain import slope

    s = slope(z, cell, cell)
    return np.asarray((s >= 30.0) & (s <= 60.0))


def medium_case(window: tuple[int, int, int]) -> tuple[F64, I32, float]:
    z, cell = bundled_dem()
    r, c, n = window
    rel = np.zeros(z.shape, dtype=np.int32)
    sub = steep_release(z, cell)[r : r + n, c : c + n]
    rel[r : r + n, c : c + n] = sub.astype(np.int32)
    return z, rel, cell


def com4flowpy(
    z: F64, rel: I32, cell: float, preview: bool = False
) -> tuple[npt.NDArray[np.float32], ...]:
    """com4FlowPy's flowCore.calculation at its defaults (nodata as -9999); ``preview``: its
    ``previewMode``."""
    from avaframe.com4FlowPy import flowCore

    var: dict[str, object] = {
        k: None for k in ("varUmaxArray", "varAlphaArray", "varExponentArray")
    }
    var.update({k: False for k in ("varUmaxBool", "varAlphaBool", "varExponentBool")})
    args: list[object] = [np.where(np.isnan(z), NODATA, z), None, (rel > 0).astype(np.int32)]
    args += [25.0, 8.0, 3.0e-4, 8848.0, NODATA, cell, False, False, var, False, preview]
    args += [None, None, ["zDelta", "cellCounts", "fpTravelAngleMax"]]
    args += [{"relIdBool": False, "relIdArray": None}]
    res = flowCore.calculation(args)
    return res[0], res[2]


def median_time(fn: Callable[[], object], repeats: int) -> tuple[float, object]:
    times = []
    out: object = None
    for _ in range(repeats):
        start = time.perf_counter()
        out = fn()
        times.append(time.perf_counter() - start)
    return statistics.median(times), out


def compare(name: str, z: F64, rel: I32, cell: float, repeats: int, preview: bool = False) -> str:
    """One markdown row: cells, release cells, both medians, ratio, IoU, max |Δz_δ|."""
    t_ours, ours = median_time(lambda: runout(z, rel, cell, preview=preview), repeats)
    t_ref, ref = median_time(lambda: com4flowpy(z, rel, cell, preview), repeats)
    if not isinstance(ours, RunoutResult) or not isinstance(ref, tuple):
        raise TypeError("unexpected benchmark result")
    ref_zd, ref_count = ref
    ref_reach = ref_count > 0
    iou = (ref_reach & ours.reach).sum() / max((ref_reach | ours.reach).sum(), 1)
    both = ref_reach & ours.reach
    dzd = float(np.max(np.abs(ours.z_delta_m[both] - ref_zd[both]))) if both.any() else math.nan
    return (
        f"| {name} | {z.shape[0]}×{z.shape[1]} | {int((rel > 0).sum())} | {int(ref_reach.sum())} "
        f"| {t_ours:.4f} | {t_ref:.2f} | {t_ref / t_ours:.0f}× | {iou:.4f} | {dzd:.1e} |"
    )


def full_row(window: tuple[int, int, int], repeats: int) -> str:
    """The kernel alone on every 30–60° cell of a larger window of the bundled DEM."""
    z, rel, cell = medium_case(window)
    t, res = median_time(lambda: runout(z, rel, cell), repeats)
    if not isinstance(res, RunoutResult):
        raise TypeError("unexpected benchmark result")
    n_rel = int((rel > 0).sum())
    return (
        f"| kernel only, window {window} | {z.shape[0]}×{z.shape[1]} | {n_rel} "
        f"| {int(res.reach.sum())} (kernel) "
        f"| {t:.2f} | – | {n_rel / t:.0f} release cells/s | – | – |"
    )


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=3, help="timed runs (median)")
    parser.add_argument(
        "--window", type=int, nargs=3, default=(424, 424, 2), metavar=("ROW", "COL", "N")
    )
    parser.add_argument(
        "--big-window", type=int, nargs=3, default=(400, 400, 32), metavar=("ROW", "COL", "N")
    )
    parser.add_argument("--skip-big", action="store_true", help="skip the kernel-only row")
    parser.add_argument(
        "--preview-window",
        type=int,
        nargs=3,
        default=(408, 408, 16),
        metavar=("ROW", "COL", "N"),
        help="window of the preview-mode row (both in previewMode; 0 0 0 skips it)",
    )
    args = parser.parse_args(argv)
    z, rel, cell = small_case()
    start = time.perf_counter()
    runout(z, rel, cell)  # compile (or load the numba cache) before timing
    print(f"first call (numba compile or cache load): {time.perf_counter() - start:.1f} s")
    machine = platform.processor() or platform.machine()
    version = f"python {platform.python_version()}, numpy {np.__version__}"
    print(f"machine: {machine}, {version}, 1 thread")
    print(
        "| case | grid | release cells | reached (com4FlowPy) | kernel (s) | com4FlowPy (s) "
        "| ratio | reach IoU | max abs Δz_δ (m) |"
    )
    print("|---|---|---:|---:|---:|---:|---:|---:|---:|")
    print(compare("small (synthetic, 10 m)", z, rel, cell, args.repeats), flush=True)
    window = (args.window[0], args.window[1], args.window[2])
    print(
        compare(f"medium (bundled DEM, window {window})", *medium_case(window), args.repeats),
        flush=True,
    )
    pw = (args.preview_window[0], args.preview_window[1], args.preview_window[2])
    if pw[2] > 0:
        row = compare(f"preview mode, window {pw}", *medium_case(pw), args.repeats, preview=True)
        print(row, flush=True)
    if not args.skip_big:
        big = (args.big_window[0], args.big_window[1], args.big_window[2])
        print(full_row(big, args.repeats), flush=True)


if __name__ == "__main__":
    main()
