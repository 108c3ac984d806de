"""Validation of hazardmap.kernels.runout against AvaFrame's com4FlowPy, run for real.

The reference is com4FlowPy's own core, ``avaframe.com4FlowPy.flowCore.calculation`` (the
function its tile runner ``flowCore.run`` hands every chunk of release cells to, with the
DEM, release raster, parameters, nodata value and cell size). We call it directly rather
than through ``com4FlowPyMain``: the main entry point imports avaframe's compiled com1DFA
module, which is built against numpy < 2 (avaframe pins ``numpy<2``) and does not import
next to this project's numpy 2, while flowCore/flowClass need only numpy and psutil. Install
the reference with ``pip install --no-deps avaframe psutil``; without it the test is skipped.

Case: a 100 × 100 DEM of 10 m cells (a 35° slope with a cross-valley bowl, two hills and a
nodata patch on the floor), three small release zones, com4FlowPy's default parameters and
a second set (α = 30°, exponent 4, flux threshold 1e-3, max z_δ 60 m).

Targets (issue 16): reach IoU ≥ 0.95, z_δ and travel angle within 5 % on the common cells.
Observed: identical reach and cell counts, z_δ/angles/lengths equal to float32 rounding. The
only systematic difference is that com4FlowPy stores its result rasters as float32 while
the kernel returns float64; there is no modelling difference (same routing, persistence,
energy line, flux cut-off, per-release-cell paths, nodata/border rule).
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np
import numpy.typing as npt
import pytest

from hazardmap.kernels.runout import runout

flow_core = pytest.importorskip("avaframe.com4FlowPy.flowCore")

F64 = npt.NDArray[np.float64]
F32 = npt.NDArray[np.float32]
CELL_M = 10.0
NODATA = -9999.0


def terrain(n: int = 100) -> tuple[F64, npt.NDArray[np.int32]]:
    """DEM (m, NaN patch) and release zones 1–3 (16 release cells)."""
    y, x = np.mgrid[0:n, 0:n].astype(np.float64) * CELL_M
    z = np.where(y < 450.0, (450.0 - y) * math.tan(math.radians(35.0)), 0.0) + 1500.0
    z += 0.0015 * (x - 500.0) ** 2
    z += 40.0 * np.exp(-(((x - 300.0) ** 2 + (y - 300.0) ** 2) / 80.0**2))
    z += 25.0 * np.exp(-(((x - 700.0) ** 2 + (y - 600.0) ** 2) / 60.0**2))
    z[70:74, 40:46] = np.nan
    rel = np.zeros((n, n), dtype=np.int32)
    rel[6:8, 20:23] = 1
    rel[8:10, 48:51] = 2
    rel[14:16, 74:76] = 3
    return z, rel


class Reference(NamedTuple):
    """com4FlowPy's result rasters (float32, -9999 where not reached) and zone ids per cell."""

    z_delta: F32
    flux: F32
    cell_count: npt.NDArray[np.int32]
    fp_angle: F32
    sl_angle: F32
    length: F32
    zone_ids: dict[tuple[int, int], npt.NDArray[np.int32]]


def com4flowpy(
    z: F64,
    rel: npt.NDArray[np.int32],
    alpha: float,
    exp: int,
    thr: float,
    max_z: float,
    preview: bool = False,
) -> Reference:
    """com4FlowPy's flowCore.calculation on the same input (nodata as -9999, like its reader);
    ``preview``: its ``previewMode`` (args[13])."""
    dem = np.where(np.isnan(z), NODATA, z)
    var = {
        "varUmaxBool": False,
        "varUmaxArray": None,
        "varAlphaBool": False,
        "varAlphaArray": None,
        "varExponentBool": False,
        "varExponentArray": None,
    }
    outputs = ["zDelta", "cellCounts", "travelLengthMax", "fpTravelAngleMax"]
    rel_out = {"relIdBool": True, "relIdArray": rel}
    args: list[object] = [
        dem,
        None,
        (rel > 0).astype(np.int32),
        alpha,
        float(exp),
        thr,
        max_z,
        NODATA,
        CELL_M,
    ]
    args += [False, False, var, False, preview, None, None, outputs, rel_out]
    res = flow_core.calculation(args)
    return Reference(res[0], res[1], res[2], res[5], res[6], res[7], res[12])


@pytest.mark.parametrize(
    ("alpha", "exp", "thr", "max_z"), [(25.0, 8, 3.0e-4, 8848.0), (30.0, 4, 1.0e-3, 60.0)]
)
def test_runout_matches_com4flowpy(alpha: float, exp: int, thr: float, max_z: float) -> None:
    z, rel = terrain()
    zd, flux, count, fp, sl, length, ids = com4flowpy(z, rel, alpha, exp, thr, max_z)
    ours = runout(
        z, rel, CELL_M, alpha_deg=alpha, exponent=exp, flux_threshold=thr, max_z_delta_m=max_z
    )
    ref_reach = count > 0
    both = ref_reach & ours.reach
    iou = both.sum() / (ref_reach | ours.reach).sum()
    assert ref_reach.sum() > 500
    assert iou >= 0.95  # issue 16 target
    assert iou == 1.0  # observed: the same cells
    np.testing.assert_array_equal(ours.cell_count, count)
    for ref, got in ((zd, ours.z_delta_m), (fp, ours.travel_angle_deg)):
        rel_err = np.abs(got[both] - ref[both]) / np.maximum(np.abs(ref[both]), 1e-3)
        assert rel_err.max() <= 0.05  # issue 16 target
        np.testing.assert_allclose(got[both], ref[both], rtol=1e-5, atol=1e-4)  # float32
    np.testing.assert_allclose(ours.sl_travel_angle_deg[both], sl[both], rtol=1e-5, atol=1e-4)
    np.testing.assert_allclose(ours.travel_length_m[both], length[both], rtol=1e-5, atol=1e-3)
    np.testing.assert_allclose(ours.flux[both], flux[both], rtol=1e-5, atol=1e-6)
    # the zone we name is one of the zones whose paths com4FlowPy records in the cell
    for (r, c), zone_ids in ids.items():
        assert ours.release_zone[r, c] in set(zone_ids.tolist())
    assert len(ids) == int(ref_reach.sum())


def test_preview_mode_matches_com4flowpy() -> None:
    """Issue 16, session 4: preview mode routes the release cells com4FlowPy's
    ``previewMode`` routes (a cell reached with z_δ > 0 by an earlier path is dropped from
    the list, and the loop index goes on in the shortened list), with the same results."""
    z, rel = terrain()
    rel = rel.copy()
    rel[6:12, 20:26] = 1  # a larger zone: upper cells' paths reach the lower ones
    ref = com4flowpy(z, rel, 25.0, 8, 3.0e-4, 8848.0, preview=True)
    full = runout(z, rel, CELL_M)
    for threads in (1, 2):
        ours = runout(z, rel, CELL_M, preview=True, n_threads=threads)
        assert 0 < ours.routed.sum() < (rel > 0).sum()  # some cells were dropped
        np.testing.assert_array_equal(ours.reach, ref.cell_count > 0)
        np.testing.assert_array_equal(ours.cell_count, ref.cell_count)
        both = ours.reach
        np.testing.assert_allclose(ours.z_delta_m[both], ref.z_delta[both], rtol=1e-5, atol=1e-4)
        np.testing.assert_allclose(
            ours.travel_angle_deg[both], ref.fp_angle[both], rtol=1e-5, atol=1e-4
        )
    # fewer paths, so a smaller runout than routing every cell (a subset, same z_δ or less)
    assert not (ours.reach & ~full.reach).any()
    assert (ours.z_delta_m[both] <= full.z_delta_m[both] + 1e-9).all()
