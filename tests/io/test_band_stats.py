"""The one statistics rule of our GeoTIFFs: strips/blocks combined == the whole band."""

from __future__ import annotations

import numpy as np
import pytest

from hazardmap.io.band_stats import BandStats, band_statistics


def _reference(values: np.ndarray, nodata: float | None = None) -> dict[str, float]:
    valid = np.isfinite(values) & ((values != nodata) if nodata is not None else True)
    v = values[valid].astype(np.float64)
    return {
        "STATISTICS_MINIMUM": v.min(),
        "STATISTICS_MAXIMUM": v.max(),
        "STATISTICS_MEAN": v.mean(),
        "STATISTICS_STDDEV": v.std(),
        "STATISTICS_VALID_PERCENT": 100.0 * v.size / values.size,
    }


@pytest.mark.parametrize("shape", [(1, 7), (513, 300), (1300, 97)])
def test_strips__equal_the_whole_band_two_pass(shape: tuple[int, int]) -> None:
    rng = np.random.default_rng(3)
    values = (1000.0 + 5.0 * rng.standard_normal(shape)).astype(np.float32)  # large offset
    values[rng.random(shape) < 0.2] = np.nan
    got = {k: float(v) for k, v in band_statistics(values).items()}
    ref = _reference(values)
    for key, want in ref.items():
        assert got[key] == pytest.approx(want, rel=1e-12, abs=1e-9), key


def test_blocks_in_any_order__same_tags_nodata_excluded() -> None:
    rng = np.random.default_rng(5)
    values = rng.uniform(0, 40, (200, 160)).astype(np.float32)
    values[:10] = -9999.0
    a, b = BandStats(-9999.0), BandStats(-9999.0)
    blocks = [values[r : r + 64, c : c + 48] for r in range(0, 200, 64) for c in range(0, 160, 48)]
    for blk in blocks:
        a.add(blk)
    for blk in reversed(blocks):
        b.add(blk)
    ta, tb = a.tags(), b.tags()
    ref = _reference(values, -9999.0)
    for key, want in ref.items():
        assert float(ta[key]) == pytest.approx(want, rel=1e-12), key
        assert float(tb[key]) == pytest.approx(float(ta[key]), rel=1e-12), key


def test_no_valid_cell__no_tags() -> None:
    assert band_statistics(np.full((4, 4), np.nan, np.float32)) == {}
    assert BandStats().tags() == {}
