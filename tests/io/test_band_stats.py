"""The one statistics rule of our GeoTIFFs: strips/blocks combined == the whole band."""

from __future__ import annotations

import math

import numpy as np
import pytest

from hazardmap.io import band_stats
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


def test_reused_work_array__the_same_bits_as_a_fresh_one() -> None:
    """Session 8: the deviations go into this thread's reused float64 array; every tag is
    the same string as with a fresh array per strip (the subtraction and pairwise sum of
    before), for strips larger and smaller than the last one."""

    def fresh(values: np.ndarray) -> dict[str, str]:
        count, mean, m2 = 0, 0.0, 0.0
        for r in range(0, values.shape[0], band_stats.STRIP_ROWS):
            part = values[r : r + band_stats.STRIP_ROWS]
            v = part[np.isfinite(part)]
            n, m = v.size, float(v.mean(dtype=np.float64))
            dev = np.subtract(v, m, dtype=np.float64)
            s2 = float(np.square(dev, out=dev).sum())
            delta, total = m - mean, count + n
            mean += delta * n / total
            m2 += s2 + delta * delta * count * n / total
            count = total
        return {
            "STATISTICS_MEAN": repr(mean),
            "STATISTICS_STDDEV": repr(math.sqrt(m2 / count)),
        }

    rng = np.random.default_rng(8)
    for shape in ((1100, 900), (40, 3000), (700, 50)):
        values = (rng.normal(size=shape) * 900.0 + 1800.0).astype(np.float32)
        values.reshape(-1)[::89] = np.nan
        tags = band_stats.band_statistics(values)
        want = fresh(values)
        assert {k: tags[k] for k in want} == want


@pytest.mark.parametrize("dtype", [np.float32, np.float64])
@pytest.mark.parametrize(
    "shape", [(1, 1), (1, 7), (1, 8), (1, 129), (3, 5), (7, 1000), (100, 77), (512, 8192),
              (5, 8192 * 3 + 77)],
)  # fmt: skip
def test_compiled_moments__numpys_sums_bit_for_bit(shape: tuple[int, int], dtype: type) -> None:
    """The compiled pass (session 10) repeats numpy's pieces and pairwise trees exactly
    (numpy 2.4, measured; the probe of ``_agrees`` is checked by the first case here)."""
    rng = np.random.default_rng(shape[0] * shape[1])
    values = (rng.standard_normal(shape) * rng.choice([1e-3, 1.0, 1e3], shape) + 900).astype(dtype)
    if not band_stats._agrees():  # a numpy that sums otherwise: its own sums are kept
        assert band_stats._compiled_moments(values, None) is None
        return
    for nodata in (None, -9999.0, float("nan")):
        ours = band_stats._compiled_moments(values, nodata)
        assert ours is not None
        assert ours == band_stats._numpy_moments(values, nodata)
    strided = values[:, ::2]
    assert band_stats._compiled_moments(strided, None) == band_stats._numpy_moments(strided, None)


def test_compiled_moments__numpy_keeps_blocks_with_nan_inf_nodata_or_ints() -> None:
    values = np.linspace(-5.0, 5.0, 1000, dtype=np.float32).reshape(10, 100)
    for bad in (np.nan, np.inf, -np.inf):
        v = values.copy()
        v[3, 7] = bad
        assert band_stats._compiled_moments(v, None) is None
    assert band_stats._compiled_moments(values, 0.5) is None  # nodata within the range
    assert band_stats._compiled_moments(values.astype(np.int16), None) is None
    stats = BandStats(-9999.0)
    stats.add(np.where(values > 4, np.float32(-9999.0), values))  # numpy's path, masked
    assert stats.count == int((values <= 4).sum())


def test_the_probe_agrees_on_the_numpy_measured() -> None:
    """numpy 2.4 (measured): its float32 sums are pieces of 8192 values, pairwise each."""
    if not np.__version__.startswith("2.4."):
        pytest.skip(f"the sums were measured on numpy 2.4, not {np.__version__}")
    assert band_stats._agrees()
